//! The `<shape>` family: `sphere`, `disk`, `cylinder`, `rectangle`, `cube`, the meshes `obj`,
//! `ply` and `serialized`, and `shapegroup`/`instance`.
//!
//! The `type` attribute is read once into a [`ShapeType`] (an unknown one refused, naming the
//! supported ones), and [`ShapeType::role`] is the one place per type: for a surface, its
//! builder, its [`Extent`] for the survey (object-space bounds for the anchor, primitives for
//! the limit) and its rule under a mirroring instance ([`Instanced`]), together; a shapegroup
//! or an instance is handled by the scene's driver. Every other decision on the type is an
//! exhaustive `match`, so a new type does not compile until each is made, and the tests build
//! every surface type to check that its bounds hold its geometry, that the survey counts its
//! primitives and that instancing keeps its normals. Adding a shape: a line in
//! `shape_types!`, an arm in [`ShapeType::role`] with its build and extent functions (below),
//! a sample in the tests, and its conventions in this doc.
//!
//! [`shape`] reads what every shape has (its BSDF, `flip_normals`, `to_world`) and hands the
//! rest to its type's builder, which bakes its transform into primitives. That
//! transform ends with the move to the scene's local coordinates (`−anchor`,
//! [`crate::scene::anchor`]); a plugin builds from [`ShapeInput::matrix`] (or
//! [`ShapeInput::matrices`]) and so joins the anchor without knowing of it. [`survey`] finds
//! where the geometry lies, in f64, for the anchor, and counts the primitives it makes,
//! instances included, against the primitive limit, before any shape is built. Mitsuba
//! 3.9.1 conventions followed (its plugins of the same names and their `Shape`/`Mesh` bases;
//! defaults in [`defaults`]):
//! - **BSDF**: at most one, inline or by `<ref>`; a shape without one gets a diffuse of
//!   reflectance 0.5, shared by all such shapes. Area emitters are refused.
//! - **Sphere**: `to_world · translate(center) · scale(radius)` is baked into a world centre
//!   `M·0` and radius `|M·x̂|`; a mirroring transform flips its normals, as Mitsuba's
//!   decomposition does. A non-uniform scale or shear is refused (Mitsuba only warns).
//! - **Disk**: the unit disk of the object plane z = 0 placed by the full `to_world` (kept in
//!   f64, [`crate::shape::Disk`]); normal `M⁻ᵀ·ẑ`; `flip_normals` negates it (Mitsuba's
//!   `to_world · scale(1, 1, −1)`, which changes nothing else). No other parameters.
//! - **Cylinder**: `p0` (0, 0, 0), `p1` (0, 0, 1), `radius` 1: the open unit cylinder placed by
//!   `to_world · translate(p0) · to_frame(d̂) · scale(r, r, |d|)`, `d = p1 − p0`, the frame's
//!   x and y from Mitsuba's `coordinate_system(d̂)` (which fixes where u = 0 lies); normal
//!   outward, whatever the sign of `det M` (Mitsuba's cylinder toggles its flip for a mirroring
//!   transform, which keeps it outward). `p0 = p1` or a zero radius is refused; a negative
//!   radius is Mitsuba's (the same surface, u turned by a half). Both accept non-uniform scales
//!   and shears (ellipses, elliptic cylinders), as Mitsuba renders them.
//! - **Rectangle**: Mitsuba's four vertices `(±1, ±1, 0)` (index bit 0 → x, bit 1 → y) and faces
//!   (1, 2, 0), (1, 3, 2), so both triangles share the bit-identical diagonal 1–2. Mitsuba
//!   shades a rectangle with the normal `M⁻ᵀ·ẑ`; when `det M < 0` refray swaps the winding so its
//!   geometric normal is that normal.
//! - **Cube**: Mitsuba's 24 vertices and 12 triangles over `[−1, 1]³`, one normal per face (so
//!   `face_normals` has no effect and is not read) and its per-face uv ([`CUBE_FACES`]).
//! - **Mesh files** (`obj`, `ply`, `serialized`): `filename` through the scene's search
//!   directories ([`super::resolver`]: later `<path>`s, then the scene file's directory, then
//!   the working directory — also for a shape written in an included file, as in Mitsuba).
//!   Positions by `to_world`, file normals by its inverse transpose, renormalised;
//!   `face_normals` (off by default) shades with the face normal; without file normals,
//!   vertex normals are Mitsuba's angle-weighted average of the face normals, computed after
//!   the transform (a zero sum gives (1, 0, 0)). `ply` keeps uv (`flip_tex_coords`, default
//!   off, takes v to 1 − v) and its named attributes; `serialized` reads `shape_index` and
//!   has no `flip_tex_coords`. [`crate::scene::mesh`] and [`crate::scene::obj`] read the
//!   files; a file is read once however many shapes and instances use it. A shape copies to
//!   its triangles only the attributes its BSDF reads (at most
//!   [`limits::MAX_SHAPE_ATTRIBUTES`]); a PLY reader keeps only those some texture reads.
//! - **PLY polygons**: Mitsuba 3.9.1 refuses faces that are not triangles ("is this a
//!   triangle mesh?"); refray splits them into fans, the split Mitsuba's own OBJ reader makes,
//!   and notes that Mitsuba refuses the file. A quad mesh then renders as the same mesh
//!   written as OBJ renders in Mitsuba, and the note says the file itself has no Mitsuba
//!   reference.
//! - **uv** ([`SurfaceUv`]): a sphere keeps the inverse of its `to_world`'s linear part for
//!   its spherical coordinates; a disk `(r, φ/2π)` and a cylinder `(φ/2π, z)` take theirs from
//!   their primitive's object frame; a rectangle's corner i has uv `(i & 1, i >> 1 & 1)`; an
//!   OBJ mesh has its `vt`s, or the hit's barycentrics without them.

//!
//! # Instancing: flattened
//! A `shapegroup` (scene level only; shapes only, no nested groups or instances) renders
//! nothing itself; each `instance` (one shapegroup child, usually a `<ref>`, and `to_world`)
//! adds every member as a shape of its own, named `member@instance`, with `instance.to_world ·
//! member.to_world` baked into world-space primitives. Mitsuba transforms an instance's
//! normals by its inverse transpose, so under a mirroring instance the members' normals keep
//! their orientation: refray reverses the mesh windings there (and computes missing vertex
//! normals in group space, for OBJ, PLY and serialized meshes alike) to match
//! ([`Geometry::unmirror_instance`], by each type's [`Instanced`] rule).
//!
//! Flattening keeps every intersector (brute force, BVH, Embree) and every hit computation
//! exactly as for other shapes. Its price grows with instances × triangles, so the survey
//! refuses a scene whose primitives after instancing pass the limit
//! ([`crate::limits::DEFAULT_MAX_PRIMITIVES`], `--max-primitives`) before any is built.
//! Measured on 2 shared cores (release build, a 9 940-triangle ASCII PLY, 64×64 at 1 spp,
//! native BVH):
//!
//! | instances | triangles | peak memory | load | BVH build |
//! |---:|---:|---:|---:|---:|
//! | 1 | 9 940 | 11 MB | 0.02 s | 0.02 s |
//! | 100 | 0.99 M | 249 MB | 0.90 s | 3.3 s |
//! | 1000 | 9.94 M | 2.5 GB | 5.7 s | 50 s |
//!
//! About 250 bytes and 5 µs of build per instanced triangle; a two-level BVH (one per group,
//! instances as transformed leaves) would hold the 1000 instances in a few MB and build in
//! milliseconds. Flattening was kept because refray's scenes are reference scenes with a
//! handful of instances (the published Mitsuba test scenes have at most a few), and a
//! two-level structure would change the `Intersector` contract of all three backends and move
//! hit points into instance space, where their error bounds must be rebuilt; it is the
//! change to make when scenes with millions of instanced triangles matter.

use std::path::{Path, PathBuf};
use std::rc::Rc;

use glam::{DAffine3, DMat4, DVec2, DVec3, Vec2, Vec3};

