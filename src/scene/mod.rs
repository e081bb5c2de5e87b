//! The scene refray renders: primitives with their shapes and BSDFs, lights, background, camera
//! and settings.
//!
//! A [`Scene`] is plain data, built by the Mitsuba XML loader ([`xml`]) or by hand in tests. All
//! transforms are baked: primitives, lights and camera hold *local* coordinates, world
//! coordinates minus the scene's [`anchor`] ([`Scene::anchor`], zero for a scene near the
//! origin, where local and world coordinates coincide). Each primitive belongs to one
//! [`Shape`] (one XML `<shape>`), which names its BSDF and, for meshes, its vertex normals.
//!
//! Surface points carry Mitsuba 3.9.1's uv parameterization ([`SurfaceUv`]) when their BSDF
//! has a texture that varies (and only then, so untextured scenes pay nothing for it):
//! - **sphere** (`sphere.cpp`): the direction d of the hit from the centre in the sphere's
//!   object frame, `u = φ/2π` with `φ = atan2(d_y, d_x)` in [0, 2π), `v = θ/π` with
//!   `θ = acos(d_z)`; v = 0 at the object's +Z pole;
//! - **meshes** (`mesh.cpp`): the vertex uvs interpolated with the hit's barycentrics, or the
//!   barycentrics `(b1, b2)` themselves when the mesh has none; a `rectangle`'s vertex i has
//!   uv `(i & 1, i >> 1 & 1)`;
//! - **disk** (`disk.cpp`): `(r, φ/2π)` of the hit in the disk's object frame;
//! - **cylinder** (`cylinder.cpp`): `(φ/2π, z)` in its object frame (z = 0 at `p0`, 1 at
//!   `p1`). Both come from the primitive itself ([`crate::shape::Disk::uv`],
//!   [`crate::shape::Cylinder::uv`]).
//!
//! A BSDF with a normal or bump map also needs the tangents of Mitsuba's shading frame at the
//! hit ([`Scene::tangents`], from each shape's `dp_du`) and, for a bump map, the surface's
//! derivatives ([`Scene::dp_duv`]); they are made, like the uv, only for such BSDFs, when the
//! hit's texture point is ([`Scene::tex_point`], [`Scene::frame`]).

pub mod anchor;
pub mod cie_tables;
pub mod conductor_iors;
pub mod error;
pub mod ior;
pub mod mesh;
pub mod obj;
pub mod spectrum;
pub mod transform;
pub mod xml;

pub use error::{SceneError, SceneErrorKind};

use glam::{DMat3, DVec3, Vec2, Vec3};

use crate::accel::Hit;
use crate::bsdf::Bsdf;
use crate::camera::Camera;
use crate::filter::Filter;
use crate::light::{Background, Light};
use crate::ray::Ray;
use crate::ray::coordinate_system;
use crate::shape::{Primitive, SurfacePoint, Triangle};
use crate::texture::{MeshPoint, ShapeAttribute, SurfaceDerivs, TexPoint};

/// One `<shape>` of the scene file.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    /// The XML `id`, or `"<type>#<index>"` for an unnamed shape.
    pub name: String,
    /// Index into [`Scene::bsdfs`].
    pub bsdf: u32,
    /// Mitsuba's `flip_normals`: both the geometric and the shading normal are negated.
    pub flip_normals: bool,
    /// The first primitive of this shape; its primitives are contiguous.
    pub first_prim: u32,
    /// Per-triangle vertex normals (unit, world space) for smooth shading, indexed by
    /// `prim − first_prim`; `None` shades with the geometric normal.
    pub vertex_normals: Option<Vec<[Vec3; 3]>>,
    /// How hits on this shape get their uv.
    pub uv: SurfaceUv,
    /// The mesh file's named attributes (`vertex_color`, `face_foo`, …), for Mitsuba's
    /// `mesh_attribute` texture.
    pub attributes: Vec<ShapeAttribute>,
}

