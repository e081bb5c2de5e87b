//! Typed reading of one object's properties, as a Mitsuba plugin reads its `Properties`.
//!
//! Every plugin reads its properties through [`Props::get`] (or [`Props::get_or`]) with the Rust
//! type it needs; [`PropType`] says which XML elements give that type. Mitsuba conventions
//! followed:
//! - A property or child the plugin does not read is an error (Mitsuba's `unused_properties`
//!   level is Error): [`Props::finish`] refuses the first one nobody read.
//! - An `<integer>` is accepted where a float is expected, not the reverse; a `<float>` (or an
//!   `<integer>`) is accepted where a colour is expected, for all three channels.
//! - A `<spectrum>` is accepted where a colour is expected and converted to RGB as Mitsuba's RGB
//!   variants convert it, which depends on the colour's role ([`SpectrumStyle`]): reflectances
//!   ([`Props::nonnegative_rgb`]), unbounded values such as a conductor's `eta` and `k` (an
//!   [`Rgb`] read with [`Props::get`]), and emission ([`Props::emission_rgb`]).
//! - A value of the wrong element type is refused, naming the elements that would do.
//! - refray's own rule: every number must stay finite once converted to f32, the precision it
//!   renders in (Mitsuba would turn 1e39 into ∞ silently).

use glam::{DMat4, DVec3, Vec3};

use super::Result;
use super::syntax::{Node, Prop, Value};
use crate::scene::error::SceneError;
use crate::scene::error::SceneErrorKind as Kind;
use crate::scene::spectrum::SpectrumStyle;

/// The properties of one object, each to be read at most once; [`Props::finish`] rejects the
/// ones no one read.
pub(super) struct Props<'n> {
    /// The scene file, for errors.
    pub(super) file: &'n str,
    pub(super) node: &'n Node,
    used: Vec<bool>,
}

/// Why a property's value cannot be read as the requested type.
pub(super) enum Mismatch {
    /// Another kind of element (a `<string>` where a `<float>` is needed).
    WrongType,
    /// The right kind of element with a value the type cannot hold; says the value and range.
    OutOfRange(String),
}

/// A type a property can be read as, with the XML elements that give it.
pub(super) trait PropType<'n>: Sized {
    /// The elements accepted, as an error names them (`"a <float>"`).
    const EXPECTED: &'static str;
    /// The value, or why this element cannot give one.
    fn from_value(value: &'n Value) -> std::result::Result<Self, Mismatch>;

    /// The numbers of the value, for the check that each stays finite in f32 ([`fits_f32`]).
    fn numbers(&self) -> Vec<f64> {
        Vec::new()
    }
}

/// Whether every number of a value is finite once converted to f32, the precision refray
/// renders in; the parser already refused non-finite f64. A value finite in f64 but beyond
/// f32's range (1e39) would turn into ∞ and NaN in the render.
fn fits_f32(numbers: &[f64]) -> std::result::Result<(), Mismatch> {
    match numbers.iter().find(|v| !(**v as f32).is_finite()) {
        None => Ok(()),
        Some(v) => Err(Mismatch::OutOfRange(format!(
            "{v:e} does not fit in f32, the precision refray renders in (magnitudes up to {:e})",
            f32::MAX
        ))),
    }
}

/// An RGB colour, given as `<rgb>`, as a `<float>` (or `<integer>`) for all three channels, or
/// as a `<spectrum>` converted as Mitsuba's unbounded textures are (D65-weighted, negatives
/// clamped: [`SpectrumStyle::Unbounded`]).
pub(super) struct Rgb(pub(super) DVec3);

/// An index of refraction as Mitsuba's `lookup_ior` reads it: a number, or a name from its table.
pub(super) enum IorSpec<'n> {
    /// A number, rounded to f32 as Mitsuba stores it.
    Index(f32),
    /// A material name, to be looked up in [`crate::scene::ior`].
    Named(&'n str),
}

impl PropType<'_> for f64 {
    const EXPECTED: &'static str = "a <float>";
    fn from_value(value: &Value) -> std::result::Result<Self, Mismatch> {
        match *value {
            Value::Float(v) => Ok(v),
            Value::Int(v) => Ok(v as f64),
            _ => Err(Mismatch::WrongType),
        }
    }
    fn numbers(&self) -> Vec<f64> {
        vec![*self]
    }
}