use super::defaults;
use super::props::Props;
use super::resolver::NoFile;
use super::syntax::{Child, Node, Prop, error};
use super::{Interp, Result, tf};
use crate::limits;
use crate::scene::anchor::Bounds;
use crate::scene::error::SceneErrorKind as Kind;
use crate::scene::error::echo;
use crate::scene::mesh::{Mesh, MeshError, ReadLimits, ply, serialized};
use crate::scene::obj::angle_weighted_normals;
use crate::scene::obj::{ObjError, ObjFile};
use crate::scene::transform::normal_matrix;
use crate::scene::{Shape, SurfaceUv};
use crate::shape::{Cylinder, Disk, FrameError, Primitive, Sphere, Triangle};
use crate::texture::ShapeAttribute;

/// What a shape plugin is given: its element, its properties (`flip_normals` and `to_world`
/// already read) and its `to_world` with the element that gave it.
pub(super) struct ShapeInput<'n> {
    pub(super) node: &'n Node,
    pub(super) props: Props<'n>,
    /// As read, for errors; the plugins build from [`ShapeInput::matrix`].
    pub(super) to_world: Option<(DMat4, &'n Prop)>,
    /// The shape's own transform: its `to_world` (identity if not given), followed by the move
    /// to local coordinates (`−anchor`) for a shape at scene level.
    pub(super) own: DMat4,
    /// For a shape of a `shapegroup`, the `instance`'s `to_world` followed by the move to local
    /// coordinates, applied after the shape's own; identity at scene level.
    pub(super) world_from_group: DMat4,
    /// The mesh attributes the shape's BSDF reads (at most [`limits::MAX_SHAPE_ATTRIBUTES`]):
    /// the only ones a mesh copies to its triangles.
    pub(super) attributes_read: Vec<String>,
}

impl ShapeInput<'_> {
    /// The object-to-local transform, instance and anchor included: what every plugin builds
    /// its primitives from.
    fn matrix(&self) -> DMat4 {
        self.world_from_group * self.own
    }

    /// The shape's own transform and the instance's, apart (the anchor in the outer one).
    fn matrices(&self) -> (&DMat4, &DMat4) {
        (&self.own, &self.world_from_group)
    }
}

/// What a shape plugin makes: world-space primitives.
pub(super) struct Geometry {
    pub(super) primitives: Vec<Primitive>,
    /// Per-triangle vertex normals for smooth shading, as [`Shape::vertex_normals`].
    pub(super) vertex_normals: Option<Vec<[Vec3; 3]>>,
    /// How hits get their uv, as [`Shape::uv`].
    pub(super) uv: SurfaceUv,
    pub(super) attributes: Vec<ShapeAttribute>,
    /// The names of every attribute the mesh file has, copied or not, for messages.
    pub(super) attribute_names: Vec<String>,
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
            attributes: Vec::new(),
            attribute_names: Vec::new(),
            mirrored: false,
        }
    }
}

/// The `<shape>` types, each with its name in the file. Every decision that depends on the type
/// is an exhaustive `match` on it ([`ShapeType::role`] for a surface's geometry, bounds and
/// instancing together), so a new type does not compile until each is made.
macro_rules! shape_types {
    ($($variant:ident = $name:literal),* $(,)?) => {
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub(super) enum ShapeType {
            $($variant),*
        }

        impl ShapeType {
            /// Every type, in the order the errors list them.
            pub(super) const ALL: &[ShapeType] = &[$(ShapeType::$variant),*];

            /// The `type` attribute that names it.
            pub(super) fn name(self) -> &'static str {
                match self {
                    $(ShapeType::$variant => $name),*
                }
            }
        }
    };
}

shape_types! {
    Sphere = "sphere",
    Disk = "disk",
    Cylinder = "cylinder",
    Rectangle = "rectangle",
    Obj = "obj",
    Ply = "ply",
    Serialized = "serialized",
    Cube = "cube",
    ShapeGroup = "shapegroup",
    Instance = "instance",
}

/// What a shape type is at scene level.
pub(super) enum Role {
    /// Geometry of its own: how it is built, bounded and instanced.
    Surface(SurfacePlugin),
    /// A `shapegroup`: nothing itself, its members through instances.
    Group,
    /// An `instance` of a shapegroup.
    Instance,
}

/// Builds a surface's primitives ([`ShapeInput`] has its transform).
type Build = fn(&mut Interp<'_>, ShapeInput<'_>) -> Result<Geometry>;

/// What the survey pass ([`survey`]) finds of a surface before it is built: where it lies in
/// its object space and how many primitives it makes.
#[derive(Clone, Copy, Debug)]
pub(super) struct Extent {
    /// Need not be tight, but must hold the built geometry.
    pub(super) bounds: Bounds,
    pub(super) primitives: u64,
}

impl Extent {
    fn new(bounds: Bounds, primitives: u64) -> Option<Self> {
        Some(Self { bounds, primitives })
    }
}

/// A surface's [`Extent`], read leniently from its properties (`None`: nothing known, the
/// shapes pass reports why).
type ObjectExtent = for<'n> fn(&mut Interp<'n>, &'n Node, &mut Props<'n>) -> Option<Extent>;

/// How a surface's geometry follows Mitsuba's `instance`, which transforms a hit's normals by
/// its inverse transpose, so that under a mirroring instance each member's normals point the
/// way they point in the group ([`Geometry::unmirror_instance`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Instanced {
    /// The normal comes from the full transform's inverse transpose already (the instance's
    /// rule): rectangles, disks, cylinders.
    AsIs,
    /// The shape's own `to_world` alone decides its flip (a sphere): undo the instance's.
    ToggleFlip,
    /// A mesh's winding normal turns over when baked into world space: reverse the winding.
    ReverseWinding,
}

/// A surface type's three decisions, made together in [`ShapeType::role`].
pub(super) struct SurfacePlugin {
    pub(super) build: Build,
    pub(super) extent: ObjectExtent,
    pub(super) instanced: Instanced,
}

impl ShapeType {
    /// The type `node` names, or the error that lists the supported ones.
    pub(super) fn of(ld: &Interp<'_>, node: &Node) -> Result<Self> {
        Self::named(&node.plugin).ok_or_else(|| {
            let names: Vec<&str> = Self::ALL.iter().map(|t| t.name()).collect();
            node.err(
                ld.file,
                Kind::Unsupported,
                super::refusals::unsupported_type(
                    "shape",
                    &node.plugin,
                    "shape",
                    &names.join(", "),
                ),
            )
        })
    }

    /// The type named `name`, if refray supports it.
    pub(super) fn named(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|t| t.name() == name)
    }

    /// The one place per type: what it is, and for a surface how it is built, where it lies
    /// before it is built, and how an instance places it.
    pub(super) fn role(self) -> Role {
        let surface = |build: Build, extent: ObjectExtent, instanced| {
            Role::Surface(SurfacePlugin {
                build,
                extent,
                instanced,
            })
        };
        match self {
            Self::Sphere => surface(sphere, sphere_extent, Instanced::ToggleFlip),
            Self::Disk => surface(disk, |_, _, _| Extent::new(UNIT_BOUNDS, 1), Instanced::AsIs),
            Self::Cylinder => surface(cylinder, cylinder_extent, Instanced::AsIs),
            Self::Rectangle => surface(
                rectangle,
                |_, _, _| Extent::new(UNIT_BOUNDS, 2),
                Instanced::AsIs,
            ),
            Self::Obj => surface(obj, obj_extent, Instanced::ReverseWinding),
            Self::Ply => surface(ply, ply_extent, Instanced::ReverseWinding),
            Self::Serialized => surface(serialized, serialized_extent, Instanced::ReverseWinding),
            Self::Cube => surface(
                cube,
                |_, _, _| Extent::new(UNIT_BOUNDS, 12),
                Instanced::ReverseWinding,
            ),
            Self::ShapeGroup => Role::Group,
            Self::Instance => Role::Instance,
        }
    }
}

