//! The Mitsuba 3 XML scene loader: the subset of the format a Whitted reference scene needs.
//!
//! This module owns the reading of scene files and the refusal — with file, line, column,
//! element and the supported alternatives — of everything refray does not render. It is split
//! by what each part knows:
//! - `syntax` turns the text into a tree of located elements and typed property values
//!   (`$name` substitution, `<default>`, transforms, the one parser of number lists, the
//!   root's `version`);
//! - `upgrade` renames the properties of each object of a file older than version 2.0.0 as
//!   Mitsuba's parser upgrades them, before any plugin reads them;
//! - `props` reads an object's properties as Rust types (`props.get::<f64>("radius")`) and
//!   refuses the ones a plugin does not read;
//! - `defaults` holds every value a property takes when the file leaves it out, with where
//!   Mitsuba defines it;
//! - `resolver` says where relative file names point (`<path>`, the scene's directory) and
//!   records every file read, refusing a name that is no regular file;
//! - one file per plugin family gives the elements their meaning: `integrator`, `sensor`
//!   (with film, filter and sampler), `shapes`, `bsdfs`, `textures` and `emitters`;
//! - this file is the driver: it loads a file or a string within its limits
//!   ([`crate::limits::LoadLimits`]), surveys its geometry before building any (its primitives
//!   against the limit; its bounds for the scene's anchor, [`crate::scene::anchor`]; every
//!   position is read relative to it, `Interp::local_from`), walks the scene's top level,
//!   resolves `id`s and `<ref>`s, and holds the **registration point** of each family — the
//!   one `match` on the plugin type that dispatches to the family's function, next to the list
//!   of supported types the errors name.
//!
//! Adding a plugin to a family: write its function in the family's file (same signature as
//! its siblings) and add one arm to the family's match below, with its name in the list
//! beside it. Shapes are the exception: their types are the enum `shapes::ShapeType`, whose
//! `role` decides each type's geometry, anchor bounds and instancing in one arm (the shapes
//! module doc says how to add one). The test `every_listed_plugin_is_registered` checks that
//! every listed type is dispatched and that an unknown one is refused.
//!
//! [`transform`](super::transform) holds the transform math, [`obj`](super::obj) the meshes,
//! [`ior`](super::ior) the named IORs and [`error`](super::error) the error type.
//!
//! Mitsuba 3.9.1 conventions followed by the driver (from its `src/core/parser.cpp` and
//! `src/render/scene.cpp`):
//! - **Scene level** holds at most one integrator and one environment emitter, as Mitsuba's
//!   scene requires; refray also renders exactly one sensor. BSDFs may stand there to be
//!   referenced; a `<ref>` there has no effect and is refused.
//! - **Files**: `<include>` and `<path>` are read by `syntax`, relative names resolved by
//!   `resolver` (Mitsuba's `FileResolver`); an included file's elements keep its name, so
//!   errors about them name it. Every file read is found through the resolver, and
//!   [`load_file_anchored`] returns them all ([`Loaded::inputs`]): what no output may replace.
//! - **References**: any object may carry an `id`; a `<ref id>` names an object anywhere in
//!   the scene — included files too, before or after the reference (`Interp::resolve`).
//!   refray reads a BSDF once however often it is referenced, and refuses one that contains
//!   itself; an `instance` refers to its `shapegroup`.
//! - **Integrator**: `whitted`, or with [`IntegratorPolicy::SubstituteWhitted`] any other (or
//!   none, which Mitsuba 3.9.1 refuses to render) replaced by it (the `integrator` module has
//!   the depth mapping).
//! - **Parameters**: a `-D` definition the file never uses is an error (Mitsuba's parser
//!   reports unused parameters; refray refuses them, as Mitsuba does at its Error level).
//! - **Textures** may stand at scene level to be referenced from BSDFs; each is read once.
//!
//! refray refuses, rather than approximates: blackbody spectra (which Mitsuba's RGB variants
//! cannot evaluate either), area emitters, and BSDF, texture, shape,
//! emitter, sensor and integrator types outside the supported set, each plugin Mitsuba has
//! with the one-line reason of its kind (`refusals`). A delta light written inside a shape is
//! read as Mitsuba's scene reads it: a scene emitter, placed by its own `to_world`, its shape
//! black unless it has a BSDF.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use std::rc::Rc;

use glam::{DMat4, DVec3, Vec3};

use super::anchor;
pub use super::anchor::AnchorPolicy;
use super::error::SceneErrorKind as Kind;
use super::error::echo;
pub use super::error::{SceneError, SceneErrorKind};
use super::mesh::{Mesh, MeshError};
use super::transform as tf;
use super::{LoadTally, Scene};
use crate::bsdf::Bsdf;
use crate::filter::Filter;
use crate::light::Background;
use crate::limits::LoadLimits;
use crate::texture::{TexelBudget, Texture};

mod bsdfs;
mod defaults;
mod emitters;
mod integrator;
mod props;
mod refusals;
mod resolver;
mod sensor;
mod shapes;
mod syntax;
mod textures;
mod upgrade;

pub use integrator::IntegratorSubstitution;
pub use sensor::samples_per_axis;

use emitters::SceneEmitters;
use props::Props;
use resolver::FileResolver;
use sensor::SensorOut;
use shapes::{Role, ShapeType};
use syntax::{Builder, Child, Node, Params, collect_ids, error};

type Result<T> = std::result::Result<T, SceneError>;