impl PropType<'_> for i64 {
    const EXPECTED: &'static str = "an <integer>";
    fn from_value(value: &Value) -> std::result::Result<Self, Mismatch> {
        match *value {
            Value::Int(v) => Ok(v),
            _ => Err(Mismatch::WrongType),
        }
    }
}

/// An integer in 0..=u32::MAX (sizes, counts, seeds).
impl PropType<'_> for u32 {
    const EXPECTED: &'static str = "an <integer>";
    fn from_value(value: &Value) -> std::result::Result<Self, Mismatch> {
        let v = i64::from_value(value)?;
        u32::try_from(v)
            .map_err(|_| Mismatch::OutOfRange(format!("{v} is out of range (0 to {})", u32::MAX)))
    }
}

impl PropType<'_> for bool {
    const EXPECTED: &'static str = "a <boolean>";
    fn from_value(value: &Value) -> std::result::Result<Self, Mismatch> {
        match *value {
            Value::Bool(v) => Ok(v),
            _ => Err(Mismatch::WrongType),
        }
    }
}

impl<'n> PropType<'n> for &'n str {
    const EXPECTED: &'static str = "a <string>";
    fn from_value(value: &'n Value) -> std::result::Result<Self, Mismatch> {
        match value {
            Value::Str(s) => Ok(s.as_str()),
            _ => Err(Mismatch::WrongType),
        }
    }
}

/// A `<point>` or a `<vector>`: Mitsuba does not tell them apart in a property.
impl PropType<'_> for DVec3 {
    const EXPECTED: &'static str = "a <point> or <vector>";
    fn from_value(value: &Value) -> std::result::Result<Self, Mismatch> {
        match *value {
            Value::Vec3(v) => Ok(v),
            _ => Err(Mismatch::WrongType),
        }
    }
    fn numbers(&self) -> Vec<f64> {
        self.to_array().to_vec()
    }
}

impl PropType<'_> for DMat4 {
    const EXPECTED: &'static str = "a <transform>";
    fn from_value(value: &Value) -> std::result::Result<Self, Mismatch> {
        match *value {
            Value::Transform(m) => Ok(m),
            _ => Err(Mismatch::WrongType),
        }
    }
    fn numbers(&self) -> Vec<f64> {
        self.to_cols_array().to_vec()
    }
}

impl PropType<'_> for Rgb {
    const EXPECTED: &'static str = "an <rgb>, a <float> or a <spectrum>";
    fn from_value(value: &Value) -> std::result::Result<Self, Mismatch> {
        colour(value, SpectrumStyle::Unbounded).map(Rgb)
    }
    fn numbers(&self) -> Vec<f64> {
        self.0.to_array().to_vec()
    }
}

impl<'n> PropType<'n> for IorSpec<'n> {
    const EXPECTED: &'static str = "a <float> or a <string> naming a material";
    fn from_value(value: &'n Value) -> std::result::Result<Self, Mismatch> {
        match value {
            Value::Float(v) => fits_f32(&[*v]).map(|()| IorSpec::Index(*v as f32)),
            Value::Int(v) => fits_f32(&[*v as f64]).map(|()| IorSpec::Index(*v as f32)),
            Value::Str(s) => Ok(IorSpec::Named(s.as_str())),
            _ => Err(Mismatch::WrongType),
        }
    }
}

/// A colour value, a spectrum converted in the role `style`.
fn colour(value: &Value, style: SpectrumStyle) -> std::result::Result<DVec3, Mismatch> {
    match value {
        Value::Rgb(v) => Ok(*v),
        Value::Float(v) => Ok(DVec3::splat(*v)),
        Value::Int(v) => Ok(DVec3::splat(*v as f64)),
        Value::Spectrum(s) => s.to_rgb(style).map_err(Mismatch::OutOfRange),
        _ => Err(Mismatch::WrongType),
    }
}