impl Geometry {
    /// Applies `rule` under a mirroring instance ([`Instanced`]): a mesh reverses its winding
    /// (corners 1 and 2, with their normals, uv and attributes), a sphere toggles its flip.
    fn unmirror_instance(&mut self, rule: Instanced) {
        match rule {
            Instanced::AsIs => {}
            Instanced::ToggleFlip => self.mirrored = !self.mirrored,
            Instanced::ReverseWinding => {
                for p in &mut self.primitives {
                    if let Primitive::Triangle(t) = p {
                        t.p.swap(1, 2);
                    }
                }
                for n in self.vertex_normals.iter_mut().flatten() {
                    n.swap(1, 2);
                }
                if let SurfaceUv::PerVertex(uvs) = &mut self.uv {
                    for uv in uvs {
                        uv.swap(1, 2);
                    }
                }
                for a in &mut self.attributes {
                    if a.name.starts_with("vertex_") {
                        for tri in a.values.chunks_exact_mut(3 * a.dim) {
                            let (first, rest) = tri.split_at_mut(2 * a.dim);
                            first[a.dim..].swap_with_slice(&mut rest[..a.dim]);
                        }
                    }
                }
            }
        }
    }
}

/// An `<emitter>` written inside a `<shape>`. Mitsuba 3.9.1's `Shape` keeps it as the shape's
/// emitter and its scene adds every scene-level shape's emitter to the scene's emitters: a
/// delta light (`point`, `spot`, `directional`, `projector`) is then an ordinary light, placed
/// by its own `to_world` (the shape's does not apply), and it emits nothing from the surface.
/// Those are queued for the scene ([`Interp`]'s nested emitters). The rest is refused with
/// what Mitsuba does with them: an `area` emitter as every area light; an environment, which
/// Mitsuba lists among the emitters but does not make the background; and any emitter of a
/// `shapegroup`'s shape, which Mitsuba's scene never sees.
fn nested_emitter<'n>(ld: &mut Interp<'n>, emitter: &'n Node, in_group: bool) -> Result<()> {
    let env = matches!(emitter.plugin.as_str(), "constant" | "envmap");
    let delta = matches!(
        emitter.plugin.as_str(),
        "point" | "spot" | "directional" | "projector"
    );
    if in_group && (delta || env) {
        return Err(emitter.err(
            ld.file,
            Kind::Unsupported,
            "an emitter inside a shape of a shapegroup: Mitsuba 3.9.1 adds only the emitters of \
             scene-level shapes to the scene, so this one would light nothing; put the emitter \
             at scene level",
        ));
    }
    if env {
        return Err(emitter.err(
            ld.file,
            Kind::Unsupported,
            format!(
                "a {} emitter inside a shape: Mitsuba 3.9.1 lists it among the scene's emitters \
                 but not as the scene's environment, so escaping rays would not see it; refray \
                 reads environments at scene level only",
                emitter.plugin
            ),
        ));
    }
    if delta {
        ld.nested_emitters.push(emitter);
        return Ok(());
    }
    // `area` and unknown types: the scene-level refusals, with their reasons.
    ld.refuse_emitter(emitter)
}

/// Where a shape is placed: at scene level, or as a member of a `shapegroup` through an
/// `instance`.
#[derive(Clone, Copy)]
pub(super) struct Placement<'a> {
    /// The instance's `to_world`.
    pub(super) world_from_group: DMat4,
    /// The instance's name, appended to the shape's (`member@instance`).
    pub(super) instance: &'a str,
}

/// A shape (the `index`-th of the scene) of a surface type, built by its `plugin`, and its
/// primitives, numbered from `first_prim`.
pub(super) fn shape<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    plugin: &SurfacePlugin,
    index: u32,
    first_prim: u32,
    placement: Option<Placement<'_>>,
) -> Result<(Shape, Vec<Primitive>)> {
    let mut bsdf = None;
    let mut emitter: Option<&Node> = None;
    for c in &node.children {
        match c {
            Child::Object(n) if n.tag == "emitter" => {
                if let Some(first) = emitter {
                    return Err(n.err(
                        ld.file,
                        Kind::InvalidValue,
                        format!(
                            "only a single emitter can be specified per shape (the first is at \
                             line {})",
                            first.loc.line
                        ),
                    ));
                }
                nested_emitter(ld, n, placement.is_some())?;
                emitter = Some(n);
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
                    return Err(c.err(
                        ld.file,
                        Kind::InvalidValue,
                        "only a single BSDF can be specified per shape",
                    ));
                }
                bsdf = Some(i);
            }
        }
    }
    let bsdf = match (bsdf, emitter) {
        (Some(i), _) => i,
        // Mitsuba's `Shape` gives a shape with an emitter a black diffuse.
        (None, Some(_)) => ld.default_emitter_bsdf(),
        (None, None) => ld.default_bsdf(),
    };
    let attributes_read = attributes_read(ld, node, bsdf)?;

    let mut props = Props::new(ld.file, node);
    let flip_normals = props.get_or("flip_normals", defaults::FLIP_NORMALS)?;
    let to_world = props.get::<DMat4>("to_world")?;
    let own = to_world.map_or(DMat4::IDENTITY, |(m, _)| m);
    // The anchor (`crate::scene::anchor`) is the last transform: after the shape's own at
    // scene level, after the instance's for a group member (whose missing vertex normals are
    // computed in group space, which the anchor must not move).
    let (own, world_from_group) = match placement {
        None => (ld.local_from(own), DMat4::IDENTITY),
        Some(p) => (own, ld.local_from(p.world_from_group)),
    };
    let mut geometry = (plugin.build)(
        ld,
        ShapeInput {
            node,
            props,
            to_world,
            own,
            world_from_group,
            attributes_read,
        },
    )?;
    ld.claim_primitives(node, geometry.primitives.len() as u64)?;
    if tf::linear(&world_from_group).determinant() < 0.0 {
        geometry.unmirror_instance(plugin.instanced);
    }
    check_mesh_attributes(ld, node, bsdf, &geometry)?;
    let mut name = node
        .id
        .clone()
        .unwrap_or_else(|| format!("{}#{index}", node.plugin));
    if let Some(p) = placement {
        name = format!("{name}@{}", p.instance);
    }
    Ok((
        Shape {
            name,
            bsdf,
            flip_normals: flip_normals != geometry.mirrored,
            first_prim,
            vertex_normals: geometry.vertex_normals,
            uv: geometry.uv,
            attributes: geometry.attributes,
        },
        geometry.primitives,
    ))
}

/// Refuses a `mesh_attribute` texture of the shape's BSDF that the shape cannot feed: an
/// attribute it does not carry, one of 4 components, or one of 3 read as a scalar (Mitsuba's
/// LLVM variants evaluate each of these to 0, its scalar variants throw).
fn check_mesh_attributes(
    ld: &Interp<'_>,
    node: &Node,
    bsdf: u32,
    geometry: &Geometry,
) -> Result<()> {
    let mut textures = Vec::new();
    ld.bsdfs[bsdf as usize].textures(&mut textures);
    for (texture, scalar) in textures {
        let Some(m) = texture.mesh_attribute() else {
            continue;
        };
        let Some(a) = geometry.attributes.iter().find(|a| a.name == m.name) else {
            let carried: Vec<&str> = geometry
                .attribute_names
                .iter()
                .map(String::as_str)
                .collect();
            return Err(node.err(
                ld.file,
                Kind::InvalidValue,
                format!(
                    "its BSDF reads the mesh attribute \"{}\", which this shape does not carry \
                     (it carries {}); mesh attributes come from a PLY file's vertex or face \
                     properties",
                    m.name,
                    if carried.is_empty() {
                        "none".to_owned()
                    } else {
                        carried.join(", ")
                    }
                ),
            ));
        };
        if a.dim == 4 || (scalar && a.dim != 1) {
            return Err(node.err(
                ld.file,
                Kind::Unsupported,
                format!(
                    "its BSDF reads the {}-component mesh attribute \"{}\" as {}; Mitsuba \
                     evaluates that to 0 (a colour needs 1 or 3 components, a scalar such as a \
                     blend weight 1)",
                    a.dim,
                    m.name,
                    if scalar { "a scalar" } else { "a colour" }
                ),
            ));
        }
    }
    Ok(())
}