/// How the loader treats the scene's `<integrator>`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum IntegratorPolicy {
    /// Only `whitted` is read; any other integrator is refused (naming `--whitted`).
    #[default]
    RequireWhitted,
    /// Any integrator is replaced by refray's `whitted`, keeping its `max_depth`
    /// (the `integrator` module says how); the substitution is reported.
    SubstituteWhitted,
}

/// Loads a Mitsuba 3 scene file; `defines` are `-D name=value` pairs that override `<default>`s.
/// Relative file names are resolved as Mitsuba resolves them (`resolver`).
pub fn load_file(path: &Path, defines: &[(String, String)]) -> Result<Scene> {
    load_file_with(path, defines, IntegratorPolicy::RequireWhitted).map(|(s, _)| s)
}

/// [`load_file`] with an integrator policy; also returns the integrator substitution made, if
/// any.
pub fn load_file_with(
    path: &Path,
    defines: &[(String, String)],
    policy: IntegratorPolicy,
) -> Result<(Scene, Option<IntegratorSubstitution>)> {
    load_file_anchored(path, defines, policy, AnchorPolicy::Auto).map(|l| (l.scene, l.substitution))
}

/// A scene as loaded from a file, with what the loader learned besides the scene.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub scene: Scene,
    /// The integrator replaced under [`IntegratorPolicy::SubstituteWhitted`], if any.
    pub substitution: Option<IntegratorSubstitution>,
    /// Every file the loader read: the scene file first, then each included file, mesh,
    /// bitmap, environment map and spectrum file in the order it was first found, each once,
    /// named as it was found (`resolver`: relative to the working directory or absolute).
    pub inputs: Vec<PathBuf>,
}

/// [`load_file_with`] with an anchor policy ([`crate::scene::anchor`]); also returns every file
/// read ([`Loaded::inputs`]).
pub fn load_file_anchored(
    path: &Path,
    defines: &[(String, String)],
    policy: IntegratorPolicy,
    anchor: AnchorPolicy,
) -> Result<Loaded> {
    load_file_limited(path, defines, policy, anchor, &LoadLimits::default())
}

/// [`load_file_anchored`] under `limits` (the command line's `--max-primitives`,
/// `--max-texels`, `--max-scene-texels`) instead of the defaults.
pub fn load_file_limited(
    path: &Path,
    defines: &[(String, String)],
    policy: IntegratorPolicy,
    anchor: AnchorPolicy,
    limits: &LoadLimits,
) -> Result<Loaded> {
    let name = path.display().to_string();
    let text = syntax::read_scene_text(path, &name)?;
    let base_dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut loaded = load_text(&text, &base_dir, &name, defines, policy, anchor, limits)?;
    // The scene file also named by the scene (as a mesh, say) stays one entry.
    let canonical = |p: &Path| p.canonicalize().unwrap_or_else(|_| p.to_path_buf());
    let scene_file = canonical(path);
    loaded.inputs.retain(|p| canonical(p) != scene_file);
    loaded.inputs.insert(0, path.to_path_buf());
    Ok(loaded)
}

/// Loads a scene from `text`; `name` is the file name used in errors and `base_dir` the
/// directory relative file names are resolved against first.
pub fn load_str(
    text: &str,
    base_dir: &Path,
    name: &str,
    defines: &[(String, String)],
) -> Result<Scene> {
    load_str_with(
        text,
        base_dir,
        name,
        defines,
        IntegratorPolicy::RequireWhitted,
    )
    .map(|(s, _)| s)
}

/// [`load_str`] with an integrator policy (see [`load_file_with`]).
pub fn load_str_with(
    text: &str,
    base_dir: &Path,
    name: &str,
    defines: &[(String, String)],
    policy: IntegratorPolicy,
) -> Result<(Scene, Option<IntegratorSubstitution>)> {
    load_str_anchored(text, base_dir, name, defines, policy, AnchorPolicy::Auto)
}

/// [`load_str_with`] with an anchor policy ([`crate::scene::anchor`]).
pub fn load_str_anchored(
    text: &str,
    base_dir: &Path,
    name: &str,
    defines: &[(String, String)],
    policy: IntegratorPolicy,
    anchor: AnchorPolicy,
) -> Result<(Scene, Option<IntegratorSubstitution>)> {
    load_str_limited(
        text,
        base_dir,
        name,
        defines,
        policy,
        anchor,
        &LoadLimits::default(),
    )
}

/// [`load_str_anchored`] under `limits` (see [`load_file_limited`]).
pub fn load_str_limited(
    text: &str,
    base_dir: &Path,
    name: &str,
    defines: &[(String, String)],
    policy: IntegratorPolicy,
    anchor: AnchorPolicy,
    limits: &LoadLimits,
) -> Result<(Scene, Option<IntegratorSubstitution>)> {
    load_text(text, base_dir, name, defines, policy, anchor, limits)
        .map(|l| (l.scene, l.substitution))
}

/// The scene in `text` and the files read for it (`text` itself is none of them).
fn load_text(
    text: &str,
    base_dir: &Path,
    name: &str,
    defines: &[(String, String)],
    policy: IntegratorPolicy,
    anchor: AnchorPolicy,
    limits: &LoadLimits,
) -> Result<Loaded> {
    let run = interpret(
        text,
        base_dir,
        name,
        defines,
        (policy, anchor, limits),
        |interp, root| interp.scene(root),
    )?;
    let (mut scene, mut notes) = (run.out, run.notes);
    notes.append(&mut scene.notes);
    scene.notes = notes;
    Ok(Loaded {
        scene,
        substitution: run.substitution,
        inputs: run.inputs,
    })
}

