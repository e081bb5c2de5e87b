//! The Mitsuba 3 XML scene loader: the subset of the format a Whitted reference scene needs.
//!
//! This module owns the reading of scene files: the XML syntax (`$name` substitution,
//! properties, references, transforms), the plugins refray renders and their defaults, and the
//! refusal — with file, line, column, element and the supported alternatives — of everything
//! else. `syntax` turns the text into a tree of located elements and typed properties; this
//! module gives them their plugin meaning. [`transform`](super::transform) holds the transform math, [`obj`](super::obj) the
//! meshes, [`ior`](super::ior) the named IORs and [`error`](super::error) the error type.
//!
//! Mitsuba 3.9.1 conventions followed (from `src/core/parser.cpp` and the plugins' sources):
//! - **Parameters**: `$name` is replaced in every attribute value, longest names first; a
//!   `\$` stays a literal `$`. Definitions given to the loader (the command line's `-D`) take
//!   precedence over `<default>`, which only defines a name not yet defined, in document order.
//!   An undefined `$name` is an error, and so is a `-D` definition the file never uses.
//! - **Properties** are unique per object; a property or child the plugin does not read is an
//!   error (Mitsuba's `unused_properties` level is Error). An `<integer>` is accepted where a
//!   float is expected, not the reverse. `<point>`/`<vector>` take `x, y, z` or
//!   `value="x, y, z"` (one value is replicated); `<rgb>` takes one or three values.
//! - **Defaults**: `diffuse.reflectance` 0.5; a shape without a BSDF gets such a diffuse;
//!   `dielectric` `int_ior` bk7 (1.5046), `ext_ior` air (1.000277), η = int/ext in f32;
//!   `conductor` without `eta`/`k` is a perfect mirror (`material="none"`); `perspective`
//!   `fov_axis` x, `near_clip` 0.01, `far_clip` 10000, and without `fov` a 50 mm
//!   `focal_length` (diagonal); `hdrfilm` 768×576; a missing sampler is Mitsuba's
//!   `independent` with 4 samples; point `intensity` and constant `radiance` 1.
//! - **Sphere**: `to_world · translate(center) · scale(radius)` is baked into a world centre
//!   `M·0` and radius `|M·x̂|`; a mirroring transform flips its normals, as Mitsuba's
//!   decomposition does.
//! - **Rectangle**: Mitsuba's four vertices `(±1, ±1, 0)` (index bit 0 → x, bit 1 → y) and faces
//!   (1, 2, 0), (1, 3, 2), so both triangles share the bit-identical diagonal 1–2. Mitsuba
//!   shades a rectangle with the normal `M⁻ᵀ·ẑ`; when `det M < 0` refray swaps the winding so its
//!   geometric normal is that normal.
//! - **Sampling**: N×N samples with N = ⌈√sample_count⌉, as Mitsuba's `stratified` sampler
//!   rounds; a rounded count is reported in [`Scene::notes`].
//!
//! refray refuses, rather than approximates: filters other than `box` (Mitsuba's default is
//! gaussian), spectral values, textures, area emitters, and BSDF, shape, emitter, sensor and
//! integrator types outside the supported set.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::{Affine3A, DMat4, DVec3, Vec3};

use super::error::SceneErrorKind as Kind;
pub use super::error::{SceneError, SceneErrorKind};
use super::ior::{ior_names, lookup_ior};
use super::obj::{ObjError, load_obj};
use super::transform as tf;
use super::{Scene, Shape};
use crate::bsdf::Bsdf;
use crate::camera::{Camera, FovAxis};
use crate::light::PointLight;
use crate::shape::{Primitive, Sphere, Triangle};

mod syntax;

use syntax::{Builder, Child, Loc, Node, Param, Prop, Value, collect_ids, error, parse_float};

type Result<T> = std::result::Result<T, SceneError>;

const BSDF_TYPES: &str = "diffuse, twosided, dielectric, conductor";
const SHAPE_TYPES: &str = "sphere, rectangle, obj";
const EMITTER_TYPES: &str = "point, constant";
const SAMPLER_TYPES: [&str; 5] = [
    "stratified",
    "independent",
    "multijitter",
    "orthogonal",
    "ldsampler",
];

/// Samples per pixel along each axis for a requested `sample_count`: the smallest N with
/// N² ≥ `sample_count`, as Mitsuba's `stratified` sampler rounds (at least 1).
#[must_use]
pub fn samples_per_axis(sample_count: u32) -> u32 {
    let n = sample_count.isqrt();
    if u64::from(n) * u64::from(n) < u64::from(sample_count) {
        n + 1
    } else {
        n.max(1)
    }
}

/// Loads a Mitsuba 3 scene file; `defines` are `-D name=value` pairs that override `<default>`s.
/// Relative mesh paths are resolved against the file's directory.
pub fn load_file(path: &Path, defines: &[(String, String)]) -> Result<Scene> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| SceneError {
        kind: Kind::Io,
        file: name.clone(),
        line: 0,
        column: 0,
        element: String::new(),
        message: format!("cannot read the scene file: {e}"),
    })?;
    let text = String::from_utf8(bytes).map_err(|_| SceneError {
        kind: Kind::Io,
        file: name.clone(),
        line: 0,
        column: 0,
        element: String::new(),
        message: "the scene file is not valid UTF-8".into(),
    })?;
    let base_dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    load_str(&text, &base_dir, &name, defines)
}