/// The distinct mesh attributes the BSDF `bsdf` reads, refused past
/// [`limits::MAX_SHAPE_ATTRIBUTES`]: each is copied to every corner of the shape's triangles.
fn attributes_read(ld: &Interp<'_>, node: &Node, bsdf: u32) -> Result<Vec<String>> {
    let mut textures = Vec::new();
    ld.bsdfs[bsdf as usize].textures(&mut textures);
    let mut names: Vec<String> = Vec::new();
    for (texture, _) in textures {
        if let Some(m) = texture.mesh_attribute()
            && !names.contains(&m.name)
        {
            if names.len() == limits::MAX_SHAPE_ATTRIBUTES {
                return Err(node.err(
                    ld.file,
                    Kind::InvalidValue,
                    format!(
                        "its BSDF reads more than {} mesh attributes (each is copied to every \
                         corner of the shape's triangles); refray reads at most that many per \
                         shape",
                        limits::MAX_SHAPE_ATTRIBUTES
                    ),
                ));
            }
            names.push(m.name.clone());
        }
    }
    Ok(names)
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

/// An analytic primitive placed by `full`, or the error that names why it cannot be.
fn analytic<T>(
    ld: &Interp<'_>,
    shape: &ShapeInput<'_>,
    full: &DMat4,
    make: impl FnOnce(DAffine3) -> std::result::Result<T, FrameError>,
    prim: impl FnOnce(T) -> Primitive,
) -> Result<Primitive> {
    let node = shape.node;
    let (loc, desc) = shape
        .to_world
        .map_or((node.loc, node.desc.as_str()), |(_, p)| {
            (p.loc, p.desc.as_str())
        });
    if !tf::is_affine(full) {
        return Err(error(
            ld.file,
            Kind::InvalidValue,
            loc,
            desc,
            format!(
                "a {}'s to_world must be affine (last row 0 0 0 1)",
                node.plugin
            ),
        ));
    }
    let made = make(DAffine3::from_mat4(*full)).map_err(|e| {
        error(
            ld.file,
            Kind::InvalidValue,
            loc,
            desc,
            format!("{}: {e}", node.plugin),
        )
    })?;
    let p = prim(made);
    let b = p.bounds();
    if !(b.min.is_finite() && b.max.is_finite()) {
        return Err(node.err(
            ld.file,
            Kind::InvalidValue,
            format!(
                "the {}'s world bounds are not representable in f32",
                node.plugin
            ),
        ));
    }
    Ok(p)
}

/// `disk`: Mitsuba's unit disk of the object plane z = 0, placed by `to_world`.
pub(super) fn disk(ld: &mut Interp<'_>, shape: ShapeInput<'_>) -> Result<Geometry> {
    let m = shape.matrix();
    let disk = analytic(ld, &shape, &m, Disk::new, |d| Primitive::Disk(Box::new(d)))?;
    shape.props.finish(&["to_world", "flip_normals"])?;
    Ok(Geometry::flat(vec![disk]))
}

/// `cylinder`: Mitsuba's open cylinder from `p0` to `p1` of radius `radius`.
pub(super) fn cylinder(ld: &mut Interp<'_>, mut shape: ShapeInput<'_>) -> Result<Geometry> {
    let p0 = shape.props.get::<DVec3>("p0")?;
    let p1 = shape.props.get::<DVec3>("p1")?;
    let radius = shape.props.get::<f64>("radius")?;
    let (a, b) = (
        p0.map_or(defaults::CYLINDER_P0, |(v, _)| v),
        p1.map_or(defaults::CYLINDER_P1, |(v, _)| v),
    );
    let d = b - a;
    let length = d.length();
    if !(length > 0.0 && length.is_finite()) {
        let (loc, desc) = p1
            .or(p0)
            .map_or((shape.node.loc, shape.node.desc.as_str()), |(_, p)| {
                (p.loc, p.desc.as_str())
            });
        return Err(error(
            ld.file,
            Kind::InvalidValue,
            loc,
            desc,
            format!("a cylinder needs distinct, finite p0 and p1; got p0 = {a}, p1 = {b}"),
        ));
    }
    let r = match radius {
        None => defaults::CYLINDER_RADIUS,
        Some((r, p)) => {
            if r == 0.0 || !r.is_finite() {
                return Err(p.err(
                    ld.file,
                    Kind::InvalidValue,
                    format!("a cylinder's radius must be finite and non-zero, got {r}"),
                ));
            }
            r
        }
    };
    // Mitsuba's to_frame(Frame3f(d̂)): columns s, t, d̂ with (s, t) = coordinate_system(d̂).
    let n = d / length;
    let (s, t) = tf::coordinate_system(n);
    let frame = DMat4::from_cols(s.extend(0.0), t.extend(0.0), n.extend(0.0), glam::DVec4::W);
    let full = shape.matrix() * tf::translate(a) * frame * tf::scale(DVec3::new(r, r, length));
    let cylinder = analytic(ld, &shape, &full, Cylinder::new, |c| {
        Primitive::Cylinder(Box::new(c))
    })?;
    shape
        .props
        .finish(&["p0", "p1", "radius", "to_world", "flip_normals"])?;
    Ok(Geometry::flat(vec![cylinder]))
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
    let (own, world_from_group) = shape.matrices();
    let (own, world_from_group) = (*own, *world_from_group);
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
    let path = mesh_path(ld, filename, fprop)?;
    let mesh = read_obj(ld, &path)
        .and_then(|file| {
            file.bake(
                &path,
                (&own, &world_from_group),
                face_normals,
                flip_tex_coords,
            )
        })
        .map_err(|e| match e {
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
        attributes: Vec::new(),
        attribute_names: Vec::new(),
        mirrored: false,
    })
}

/// The file a mesh shape's `filename` names, through the scene's search directories.
fn mesh_path(ld: &Interp<'_>, filename: &str, fprop: &Prop) -> Result<PathBuf> {
    match ld.resolver.find_file(Path::new(filename)) {
        Ok(path) => return Ok(path),
        Err(NoFile::Missing(_)) => {}
        Err(e) => {
            return Err(fprop.err(ld.file, Kind::Io, format!("the mesh file {e}")));
        }
    }
    // Mitsuba resolves plugin files with the scene file's search list only, also inside an
    // included file; say so when the file lies beside the included file.
    let beside_include = fprop
        .loc
        .file
        .and_then(|f| Path::new(f).parent())
        .map(|d| d.join(filename))
        .filter(|p| p.is_file())
        .map_or(String::new(), |p| {
            format!(
                "; {} exists beside the included file, but Mitsuba resolves mesh files against \
                 the scene file's search path (add a <path> to the scene file)",
                p.display()
            )
        });
    Err(fprop.err(
        ld.file,
        Kind::Io,
        format!(
            "mesh file not found: \"{}\" (searched {}){beside_include}",
            echo(filename),
            ld.resolver.describe()
        ),
    ))
}

/// A mesh file's error at the `filename` property that named it.
fn mesh_error(
    ld: &Interp<'_>,
    fprop: &Prop,
    path: &Path,
    e: &MeshError,
) -> crate::scene::SceneError {
    let kind = if e.at == crate::scene::mesh::Location::File && e.message.starts_with("cannot read")
    {
        Kind::Io
    } else {
        Kind::Mesh
    };
    fprop.err(ld.file, kind, format!("{}: {e}", path.display()))
}

/// The `filename` a mesh plugin needs.
fn filename<'n>(
    ld: &Interp<'_>,
    shape: &mut ShapeInput<'n>,
    plugin: &str,
) -> Result<(&'n str, &'n Prop)> {
    match shape.props.get::<&str>("filename")? {
        Some(f) => Ok(f),
        None => Err(shape.node.err(
            ld.file,
            Kind::Missing,
            format!("a {plugin} shape needs <string name=\"filename\" value=\"...\"/>"),
        )),
    }
}

/// `ply`: a triangle mesh from a Stanford PLY file ([`crate::scene::mesh::ply`] reads it).
///
/// Mitsuba 3.9.1 refuses faces that are not triangles; refray splits them into fans (the
/// split Mitsuba's own OBJ reader makes) and notes that Mitsuba would refuse the file, so that
/// meshes exported with quads still render, and the render says it has no Mitsuba reference.
pub(super) fn ply(ld: &mut Interp<'_>, mut shape: ShapeInput<'_>) -> Result<Geometry> {
    let (own, world_from_group) = shape.matrices();
    let (own, world_from_group) = (*own, *world_from_group);
    let (filename, fprop) = filename(ld, &mut shape, "ply")?;
    let face_normals = shape.props.get_or("face_normals", defaults::FACE_NORMALS)?;
    let flip_tex_coords = shape
        .props
        .get_or("flip_tex_coords", defaults::PLY_FLIP_TEX_COORDS)?;
    shape.props.finish(&[
        "filename",
        "face_normals",
        "flip_normals",
        "flip_tex_coords",
        "to_world",
    ])?;
    let path = mesh_path(ld, filename, fprop)?;
    let mesh = read_ply(ld, &path, true).map_err(|e| mesh_error(ld, fprop, &path, &e))?;
    bake_mesh(
        ld,
        shape.node,
        &mesh,
        (&own, &world_from_group),
        (face_normals, flip_tex_coords),
        (fprop, &shape.attributes_read),
    )
}