/// A shape's uv parameterization (module doc); disks and cylinders take theirs from the
/// primitive and carry [`SurfaceUv::Barycentric`] here.
#[derive(Clone, Debug, PartialEq)]
pub enum SurfaceUv {
    /// A mesh without texture coordinates: uv = (b1, b2), Mitsuba's fallback.
    Barycentric,
    /// Per-triangle vertex uvs, indexed by `prim − first_prim`.
    PerVertex(Vec<[Vec2; 3]>),
    /// A sphere: spherical coordinates of the hit in the sphere's object frame, whose axes
    /// are the rows of `object_from_world` (the inverse of `to_world`'s rotation).
    Sphere { object_from_world: DMat3 },
}

impl SurfaceUv {
    /// The per-triangle vertex uvs, if the shape has them.
    #[must_use]
    pub fn per_vertex(&self) -> Option<&[[Vec2; 3]]> {
        match self {
            SurfaceUv::PerVertex(uvs) => Some(uvs),
            SurfaceUv::Barycentric | SurfaceUv::Sphere { .. } => None,
        }
    }

    /// The uv of a hit at `p` (barycentrics `b1`, `b2` of the shape's `local`-th triangle, or
    /// a point of the sphere of centre `center`).
    #[must_use]
    pub fn eval(&self, local: usize, b1: f32, b2: f32, p: Vec3, center: Vec3) -> Vec2 {
        match self {
            SurfaceUv::Barycentric => Vec2::new(b1, b2),
            SurfaceUv::PerVertex(uvs) => {
                let [t0, t1, t2] = uvs[local];
                (1.0 - b1 - b2) * t0 + b1 * t1 + b2 * t2
            }
            SurfaceUv::Sphere { object_from_world } => {
                let d: DVec3 = *object_from_world * (p.as_dvec3() - center.as_dvec3());
                let d = d.normalize_or(DVec3::Z);
                let mut phi = d.y.atan2(d.x);
                if phi < 0.0 {
                    phi += std::f64::consts::TAU;
                }
                let theta = d.z.clamp(-1.0, 1.0).acos();
                Vec2::new(
                    (phi / std::f64::consts::TAU) as f32,
                    (theta / std::f64::consts::PI) as f32,
                )
            }
        }
    }
}

/// Everything needed to render an image.
#[derive(Clone, Debug)]
pub struct Scene {
    pub camera: Camera,
    /// Samples per pixel along each axis: N×N cell-centre samples.
    pub samples_per_axis: u32,
    /// The film's reconstruction filter: how samples are weighed into pixels.
    pub filter: Filter,
    /// How many pixels beyond each edge of the film have their samples traced too, for the
    /// film's pixels within the filter's reach (Mitsuba's `sample_border`: the filter's
    /// [`Filter::border_size`]; 0 without it, where only the film's own samples exist).
    pub sample_border: u32,
    /// The largest number of specular bounces on a path (`docs/design.md` §1).
    pub max_depth: u32,
    pub primitives: Vec<Primitive>,
    /// The shape of each primitive (index into `shapes`).
    pub prim_shape: Vec<u32>,
    pub shapes: Vec<Shape>,
    pub bsdfs: Vec<Bsdf>,
    pub lights: Vec<Light>,
    /// What escaping rays see (`constant` or `envmap`; black if there is none). It lights
    /// nothing.
    pub background: Background,
    /// Remarks the loader made about the file that are not errors (e.g. a rounded sample count).
    pub notes: Vec<String>,
    /// The world position of the local origin ([`anchor`]): every position in the scene is
    /// its world position minus this, computed in f64 before rounding to f32.
    pub anchor: DVec3,
    /// The unit geometric normal of each triangle ([`Triangle::geometric_normal`], before
    /// `flip_normals`), indexed like `primitives` (zero for the other kinds), so that a hit
    /// reads it rather than recomputes it: 12 bytes a primitive ([`face_normals`]). It may be
    /// shorter than `primitives` (empty in a scene built by hand, or primitives appended
    /// after it was made): a hit beyond it computes its normal, with the same bits.
    pub face_normals: Vec<Vec3>,
    /// What loading the scene file read and did.
    pub loaded: LoadTally,
}

