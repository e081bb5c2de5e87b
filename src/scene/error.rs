//! What can go wrong when loading a scene, and where.
//!
//! A [`SceneError`] names the file, the line and column (1-based) of the offending XML element,
//! the element itself as it appears in the file (`<bsdf type="plastic">`), what was wrong, and
//! — where refray refuses something a Mitsuba 3 file may hold — what refray supports instead.
//! It prints as `file:line:column: <element>: message`, the form editors and terminals link to.
//! Input a message repeats (in the element or the message) is cut to a readable length by
//! [`echo`].

use std::borrow::Cow;
use std::fmt;

/// The most characters of an input value that a message repeats ([`echo`]).
pub const MAX_ECHOED_CHARS: usize = 100;

/// An input value (an attribute, a token, a name) as a message repeats it: whole if it has at
/// most [`MAX_ECHOED_CHARS`] characters, else its start, an ellipsis and its length, so that
/// a 10 MB value gives a readable message, not a 10 MB one. Every message that echoes input
/// goes through this.
#[must_use]
pub fn echo(text: &str) -> Cow<'_, str> {
    match text.char_indices().nth(MAX_ECHOED_CHARS) {
        None => Cow::Borrowed(text),
        Some((cut, _)) => Cow::Owned(format!("{}… ({} bytes in all)", &text[..cut], text.len())),
    }
}

/// A path named by input, as a message repeats it ([`echo`] of its display form).
#[must_use]
pub fn echo_path(path: &std::path::Path) -> String {
    echo(&path.display().to_string()).into_owned()
}

/// The broad class of a [`SceneError`], for callers that react differently to each.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SceneErrorKind {
    /// The file could not be read (missing scene file, missing mesh file, a name that is a
    /// directory or a device, not UTF-8).
    Io,
    /// The text is not well-formed XML.
    Xml,
    /// Valid Mitsuba 3 input that refray deliberately does not render (a plugin type, a spectral
    /// value, a non-box filter, an area emitter, ...).
    Unsupported,
    /// A property or child element the plugin does not have.
    UnknownProperty,
    /// A value that cannot be parsed or is out of range (NaN, negative radius, singular matrix).
    InvalidValue,
    /// A `$name` without a `<default>` or `-D` definition, or a `-D` definition never used.
    UndefinedVariable,
    /// A `<ref id>` to an id that does not exist or names the wrong kind of object.
    UnknownReference,
    /// A required element or property is absent (no sensor, no OBJ filename, ...).
    Missing,
    /// The OBJ file could not be parsed or holds invalid data.
    Mesh,
}

/// A scene file that refray cannot load, with its location and a message saying why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SceneError {
    pub kind: SceneErrorKind,
    /// The scene file (or the name given to [`load_str`](super::xml::load_str)).
    pub file: String,
    /// 1-based line of the element at fault; 0 when the error concerns the file as a whole.
    pub line: u32,
    /// 1-based column of the element at fault; 0 when `line` is 0.
    pub column: u32,
    /// The element as written, e.g. `<bsdf type="plastic">`; empty for file-level errors.
    pub element: String,
    /// What was wrong and, for refused input, what refray supports.
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.column)?;
        }
        if !self.element.is_empty() {
            write!(f, ": {}", self.element)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for SceneError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn echo_keeps_short_text_and_cuts_long_text_at_a_character() {
        assert_eq!(echo("radius"), "radius");
        let exact = "é".repeat(MAX_ECHOED_CHARS);
        assert_eq!(echo(&exact), exact);
        let long = "é".repeat(MAX_ECHOED_CHARS + 1);
        let shown = echo(&long);
        assert!(shown.starts_with(&exact), "{shown}");
        assert!(
            shown.ends_with(&format!("… ({} bytes in all)", long.len())),
            "{shown}"
        );
    }
}