/// `serialized`: shape `shape_index` of a Mitsuba serialized file
/// ([`crate::scene::mesh::serialized`] reads it). Its face-normals flag is ignored, as in
/// Mitsuba 3.9.1: only the `face_normals` property counts. It has no `flip_tex_coords`.
pub(super) fn serialized(ld: &mut Interp<'_>, mut shape: ShapeInput<'_>) -> Result<Geometry> {
    let (own, world_from_group) = shape.matrices();
    let (own, world_from_group) = (*own, *world_from_group);
    let (filename, fprop) = filename(ld, &mut shape, "serialized")?;
    let face_normals = shape.props.get_or("face_normals", defaults::FACE_NORMALS)?;
    let index = match shape.props.get::<i64>("shape_index")? {
        None => defaults::SERIALIZED_SHAPE_INDEX,
        // Mitsuba reads it as an `int`.
        Some((i, _)) if (0..=i64::from(i32::MAX)).contains(&i) => i as u32,
        Some((i, p)) => {
            return Err(p.err(
                ld.file,
                Kind::InvalidValue,
                format!(
                    "shape_index must be from 0 to {} (Mitsuba reads it as a 32-bit int), got {i}",
                    i32::MAX
                ),
            ));
        }
    };
    shape.props.finish(&[
        "filename",
        "shape_index",
        "face_normals",
        "flip_normals",
        "to_world",
    ])?;
    let path = mesh_path(ld, filename, fprop)?;
    let mesh =
        read_serialized(ld, &path, index, true).map_err(|e| mesh_error(ld, fprop, &path, &e))?;
    bake_mesh(
        ld,
        shape.node,
        &mesh,
        (&own, &world_from_group),
        (face_normals, false),
        (fprop, &shape.attributes_read),
    )
}

/// The PLY file at `path`, read once ([`Interp::mesh`]) within the scene's limits: its counts
/// at most the primitive limit, only the attributes some texture of the scene reads kept.
fn read_ply(
    ld: &mut Interp<'_>,
    path: &Path,
    note: bool,
) -> std::result::Result<Rc<Mesh>, MeshError> {
    let keep = Rc::clone(&ld.mesh_attributes);
    let limits = ReadLimits {
        max_elements: ld.limits.primitives,
        keep_attributes: Some(&keep),
    };
    if !ld.meshes.contains_key(&(path.to_path_buf(), 0)) {
        ld.tally.files_read += 1;
    }
    ld.mesh(path, 0, note, || ply::read_ply_file(path, &limits))
}

/// Shape `index` of the serialized file at `path`, read once within the scene's limits (as
/// [`read_ply`]). The file itself is read once however many of its shapes the scene names.
fn read_serialized(
    ld: &mut Interp<'_>,
    path: &Path,
    index: u32,
    note: bool,
) -> std::result::Result<Rc<Mesh>, MeshError> {
    let limits = ReadLimits {
        max_elements: ld.limits.primitives,
        keep_attributes: None,
    };
    if ld.meshes.contains_key(&(path.to_path_buf(), index)) {
        return ld.mesh(path, index, note, || {
            unreachable!("a mesh read before is cached")
        });
    }
    let bytes = match ld.serialized_files.get(path) {
        Some(b) => Rc::clone(b),
        None => {
            ld.tally.files_read += 1;
            let b = Rc::new(crate::scene::mesh::read_file(
                path,
                crate::scene::mesh::MeshFormat::Serialized,
            )?);
            ld.serialized_files
                .insert(path.to_path_buf(), Rc::clone(&b));
            b
        }
    };
    let mesh = serialized::read_serialized_within(&bytes, index, &limits)?.mesh;
    ld.mesh(path, index, note, || Ok(mesh))
}

/// The OBJ file at `path`, read and parsed once however many shapes name it (each bakes its
/// own transform into it), its counts at most the primitive limit.
fn read_obj(ld: &mut Interp<'_>, path: &Path) -> std::result::Result<Rc<ObjFile>, ObjError> {
    if let Some(f) = ld.objs.get(path) {
        return Ok(Rc::clone(f));
    }
    ld.tally.files_read += 1;
    let f = Rc::new(ObjFile::read(path, ld.limits.primitives)?);
    ld.objs.insert(path.to_path_buf(), Rc::clone(&f));
    Ok(f)
}

/// A mesh file's content in world space, as Mitsuba's `Mesh` holds it: positions by
/// `to_world`, file normals by its inverse transpose and renormalised, missing normals
/// computed after the transform ([`angle_weighted_normals`]), `face_normals` dropping them,
/// uv per corner (v flipped by `flip_tex_coords`), the attributes `read` (those the shape's
/// BSDF reads) laid out per triangle. Its triangles are claimed from the scene's primitive
/// limit before anything is built.
fn bake_mesh(
    ld: &mut Interp<'_>,
    node: &Node,
    mesh: &Mesh,
    (own, world_from_group): (&DMat4, &DMat4),
    (face_normals, flip_tex_coords): (bool, bool),
    (fprop, read): (&Prop, &[String]),
) -> Result<Geometry> {
    let invalid = |msg: String| fprop.err(ld.file, Kind::Mesh, msg);
    let m = &(*world_from_group * *own);
    if mesh.triangles.is_empty() {
        return Err(invalid("the mesh has no triangles".into()));
    }
    ld.room_for_primitives(node, mesh.triangles.len() as u64)?;
    let world: Vec<Vec3> = mesh
        .positions
        .iter()
        .map(|p| m.transform_point3(DVec3::from_array(*p)).as_vec3())
        .collect();
    if world.iter().any(|p| !p.is_finite()) {
        return Err(invalid(
            "the mesh's world-space positions are not representable in f32".into(),
        ));
    }
    let corners = |t: &[u32; 3]| t.map(|i| i as usize);
    let primitives = mesh
        .triangles
        .iter()
        .map(|t| {
            Primitive::Triangle(Triangle {
                p: corners(t).map(|i| world[i]),
            })
        })
        .collect();
    let per_vertex: Option<Vec<Vec3>> = if face_normals {
        None
    } else if let Some(normals) = &mesh.normals {
        let nm = normal_matrix(m);
        let mut out = Vec::with_capacity(normals.len());
        for n in normals {
            let n = (nm * Vec3::from_array(*n).as_dvec3()).normalize();
            if !n.is_finite() {
                return Err(invalid(
                    "the mesh has a zero or non-finite vertex normal".into(),
                ));
            }
            out.push(n.as_vec3());
        }
        Some(out)
    } else {
        let flat: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
        // Mitsuba computes them in the shape's space (an instance's group space) and the
        // instance turns them by its inverse transpose; a mirroring instance must not turn
        // them inside out.
        let group: Vec<Vec3> = mesh
            .positions
            .iter()
            .map(|p| own.transform_point3(DVec3::from_array(*p)).as_vec3())
            .collect();
        let nm = normal_matrix(world_from_group);
        let computed = angle_weighted_normals(&group, &flat);
        Some(
            computed
                .into_iter()
                .map(|n| (nm * n.as_dvec3()).normalize().as_vec3())
                .collect(),
        )
    };
    let vertex_normals = per_vertex.map(|n| {
        mesh.triangles
            .iter()
            .map(|t| corners(t).map(|i| n[i]))
            .collect()
    });
    let uv = mesh.uvs.as_ref().map(|uvs| {
        mesh.triangles
            .iter()
            .map(|t| {
                corners(t).map(|i| {
                    let [u, v] = uvs[i];
                    if flip_tex_coords {
                        Vec2::new(u, 1.0 - v)
                    } else {
                        Vec2::new(u, v)
                    }
                })
            })
            .collect()
    });
    let attributes = mesh
        .attributes
        .iter()
        .filter(|(name, _)| read.contains(name))
        .map(|(name, a)| {
            let values = if name.starts_with("vertex_") {
                mesh.triangles
                    .iter()
                    .flat_map(|t| {
                        corners(t)
                            .into_iter()
                            .flat_map(|i| &a.values[i * a.dim..(i + 1) * a.dim])
                    })
                    .copied()
                    .collect()
            } else {
                a.values.clone()
            };
            ShapeAttribute {
                name: name.clone(),
                dim: a.dim,
                values,
            }
        })
        .collect();
    let attribute_names = mesh
        .attributes
        .iter()
        .map(|(name, _)| name.clone())
        .chain(mesh.skipped_attributes.iter().cloned())
        .collect();
    Ok(Geometry {
        primitives,
        vertex_normals,
        uv: uv.map_or(SurfaceUv::Barycentric, SurfaceUv::PerVertex),
        attributes,
        attribute_names,
        mirrored: false,
    })
}