/// What loading a scene read and did, counted as it went: the work of a load, bounded by
/// [`crate::limits::MAX_SCENE_TEXT_BYTES`] and [`crate::limits::MAX_INCLUDES`], and what
/// shows that it stays linear in what it reads.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LoadTally {
    /// Scene text read, in bytes: the scene file, every included file each time it is
    /// included, every spectrum file.
    pub bytes: u64,
    /// `<include>`s followed, each time.
    pub includes: u32,
    /// Files read besides the scene file, each time one is read: included, spectrum, mesh and
    /// image files (a mesh or image file named by many shapes or textures is read once).
    pub files_read: u32,
    /// Directories looked in to resolve relative file names (includes, meshes, images,
    /// spectra), one per directory tried.
    pub path_lookups: u64,
    /// Names looked up while reading the text: `$name` parameters (by substitution and by
    /// `<default>`), property names (checked for repeats within their object), `id`s
    /// (checked for repeats in the file) and `<ref>`s (each time one is resolved).
    pub name_lookups: u64,
    /// The work of finding elements' lines and columns for messages, over all files: one step
    /// per element located plus one per byte of its line scanned to count its column.
    pub location_steps: u64,
}

/// [`Scene::face_normals`] of `primitives`.
#[must_use]
pub fn face_normals(primitives: &[Primitive]) -> Vec<Vec3> {
    primitives
        .iter()
        .map(|p| match p {
            Primitive::Triangle(t) => t.geometric_normal(),
            _ => Vec3::ZERO,
        })
        .collect()
}

/// A ray's hit on a surface, with everything shading needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interaction {
    pub p: Vec3,
    /// Per-axis bound on the rounding error of `p`.
    pub p_error: Vec3,
    /// Unit geometric normal (after `flip_normals`).
    pub n_geo: Vec3,
    /// Unit shading normal (interpolated vertex normal, or `n_geo`).
    pub n_shading: Vec3,
    /// Mitsuba's uv of the point, when the shape's BSDF has a texture that varies; else 0.
    pub uv: Vec2,
    /// Index into `Scene::shapes`.
    pub shape: u32,
    /// The primitive's index within its shape (a mesh's triangle) and the hit's barycentrics
    /// `(b1, b2)` on it, for `mesh_attribute` textures.
    pub local_prim: u32,
    pub bary: Vec2,
}

impl Scene {
    /// The world position of a local point (in f64, as the anchor was subtracted).
    #[must_use]
    pub fn to_world(&self, local: Vec3) -> DVec3 {
        local.as_dvec3() + self.anchor
    }

    /// The full surface description of a hit returned by an intersector for `ray`.
    #[inline(always)]
    #[must_use]
    pub fn interaction(&self, ray: &Ray, hit: &Hit) -> Interaction {
        let shape_id = self.prim_shape[hit.prim as usize];
        let shape = &self.shapes[shape_id as usize];
        let prim = &self.primitives[hit.prim as usize];
        // The rest is made in each arm (`with_surface`), so that a triangle's point stays in
        // registers instead of meeting the other primitives' out-of-line result in memory.
        match prim {
            Primitive::Triangle(tri) => {
                let (p, p_error) = tri.point(hit.hit.b1, hit.hit.b2);
                let n = self.face_normal(hit.prim, tri);
                self.with_surface(hit, shape_id, shape, SurfacePoint { p, p_error, n })
            }
            // Inline too: out of line, the ray's origin is read from the caller's copy in a
            // way the store buffer cannot forward (a stall every sphere hit).
            Primitive::Sphere(sphere) => {
                let sp = sphere.surface_point(ray, hit.hit.t);
                self.with_surface(hit, shape_id, shape, sp)
            }
            _ => {
                let sp = prim.surface_point(ray, &hit.hit);
                self.with_surface(hit, shape_id, shape, sp)
            }
        }
    }