/// What [`interpret`] returns besides its pass's result.
struct Interpreted<T> {
    /// The pass's result.
    out: T,
    /// The parser's notes.
    notes: Vec<String>,
    substitution: Option<IntegratorSubstitution>,
    /// Every file the parser and the pass read (`resolver`).
    inputs: Vec<PathBuf>,
}

/// Parses `text` and runs `run` on its interpreter and root element: the scene, or in tests a
/// pass of its own.
fn interpret<T>(
    text: &str,
    base_dir: &Path,
    name: &str,
    defines: &[(String, String)],
    (policy, anchor, limits): (IntegratorPolicy, AnchorPolicy, &LoadLimits),
    run: impl for<'n> FnOnce(&mut Interp<'n>, &'n Node) -> Result<T>,
) -> Result<Interpreted<T>> {
    let file_error = |kind, message: String| SceneError {
        kind,
        file: name.to_string(),
        line: 0,
        column: 0,
        element: String::new(),
        message,
    };
    let doc = syntax::parse_document(text, name)?;

    let mut params = Params::default();
    for (key, value) in defines {
        if key.is_empty() {
            return Err(file_error(
                Kind::InvalidValue,
                "a -D definition needs a name (-D name=value)".into(),
            ));
        }
        if let Some(why) = Params::invalid_name(key) {
            return Err(file_error(Kind::InvalidValue, format!("-D: {why}")));
        }
        params.set(key, value, false);
    }

    let scene_path = base_dir.join(Path::new(name).file_name().unwrap_or_default());
    let mut builder = Builder {
        file: name,
        origin: None,
        doc: &doc,
        dir: base_dir.to_path_buf(),
        resolver: FileResolver::for_scene(base_dir),
        chain: vec![scene_path.canonicalize().unwrap_or(scene_path)],
        nesting: 0,
        params,
        notes: Vec::new(),
        ids: HashMap::new(),
        lines: syntax::LineIndex::new(text),
        substituted_growth: 0,
        tally: LoadTally {
            bytes: text.len() as u64,
            ..LoadTally::default()
        },
        names: Vec::new(),
        upgrade: false,
    };
    let root = builder.root()?;
    if let Some(p) = builder.params.unused() {
        return Err(file_error(
            Kind::UndefinedVariable,
            format!(
                "-D {}={} is not used by the scene (Mitsuba refuses unused parameters too)",
                echo(&p.name),
                echo(&p.value)
            ),
        ));
    }
    let notes = builder.notes;
    let tally = LoadTally {
        location_steps: builder.tally.location_steps + builder.lines.steps(),
        ..builder.tally
    };
    let mut interp = Interp {
        file: name,
        resolver: builder.resolver,
        policy,
        substitution: None,
        ids: HashMap::new(),
        bsdf_ids: HashMap::new(),
        bsdfs: Vec::new(),
        texture_ids: HashMap::new(),
        default_bsdf: None,
        default_emitter_bsdf: None,
        nested_emitters: Vec::new(),
        meshes: HashMap::new(),
        notes: Vec::new(),
        anchor_policy: anchor,
        anchor: DVec3::ZERO,
        limits: *limits,
        texels: TexelBudget::new(limits),
        primitives: 0,
        extents: HashMap::new(),
        serialized_files: HashMap::new(),
        objs: HashMap::new(),
        images: HashMap::new(),
        mesh_attributes: Rc::new(textures::mesh_attribute_names(&root)),
        tally,
        ref_lookups: std::cell::Cell::new(0),
    };
    collect_ids(&root, &mut interp.ids);
    let out = run(&mut interp, &root)?;
    Ok(Interpreted {
        out,
        notes,
        substitution: interp.substitution,
        inputs: interp.resolver.found(),
    })
}

// ---------------------------------------------------------------------------------------------
// Scene traversal, ids and references.

#[derive(Clone, Copy, Debug)]
enum BsdfSlot {
    InProgress,
    Done(u32),
}