/// One face of Mitsuba's `cube`: its outward normal and the axes along which u and v grow.
/// Corner (u, v) lies at `n + (2u − 1)·u_axis + (2v − 1)·v_axis`; the corners are taken at
/// uv (0, 1), (1, 1), (1, 0), (0, 0) and split into triangles (0, 1, 2), (3, 0, 2), which Mitsuba's
/// vertex and index tables amount to (faces in its order: −Y, +Y, +X, +Z, −X, −Z).
const CUBE_FACES: [[DVec3; 3]; 6] = [
    [DVec3::NEG_Y, DVec3::Z, DVec3::X],
    [DVec3::Y, DVec3::NEG_X, DVec3::NEG_Z],
    [DVec3::X, DVec3::Y, DVec3::NEG_Z],
    [DVec3::Z, DVec3::Y, DVec3::X],
    [DVec3::NEG_X, DVec3::Y, DVec3::Z],
    [DVec3::NEG_Z, DVec3::NEG_Y, DVec3::X],
];
/// The uv of each face's four corners, in Mitsuba's vertex order.
const CUBE_CORNER_UV: [DVec2; 4] = [
    DVec2::new(0.0, 1.0),
    DVec2::new(1.0, 1.0),
    DVec2::new(1.0, 0.0),
    DVec2::new(0.0, 0.0),
];
/// Each face's two triangles, as indices into its corners.
const CUBE_FACE_TRIANGLES: [[usize; 3]; 2] = [[0, 1, 2], [3, 0, 2]];

/// `cube`: the 24-vertex, 12-triangle mesh of `[−1, 1]³` with per-face normals (so
/// `face_normals` changes nothing, and Mitsuba does not read it).
pub(super) fn cube(ld: &mut Interp<'_>, shape: ShapeInput<'_>) -> Result<Geometry> {
    let m = shape.matrix();
    shape.props.finish(&["to_world", "flip_normals"])?;
    let nm = normal_matrix(&m);
    let mut primitives = Vec::with_capacity(12);
    let mut vertex_normals = Vec::with_capacity(12);
    let mut uv = Vec::with_capacity(12);
    for [n, u_axis, v_axis] in CUBE_FACES {
        let corner = |c: DVec2| n + (2.0 * c.x - 1.0) * u_axis + (2.0 * c.y - 1.0) * v_axis;
        let p = CUBE_CORNER_UV.map(|c| m.transform_point3(corner(c)).as_vec3());
        if p.iter().any(|v| !v.is_finite()) {
            return Err(shape.node.err(
                ld.file,
                Kind::InvalidValue,
                "the cube's world vertices are not representable in f32",
            ));
        }
        let normal = (nm * n).normalize().as_vec3();
        for t in CUBE_FACE_TRIANGLES {
            primitives.push(Primitive::Triangle(Triangle { p: t.map(|i| p[i]) }));
            vertex_normals.push([normal; 3]);
            uv.push(t.map(|i| CUBE_CORNER_UV[i].as_vec2()));
        }
    }
    Ok(Geometry {
        primitives,
        vertex_normals: Some(vertex_normals),
        uv: SurfaceUv::PerVertex(uv),
        attributes: Vec::new(),
        attribute_names: Vec::new(),
        mirrored: false,
    })
}

/// Checks a scene-level `shapegroup`: shapes only (inline or by `<ref>`), no nested groups or
/// instances, no emitters, and no properties (Mitsuba's `shapegroup.cpp`). It renders nothing
/// itself. Its members, each with its surface plugin.
pub(super) fn check_group<'n>(
    ld: &Interp<'n>,
    group: &'n Node,
) -> Result<Vec<(&'n Node, SurfacePlugin)>> {
    Props::new(ld.file, group).finish(&[])?;
    let mut members = Vec::new();
    for c in &group.children {
        let member = ld.resolve(c)?;
        if member.tag != "shape" {
            return Err(c.err(
                ld.file,
                Kind::InvalidValue,
                format!("a shapegroup holds shapes only, not {}", member.desc),
            ));
        }
        match ShapeType::of(ld, member)?.role() {
            Role::Surface(plugin) => members.push((member, plugin)),
            Role::Group | Role::Instance => {
                return Err(c.err(
                    ld.file,
                    Kind::Unsupported,
                    "a shapegroup cannot hold a shapegroup or an instance (Mitsuba refuses nested instancing)",
                ));
            }
        }
    }
    Ok(members)
}

/// The `shapegroup` an `instance` places (its one child, usually a `<ref>`), and its
/// `to_world`.
pub(super) fn instance_of<'n>(ld: &Interp<'n>, node: &'n Node) -> Result<(&'n Node, DMat4)> {
    let mut props = Props::new(ld.file, node);
    let to_world = props
        .get::<DMat4>("to_world")?
        .map_or(DMat4::IDENTITY, |(m, _)| m);
    props.finish(&["to_world"])?;
    let group = match node.children.as_slice() {
        [c] => {
            let target = ld.resolve(c)?;
            if target.tag != "shape"
                || ShapeType::named(&target.plugin) != Some(ShapeType::ShapeGroup)
            {
                return Err(c.err(
                    ld.file,
                    Kind::InvalidValue,
                    format!(
                        "an instance places a <shape type=\"shapegroup\">, not {}",
                        target.desc
                    ),
                ));
            }
            target
        }
        _ => {
            return Err(node.err(
                ld.file,
                Kind::Missing,
                "an instance needs exactly one shapegroup (e.g. <ref id=\"...\"/> to a <shape type=\"shapegroup\" id=\"...\">)",
            ));
        }
    };
    Ok((group, to_world))
}

// ---------------------------------------------------------------------------------------------
// The survey pass, before any shape is built: where the scene's geometry lies, in f64, for the
// anchor (`crate::scene::anchor`), and how many primitives it makes, instances included, for
// the primitive limit. Best effort: a shape this pass cannot read adds no bounds and counts as
// one primitive (the shapes pass then reports what is wrong with it); the bounds need not be
// tight, only near the geometry. Each surface element is read once however many instances
// place it, so the pass costs one step per instanced member, and stops at the limit.

/// What the survey pass found.
pub(super) struct Survey {
    /// The f64 world bounds of every shape the scene renders.
    pub(super) bounds: Bounds,
    /// The primitives the shapes pass will build (at most the limit).
    pub(super) primitives: u64,
}