    /// [`Scene::interaction`] of `hit` from its surface point `sp` (made already, as
    /// `Primitive::surface_point` makes it).
    #[inline(always)]
    #[must_use]
    pub fn interaction_at(&self, hit: &Hit, sp: SurfacePoint) -> Interaction {
        let shape_id = self.prim_shape[hit.prim as usize];
        self.with_surface(hit, shape_id, &self.shapes[shape_id as usize], sp)
    }

    /// The unit face normal of triangle `tri`, primitive `prim`: read from
    /// [`Scene::face_normals`] where it holds one, else computed.
    #[inline(always)]
    #[must_use]
    pub fn face_normal(&self, prim: u32, tri: &Triangle) -> Vec3 {
        match self.face_normals.get(prim as usize) {
            Some(&n) => n,
            None => tri.geometric_normal(),
        }
    }

    /// [`Scene::interaction`] from the surface point `sp` of `hit` on shape `shape_id`.
    #[inline(always)]
    fn with_surface(
        &self,
        hit: &Hit,
        shape_id: u32,
        shape: &Shape,
        sp: SurfacePoint,
    ) -> Interaction {
        let local = hit.prim - shape.first_prim;
        let prim = &self.primitives[hit.prim as usize];
        let (b1, b2) = (hit.hit.b1, hit.hit.b2);
        let (n_geo, n_shading) = surface_normals(shape, hit, sp.n);
        // Chosen as one 64-bit value: as two floats, the choice is stored in two halves that a
        // later 8-byte read of the uv cannot take from the store buffer (a stall every hit).
        let uv_bits = if self.bsdfs[shape.bsdf as usize].uses_uv() {
            let uv = surface_uv(prim, shape, local, b1, b2, sp.p);
            u64::from(uv.x.to_bits()) | u64::from(uv.y.to_bits()) << 32
        } else {
            0
        };
        let uv = Vec2::new(
            f32::from_bits(uv_bits as u32),
            f32::from_bits((uv_bits >> 32) as u32),
        );
        Interaction {
            p: sp.p,
            p_error: sp.p_error,
            n_geo,
            n_shading,
            uv,
            shape: shape_id,
            local_prim: local,
            bary: Vec2::new(b1, b2),
        }
    }

