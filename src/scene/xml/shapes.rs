//! The `<shape>` family: `sphere`, `rectangle` and `obj` meshes.
//!
//! [`shape`] reads what every shape has (its BSDF, `flip_normals`, `to_world`) and hands the
//! rest to the plugin registered for its type, which bakes `to_world` into world-space
//! primitives. Mitsuba 3.9.1 conventions followed (its plugins of the same names and their
//! `Shape`/`Mesh` bases; defaults in [`defaults`]):
//! - **BSDF**: at most one, inline or by `<ref>`; a shape without one gets a diffuse of
//!   reflectance 0.5, shared by all such shapes. Area emitters are refused.
//! - **Sphere**: `to_world · translate(center) · scale(radius)` is baked into a world centre
//!   `M·0` and radius `|M·x̂|`; a mirroring transform flips its normals, as Mitsuba's
//!   decomposition does. A non-uniform scale or shear is refused (Mitsuba only warns).
//! - **Rectangle**: Mitsuba's four vertices `(±1, ±1, 0)` (index bit 0 → x, bit 1 → y) and faces
//!   (1, 2, 0), (1, 3, 2), so both triangles share the bit-identical diagonal 1–2. Mitsuba
//!   shades a rectangle with the normal `M⁻ᵀ·ẑ`; when `det M < 0` refray swaps the winding so its
//!   geometric normal is that normal.
//! - **obj**: `filename` relative to the scene file's directory; `face_normals` off by default,
//!   so vertex normals are interpolated; `flip_tex_coords` on by default (v ↦ 1 − v)
//!   ([`crate::scene::obj`] reads the file).
//! - **uv** ([`SurfaceUv`]): a sphere keeps the inverse of its `to_world`'s linear part for
//!   its spherical coordinates; a rectangle's corner i has uv `(i & 1, i >> 1 & 1)`; an OBJ
//!   mesh has its `vt`s, or the hit's barycentrics without them.

use std::path::{Path, PathBuf};

use glam::{DMat4, DVec3, Vec2, Vec3};

use super::defaults;
use super::props::Props;
use super::syntax::{Child, Node, Prop, error};
use super::{EMITTER_TYPES, Interp, Result, tf};
use crate::scene::error::SceneErrorKind as Kind;
use crate::scene::obj::{ObjError, load_obj};
use crate::scene::{Shape, SurfaceUv};
use crate::shape::{Primitive, Sphere, Triangle};

/// What a shape plugin is given: its element, its properties (`flip_normals` and `to_world`
/// already read) and its `to_world` with the element that gave it.
pub(super) struct ShapeInput<'n> {
    pub(super) node: &'n Node,
    pub(super) props: Props<'n>,
    pub(super) to_world: Option<(DMat4, &'n Prop)>,
}

impl ShapeInput<'_> {
    /// The object-to-world transform (identity if not given).
    fn matrix(&self) -> DMat4 {
        self.to_world.map_or(DMat4::IDENTITY, |(m, _)| m)
    }
}

/// What a shape plugin makes: world-space primitives.
pub(super) struct Geometry {
    pub(super) primitives: Vec<Primitive>,
    /// Per-triangle vertex normals for smooth shading, as [`Shape::vertex_normals`].
    pub(super) vertex_normals: Option<Vec<[Vec3; 3]>>,
    /// How hits get their uv, as [`Shape::uv`].
    pub(super) uv: SurfaceUv,
    /// Whether the baked transform turns the primitives' normals inside out, so that
    /// `flip_normals` must be toggled to keep Mitsuba's orientation.
    pub(super) mirrored: bool,
}

impl Geometry {
    fn flat(primitives: Vec<Primitive>) -> Self {
        Self {
            primitives,
            vertex_normals: None,
            uv: SurfaceUv::Barycentric,
            mirrored: false,
        }
    }
}