/// The survey of the scene's shapes (instances through their groups); refuses a scene whose
/// primitives after instancing pass [`LoadLimits::primitives`](crate::limits::LoadLimits) at
/// the element that passes it, before any is built.
pub(super) fn survey<'n>(ld: &mut Interp<'n>, root: &'n Node) -> Result<Survey> {
    let mut out = Survey {
        bounds: Bounds::EMPTY,
        primitives: 0,
    };
    for child in &root.children {
        let Child::Object(node) = child else { continue };
        if node.tag != "shape" {
            continue;
        }
        let Some(ty) = ShapeType::named(&node.plugin) else {
            continue;
        };
        match ty.role() {
            Role::Group => {}
            Role::Instance => {
                let Ok((group, world_from_group)) = instance_of(ld, node) else {
                    continue;
                };
                let members: Vec<&'n Node> = group
                    .children
                    .iter()
                    .filter_map(|c| ld.resolve(c).ok())
                    .collect();
                let mut added = 0u64;
                for member in &members {
                    added = added.saturating_add(surface_extent(ld, member).primitives);
                }
                let total = out.primitives.saturating_add(added);
                if total > ld.limits.primitives {
                    let group = group.id.as_deref().unwrap_or("?");
                    return Err(too_many_primitives(
                        ld,
                        node,
                        total,
                        format!("this instance of shapegroup \"{group}\" adds {added}"),
                    ));
                }
                out.primitives = total;
                for member in members {
                    let e = surface_extent(ld, member);
                    if let Some(b) = e.bounds {
                        out.bounds
                            .union(&b.transformed(&(world_from_group * e.own)));
                    }
                }
            }
            Role::Surface(_) => {
                let e = surface_extent(ld, node);
                let total = out.primitives.saturating_add(e.primitives);
                if total > ld.limits.primitives {
                    let file = Props::new(ld.file, node)
                        .get::<&str>("filename")
                        .ok()
                        .flatten()
                        .map_or(String::new(), |(f, _)| format!(" of {f}"));
                    return Err(too_many_primitives(
                        ld,
                        node,
                        total,
                        format!("this shape{file} adds {}", e.primitives),
                    ));
                }
                out.primitives = total;
                if let Some(b) = e.bounds {
                    out.bounds.union(&b.transformed(&e.own));
                }
            }
        }
    }
    Ok(out)
}

/// The error of a scene whose primitives pass the limit at `node` (which adds `what`).
pub(super) fn too_many_primitives(
    ld: &Interp<'_>,
    node: &Node,
    total: u64,
    what: String,
) -> crate::scene::SceneError {
    node.err(
        ld.file,
        Kind::InvalidValue,
        format!(
            "the scene would hold {total} primitives ({what}), more than the limit of {} \
             (--max-primitives raises it; instances are flattened, each triangle taking about \
             250 bytes)",
            ld.limits.primitives
        ),
    )
}

/// A surface element as the survey sees it: its object-space bounds, its own `to_world` and
/// its primitives.
#[derive(Clone, Copy, Debug)]
pub(super) struct SurfaceExtent {
    bounds: Option<Bounds>,
    own: DMat4,
    primitives: u64,
}

/// The [`SurfaceExtent`] of `node`, read once per element ([`Interp::extents`]); nothing for
/// what is not a surface.
fn surface_extent<'n>(ld: &mut Interp<'n>, node: &'n Node) -> SurfaceExtent {
    let key = std::ptr::from_ref(node) as usize;
    if let Some(e) = ld.extents.get(&key) {
        return *e;
    }
    let e = read_extent(ld, node);
    ld.extents.insert(key, e);
    e
}

fn read_extent<'n>(ld: &mut Interp<'n>, node: &'n Node) -> SurfaceExtent {
    let nothing = SurfaceExtent {
        bounds: None,
        own: DMat4::IDENTITY,
        primitives: 0,
    };
    let Some(Role::Surface(plugin)) = ShapeType::named(&node.plugin).map(ShapeType::role) else {
        return nothing;
    };
    let unknown = SurfaceExtent {
        primitives: 1,
        ..nothing
    };
    let mut props = Props::new(ld.file, node);
    let own = match props.get::<DMat4>("to_world") {
        Ok(m) => m.map_or(DMat4::IDENTITY, |(m, _)| m),
        Err(_) => return unknown,
    };
    match (plugin.extent)(ld, node, &mut props) {
        Some(e) => SurfaceExtent {
            bounds: Some(e.bounds),
            own,
            primitives: e.primitives,
        },
        None => unknown,
    }
}

/// `[−1, 1]³`, where Mitsuba's rectangle, cube and disk lie in object space.
const UNIT_BOUNDS: Bounds = Bounds {
    lo: DVec3::NEG_ONE,
    hi: DVec3::ONE,
};

/// A sphere's box: the unit box by `translate(center) · scale(radius)`.
fn sphere_extent<'n>(_: &mut Interp<'n>, _: &'n Node, props: &mut Props<'n>) -> Option<Extent> {
    let c = props
        .get_or::<DVec3>("center", defaults::SPHERE_CENTER)
        .unwrap_or(DVec3::ZERO);
    let r = props
        .get_or::<f64>("radius", defaults::SPHERE_RADIUS)
        .unwrap_or(1.0);
    Extent::new(
        UNIT_BOUNDS.transformed(&(tf::translate(c) * tf::scale(DVec3::splat(r)))),
        1,
    )
}

/// A cylinder's box: both end points ± the radius on every axis.
fn cylinder_extent<'n>(_: &mut Interp<'n>, _: &'n Node, props: &mut Props<'n>) -> Option<Extent> {
    let a = props
        .get_or::<DVec3>("p0", defaults::CYLINDER_P0)
        .unwrap_or(defaults::CYLINDER_P0);
    let b = props
        .get_or::<DVec3>("p1", defaults::CYLINDER_P1)
        .unwrap_or(defaults::CYLINDER_P1);
    let r = props
        .get_or::<f64>("radius", defaults::CYLINDER_RADIUS)
        .unwrap_or(defaults::CYLINDER_RADIUS)
        .abs();
    Extent::new(Bounds::of([a - r, a + r, b - r, b + r]), 1)
}

/// The existing file a mesh's `filename` names, through the scene's search directories.
fn bounds_file<'n>(ld: &Interp<'n>, props: &mut Props<'n>) -> Option<PathBuf> {
    let (name, _) = props.get::<&str>("filename").ok()??;
    ld.resolver.find_file(Path::new(name)).ok()
}

/// An OBJ file's positions' box and the triangles its faces make (the file is read once, for
/// this and for its shapes).
fn obj_extent<'n>(ld: &mut Interp<'n>, _: &'n Node, props: &mut Props<'n>) -> Option<Extent> {
    let path = bounds_file(ld, props)?;
    let file = read_obj(ld, &path).ok()?;
    Extent::new(file.bounds, file.triangles)
}

/// A PLY file's positions' box and triangles (the file is read once, for this and for its
/// shape).
fn ply_extent<'n>(ld: &mut Interp<'n>, _: &'n Node, props: &mut Props<'n>) -> Option<Extent> {
    let path = bounds_file(ld, props)?;
    let mesh = read_ply(ld, &path, false).ok()?;
    mesh_extent(&mesh)
}

/// The box and triangles of shape `shape_index` of a serialized file (read once, as for
/// [`ply_extent`]).
fn serialized_extent<'n>(
    ld: &mut Interp<'n>,
    _: &'n Node,
    props: &mut Props<'n>,
) -> Option<Extent> {
    let path = bounds_file(ld, props)?;
    let index = match props.get::<i64>("shape_index").ok()? {
        None => defaults::SERIALIZED_SHAPE_INDEX,
        Some((i, _)) => u32::try_from(i).ok()?,
    };
    let mesh = read_serialized(ld, &path, index, false).ok()?;
    mesh_extent(&mesh)
}