/// Loads a scene from `text`; `name` is the file name used in errors and `base_dir` the
/// directory relative mesh paths are resolved against.
pub fn load_str(
    text: &str,
    base_dir: &Path,
    name: &str,
    defines: &[(String, String)],
) -> Result<Scene> {
    let file_error = |kind, message: String| SceneError {
        kind,
        file: name.to_string(),
        line: 0,
        column: 0,
        element: String::new(),
        message,
    };
    let options = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    let doc = roxmltree::Document::parse_with_options(text, options).map_err(|e| {
        let pos = e.pos();
        let full = e.to_string();
        let what = full.strip_suffix(&format!(" at {pos}")).unwrap_or(&full);
        SceneError {
            kind: Kind::Xml,
            file: name.to_string(),
            line: pos.row,
            column: pos.col,
            element: String::new(),
            message: format!("malformed XML: {what}"),
        }
    })?;

    let mut params: Vec<Param> = Vec::new();
    for (key, value) in defines {
        if key.is_empty() {
            return Err(file_error(
                Kind::InvalidValue,
                "a -D definition needs a name (-D name=value)".into(),
            ));
        }
        params.retain(|p| p.key[1..] != **key);
        params.push(Param {
            key: format!("${key}"),
            value: value.clone(),
            used: false,
        });
    }
    params.sort_by_key(|p| std::cmp::Reverse(p.key.len()));

    let mut builder = Builder {
        file: name,
        doc: &doc,
        params,
        notes: Vec::new(),
        ids: HashMap::new(),
    };
    let root = builder.root()?;
    if let Some(p) = builder.params.iter().find(|p| !p.used) {
        return Err(file_error(
            Kind::UndefinedVariable,
            format!(
                "-D {}={} is not used by the scene (Mitsuba refuses unused parameters too)",
                &p.key[1..],
                p.value
            ),
        ));
    }
    let mut notes = builder.notes;
    let mut interp = Interp {
        file: name,
        base_dir,
        ids: HashMap::new(),
        bsdf_ids: HashMap::new(),
        bsdfs: Vec::new(),
        default_bsdf: None,
        notes: Vec::new(),
    };
    collect_ids(&root, &mut interp.ids);
    let mut scene = interp.scene(&root)?;
    notes.append(&mut scene.notes);
    scene.notes = notes;
    Ok(scene)
}

// ---------------------------------------------------------------------------------------------
// Plugin semantics.

/// The properties of one object, each to be read at most once; [`Props::finish`] rejects the
/// ones no one read.
struct Props<'n> {
    file: &'n str,
    node: &'n Node,
    used: Vec<bool>,
}

impl<'n> Props<'n> {
    fn new(file: &'n str, node: &'n Node) -> Self {
        Self {
            file,
            node,
            used: vec![false; node.props.len()],
        }
    }

    fn take(&mut self, name: &str) -> Option<&'n Prop> {
        let i = self.node.props.iter().position(|p| p.name == name)?;
        self.used[i] = true;
        Some(&self.node.props[i])
    }

    fn has(&self, name: &str) -> bool {
        self.node.props.iter().any(|p| p.name == name)
    }

    fn wrong_type(&self, p: &Prop, expected: &str) -> SceneError {
        p.err(
            self.file,
            Kind::InvalidValue,
            format!("\"{}\" must be {expected}, not a <{}>", p.name, p.tag),
        )
    }

    fn float(&mut self, name: &str) -> Result<Option<(f64, &'n Prop)>> {
        let Some(p) = self.take(name) else {
            return Ok(None);
        };
        match p.value {
            Value::Float(v) => Ok(Some((v, p))),
            Value::Int(v) => Ok(Some((v as f64, p))),
            _ => Err(self.wrong_type(p, "a <float>")),
        }
    }

    fn int(&mut self, name: &str) -> Result<Option<(i64, &'n Prop)>> {
        let Some(p) = self.take(name) else {
            return Ok(None);
        };
        match p.value {
            Value::Int(v) => Ok(Some((v, p))),
            _ => Err(self.wrong_type(p, "an <integer>")),
        }
    }

    /// An integer in 0..=u32::MAX.
    fn u32(&mut self, name: &str) -> Result<Option<(u32, &'n Prop)>> {
        match self.int(name)? {
            None => Ok(None),
            Some((v, p)) => match u32::try_from(v) {
                Ok(u) => Ok(Some((u, p))),
                Err(_) => Err(p.err(
                    self.file,
                    Kind::InvalidValue,
                    format!("\"{name}\" = {v} is out of range (0 to {})", u32::MAX),
                )),
            },
        }
    }

    fn bool(&mut self, name: &str) -> Result<Option<bool>> {
        let Some(p) = self.take(name) else {
            return Ok(None);
        };
        match p.value {
            Value::Bool(v) => Ok(Some(v)),
            _ => Err(self.wrong_type(p, "a <boolean>")),
        }
    }

    fn string(&mut self, name: &str) -> Result<Option<(&'n str, &'n Prop)>> {
        let Some(p) = self.take(name) else {
            return Ok(None);
        };
        match &p.value {
            Value::Str(s) => Ok(Some((s.as_str(), p))),
            _ => Err(self.wrong_type(p, "a <string>")),
        }
    }

    fn vec3(&mut self, name: &str) -> Result<Option<(DVec3, &'n Prop)>> {
        let Some(p) = self.take(name) else {
            return Ok(None);
        };
        match p.value {
            Value::Vec3(v) => Ok(Some((v, p))),
            _ => Err(self.wrong_type(p, "a <point> or <vector>")),
        }
    }

    fn transform(&mut self, name: &str) -> Result<Option<(DMat4, &'n Prop)>> {
        let Some(p) = self.take(name) else {
            return Ok(None);
        };
        match p.value {
            Value::Transform(m) => Ok(Some((m, p))),
            _ => Err(self.wrong_type(p, "a <transform>")),
        }
    }

    /// An RGB value, given as `<rgb>` or as a `<float>` for all three channels.
    fn color(&mut self, name: &str) -> Result<Option<(DVec3, &'n Prop)>> {
        let Some(p) = self.take(name) else {
            return Ok(None);
        };
        match p.value {
            Value::Rgb(v) => Ok(Some((v, p))),
            Value::Float(v) => Ok(Some((DVec3::splat(v), p))),
            Value::Int(v) => Ok(Some((DVec3::splat(v as f64), p))),
            _ => Err(self.wrong_type(p, "an <rgb> or a <float>")),
        }
    }

    /// A non-negative RGB value (reflectances, intensities), `default` if absent.
    fn nonnegative_color(&mut self, name: &str, default: f32) -> Result<Vec3> {
        match self.color(name)? {
            None => Ok(Vec3::splat(default)),
            Some((v, p)) => {
                if v.min_element() < 0.0 {
                    return Err(p.err(
                        self.file,
                        Kind::InvalidValue,
                        format!("\"{name}\" must not be negative"),
                    ));
                }
                Ok(v.as_vec3())
            }
        }
    }

    /// Mitsuba's `lookup_ior`: a number, or a name from its IOR table.
    fn ior(&mut self, name: &str, default: &str) -> Result<f32> {
        let (value, prop) = match self.take(name) {
            None => (lookup_ior(default).unwrap_or(1.0), None),
            Some(p) => match &p.value {
                Value::Float(v) => (*v as f32, Some(p)),
                Value::Int(v) => (*v as f32, Some(p)),
                Value::Str(s) => match lookup_ior(s) {
                    Some(v) => (v, Some(p)),
                    None => {
                        return Err(p.err(
                            self.file,
                            Kind::InvalidValue,
                            format!("unknown IOR name \"{s}\"; give a number or one of Mitsuba's names: {}", ior_names()),
                        ));
                    }
                },
                _ => return Err(self.wrong_type(p, "a <float> or a <string> naming a material")),
            },
        };
        if !(value > 0.0 && value.is_finite()) {
            let msg = format!("\"{name}\" must be a positive index of refraction, got {value}");
            return Err(match prop {
                Some(p) => p.err(self.file, Kind::InvalidValue, msg),
                None => self.node.err(self.file, Kind::InvalidValue, msg),
            });
        }
        Ok(value)
    }

    /// Rejects the first property no one read, naming what the plugin supports.
    fn finish(self, supported: &[&str]) -> Result<()> {
        if let Some(i) = self.used.iter().position(|u| !u) {
            let p = &self.node.props[i];
            let list = if supported.is_empty() {
                "no properties".to_string()
            } else {
                supported.join(", ")
            };
            return Err(p.err(
                self.file,
                Kind::UnknownProperty,
                format!(
                    "unknown property \"{}\" of {}; refray supports: {list}",
                    p.name, self.node.desc
                ),
            ));
        }
        Ok(())
    }
}