/// A shape (the `index`-th of the scene) and its primitives, numbered from `first_prim`.
pub(super) fn shape<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    index: u32,
    first_prim: u32,
) -> Result<(Shape, Vec<Primitive>)> {
    let mut bsdf = None;
    for c in &node.children {
        match c {
            Child::Object(n) if n.tag == "emitter" => {
                return Err(n.err(
                    ld.file,
                    Kind::Unsupported,
                    format!(
                        "area emitters (an <emitter> inside a <shape>) are not supported; refray supports the emitters {} at scene level",
                        EMITTER_TYPES.join(", ")
                    ),
                ));
            }
            Child::Object(n) if n.tag != "bsdf" => {
                return Err(n.err(
                    ld.file,
                    Kind::UnknownProperty,
                    format!(
                        "unexpected {} inside {}; a shape holds one BSDF",
                        n.desc, node.desc
                    ),
                ));
            }
            _ => {
                let i = ld.bsdf_child(c, node)?;
                if bsdf.is_some() {
                    let (loc, desc) = c.loc_desc();
                    return Err(error(
                        ld.file,
                        Kind::InvalidValue,
                        loc,
                        desc,
                        "only a single BSDF can be specified per shape",
                    ));
                }
                bsdf = Some(i);
            }
        }
    }
    let bsdf = match bsdf {
        Some(i) => i,
        None => ld.default_bsdf(),
    };

    let mut props = Props::new(ld.file, node);
    let flip_normals = props.get_or("flip_normals", defaults::FLIP_NORMALS)?;
    let to_world = props.get::<DMat4>("to_world")?;
    let geometry = ld.shape_plugin(ShapeInput {
        node,
        props,
        to_world,
    })?;
    let name = node
        .id
        .clone()
        .unwrap_or_else(|| format!("{}#{index}", node.plugin));
    Ok((
        Shape {
            name,
            bsdf,
            flip_normals: flip_normals != geometry.mirrored,
            first_prim,
            vertex_normals: geometry.vertex_normals,
            uv: geometry.uv,
        },
        geometry.primitives,
    ))
}

/// `sphere`: one analytic sphere.
pub(super) fn sphere(ld: &mut Interp<'_>, mut shape: ShapeInput<'_>) -> Result<Geometry> {
    let node = shape.node;
    let center = shape
        .props
        .get_or::<DVec3>("center", defaults::SPHERE_CENTER)?;
    let radius = match shape.props.get::<f64>("radius")? {
        None => defaults::SPHERE_RADIUS,
        Some((r, p)) => {
            if r <= 0.0 {
                return Err(p.err(
                    ld.file,
                    Kind::InvalidValue,
                    format!("radius must be greater than zero, got {r}"),
                ));
            }
            r
        }
    };
    let m = shape.matrix();
    let to_world = shape.to_world;
    shape
        .props
        .finish(&["center", "radius", "to_world", "flip_normals"])?;
    let full = m * tf::translate(center) * tf::scale(DVec3::splat(radius));
    if tf::uniform_scale(&full).is_none() {
        let (loc, desc) = to_world.map_or((node.loc, node.desc.as_str()), |(_, p)| {
            (p.loc, p.desc.as_str())
        });
        return Err(error(
            ld.file,
            Kind::InvalidValue,
            loc,
            desc,
            "a sphere's to_world must be a rotation, uniform scale and translation; it has a \
             non-uniform scale or shear (Mitsuba only warns, then renders a sphere of radius |M·x|)",
        ));
    }
    // Mitsuba: centre M·0, radius |M·x̂|, normals flipped by a mirroring transform.
    let center = full.transform_point3(DVec3::ZERO).as_vec3();
    let radius = full.transform_vector3(DVec3::X).length() as f32;
    let mirrored = tf::linear(&full).determinant() < 0.0;
    if !(radius > 0.0 && radius.is_finite() && center.is_finite()) {
        return Err(node.err(
            ld.file,
            Kind::InvalidValue,
            format!(
                "the sphere's world radius {radius} or centre {center} is not representable in f32"
            ),
        ));
    }
    Ok(Geometry {
        mirrored,
        uv: SurfaceUv::Sphere {
            object_from_world: tf::linear(&full).inverse(),
        },
        ..Geometry::flat(vec![Primitive::Sphere(Sphere { center, radius })])
    })
}