/// The interpreter of a parsed scene: what the plugins of all families share while reading it.
struct Interp<'n> {
    /// The scene file, for errors.
    file: &'n str,
    /// Resolves the plugins' file names (the scene file's search list after parsing).
    resolver: FileResolver,
    /// What to do with a non-`whitted` integrator.
    policy: IntegratorPolicy,
    /// The integrator replaced under [`IntegratorPolicy::SubstituteWhitted`].
    substitution: Option<IntegratorSubstitution>,
    /// Every object with an `id`, for `<ref>`s.
    ids: HashMap<String, &'n Node>,
    /// The BSDFs with an `id` read so far (or being read), by id.
    bsdf_ids: HashMap<String, BsdfSlot>,
    bsdfs: Vec<Bsdf>,
    /// The textures with an `id` read so far, by id.
    texture_ids: HashMap<String, Texture>,
    /// The diffuse given to shapes without a BSDF, once one needs it.
    default_bsdf: Option<u32>,
    /// The black diffuse Mitsuba gives a shape that holds an emitter but no BSDF.
    default_emitter_bsdf: Option<u32>,
    /// Delta emitters nested in the shape being read, which Mitsuba adds to the scene's
    /// emitters after it (their own `to_world`, not the shape's).
    nested_emitters: Vec<&'n Node>,
    /// Mesh files read so far, by path and shape index: instances of a group read its
    /// meshes once, and the survey pass reads them for the shapes. Whether the file's notes
    /// have been passed on yet (only the shapes pass passes them on, so they keep their order).
    meshes: HashMap<(PathBuf, u32), (Rc<Mesh>, bool)>,
    notes: Vec<String>,
    /// Whether the scene is anchored.
    anchor_policy: AnchorPolicy,
    /// The scene's anchor ([`crate::scene::anchor`]), subtracted from every world position;
    /// chosen before any shape is read.
    anchor: DVec3,
    /// The limits of this load.
    limits: LoadLimits,
    /// The texels the scene's images may still take (every texture and environment map
    /// claims its own from its header).
    texels: TexelBudget,
    /// Primitives built so far; a shape claims its own ([`Interp::claim_primitives`]).
    primitives: u64,
    /// The survey pass's reading of each surface element, by its address: read once however
    /// many instances place it.
    extents: HashMap<usize, shapes::SurfaceExtent>,
    /// The serialized files read so far, whole: each is read once however many of its shapes
    /// the scene names.
    serialized_files: HashMap<PathBuf, Rc<Vec<u8>>>,
    /// The OBJ files read so far, parsed, by path.
    objs: HashMap<PathBuf, Rc<crate::scene::obj::ObjFile>>,
    /// The bitmaps decoded so far, by path, `raw` and `format`: each file is read and its texels claimed
    /// once however many textures name it.
    images: HashMap<(PathBuf, bool, crate::texture::Storage), textures::SharedImage>,
    /// The attribute names the scene's `mesh_attribute` textures read: the only ones a mesh
    /// file's reader keeps.
    mesh_attributes: Rc<std::collections::HashSet<String>>,
    /// What reading the scene's text took ([`Scene::loaded`]).
    tally: LoadTally,
    /// `<ref>`s resolved so far (added to [`LoadTally::name_lookups`]).
    ref_lookups: std::cell::Cell<u64>,
}

impl<'n> Interp<'n> {
    fn scene(&mut self, root: &'n Node) -> Result<Scene> {
        Props::new(self.file, root).finish(&[])?;
        let mut integrator: Option<&'n Node> = None;
        let mut sensor: Option<(SensorOut, &Node)> = None;
        let mut emitters = SceneEmitters::default();
        let mut shapes = Vec::new();
        let mut primitives = Vec::new();
        let mut prim_shape = Vec::new();

        // The survey comes first: it refuses a scene of too many primitives before any is
        // built, and gives the anchor, relative to which every shape, light and the camera
        // are read.
        let survey = shapes::survey(self, root)?;
        if self.anchor_policy == AnchorPolicy::Auto {
            self.anchor = anchor::choose(&survey.bounds);
        }
        let capacity = usize::try_from(survey.primitives).unwrap_or(0);
        primitives.reserve_exact(capacity);
        prim_shape.reserve_exact(capacity);

        for child in &root.children {
            let node = match child {
                Child::Object(n) => n,
                Child::Ref(r) => {
                    return Err(r.err(
                        self.file,
                        Kind::Unsupported,
                        "a <ref> at scene level has no effect; use it inside a <shape>",
                    ));
                }
            };
            match node.tag.as_str() {
                "integrator" => {
                    if let Some(prev) = integrator {
                        return Err(node.err(
                            self.file,
                            Kind::InvalidValue,
                            format!(
                                "only one integrator can be specified per scene (first at line {})",
                                prev.loc.line
                            ),
                        ));
                    }
                    integrator = Some(node);
                }
                "sensor" => {
                    if let Some((_, prev)) = &sensor {
                        return Err(node.err(
                            self.file,
                            Kind::Unsupported,
                            format!(
                                "refray renders one sensor per scene (the first is at line {})",
                                prev.loc.line
                            ),
                        ));
                    }
                    sensor = Some((self.sensor(node)?, node));
                }
                "bsdf" => {
                    self.bsdf_index(node)?;
                }
                "shape" => match ShapeType::of(self, node)?.role() {
                    Role::Surface(plugin) => {
                        let index = shapes.len() as u32;
                        let (shape, prims) = shapes::shape(
                            self,
                            node,
                            &plugin,
                            index,
                            primitives.len() as u32,
                            None,
                        )?;
                        prim_shape.extend(std::iter::repeat_n(index, prims.len()));
                        primitives.extend(prims);
                        shapes.push(shape);
                        // Its emitter joins the scene's, in document order, as Mitsuba's
                        // scene adds a shape's emitter where the shape is.
                        for emitter in std::mem::take(&mut self.nested_emitters) {
                            self.emitter(emitter, &mut emitters)?;
                        }
                    }
                    // Rendered only through instances.
                    Role::Group => {
                        shapes::check_group(self, node)?;
                    }
                    Role::Instance => {
                        let (group, world_from_group) = shapes::instance_of(self, node)?;
                        let instance = node
                            .id
                            .clone()
                            .unwrap_or_else(|| format!("instance#{}", shapes.len()));
                        let placement = shapes::Placement {
                            world_from_group,
                            instance: &instance,
                        };
                        for (member, plugin) in shapes::check_group(self, group)? {
                            let index = shapes.len() as u32;
                            let (shape, prims) = shapes::shape(
                                self,
                                member,
                                &plugin,
                                index,
                                primitives.len() as u32,
                                Some(placement),
                            )?;
                            prim_shape.extend(std::iter::repeat_n(index, prims.len()));
                            primitives.extend(prims);
                            shapes.push(shape);
                        }
                    }
                },
                "texture" => {
                    self.texture_by_id(node)?;
                }
                "emitter" => self.emitter(node, &mut emitters)?,
                // Mitsuba's scene ignores these; a sensor or film may refer to them by id.
                "film" | "sampler" | "rfilter" => {}
                _ => {
                    return Err(node.err(
                        self.file,
                        Kind::Unsupported,
                        format!("<{}> cannot appear at scene level; a scene holds integrator, sensor, bsdf, texture, shape, emitter (and films, samplers and filters for references)", node.tag),
                    ));
                }
            }
        }

        let missing = |what: &str| {
            error(
                self.file,
                Kind::Missing,
                root.loc,
                &root.desc,
                what.to_string(),
            )
        };
        let max_depth = match (self.policy, integrator) {
            (_, Some(node)) if node.plugin == "whitted" => self.integrator(node)?,
            (IntegratorPolicy::RequireWhitted, None) => {
                return Err(missing(
                    "the scene has no <integrator>, which Mitsuba 3.9.1 refuses to render too \
                     (\"No integrator specified\"); add <integrator type=\"whitted\">, or render \
                     it with `refray render --whitted`, which uses whitted with its default \
                     max_depth (5)",
                ));
            }
            (IntegratorPolicy::RequireWhitted, Some(node)) => self.integrator(node)?,
            (IntegratorPolicy::SubstituteWhitted, node) => {
                let (max_depth, mut record) = integrator::substitute(self, node)?;
                // Mitsuba's integrators light surfaces with an environment; refray's does not,
                // which the record must say, since the image then differs by design.
                if let Some((_, env)) = &emitters.environment {
                    record.explanation.push_str(&format!(
                        "; the {} at {}:{} is a background only and lights no surface, where \
                         Mitsuba's integrator lights surfaces with it",
                        env.desc,
                        env.loc.file.unwrap_or(self.file),
                        env.loc.line
                    ));
                }
                self.substitution = Some(record);
                max_depth
            }
        };
        let Some((sensor, _)) = sensor else {
            return Err(missing(
                "the scene has no <sensor>; refray needs a <sensor type=\"perspective\">",
            ));
        };
        Ok(Scene {
            face_normals: super::face_normals(&primitives),
            camera: sensor.camera,
            samples_per_axis: sensor.samples_per_axis,
            filter: sensor.filter,
            sample_border: sensor.sample_border,
            max_depth,
            primitives,
            prim_shape,
            shapes,
            bsdfs: std::mem::take(&mut self.bsdfs),
            lights: emitters.lights,
            background: emitters
                .environment
                .map_or(Background::Constant(Vec3::ZERO), |(b, _)| b),
            notes: std::mem::take(&mut self.notes),
            anchor: self.anchor,
            loaded: LoadTally {
                path_lookups: self.resolver.looks(),
                name_lookups: self.tally.name_lookups + self.ref_lookups.get(),
                ..self.tally
            },
        })
    }