impl<'n> Props<'n> {
    pub(super) fn new(file: &'n str, node: &'n Node) -> Self {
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

    /// Marks the property `name` as read without reading it: a parameter the plugin accepts
    /// and ignores, whatever its value (Mitsuba's `mark_queried`). Returns whether it was given.
    pub(super) fn ignore(&mut self, name: &str) -> bool {
        self.take(name).is_some()
    }

    /// Whether the object has the property, without reading it.
    pub(super) fn has(&self, name: &str) -> bool {
        self.node.props.iter().any(|p| p.name == name)
    }

    /// Whether the property `name` is given as a `<spectrum>`.
    pub(super) fn is_spectrum(&self, name: &str) -> bool {
        self.node
            .props
            .iter()
            .any(|p| p.name == name && p.tag == "spectrum")
    }

    /// The property `name` read as a `T`, with its element (for errors about the value);
    /// `None` if the object does not have it.
    pub(super) fn get<T: PropType<'n>>(&mut self, name: &str) -> Result<Option<(T, &'n Prop)>> {
        let Some(p) = self.take(name) else {
            return Ok(None);
        };
        match T::from_value(&p.value).and_then(|v| fits_f32(&v.numbers()).map(|()| v)) {
            Ok(v) => Ok(Some((v, p))),
            Err(Mismatch::WrongType) => Err(p.err(
                self.file,
                Kind::InvalidValue,
                format!(
                    "\"{}\" must be {}, not a <{}>",
                    p.shown(),
                    T::EXPECTED,
                    p.tag
                ),
            )),
            Err(Mismatch::OutOfRange(why)) => Err(p.err(
                self.file,
                Kind::InvalidValue,
                format!("\"{}\" = {why}", p.shown()),
            )),
        }
    }

    /// The value of the property `name` as a `T`, `default` if the object does not have it.
    pub(super) fn get_or<T: PropType<'n>>(&mut self, name: &str, default: T) -> Result<T> {
        Ok(self.get(name)?.map_or(default, |(v, _)| v))
    }

    /// A non-negative RGB reflectance (a spectrum converted as a reflectance), `default` for
    /// all channels if absent.
    pub(super) fn nonnegative_rgb(&mut self, name: &str, default: f32) -> Result<Vec3> {
        self.nonnegative_colour(name, default, SpectrumStyle::Reflectance)
    }

    /// A non-negative RGB emission (radiance, intensity, irradiance; a spectrum converted as
    /// emission), `default` for all channels if absent.
    pub(super) fn emission_rgb(&mut self, name: &str, default: f32) -> Result<Vec3> {
        self.nonnegative_colour(name, default, SpectrumStyle::Emission)
    }

    fn nonnegative_colour(
        &mut self,
        name: &str,
        default: f32,
        style: SpectrumStyle,
    ) -> Result<Vec3> {
        let Some(p) = self.take(name) else {
            return Ok(Vec3::splat(default));
        };
        match colour(&p.value, style) {
            Err(Mismatch::OutOfRange(why)) => Err(p.err(
                self.file,
                Kind::InvalidValue,
                format!("\"{}\" = {why}", p.shown()),
            )),
            Err(Mismatch::WrongType) => Err(p.err(
                self.file,
                Kind::InvalidValue,
                format!(
                    "\"{}\" must be {}, not a <{}>",
                    p.shown(),
                    Rgb::EXPECTED,
                    p.tag
                ),
            )),
            Ok(v) => {
                if let Err(Mismatch::OutOfRange(why)) = fits_f32(&v.to_array()) {
                    return Err(p.err(
                        self.file,
                        Kind::InvalidValue,
                        format!("\"{}\" = {why}", p.shown()),
                    ));
                }
                if v.min_element() < 0.0 {
                    return Err(p.err(
                        self.file,
                        Kind::InvalidValue,
                        format!("\"{}\" must not be negative", p.shown()),
                    ));
                }
                Ok(v.as_vec3())
            }
        }
    }

    /// An error located at the object itself (for a problem with a defaulted value).
    pub(super) fn node_err(&self, kind: Kind, message: impl Into<String>) -> SceneError {
        self.node.err(self.file, kind, message)
    }

    /// Rejects the first property no one read, naming what the plugin supports.
    pub(super) fn finish(self, supported: &[&str]) -> Result<()> {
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
                    p.shown(),
                    self.node.desc
                ),
            ));
        }
        Ok(())
    }
}