#[derive(Clone, Copy, Debug)]
enum BsdfSlot {
    InProgress,
    Done(u32),
}

struct Interp<'n> {
    file: &'n str,
    base_dir: &'n Path,
    ids: HashMap<String, &'n Node>,
    bsdf_ids: HashMap<String, BsdfSlot>,
    bsdfs: Vec<Bsdf>,
    default_bsdf: Option<u32>,
    notes: Vec<String>,
}

/// What a sensor describes.
struct SensorOut {
    camera: Camera,
    samples_per_axis: u32,
}

impl<'n> Interp<'n> {
    fn scene(&mut self, root: &'n Node) -> Result<Scene> {
        Props::new(self.file, root).finish(&[])?;
        let mut integrator: Option<(u32, &Node)> = None;
        let mut sensor: Option<(SensorOut, &Node)> = None;
        let mut background: Option<(Vec3, &Node)> = None;
        let mut lights = Vec::new();
        let mut shapes = Vec::new();
        let mut primitives = Vec::new();
        let mut prim_shape = Vec::new();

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
                    if let Some((_, prev)) = integrator {
                        return Err(node.err(
                            self.file,
                            Kind::InvalidValue,
                            format!(
                                "only one integrator can be specified per scene (first at line {})",
                                prev.loc.line
                            ),
                        ));
                    }
                    integrator = Some((self.integrator(node)?, node));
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
                "shape" => {
                    let index = shapes.len() as u32;
                    let (shape, prims) = self.shape(node, index, primitives.len() as u32)?;
                    prim_shape.extend(std::iter::repeat_n(index, prims.len()));
                    primitives.extend(prims);
                    shapes.push(shape);
                }
                "emitter" => match node.plugin.as_str() {
                    "point" => lights.push(self.point_light(node)?),
                    "constant" => {
                        if let Some((_, prev)) = background {
                            return Err(node.err(
                                self.file,
                                Kind::InvalidValue,
                                format!(
                                    "only one environment emitter can be specified per scene (first at line {})",
                                    prev.loc.line
                                ),
                            ));
                        }
                        background = Some((self.constant(node)?, node));
                    }
                    "area" => {
                        return Err(node.err(
                            self.file,
                            Kind::Unsupported,
                            format!("area emitters are not supported; refray supports the emitters {EMITTER_TYPES}"),
                        ));
                    }
                    _ => {
                        return Err(node.err(
                            self.file,
                            Kind::Unsupported,
                            format!("unsupported emitter type; refray supports {EMITTER_TYPES}"),
                        ));
                    }
                },
                _ => {
                    return Err(node.err(
                        self.file,
                        Kind::Unsupported,
                        format!("<{}> cannot appear at scene level; a scene holds integrator, sensor, bsdf, shape, emitter", node.tag),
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
        let Some((max_depth, _)) = integrator else {
            return Err(missing(
                "the scene has no <integrator>; refray renders <integrator type=\"whitted\"> \
                 (Mitsuba would default to a path tracer)",
            ));
        };
        let Some((sensor, _)) = sensor else {
            return Err(missing(
                "the scene has no <sensor>; refray needs a <sensor type=\"perspective\">",
            ));
        };
        Ok(Scene {
            camera: sensor.camera,
            samples_per_axis: sensor.samples_per_axis,
            max_depth,
            primitives,
            prim_shape,
            shapes,
            bsdfs: std::mem::take(&mut self.bsdfs),
            lights,
            background: background.map_or(Vec3::ZERO, |(b, _)| b),
            notes: std::mem::take(&mut self.notes),
        })
    }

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

    fn integrator(&mut self, node: &'n Node) -> Result<u32> {
        if node.plugin != "whitted" {
            return Err(node.err(
                self.file,
                Kind::Unsupported,
                "unsupported integrator type; refray renders only <integrator type=\"whitted\"> (Whitted radiance)",
            ));
        }
        let mut props = Props::new(self.file, node);
        let max_depth = match props.int("max_depth")? {
            None => 5,
            Some((v, p)) => {
                if v < 0 {
                    return Err(p.err(
                        self.file,
                        Kind::InvalidValue,
                        format!("max_depth must be ≥ 0 (got {v}); refray needs a finite number of specular bounces, not Mitsuba's −1"),
                    ));
                }
                u32::try_from(v).map_err(|_| {
                    p.err(
                        self.file,
                        Kind::InvalidValue,
                        format!("max_depth {v} is too large"),
                    )
                })?
            }
        };
        props.finish(&["max_depth"])?;
        self.no_children(node)?;
        Ok(max_depth)
    }

    fn sensor(&mut self, node: &'n Node) -> Result<SensorOut> {
        if node.plugin != "perspective" {
            return Err(node.err(
                self.file,
                Kind::Unsupported,
                "unsupported sensor type; refray supports perspective",
            ));
        }
        let mut film: Option<&Node> = None;
        let mut sampler: Option<&Node> = None;
        for c in &node.children {
            match c {
                Child::Object(c) if c.tag == "film" || c.tag == "sampler" => {
                    let slot = if c.tag == "film" {
                        &mut film
                    } else {
                        &mut sampler
                    };
                    if slot.is_some() {
                        return Err(c.err(
                            self.file,
                            Kind::InvalidValue,
                            format!("only one <{}> can be specified per sensor", c.tag),
                        ));
                    }
                    *slot = Some(c);
                }
                Child::Object(c) => {
                    return Err(c.err(
                        self.file,
                        Kind::UnknownProperty,
                        format!(
                            "unexpected {} inside {}; a sensor holds a film and a sampler",
                            c.desc, node.desc
                        ),
                    ));
                }
                Child::Ref(r) => {
                    return Err(r.err(
                        self.file,
                        Kind::Unsupported,
                        "references inside a <sensor> are not supported",
                    ));
                }
            }
        }
        let Some(film) = film else {
            return Err(node.err(
                self.file,
                Kind::Missing,
                "the sensor has no <film>; Mitsuba's default film uses a gaussian filter — give \
                 <film type=\"hdrfilm\"> with <rfilter type=\"box\"/>",
            ));
        };
        let (width, height) = self.film(film)?;
        let samples_per_axis = match sampler {
            Some(s) => self.sampler(s)?,
            None => samples_per_axis(4),
        };

        let mut props = Props::new(self.file, node);
        let aspect = f64::from(width) / f64::from(height);
        let fov_prop = props.float("fov")?;
        let (fov, axis) = if let Some((fov, p)) = fov_prop {
            if props.has("focal_length") {
                return Err(p.err(self.file, Kind::InvalidValue, "specify either a focal length (focal_length) or a field of view (fov), not both"));
            }
            if !(fov > 0.0 && fov < 180.0) {
                return Err(p.err(
                    self.file,
                    Kind::InvalidValue,
                    format!("fov must lie in (0, 180) degrees, got {fov}"),
                ));
            }
            let axis = match props.string("fov_axis")? {
                None => FovAxis::X,
                Some((s, p)) => match s.to_lowercase().as_str() {
                    "x" => FovAxis::X,
                    "y" => FovAxis::Y,
                    "diagonal" => FovAxis::Diagonal,
                    "smaller" => FovAxis::Smaller,
                    "larger" => FovAxis::Larger,
                    _ => {
                        return Err(p.err(
                            self.file,
                            Kind::InvalidValue,
                            format!("unknown fov_axis \"{s}\"; it must be one of x, y, diagonal, smaller, larger"),
                        ));
                    }
                },
            };
            (fov, axis)
        } else {
            // Mitsuba's default: a 50 mm lens on a 36 × 24 mm sensor, along the diagonal.
            let (text, prop) = match props.string("focal_length")? {
                Some((s, p)) => (s, Some(p)),
                None => ("50mm", None),
            };
            let number = text.strip_suffix("mm").unwrap_or(text);
            let f = match parse_float(number) {
                Ok(f) if f > 0.0 => f,
                _ => {
                    let msg = format!(
                        "could not parse the focal length \"{text}\"; it must be of the form <x>mm with x > 0"
                    );
                    return Err(match prop {
                        Some(p) => p.err(self.file, Kind::InvalidValue, msg),
                        None => node.err(self.file, Kind::InvalidValue, msg),
                    });
                }
            };
            (
                2.0 * ((36.0f64 * 36.0 + 24.0 * 24.0).sqrt() / (2.0 * f))
                    .atan()
                    .to_degrees(),
                FovAxis::Diagonal,
            )
        };
        // Mitsuba converts to the horizontal field of view in f64 and stores it as f32.
        let x_fov = x_fov_degrees(fov, axis, aspect);
        if !(x_fov > 0.0 && x_fov < 180.0) {
            return Err(node.err(
                self.file,
                Kind::InvalidValue,
                format!("the horizontal field of view must lie in (0, 180) degrees, got {x_fov}"),
            ));
        }

        let to_world = match props.transform("to_world")? {
            None => DMat4::IDENTITY,
            Some((m, p)) => {
                if tf::has_scale(&m) {
                    return Err(p.err(self.file, Kind::InvalidValue, "scale factors in the camera-to-world transformation are not allowed (Mitsuba refuses them too)"));
                }
                m
            }
        };
        let near_clip = props.float("near_clip")?;
        let far_clip = props.float("far_clip")?;
        let near = near_clip.map_or(1e-2, |(v, _)| v);
        let far = far_clip.map_or(1e4, |(v, _)| v);
        let at = |p: Option<(f64, &'n Prop)>| -> (Loc, &'n str) {
            p.map_or((node.loc, node.desc.as_str()), |(_, p)| {
                (p.loc, p.desc.as_str())
            })
        };
        if near <= 0.0 {
            let (loc, desc) = at(near_clip);
            return Err(error(
                self.file,
                Kind::InvalidValue,
                loc,
                desc,
                format!("near_clip must be greater than zero, got {near}"),
            ));
        }
        if near >= far {
            let (loc, desc) = at(far_clip.or(near_clip));
            return Err(error(
                self.file,
                Kind::InvalidValue,
                loc,
                desc,
                format!("near_clip ({near}) must be smaller than far_clip ({far})"),
            ));
        }
        // Accepted and ignored: they cannot change a pinhole image of a static scene.
        let _ = props.float("focus_distance")?;
        let open = props.float("shutter_open")?;
        let close = props.float("shutter_close")?;
        if close.map_or(0.0, |(v, _)| v) < open.map_or(0.0, |(v, _)| v) {
            let (loc, desc) = at(close.or(open));
            return Err(error(
                self.file,
                Kind::InvalidValue,
                loc,
                desc,
                "shutter_open must not be later than shutter_close (which defaults to 0)",
            ));
        }
        props.finish(&[
            "fov",
            "fov_axis",
            "focal_length",
            "to_world",
            "near_clip",
            "far_clip",
            "focus_distance",
            "shutter_open",
            "shutter_close",
        ])?;

        let camera = Camera::new(
            Affine3A::from_mat4(to_world.as_mat4()),
            width,
            height,
            x_fov as f32,
            FovAxis::X,
            near as f32,
            far as f32,
        );
        Ok(SensorOut {
            camera,
            samples_per_axis,
        })
    }

    fn film(&mut self, node: &'n Node) -> Result<(u32, u32)> {
        if node.plugin != "hdrfilm" {
            return Err(node.err(
                self.file,
                Kind::Unsupported,
                "unsupported film type; refray supports hdrfilm",
            ));
        }
        let mut props = Props::new(self.file, node);
        let mut size = [768u32, 576];
        for (i, name) in ["width", "height"].into_iter().enumerate() {
            if let Some((v, p)) = props.u32(name)? {
                if v == 0 {
                    return Err(p.err(
                        self.file,
                        Kind::InvalidValue,
                        format!("the film {name} must be at least 1"),
                    ));
                }
                size[i] = v;
            }
        }
        // Output formats: accepted (refray always writes float32 RGB) but checked as Mitsuba does.
        let formats: [(&str, &[&str]); 3] = [
            ("file_format", &["openexr", "exr", "rgbe", "pfm"]),
            (
                "pixel_format",
                &["luminance", "luminance_alpha", "rgb", "rgba", "xyz", "xyza"],
            ),
            ("component_format", &["float16", "float32", "uint32"]),
        ];
        for (name, allowed) in formats {
            if let Some((s, p)) = props.string(name)?
                && !allowed.contains(&s.to_lowercase().as_str())
            {
                return Err(p.err(
                    self.file,
                    Kind::InvalidValue,
                    format!("{name} must be one of {}, got \"{s}\"", allowed.join(", ")),
                ));
            }
        }
        // A box filter has no border, so sampling the border changes nothing.
        let _ = props.bool("sample_border")?;
        props.finish(&[
            "width",
            "height",
            "file_format",
            "pixel_format",
            "component_format",
            "sample_border",
        ])?;

        let mut rfilter = None;
        for c in &node.children {
            match c {
                Child::Object(c) if c.tag == "rfilter" => {
                    if rfilter.is_some() {
                        return Err(c.err(
                            self.file,
                            Kind::InvalidValue,
                            "a film can only have one reconstruction filter",
                        ));
                    }
                    rfilter = Some(c);
                }
                Child::Object(c) => {
                    return Err(c.err(
                        self.file,
                        Kind::UnknownProperty,
                        format!(
                            "unexpected {} inside {}; a film holds an <rfilter>",
                            c.desc, node.desc
                        ),
                    ));
                }
                Child::Ref(r) => {
                    return Err(r.err(
                        self.file,
                        Kind::Unsupported,
                        "references inside a <film> are not supported",
                    ));
                }
            }
        }
        match rfilter {
            None => Err(node.err(
                self.file,
                Kind::Unsupported,
                "the film has no <rfilter>, and Mitsuba's hdrfilm then uses a gaussian filter; \
                 reference scenes must say <rfilter type=\"box\"/>",
            )),
            Some(f) if f.plugin != "box" => Err(f.err(
                self.file,
                Kind::Unsupported,
                "refray renders box-filtered pixels (the mean over each pixel); reference scenes must say <rfilter type=\"box\"/>",
            )),
            Some(f) => {
                Props::new(self.file, f).finish(&[])?;
                self.no_children(f)?;
                Ok((size[0], size[1]))
            }
        }
    }

    fn sampler(&mut self, node: &'n Node) -> Result<u32> {
        if !SAMPLER_TYPES.contains(&node.plugin.as_str()) {
            return Err(node.err(
                self.file,
                Kind::Unsupported,
                format!("unsupported sampler type; refray accepts {} (and always places N×N cell-centre samples)", SAMPLER_TYPES.join(", ")),
            ));
        }
        let mut props = Props::new(self.file, node);
        let count = match props.u32("sample_count")? {
            None => 4,
            Some((0, p)) => {
                return Err(p.err(
                    self.file,
                    Kind::InvalidValue,
                    "sample_count must be at least 1",
                ));
            }
            Some((v, _)) => v,
        };
        // Accepted and ignored: refray's samples are deterministic cell centres.
        let _ = props.u32("seed")?;
        let mut supported = vec!["sample_count", "seed"];
        if matches!(
            node.plugin.as_str(),
            "stratified" | "multijitter" | "orthogonal"
        ) {
            let _ = props.bool("jitter")?;
            supported.push("jitter");
        }
        if node.plugin == "orthogonal" {
            let _ = props.int("strength")?;
            supported.push("strength");
        }
        props.finish(&supported)?;
        self.no_children(node)?;
        let n = samples_per_axis(count);
        if u64::from(n) * u64::from(n) != u64::from(count) {
            self.notes.push(format!(
                "{}:{}:{}: sample_count {count} rounded up to {} = {n}×{n}, as Mitsuba's stratified sampler",
                self.file,
                node.loc.line,
                node.loc.column,
                u64::from(n) * u64::from(n)
            ));
        }
        Ok(n)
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
                    format!("circular reference: BSDF \"{id}\" contains itself"),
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
                let Some(&target) = self.ids.get(&r.id) else {
                    return Err(r.err(
                        self.file,
                        Kind::UnknownReference,
                        format!(
                            "unknown id \"{}\": no object in the file has id=\"{}\"",
                            r.id, r.id
                        ),
                    ));
                };
                if target.tag == "emitter" && parent.tag == "shape" {
                    return Err(r.err(
                        self.file,
                        Kind::Unsupported,
                        format!("area emitters (an emitter attached to a shape) are not supported; refray supports the emitters {EMITTER_TYPES} at scene level"),
                    ));
                }
                if target.tag != "bsdf" {
                    return Err(r.err(
                        self.file,
                        Kind::UnknownReference,
                        format!(
                            "id \"{}\" names a {}, but {} needs a <bsdf>",
                            r.id, target.desc, parent.desc
                        ),
                    ));
                }
                self.bsdf_index(target)
            }
        }
    }

    fn bsdf(&mut self, node: &'n Node) -> Result<Bsdf> {
        let mut props = Props::new(self.file, node);
        let bsdf = match node.plugin.as_str() {
            "diffuse" => {
                let reflectance = props.nonnegative_color("reflectance", 0.5)?;
                props.finish(&["reflectance"])?;
                self.no_children(node)?;
                Bsdf::Diffuse { reflectance }
            }
            "dielectric" => {
                let int_ior = props.ior("int_ior", "bk7")?;
                let ext_ior = props.ior("ext_ior", "air")?;
                let specular_reflectance = props.nonnegative_color("specular_reflectance", 1.0)?;
                let specular_transmittance =
                    props.nonnegative_color("specular_transmittance", 1.0)?;
                props.finish(&[
                    "int_ior",
                    "ext_ior",
                    "specular_reflectance",
                    "specular_transmittance",
                ])?;
                self.no_children(node)?;
                Bsdf::Dielectric {
                    eta: int_ior / ext_ior,
                    specular_reflectance,
                    specular_transmittance,
                }
            }
            "conductor" => {
                let specular_reflectance = props.nonnegative_color("specular_reflectance", 1.0)?;
                let material = props.string("material")?;
                let eta = props.color("eta")?;
                let k = props.color("k")?;
                match material {
                    Some((m, p)) if m != "none" => {
                        let msg = if eta.is_some() {
                            "specify either eta/k or material, not both".to_string()
                        } else {
                            format!(
                                "named conductor materials (\"{m}\") are spectral data that Mitsuba converts to RGB; \
                                 give <rgb name=\"eta\"> and <rgb name=\"k\"> instead (or material=\"none\" for a perfect mirror)"
                            )
                        };
                        return Err(p.err(
                            self.file,
                            if eta.is_some() {
                                Kind::InvalidValue
                            } else {
                                Kind::Unsupported
                            },
                            msg,
                        ));
                    }
                    _ => {}
                }
                props.finish(&["eta", "k", "material", "specular_reflectance"])?;
                self.no_children(node)?;
                // Mitsuba: eta defaults to 0 and k to 1, i.e. a perfect mirror.
                let eta_k = match (eta, k) {
                    (None, None) => None,
                    (eta, k) => Some((
                        eta.map_or(Vec3::ZERO, |(v, _)| v.as_vec3()),
                        k.map_or(Vec3::ONE, |(v, _)| v.as_vec3()),
                    )),
                };
                Bsdf::Conductor {
                    eta_k,
                    specular_reflectance,
                }
            }
            "twosided" => {
                let allow_transmission = props.bool("allow_transmission")?.unwrap_or(false);
                props.finish(&["allow_transmission"])?;
                let mut sides = Vec::new();
                for c in &node.children {
                    if let Child::Object(n) = c
                        && n.tag != "bsdf"
                    {
                        return Err(n.err(
                            self.file,
                            Kind::UnknownProperty,
                            format!(
                                "unexpected {} inside {}; it holds one or two BSDFs",
                                n.desc, node.desc
                            ),
                        ));
                    }
                    if sides.len() == 2 {
                        let (loc, desc) = match c {
                            Child::Object(n) => (n.loc, &n.desc),
                            Child::Ref(r) => (r.loc, &r.desc),
                        };
                        return Err(error(
                            self.file,
                            Kind::InvalidValue,
                            loc,
                            desc,
                            "at most two nested BSDFs can be specified in a twosided",
                        ));
                    }
                    let i = self.bsdf_child(c, node)?;
                    sides.push((i, c));
                }
                let Some(&(front, _)) = sides.first() else {
                    return Err(node.err(
                        self.file,
                        Kind::Missing,
                        "twosided needs a nested one-sided BSDF (front, and optionally back)",
                    ));
                };
                let back = sides.get(1).map_or(front, |s| s.0);
                for &(i, c) in &sides {
                    if !allow_transmission && has_transmission(&self.bsdfs[i as usize]) {
                        let (loc, desc) = match c {
                            Child::Object(n) => (n.loc, &n.desc),
                            Child::Ref(r) => (r.loc, &r.desc),
                        };
                        return Err(error(
                            self.file,
                            Kind::Unsupported,
                            loc,
                            desc,
                            "a dielectric cannot be nested in twosided (Mitsuba: only materials without a transmission \
                             component can be nested); a dielectric is two-sided already — use it directly",
                        ));
                    }
                }
                Bsdf::TwoSided {
                    front: Box::new(self.bsdfs[front as usize].clone()),
                    back: Box::new(self.bsdfs[back as usize].clone()),
                }
            }
            _ => {
                return Err(node.err(
                    self.file,
                    Kind::Unsupported,
                    format!("unsupported BSDF type; refray supports {BSDF_TYPES}"),
                ));
            }
        };
        Ok(bsdf)
    }

    /// A shape and its primitives, numbered from `first_prim`.
    fn shape(
        &mut self,
        node: &'n Node,
        index: u32,
        first_prim: u32,
    ) -> Result<(Shape, Vec<Primitive>)> {
        let mut bsdf = None;
        for c in &node.children {
            match c {
                Child::Object(n) if n.tag == "emitter" => {
                    return Err(n.err(
                        self.file,
                        Kind::Unsupported,
                        format!("area emitters (an <emitter> inside a <shape>) are not supported; refray supports the emitters {EMITTER_TYPES} at scene level"),
                    ));
                }
                Child::Object(n) if n.tag != "bsdf" => {
                    return Err(n.err(
                        self.file,
                        Kind::UnknownProperty,
                        format!(
                            "unexpected {} inside {}; a shape holds one BSDF",
                            n.desc, node.desc
                        ),
                    ));
                }
                _ => {
                    let i = self.bsdf_child(c, node)?;
                    if bsdf.is_some() {
                        let (loc, desc) = match c {
                            Child::Object(n) => (n.loc, &n.desc),
                            Child::Ref(r) => (r.loc, &r.desc),
                        };
                        return Err(error(
                            self.file,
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
            None => *self.default_bsdf.get_or_insert_with(|| {
                // Mitsuba gives a shape without a BSDF a default diffuse (reflectance 0.5).
                self.bsdfs.push(Bsdf::Diffuse {
                    reflectance: Vec3::splat(0.5),
                });
                self.bsdfs.len() as u32 - 1
            }),
        };

        let mut props = Props::new(self.file, node);
        let mut flip_normals = props.bool("flip_normals")?.unwrap_or(false);
        let to_world = props.transform("to_world")?;
        let m = to_world.map_or(DMat4::IDENTITY, |(m, _)| m);
        let mut vertex_normals = None;
        let prims = match node.plugin.as_str() {
            "sphere" => {
                let center = props.vec3("center")?.map_or(DVec3::ZERO, |(v, _)| v);
                let radius = match props.float("radius")? {
                    None => 1.0,
                    Some((r, p)) => {
                        if r <= 0.0 {
                            return Err(p.err(
                                self.file,
                                Kind::InvalidValue,
                                format!("radius must be greater than zero, got {r}"),
                            ));
                        }
                        r
                    }
                };
                props.finish(&["center", "radius", "to_world", "flip_normals"])?;
                let full = m * tf::translate(center) * tf::scale(DVec3::splat(radius));
                if tf::uniform_scale(&full).is_none() {
                    let (loc, desc) = to_world.map_or((node.loc, node.desc.as_str()), |(_, p)| {
                        (p.loc, p.desc.as_str())
                    });
                    return Err(error(
                        self.file,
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
                if tf::linear(&full).determinant() < 0.0 {
                    flip_normals = !flip_normals;
                }
                if !(radius > 0.0 && radius.is_finite() && center.is_finite()) {
                    return Err(node.err(self.file, Kind::InvalidValue, format!("the sphere's world radius {radius} or centre {center} is not representable in f32")));
                }
                vec![Primitive::Sphere(Sphere { center, radius })]
            }
            "rectangle" => {
                props.finish(&["to_world", "flip_normals"])?;
                let corner = |i: u32| {
                    let x = if i & 1 == 1 { 1.0 } else { -1.0 };
                    let y = if i & 2 == 2 { 1.0 } else { -1.0 };
                    m.transform_point3(DVec3::new(x, y, 0.0)).as_vec3()
                };
                let p = [corner(0), corner(1), corner(2), corner(3)];
                if p.iter().any(|v| !v.is_finite()) {
                    return Err(node.err(
                        self.file,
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
                faces
                    .iter()
                    .map(|f| Primitive::Triangle(Triangle { p: f.map(|i| p[i]) }))
                    .collect()
            }
            "obj" => {
                let Some((filename, fprop)) = props.string("filename")? else {
                    return Err(node.err(
                        self.file,
                        Kind::Missing,
                        "an obj shape needs <string name=\"filename\" value=\"...\"/>",
                    ));
                };
                let face_normals = props.bool("face_normals")?.unwrap_or(false);
                // Texture coordinates do not matter to refray.
                let _ = props.bool("flip_tex_coords")?;
                props.finish(&[
                    "filename",
                    "face_normals",
                    "flip_normals",
                    "to_world",
                    "flip_tex_coords",
                ])?;
                let path = if Path::new(filename).is_absolute() {
                    PathBuf::from(filename)
                } else {
                    self.base_dir.join(filename)
                };
                if !path.is_file() {
                    return Err(fprop.err(self.file, Kind::Io, format!("mesh file not found: {} (relative paths start at the scene file's directory)", path.display())));
                }
                let mesh = load_obj(&path, &m, face_normals).map_err(|e| match e {
                    ObjError::Io(msg) => fprop.err(self.file, Kind::Io, msg),
                    ObjError::Invalid(msg) => fprop.err(self.file, Kind::Mesh, msg),
                })?;
                vertex_normals = mesh.vertex_normals;
                mesh.triangles
                    .into_iter()
                    .map(|p| Primitive::Triangle(Triangle { p }))
                    .collect()
            }
            _ => {
                return Err(node.err(
                    self.file,
                    Kind::Unsupported,
                    format!("unsupported shape type; refray supports {SHAPE_TYPES}"),
                ));
            }
        };
        let name = node
            .id
            .clone()
            .unwrap_or_else(|| format!("{}#{index}", node.plugin));
        Ok((
            Shape {
                name,
                bsdf,
                flip_normals,
                first_prim,
                vertex_normals,
            },
            prims,
        ))
    }

    fn point_light(&mut self, node: &'n Node) -> Result<PointLight> {
        let mut props = Props::new(self.file, node);
        let position = props.vec3("position")?;
        let to_world = props.transform("to_world")?;
        let position = match (position, to_world) {
            (Some(_), Some((_, p))) => {
                return Err(p.err(
                    self.file,
                    Kind::InvalidValue,
                    "only one of position and to_world can be given for a point emitter",
                ));
            }
            (Some((v, _)), None) => v,
            (None, Some((m, _))) => m.w_axis.truncate(),
            (None, None) => DVec3::ZERO,
        };
        let intensity = props.nonnegative_color("intensity", 1.0)?;
        props.finish(&["position", "to_world", "intensity"])?;
        self.no_children(node)?;
        Ok(PointLight {
            position: position.as_vec3(),
            intensity,
        })
    }

    fn constant(&mut self, node: &'n Node) -> Result<Vec3> {
        let mut props = Props::new(self.file, node);
        let radiance = props.nonnegative_color("radiance", 1.0)?;
        props.finish(&["radiance"])?;
        self.no_children(node)?;
        Ok(radiance)
    }
}

fn has_transmission(b: &Bsdf) -> bool {
    match b {
        Bsdf::Dielectric { .. } => true,
        Bsdf::TwoSided { front, back } => has_transmission(front) || has_transmission(back),
        _ => false,
    }
}

/// Mitsuba's `parse_fov`: the horizontal field of view, in degrees, for `fov` along `axis`.
fn x_fov_degrees(fov: f64, axis: FovAxis, aspect: f64) -> f64 {
    let axis = match axis {
        FovAxis::Smaller => {
            if aspect > 1.0 {
                FovAxis::Y
            } else {
                FovAxis::X
            }
        }
        FovAxis::Larger => {
            if aspect > 1.0 {
                FovAxis::X
            } else {
                FovAxis::Y
            }
        }
        a => a,
    };
    let half = (0.5 * fov).to_radians().tan();
    match axis {
        FovAxis::Y => (2.0 * (half * aspect).atan()).to_degrees(),
        FovAxis::Diagonal => {
            let width = 2.0 * half / (1.0 + 1.0 / (aspect * aspect)).sqrt();
            (2.0 * (0.5 * width).atan()).to_degrees()
        }
        _ => fov,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_per_axis_rounds_up_to_a_square() {
        let cases = [
            (0, 1),
            (1, 1),
            (2, 2),
            (4, 2),
            (5, 3),
            (9, 3),
            (10, 4),
            (16, 4),
            (17, 5),
            (u32::MAX, 65536),
        ];
        for (count, n) in cases {
            assert_eq!(samples_per_axis(count), n, "{count}");
        }
    }

    #[test]
    fn x_fov_conversions_match_mitsuba() {
        assert_eq!(x_fov_degrees(40.0, FovAxis::X, 1.5), 40.0);
        let y = x_fov_degrees(90.0, FovAxis::Y, 2.0);
        assert!((y - 2.0 * 2.0f64.atan().to_degrees()).abs() < 1e-12);
        assert_eq!(x_fov_degrees(90.0, FovAxis::Smaller, 2.0), y);
        assert_eq!(x_fov_degrees(90.0, FovAxis::Larger, 2.0), 90.0);
    }
}
