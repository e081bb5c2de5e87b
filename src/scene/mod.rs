//! The scene refray renders: primitives with their shapes and BSDFs, lights, background, camera
//! and settings.
//!
//! A [`Scene`] is plain data, built by the Mitsuba XML loader ([`xml`]) or by hand in tests. All
//! transforms are baked: primitives hold world-space geometry. Each primitive belongs to one
//! [`Shape`] (one XML `<shape>`), which names its BSDF and, for meshes, its vertex normals.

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

use glam::{Vec2, Vec3};

use crate::accel::Hit;
use crate::bsdf::Bsdf;
use crate::camera::Camera;
use crate::light::{Background, Light};
use crate::ray::Ray;
use crate::shape::Primitive;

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
    /// Per-triangle texture coordinates, indexed as `vertex_normals`, for meshes whose file
    /// has them (`ply`, `serialized`) and for `cube`; `None` otherwise (Mitsuba then uses the
    /// barycentrics `(b1, b2)`). Read for textures; shading does not use them yet.
    pub uv: Option<Vec<[Vec2; 3]>>,
    /// The mesh file's named attributes (`vertex_color`, `face_foo`, …), for Mitsuba's
    /// `mesh_attribute` texture.
    pub attributes: Vec<ShapeAttribute>,
}

/// A named per-vertex or per-face attribute of a mesh, laid out per triangle of its shape.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeAttribute {
    /// Mitsuba's name, with its `vertex_` or `face_` prefix.
    pub name: String,
    /// Components per value: 1, 3 or 4.
    pub dim: usize,
    /// `vertex_`: `3 · dim` values per triangle (its corners in order); `face_`: `dim` values
    /// per triangle.
    pub values: Vec<f32>,
}

/// Everything needed to render an image.
#[derive(Clone, Debug)]
pub struct Scene {
    pub camera: Camera,
    /// Samples per pixel along each axis: N×N cell-centre samples.
    pub samples_per_axis: u32,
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
    /// Index into `Scene::shapes`.
    pub shape: u32,
}

impl Scene {
    /// The full surface description of a hit returned by an intersector for `ray`.
    #[must_use]
    pub fn interaction(&self, ray: &Ray, hit: &Hit) -> Interaction {
        let prim = &self.primitives[hit.prim as usize];
        let sp = prim.surface_point(ray, &hit.hit);
        let shape_id = self.prim_shape[hit.prim as usize];
        let shape = &self.shapes[shape_id as usize];
        let mut n_shading = match &shape.vertex_normals {
            Some(normals) => {
                let [n0, n1, n2] = normals[(hit.prim - shape.first_prim) as usize];
                let (b1, b2) = (hit.hit.b1, hit.hit.b2);
                let n = (1.0 - b1 - b2) * n0 + b1 * n1 + b2 * n2;
                n.try_normalize().unwrap_or(sp.n)
            }
            None => sp.n,
        };
        let mut n_geo = sp.n;
        if shape.flip_normals {
            n_geo = -n_geo;
            n_shading = -n_shading;
        }
        Interaction {
            p: sp.p,
            p_error: sp.p_error,
            n_geo,
            n_shading,
            shape: shape_id,
        }
    }

    /// The BSDF of a shape.
    #[must_use]
    pub fn bsdf(&self, shape: u32) -> &Bsdf {
        &self.bsdfs[self.shapes[shape as usize].bsdf as usize]
    }
}