    /// Refuses `n` more primitives at `node` when the scene's would pass its limit (the
    /// survey's count is best effort; this is checked again before a mesh is built).
    fn room_for_primitives(&self, node: &Node, n: u64) -> Result<()> {
        let total = self.primitives.saturating_add(n);
        if total > self.limits.primitives {
            return Err(shapes::too_many_primitives(
                self,
                node,
                total,
                format!("this shape adds {n}"),
            ));
        }
        Ok(())
    }

    /// [`Interp::room_for_primitives`], then counts them.
    fn claim_primitives(&mut self, node: &Node, n: u64) -> Result<()> {
        self.room_for_primitives(node, n)?;
        self.primitives += n;
        Ok(())
    }

    /// `m` followed by the move to local coordinates (`−anchor`, in f64).
    fn local_from(&self, m: DMat4) -> DMat4 {
        if self.anchor == DVec3::ZERO {
            m
        } else {
            tf::translate(-self.anchor) * m
        }
    }

    /// Refuses any child element of a plugin that holds none.
    fn no_children(&self, node: &Node) -> Result<()> {
        match node.children.first() {
            None => Ok(()),
            Some(Child::Object(c)) => Err(c.err(
                self.file,
                Kind::UnknownProperty,
                format!("unexpected {} inside {}", c.desc, node.desc),
            )),
            Some(Child::Ref(r)) => Err(r.err(
                self.file,
                Kind::UnknownProperty,
                format!("unexpected <ref> inside {}", node.desc),
            )),
        }
    }

    /// The index in `bsdfs` of a `<bsdf>` element, parsing it once even if referenced often.
    fn bsdf_index(&mut self, node: &'n Node) -> Result<u32> {
        let Some(id) = &node.id else {
            let bsdf = self.bsdf(node)?;
            self.bsdfs.push(bsdf);
            return Ok(self.bsdfs.len() as u32 - 1);
        };
        match self.bsdf_ids.get(id) {
            Some(BsdfSlot::Done(i)) => return Ok(*i),
            Some(BsdfSlot::InProgress) => {
                return Err(node.err(
                    self.file,
                    Kind::InvalidValue,
                    format!("circular reference: BSDF \"{}\" contains itself", echo(id)),
                ));
            }
            None => {}
        }
        self.bsdf_ids.insert(id.clone(), BsdfSlot::InProgress);
        let bsdf = self.bsdf(node)?;
        self.bsdfs.push(bsdf);
        let i = self.bsdfs.len() as u32 - 1;
        self.bsdf_ids.insert(id.clone(), BsdfSlot::Done(i));
        Ok(i)
    }