fn mesh_extent(mesh: &Mesh) -> Option<Extent> {
    Extent::new(
        Bounds::of(mesh.positions.iter().map(|p| DVec3::from_array(*p))),
        mesh.triangles.len() as u64,
    )
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use glam::{DMat3, DMat4, DQuat, DVec3};

    use super::super::{IntegratorPolicy, interpret, load_str_anchored};
    use super::{Role, ShapeType, survey};
    use crate::accel::Intersector;
    use crate::accel::brute::Brute;
    use crate::ray::Ray;
    use crate::scene::Scene;
    use crate::scene::anchor::{AnchorPolicy, Bounds};
    use crate::testing::Rng;

    /// The body of a `<shape>` of each surface type, its meshes from `scenes/meshes`; `None`
    /// for the types that are not surfaces. A new type must say what it is tested with.
    fn sample(t: ShapeType) -> Option<&'static str> {
        match t {
            ShapeType::Sphere => Some(
                r#"<point name="center" x="0.2" y="-0.1" z="0.3"/><float name="radius" value="0.7"/>"#,
            ),
            ShapeType::Cylinder => Some(
                r#"<point name="p0" x="0.1" y="0.2" z="-0.5"/><point name="p1" x="-0.3" y="0.1" z="0.8"/><float name="radius" value="0.4"/>"#,
            ),
            ShapeType::Disk | ShapeType::Rectangle | ShapeType::Cube => Some(""),
            ShapeType::Obj => Some(r#"<string name="filename" value="meshes/prism.obj"/>"#),
            ShapeType::Ply => Some(r#"<string name="filename" value="meshes/blob.ply"/>"#),
            ShapeType::Serialized => Some(
                r#"<string name="filename" value="meshes/two-shapes.serialized"/><integer name="shape_index" value="1"/>"#,
            ),
            ShapeType::ShapeGroup | ShapeType::Instance => None,
        }
    }

    fn matrix_xml(m: &DMat4) -> String {
        let rows = m.transpose().to_cols_array();
        let values: Vec<String> = rows.iter().map(|v| format!("{v:e}")).collect();
        format!(
            r#"<transform name="to_world"><matrix value="{}"/></transform>"#,
            values.join(" ")
        )
    }

    fn scene_text(shapes: &str) -> String {
        format!(
            r#"<scene version="3.0.0"><integrator type="whitted"/>
            <sensor type="perspective"><film type="hdrfilm"><rfilter type="box"/></film></sensor>
            {shapes}</scene>"#
        )
    }

    fn load(text: &str, anchor: AnchorPolicy) -> Scene {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        load_str_anchored(
            text,
            &dir,
            "t.xml",
            &[],
            IntegratorPolicy::RequireWhitted,
            anchor,
        )
        .unwrap_or_else(|e| panic!("{e}\n{text}"))
        .0
    }

    /// What the survey pass finds for `text`: the bounds for the anchor, and the primitives.
    fn survey_pass(text: &str) -> (Bounds, u64) {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        interpret(
            text,
            &dir,
            "t.xml",
            &[],
            (
                IntegratorPolicy::RequireWhitted,
                AnchorPolicy::Auto,
                &crate::limits::LoadLimits::default(),
            ),
            |ld, root| survey(ld, root).map(|s| (s.bounds, s.primitives)),
        )
        .unwrap()
        .out
    }

    /// A rotation, a scale (uniform for a sphere, which refuses others; mirroring when asked)
    /// and a translation of length about `distance`.
    fn placement(rng: &mut Rng, t: ShapeType, distance: f64, mirror: bool) -> DMat4 {
        let axis = rng.unit_vector();
        let rotation = DQuat::from_axis_angle(axis, 6.0 * rng.next_f64());
        let s = 0.5 + 1.5 * rng.next_f64();
        let mut scale = if t == ShapeType::Sphere {
            DVec3::splat(s)
        } else {
            DVec3::new(s, 0.5 + 1.5 * rng.next_f64(), 0.5 + 1.5 * rng.next_f64())
        };
        if mirror {
            scale.x = -scale.x;
        }
        let offset = rng.unit_vector() * distance * (1.0 + rng.next_f64());
        DMat4::from_scale_rotation_translation(scale, rotation, offset)
    }

    /// Every surface type the loader registers has bounds, for the anchor, that hold its
    /// built geometry, near the origin and far from it, at scene level and instanced, and the
    /// survey counts the primitives it builds.
    #[test]
    fn every_surface_type_is_bounded_for_the_anchor() {
        let mut rng = Rng::new(7);
        let mut tested = 0;
        for &t in ShapeType::ALL {
            let body = sample(t);
            assert_eq!(
                body.is_some(),
                matches!(t.role(), Role::Surface(_)),
                "{t:?}: a sample exactly for the surfaces"
            );
            let Some(body) = body else { continue };
            for distance in [0.0, 3.0, 1e5, 3e7] {
                for instanced in [false, true] {
                    let own = placement(&mut rng, t, distance, false);
                    let shape = format!(
                        r#"<shape type="{}">{body}{}</shape>"#,
                        t.name(),
                        matrix_xml(&own)
                    );
                    let text = if instanced {
                        let mirror = rng.next_f64() < 0.5;
                        let outer = placement(&mut rng, t, distance, mirror);
                        scene_text(&format!(
                            r#"<shape type="shapegroup" id="g">{shape}</shape>
                            <shape type="instance"><ref id="g"/>{}</shape>"#,
                            matrix_xml(&outer)
                        ))
                    } else {
                        scene_text(&shape)
                    };
                    let (bounds, primitives) = survey_pass(&text);
                    let scene = load(&text, AnchorPolicy::Auto);
                    assert!(!scene.primitives.is_empty());
                    assert_eq!(
                        primitives,
                        scene.primitives.len() as u64,
                        "{t:?}: the survey's count"
                    );
                    let diagonal = (bounds.hi - bounds.lo).length();
                    for p in &scene.primitives {
                        let b = p.bounds();
                        // f32 local coordinates: rounding relative to the local extent.
                        let tol =
                            1e-6 * (diagonal + b.min.abs().max(b.max.abs()).max_element() as f64);
                        let (lo, hi) = (scene.to_world(b.min), scene.to_world(b.max));
                        assert!(
                            (lo - bounds.lo).min_element() >= -tol
                                && (bounds.hi - hi).min_element() >= -tol,
                            "{t:?} at {distance} (instanced: {instanced}): primitive {lo}..{hi} \
                             outside the bounds {}..{}",
                            bounds.lo,
                            bounds.hi
                        );
                    }
                }
            }
            tested += 1;
        }
        assert_eq!(tested, 8);
    }

    /// Under a mirroring instance, every surface type keeps Mitsuba's rule: a member's normals
    /// are its group-space normals by the instance's inverse transpose. (Shading normals are
    /// compared under conformal instances only: refray interpolates vertex normals already
    /// turned by the instance, which under a non-uniform scale weighs them differently.)
    #[test]
    fn every_surface_type_follows_the_instance_rule_for_normals() {
        let mut rng = Rng::new(11);
        for &t in ShapeType::ALL {
            let Some(body) = sample(t) else { continue };
            for conformal in [true, false, true, false] {
                let own = placement(&mut rng, t, 0.5, false);
                let scaled = if conformal { ShapeType::Sphere } else { t };
                let m = placement(&mut rng, scaled, 2.0, true);
                let shape = format!(
                    r#"<shape type="{}">{body}{}</shape>"#,
                    t.name(),
                    matrix_xml(&own)
                );
                let group = load(&scene_text(&shape), AnchorPolicy::Off);
                let instanced = load(
                    &scene_text(&format!(
                        r#"<shape type="shapegroup" id="g">{shape}</shape>
                        <shape type="instance"><ref id="g"/>{}</shape>"#,
                        matrix_xml(&m)
                    )),
                    AnchorPolicy::Off,
                );
                let (g_accel, i_accel) = (
                    Brute::new(&group.primitives),
                    Brute::new(&instanced.primitives),
                );
                let normals = DMat3::from_mat4(m).inverse().transpose();
                let centre = own.transform_point3(DVec3::ZERO);
                let mut hits = 0;
                for _ in 0..64 {
                    let origin = centre + 6.0 * rng.unit_vector();
                    let target = centre + 0.5 * rng.unit_vector();
                    let d = (target - origin).normalize();
                    let g_ray = Ray::new(origin.as_vec3(), d.as_vec3());
                    let i_ray = Ray::new(
                        m.transform_point3(origin).as_vec3(),
                        m.transform_vector3(d).normalize().as_vec3(),
                    );
                    let (Some(gh), Some(ih)) = (
                        g_accel.intersect(&g_ray, f32::INFINITY),
                        i_accel.intersect(&i_ray, f32::INFINITY),
                    ) else {
                        continue;
                    };
                    let (gi, ii) = (
                        group.interaction(&g_ray, &gh),
                        instanced.interaction(&i_ray, &ih),
                    );
                    let shading = [("shading", gi.n_shading, ii.n_shading)];
                    let checked = if conformal { &shading[..] } else { &[] };
                    for &(name, g, i) in [("geometric", gi.n_geo, ii.n_geo)].iter().chain(checked) {
                        let want = (normals * g.as_dvec3()).normalize();
                        assert!(
                            want.dot(i.as_dvec3()) > 0.99,
                            "{t:?}: {name} normal {i} under a mirroring instance, want {want} \
                             (group space {g})"
                        );
                    }
                    hits += 1;
                }
                assert!(hits > 8, "{t:?}: only {hits} rays hit");
            }
        }
    }
}