    /// Where the textures of the BSDF at `it` are evaluated: its uv, and on a mesh its
    /// triangle.
    #[must_use]
    pub fn tex_point(&self, it: &Interaction) -> TexPoint<'_> {
        self.tex_point_on(&self.shapes[it.shape as usize], it)
    }

    /// The BSDF of the shape hit at `it` and where its textures are read: [`Scene::bsdf`] and
    /// [`Scene::tex_point`] with one lookup of the shape.
    #[inline(always)]
    #[must_use]
    pub fn bsdf_at(&self, it: &Interaction) -> (&Bsdf, TexPoint<'_>) {
        let shape = &self.shapes[it.shape as usize];
        (
            &self.bsdfs[shape.bsdf as usize],
            self.tex_point_on(shape, it),
        )
    }

    #[inline(always)]
    fn tex_point_on<'a>(&'a self, shape: &'a Shape, it: &Interaction) -> TexPoint<'a> {
        let (tangents, derivs) = if self.bsdfs[shape.bsdf as usize].uses_frame() {
            let (t, d) = self.frame(shape, it);
            (Some(t), Some(d))
        } else {
            (None, None)
        };
        TexPoint {
            uv: it.uv,
            mesh: (!shape.attributes.is_empty()).then_some(MeshPoint {
                attributes: &shape.attributes,
                triangle: it.local_prim as usize,
                b1: it.bary.x,
                b2: it.bary.y,
            }),
            tangents,
            derivs,
        }
    }

    /// The tangents `(s, t)` of the shading frame and the surface's derivatives at `it`
    /// ([`Scene::tangents`], [`Scene::dp_duv`]).
    #[inline(never)]
    #[must_use]
    pub fn frame(&self, shape: &Shape, it: &Interaction) -> ([Vec3; 2], SurfaceDerivs) {
        let [dp_du, dp_dv] = self.dp_duv(shape, it);
        let derivs = SurfaceDerivs {
            dp_du,
            dp_dv,
            n: it.n_shading,
            n_geo: it.n_geo,
        };
        (tangents_from(it.n_shading, dp_du), derivs)
    }

    /// The tangents `(s, t)` of Mitsuba's shading frame at `it` (`initialize_sh_frame`):
    /// `s = normalize(dp_du − n·(n·dp_du))` with `n` the shading normal (after
    /// `flip_normals`), `coordinate_system(n).0` where `dp_du` is zero, and `t = n × s`.
    #[inline(never)]
    #[must_use]
    pub fn tangents(&self, shape: &Shape, it: &Interaction) -> [Vec3; 2] {
        tangents_from(it.n_shading, self.dp_du(shape, it))
    }

    /// Mitsuba's `dp_du` at `it`, the derivative of the surface point along u:
    /// - a triangle (`mesh.cpp`): with vertex uvs, `(Δuv₂.v·Δp₁ − Δuv₁.v·Δp₂) / det`,
    ///   `det = Δuv₁.u·Δuv₂.v − Δuv₁.v·Δuv₂.u` (`Δpₖ = pₖ − p₀`, `Δuvₖ = uvₖ − uv₀`), or
    ///   `coordinate_system(n_face).0` where `det = 0`; without them `p₁ − p₀`;
    /// - a sphere (`sphere.cpp`): `2π·M·(−d_y, d_x, 0)`, `d` the hit's direction in the object
    ///   frame and `M` the sphere's `to_world` (zero at the poles);
    /// - a disk or a cylinder: [`crate::shape::Disk::dp_du`], [`crate::shape::Cylinder::dp_du`].
    #[must_use]
    pub fn dp_du(&self, shape: &Shape, it: &Interaction) -> Vec3 {
        self.dp_duv(shape, it)[0]
    }

    /// Mitsuba's `dp_du` ([`Scene::dp_du`]) and `dp_dv` at `it`, the derivatives of the
    /// surface point along u and v:
    /// - a triangle with vertex uvs: `dp_dv = (Δuv₁.u·Δp₂ − Δuv₂.u·Δp₁) / det`, and
    ///   `coordinate_system(n_face)` for both where `det = 0`; without them `p₂ − p₀`;
    /// - a sphere: `π·M·(d_z cos φ, d_z sin φ, −ρ)`, `ρ = √(d_x² + d_y²)`, `(cos φ, sin φ) =
    ///   (d_x, d_y)/ρ`, and `π·M·(1, 0, 0)` at the poles;
    /// - a disk or a cylinder: [`crate::shape::Disk::dp_dv`], [`crate::shape::Cylinder::dp_dv`].
    #[must_use]
    pub fn dp_duv(&self, shape: &Shape, it: &Interaction) -> [Vec3; 2] {
        let local = it.local_prim as usize;
        match &self.primitives[(shape.first_prim + it.local_prim) as usize] {
            Primitive::Triangle(tri) => {
                let [p0, p1, p2] = tri.p;
                let (dp0, dp1) = (p1 - p0, p2 - p0);
                match shape.uv.per_vertex() {
                    None => [dp0, dp1],
                    Some(uvs) => {
                        let [uv0, uv1, uv2] = uvs[local];
                        let (duv0, duv1) = (uv1 - uv0, uv2 - uv0);
                        let det = duv0.x * duv1.y - duv0.y * duv1.x;
                        if det == 0.0 {
                            let (s, t) = coordinate_system(tri.geometric_normal().as_dvec3());
                            [s.as_vec3(), t.as_vec3()]
                        } else {
                            let inv = 1.0 / det;
                            [
                                (duv1.y * dp0 - duv0.y * dp1) * inv,
                                (duv0.x * dp1 - duv1.x * dp0) * inv,
                            ]
                        }
                    }
                }
            }
            Primitive::Sphere(sphere) => match &shape.uv {
                SurfaceUv::Sphere { object_from_world } => {
                    let d = (*object_from_world * (it.p - sphere.center).as_dvec3())
                        .normalize_or(DVec3::Z);
                    // `object_from_world` is M⁻¹ with M = r·R, R orthogonal: M = r²·M⁻ᵀ.
                    let r2 = f64::from(sphere.radius) * f64::from(sphere.radius);
                    let m = object_from_world.transpose();
                    let rho = d.x.hypot(d.y);
                    let dv = if rho == 0.0 {
                        DVec3::X
                    } else {
                        DVec3::new(d.z * d.x / rho, d.z * d.y / rho, -rho)
                    };
                    [
                        (m * DVec3::new(-d.y, d.x, 0.0) * (std::f64::consts::TAU * r2)).as_vec3(),
                        (m * dv * (std::f64::consts::PI * r2)).as_vec3(),
                    ]
                }
                SurfaceUv::Barycentric | SurfaceUv::PerVertex(_) => [Vec3::ZERO; 2],
            },
            Primitive::Disk(d) => [d.dp_du(it.p), d.dp_dv(it.p)],
            Primitive::Cylinder(c) => [c.dp_du(it.p), c.dp_dv(it.p)],
        }
    }

    /// The BSDF of a shape.
    #[must_use]
    pub fn bsdf(&self, shape: u32) -> &Bsdf {
        &self.bsdfs[self.shapes[shape as usize].bsdf as usize]
    }
}