    /// The BSDF index of a child that must be a BSDF (inline or a reference).
    fn bsdf_child(&mut self, child: &'n Child, parent: &Node) -> Result<u32> {
        match child {
            Child::Object(n) => self.bsdf_index(n),
            Child::Ref(r) => {
                let target = self.resolve(child)?;
                if target.tag == "emitter" && parent.tag == "shape" {
                    // An area light is refused for what it is, wherever it is.
                    if refusals::reason("emitter", &target.plugin).is_some() {
                        return self.refuse_emitter(target);
                    }
                    return Err(r.err(
                        self.file,
                        Kind::Unsupported,
                        "a <ref> to an emitter inside a shape: refray reads an emitter inside a \
                         shape only when it is written there; write the <emitter> inside the \
                         <shape>, or at scene level",
                    ));
                }
                if target.tag != "bsdf" {
                    return Err(r.err(
                        self.file,
                        Kind::UnknownReference,
                        format!(
                            "id \"{}\" names a {}, but {} needs a <bsdf>",
                            echo(&r.id),
                            target.desc,
                            parent.desc
                        ),
                    ));
                }
                self.bsdf_index(target)
            }
        }
    }

    /// The object a child stands for: itself, or the object its `<ref id>` names (anywhere in
    /// the scene, included files too, before or after the reference).
    fn resolve(&self, child: &'n Child) -> Result<&'n Node> {
        match child {
            Child::Object(n) => Ok(n),
            Child::Ref(r) => {
                self.ref_lookups.set(self.ref_lookups.get() + 1);
                self.ids.get(&r.id).copied().ok_or_else(|| {
                    r.err(
                        self.file,
                        Kind::UnknownReference,
                        format!(
                            "unknown id \"{}\": no object in the file has that id",
                            echo(&r.id)
                        ),
                    )
                })
            }
        }
    }

    /// The mesh at `path` (shape `index` of it), read by `read` the first time it is asked for.
    /// Its notes are passed on the first time a shape (not the survey pass, `note = false`)
    /// asks for it.
    fn mesh(
        &mut self,
        path: &Path,
        index: u32,
        note: bool,
        read: impl FnOnce() -> std::result::Result<Mesh, MeshError>,
    ) -> std::result::Result<Rc<Mesh>, MeshError> {
        let key = (path.to_path_buf(), index);
        let (mesh, noted) = match self.meshes.get(&key) {
            Some((m, noted)) => (Rc::clone(m), *noted),
            None => (Rc::new(read()?), false),
        };
        if note && !noted {
            for n in &mesh.notes {
                self.notes.push(format!("{}: {n}", path.display()));
            }
        }
        self.meshes.insert(key, (Rc::clone(&mesh), noted || note));
        Ok(mesh)
    }

    /// A `<texture>` element, read once per `id` however often it is referenced.
    fn texture_by_id(&mut self, node: &'n Node) -> Result<Texture> {
        if let Some(t) = node.id.as_ref().and_then(|id| self.texture_ids.get(id)) {
            return Ok(t.clone());
        }
        let t = self.texture(node)?;
        if let Some(id) = &node.id {
            self.texture_ids.insert(id.clone(), t.clone());
        }
        Ok(t)
    }

    /// The texture of a child that must be one (inline or a reference).
    fn texture_child(&mut self, child: &'n Child, parent: &Node) -> Result<Texture> {
        match child {
            Child::Object(n) if n.tag == "texture" => self.texture_by_id(n),
            Child::Object(n) => Err(n.err(
                self.file,
                Kind::InvalidValue,
                format!("{} inside {} must be a <texture>", n.desc, parent.desc),
            )),
            Child::Ref(r) => {
                let target = self.resolve(child)?;
                if target.tag != "texture" {
                    return Err(r.err(
                        self.file,
                        Kind::UnknownReference,
                        format!(
                            "id \"{}\" names a {}, but this parameter of {} needs a <texture>",
                            echo(&r.id),
                            target.desc,
                            parent.desc
                        ),
                    ));
                }
                self.texture_by_id(target)
            }
        }
    }

    /// The index of the BSDF of shapes that have none (added on first use).
    fn default_bsdf(&mut self) -> u32 {
        *self.default_bsdf.get_or_insert_with(|| {
            self.bsdfs.push(bsdfs::default_diffuse());
            self.bsdfs.len() as u32 - 1
        })
    }

    /// The BSDF of a shape that holds an emitter and no BSDF: Mitsuba's `Shape` then makes a
    /// diffuse of reflectance 0.
    fn default_emitter_bsdf(&mut self) -> u32 {
        *self.default_emitter_bsdf.get_or_insert_with(|| {
            self.bsdfs.push(bsdfs::black_diffuse());
            self.bsdfs.len() as u32 - 1
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Registration: one `match` per plugin family, dispatching on the `type` attribute to the
// family's file. Each list beside a match is what the errors name as supported; the integrator
// family has a single type, which its refusal message names.

/// The `<sensor>` types.
const SENSOR_TYPES: [&str; 2] = ["perspective", "orthographic"];
/// The `<film>` types.
const FILM_TYPES: [&str; 1] = ["hdrfilm"];
/// The `<rfilter>` types.
const RFILTER_TYPES: [&str; 6] = [
    "box",
    "gaussian",
    "tent",
    "mitchell",
    "catmullrom",
    "lanczos",
];
/// The `<sampler>` types accepted (all of them place refray's N×N cell-centre samples).
const SAMPLER_TYPES: [&str; 5] = [
    "stratified",
    "independent",
    "multijitter",
    "orthogonal",
    "ldsampler",
];
/// The `<bsdf>` types.
const BSDF_TYPES: [&str; 9] = [
    "diffuse",
    "twosided",
    "dielectric",
    "conductor",
    "plastic",
    "thindielectric",
    "blendbsdf",
    "normalmap",
    "bumpmap",
];
/// The `<texture>` types.
const TEXTURE_TYPES: [&str; 3] = ["bitmap", "checkerboard", "mesh_attribute"];
/// The scene-level `<emitter>` types.
const EMITTER_TYPES: [&str; 6] = [
    "point",
    "directional",
    "spot",
    "projector",
    "constant",
    "envmap",
];

impl<'n> Interp<'n> {
    /// An `<integrator>`: the largest number of specular bounces on a path.
    fn integrator(&mut self, node: &'n Node) -> Result<u32> {
        match node.plugin.as_str() {
            "whitted" => integrator::whitted(self, node),
            _ => Err(node.err(
                self.file,
                Kind::Unsupported,
                "unsupported integrator type; refray renders only <integrator type=\"whitted\"> \
                 (Whitted radiance); `refray render --whitted` replaces this integrator by it, \
                 keeping its max_depth",
            )),
        }
    }

    /// A `<sensor>`: the camera and the sampling it describes.
    fn sensor(&mut self, node: &'n Node) -> Result<SensorOut> {
        match node.plugin.as_str() {
            "perspective" => sensor::perspective(self, node),
            "orthographic" => sensor::orthographic(self, node),
            _ => Err(node.err(
                self.file,
                Kind::Unsupported,
                refusals::unsupported_type(
                    "sensor",
                    &node.plugin,
                    "sensor",
                    &SENSOR_TYPES.join(", "),
                ),
            )),
        }
    }

    /// A sensor's `<film>`: the image size in pixels and the filter.
    fn film(&mut self, node: &'n Node) -> Result<sensor::FilmOut> {
        match node.plugin.as_str() {
            "hdrfilm" => sensor::hdrfilm(self, node),
            _ => Err(node.err(
                self.file,
                Kind::Unsupported,
                refusals::unsupported_type("film", &node.plugin, "film", &FILM_TYPES.join(", ")),
            )),
        }
    }

    /// A film's `<rfilter>`: how samples are weighed into pixels.
    fn rfilter(&mut self, node: &'n Node) -> Result<Filter> {
        match node.plugin.as_str() {
            "box" => sensor::box_filter(self, node),
            "gaussian" => sensor::gaussian_filter(self, node),
            "tent" => sensor::tent_filter(self, node),
            "mitchell" | "catmullrom" => sensor::cubic_filter(self, node),
            "lanczos" => sensor::lanczos_filter(self, node),
            _ => Err(node.err(
                self.file,
                Kind::Unsupported,
                format!(
                    "unsupported rfilter type; refray supports {}",
                    RFILTER_TYPES.join(", ")
                ),
            )),
        }
    }

    /// A sensor's `<sampler>`: samples per pixel along each axis.
    fn sampler(&mut self, node: &'n Node) -> Result<u32> {
        match node.plugin.as_str() {
            "stratified" | "independent" | "multijitter" | "orthogonal" | "ldsampler" => {
                sensor::sampler(self, node)
            }
            _ => Err(node.err(
                self.file,
                Kind::Unsupported,
                format!(
                    "unsupported sampler type; refray accepts {} (and always places N×N cell-centre samples)",
                    SAMPLER_TYPES.join(", ")
                ),
            )),
        }
    }

    /// A `<bsdf>` element (use [`Interp::bsdf_index`], which reads each one once).
    fn bsdf(&mut self, node: &'n Node) -> Result<Bsdf> {
        let props = Props::new(self.file, node);
        match node.plugin.as_str() {
            "diffuse" => bsdfs::diffuse(self, node, props),
            "twosided" => bsdfs::twosided(self, node, props),
            "dielectric" => bsdfs::dielectric(self, node, props),
            "conductor" => bsdfs::conductor(self, node, props),
            "plastic" => bsdfs::plastic(self, node, props),
            "thindielectric" => bsdfs::thindielectric(self, node, props),
            "blendbsdf" => bsdfs::blendbsdf(self, node, props),
            "normalmap" => bsdfs::normalmap(self, node, props),
            "bumpmap" => bsdfs::bumpmap(self, node, props),
            _ => Err(node.err(
                self.file,
                Kind::Unsupported,
                refusals::unsupported_type("bsdf", &node.plugin, "BSDF", &BSDF_TYPES.join(", ")),
            )),
        }
    }

    /// A `<texture>` element (use [`Interp::texture_by_id`], which reads each one once).
    fn texture(&mut self, node: &'n Node) -> Result<Texture> {
        match node.plugin.as_str() {
            "bitmap" => textures::bitmap(self, node),
            "checkerboard" => textures::checkerboard(self, node),
            "mesh_attribute" => textures::mesh_attribute(self, node),
            _ => Err(node.err(
                self.file,
                Kind::Unsupported,
                refusals::unsupported_type(
                    "texture",
                    &node.plugin,
                    "texture",
                    &TEXTURE_TYPES.join(", "),
                ),
            )),
        }
    }

    /// A scene-level `<emitter>`, added to `out`.
    fn emitter(&mut self, node: &'n Node, out: &mut SceneEmitters<'n>) -> Result<()> {
        match node.plugin.as_str() {
            "point" => emitters::point(self, node, out),
            "directional" => emitters::directional(self, node, out),
            "spot" => emitters::spot(self, node, out),
            "projector" => emitters::projector(self, node, out),
            "constant" => emitters::constant(self, node, out),
            "envmap" => emitters::envmap(self, node, out),
            _ => self.refuse_emitter(node),
        }
    }

    /// The refusal of an emitter refray does not read (`area` and the rest), with its reason.
    fn refuse_emitter<T>(&self, node: &'n Node) -> Result<T> {
        Err(node.err(
            self.file,
            Kind::Unsupported,
            refusals::unsupported_type(
                "emitter",
                &node.plugin,
                "emitter",
                &EMITTER_TYPES.join(", "),
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scene whose only unusual element is `element`, between the sensor and the end.
    fn scene_with(sensor_body: &str, element: &str) -> String {
        format!(
            "<scene version=\"3.0.0\">
    <integrator type=\"whitted\"/>
    <sensor type=\"perspective\">{sensor_body}</sensor>
    {element}
</scene>"
        )
    }

    /// Whether loading `text` fails with an "unsupported … type" error.
    fn refused_as_unsupported_type(text: &str) -> bool {
        match load_str(text, Path::new("."), "t.xml", &[]) {
            Ok(_) => false,
            Err(e) => e.kind == Kind::Unsupported && e.message.contains("type"),
        }
    }

    const FILM: &str = "<film type=\"hdrfilm\"><rfilter type=\"box\"/></film>";

    /// What reading `text` took, up to the interpretation of its elements.
    fn tally(text: &str, defines: &[(String, String)]) -> Result<LoadTally> {
        let limits = LoadLimits::default();
        let policies = (
            IntegratorPolicy::RequireWhitted,
            AnchorPolicy::Auto,
            &limits,
        );
        interpret(text, Path::new("."), "t.xml", defines, policies, |ld, _| {
            Ok(ld.tally)
        })
        .map(|run| run.out)
    }

    /// An object's property names are checked for repeats with one lookup each (a scan of the
    /// earlier ones made 20 000 properties 2·10⁸ comparisons), a repeat is still refused with
    /// where it was first given, and parameter names that substitution could not bound are
    /// refused.
    #[test]
    fn names_are_looked_up_not_scanned() {
        let props: String = (0..20_000)
            .map(|i| format!("<float name=\"p{i}\" value=\"0\"/>"))
            .collect();
        let text = scene_with("", &format!("<bsdf type=\"diffuse\">{props}</bsdf>"));
        let lookups = tally(&text, &[]).unwrap().name_lookups;
        assert!(lookups <= 20_100, "{lookups} lookups");
        let twice = scene_with(
            "",
            "<bsdf type=\"diffuse\">\n<float name=\"a\" value=\"0\"/>\n<rgb name=\"a\" value=\"0\"/></bsdf>",
        );
        let e = tally(&twice, &[]).unwrap_err();
        assert!(
            e.to_string().starts_with("t.xml:6:1:") && e.message.contains("first at line 5"),
            "{e}"
        );
        let long = "n".repeat(crate::limits::MAX_PARAMETER_NAME_BYTES + 1);
        for bad in ["a$b", long.as_str()] {
            let text = scene_with("", &format!("<default name=\"{bad}\" value=\"1\"/>"));
            assert!(
                tally(&text, &[]).is_err(),
                "<default name=\"{bad}\"> accepted"
            );
            let defines = [(bad.to_owned(), "1".to_owned())];
            assert!(
                tally(&scene_with("", ""), &defines).is_err(),
                "-D {bad} accepted"
            );
        }
    }

    /// A scene holding one plugin of the given type.
    type SceneWith = fn(&str) -> String;

    #[test]
    fn every_listed_plugin_is_registered() {
        // Each family's types, with a scene that holds one plugin of a given type.
        let shape_types: Vec<&str> = ShapeType::ALL.iter().map(|t| t.name()).collect();
        let cases: [(&[&str], SceneWith); 9] = [
            (&["whitted"], |t| {
                format!(
                    "<scene version=\"3.0.0\"><integrator type=\"{t}\"/>\
                         <sensor type=\"perspective\">{FILM}</sensor></scene>"
                )
            }),
            (&SENSOR_TYPES, |t| {
                format!(
                    "<scene version=\"3.0.0\"><integrator type=\"whitted\"/>\
                         <sensor type=\"{t}\">{FILM}</sensor></scene>"
                )
            }),
            (&FILM_TYPES, |t| {
                scene_with(
                    &format!("<film type=\"{t}\"><rfilter type=\"box\"/></film>"),
                    "",
                )
            }),
            (&RFILTER_TYPES, |t| {
                scene_with(
                    &format!("<film type=\"hdrfilm\"><rfilter type=\"{t}\"/></film>"),
                    "",
                )
            }),
            (&SAMPLER_TYPES, |t| {
                scene_with(&format!("{FILM}<sampler type=\"{t}\"/>"), "")
            }),
            (&shape_types, |t| {
                scene_with(FILM, &format!("<shape type=\"{t}\"/>"))
            }),
            (&BSDF_TYPES, |t| {
                scene_with(FILM, &format!("<bsdf type=\"{t}\"/>"))
            }),
            (&EMITTER_TYPES, |t| {
                scene_with(FILM, &format!("<emitter type=\"{t}\"/>"))
            }),
            (&TEXTURE_TYPES, |t| {
                scene_with(FILM, &format!("<texture type=\"{t}\"/>"))
            }),
        ];
        for (types, scene) in &cases {
            for t in *types {
                assert!(
                    !refused_as_unsupported_type(&scene(t)),
                    "\"{t}\" is listed as supported but not dispatched"
                );
            }
            assert!(
                refused_as_unsupported_type(&scene("no-such-plugin")),
                "an unknown type is not refused: {}",
                scene("no-such-plugin")
            );
        }
    }
}