/// `rectangle`: the square `[−1, 1]²` of the plane z = 0, as two triangles.
pub(super) fn rectangle(ld: &mut Interp<'_>, shape: ShapeInput<'_>) -> Result<Geometry> {
    let m = shape.matrix();
    shape.props.finish(&["to_world", "flip_normals"])?;
    let corner = |i: u32| {
        let x = if i & 1 == 1 { 1.0 } else { -1.0 };
        let y = if i & 2 == 2 { 1.0 } else { -1.0 };
        m.transform_point3(DVec3::new(x, y, 0.0)).as_vec3()
    };
    let p = [corner(0), corner(1), corner(2), corner(3)];
    if p.iter().any(|v| !v.is_finite()) {
        return Err(shape.node.err(
            ld.file,
            Kind::InvalidValue,
            "the rectangle's world vertices are not representable in f32",
        ));
    }
    // Mitsuba's faces; swapped under a mirroring to_world so that the winding normal is M⁻ᵀ·ẑ.
    let faces = if tf::linear(&m).determinant() > 0.0 {
        [[1, 2, 0], [1, 3, 2]]
    } else {
        [[1, 0, 2], [1, 2, 3]]
    };
    let corner_uv = |i: usize| Vec2::new((i & 1) as f32, (i >> 1 & 1) as f32);
    Ok(Geometry {
        uv: SurfaceUv::PerVertex(faces.iter().map(|f| f.map(corner_uv)).collect()),
        ..Geometry::flat(
            faces
                .iter()
                .map(|f| Primitive::Triangle(Triangle { p: f.map(|i| p[i]) }))
                .collect(),
        )
    })
}

/// `obj`: a triangle mesh from a Wavefront OBJ file.
pub(super) fn obj(ld: &mut Interp<'_>, mut shape: ShapeInput<'_>) -> Result<Geometry> {
    let m = shape.matrix();
    let props = &mut shape.props;
    let Some((filename, fprop)) = props.get::<&str>("filename")? else {
        return Err(shape.node.err(
            ld.file,
            Kind::Missing,
            "an obj shape needs <string name=\"filename\" value=\"...\"/>",
        ));
    };
    let face_normals = props.get_or("face_normals", defaults::FACE_NORMALS)?;
    let flip_tex_coords = props.get_or("flip_tex_coords", defaults::FLIP_TEX_COORDS)?;
    shape.props.finish(&[
        "filename",
        "face_normals",
        "flip_normals",
        "to_world",
        "flip_tex_coords",
    ])?;
    let path = if Path::new(filename).is_absolute() {
        PathBuf::from(filename)
    } else {
        ld.base_dir.join(filename)
    };
    if !path.is_file() {
        return Err(fprop.err(
            ld.file,
            Kind::Io,
            format!(
                "mesh file not found: {} (relative paths start at the scene file's directory)",
                path.display()
            ),
        ));
    }
    let mesh = load_obj(&path, &m, face_normals, flip_tex_coords).map_err(|e| match e {
        ObjError::Io(msg) => fprop.err(ld.file, Kind::Io, msg),
        ObjError::Invalid(msg) => fprop.err(ld.file, Kind::Mesh, msg),
    })?;
    Ok(Geometry {
        primitives: mesh
            .triangles
            .into_iter()
            .map(|p| Primitive::Triangle(Triangle { p }))
            .collect(),
        vertex_normals: mesh.vertex_normals,
        uv: mesh
            .vertex_uvs
            .map_or(SurfaceUv::Barycentric, SurfaceUv::PerVertex),
        mirrored: false,
    })
}