/// Mitsuba's shading tangents about the unit normal `n` from `dp_du`:
/// `s = normalize(dp_du − n·(n·dp_du))`, `coordinate_system(n).0` where `dp_du` is zero, and
/// `t = n × s`.
#[must_use]
pub fn tangents_from(n: Vec3, dp_du: Vec3) -> [Vec3; 2] {
    let s = if dp_du == Vec3::ZERO {
        coordinate_system(n.as_dvec3()).0.as_vec3()
    } else {
        (dp_du - n * n.dot(dp_du)).normalize()
    };
    [s, n.cross(s)]
}

/// The geometric and shading normals of `hit` on `shape` whose surface point has the normal
/// `n`, as [`Scene::interaction`] makes them: the shading normal interpolated from the vertex
/// normals (`n` where they are absent or sum to zero), both negated under `flip_normals`.
#[inline(always)]
#[must_use]
pub fn surface_normals(shape: &Shape, hit: &Hit, n: Vec3) -> (Vec3, Vec3) {
    let (b1, b2) = (hit.hit.b1, hit.hit.b2);
    let mut n_shading = match &shape.vertex_normals {
        Some(normals) => {
            let [n0, n1, n2] = normals[(hit.prim - shape.first_prim) as usize];
            let interpolated = (1.0 - b1 - b2) * n0 + b1 * n1 + b2 * n2;
            interpolated.try_normalize().unwrap_or(n)
        }
        None => n,
    };
    let mut n_geo = n;
    if shape.flip_normals {
        n_geo = -n_geo;
        n_shading = -n_shading;
    }
    (n_geo, n_shading)
}

/// The uv of a hit at `p` on `prim`, the `local`-th primitive of `shape` (barycentrics `b1`,
/// `b2` on a triangle); out of line, since only textured BSDFs need it.
#[inline(never)]
fn surface_uv(prim: &Primitive, shape: &Shape, local: u32, b1: f32, b2: f32, p: Vec3) -> Vec2 {
    let local = local as usize;
    match prim {
        Primitive::Sphere(s) => shape.uv.eval(local, 0.0, 0.0, p, s.center),
        Primitive::Triangle(_) => shape.uv.eval(local, b1, b2, p, Vec3::ZERO),
        // Their own parameterizations, whatever the shape's uv says.
        Primitive::Disk(d) => d.uv(p),
        Primitive::Cylinder(c) => c.uv(p),
    }
}
