//! The XML syntax of a scene file, before any plugin semantics: the element tree with `$name`
//! substitution applied, typed properties (`integer float boolean string rgb spectrum point vector`,
//! transforms composed in document order) and `id`/`<ref>` bookkeeping. Every item keeps its
//! file location and its text as written, for error messages; what the properties mean is the
//! plugin families' (see [`super`]).
//!
//! Mitsuba 3.9.1 conventions followed (from its `src/core/parser.cpp`):
//! - **Parameters**: `$name` is replaced in every attribute value, longest names first: each
//!   `$` starts the longest defined name that follows it, and the value put in its place is not
//!   substituted again; a `\$` stays a literal `$`. Definitions given to the loader (the command
//!   line's `-D`) take precedence over `<default>`, which only defines a name not yet defined,
//!   in document order. An undefined `$name` is an error. The parameters are a table by name
//!   ([`Params`]), so that a `$` costs a few lookups however many parameters there are.
//! - **Properties** are unique per object (a property name or a child's `name`); `id`s are
//!   unique in the file.
//! - **Values**: numbers are finite f64; lists of numbers are separated by commas and/or
//!   whitespace ([`FloatList`]). `<point>`/`<vector>` take `x, y, z` or `value="x, y, z"` (one
//!   value is replicated); `<rgb>` takes one or three values; `<spectrum value>` one number or
//!   `wavelength:value` pairs ([`Spectrum::parse`]), `<spectrum filename>` a `.spd` file read
//!   when the element is parsed ([`Spectrum::parse_spd`]); either is kept as given until its
//!   reader converts it. `blackbody` spectra are refused (Mitsuba's RGB variants cannot
//!   evaluate them).
//! - **Transforms**: `translate scale rotate lookat matrix` (3×3 or affine 4×4), each applied
//!   after the previous; components left out of `translate`/`scale`/`rotate` take the values in
//!   [`defaults`]. A non-finite or singular result is an error.
//! - **Files**: `<include filename [name]>` reads another file in place (its `<scene>` root's
//!   children, or its one root object); `<path value>` adds a search directory
//!   ([`super::resolver`] has the order; at most [`limits::MAX_SEARCH_DIRS`]). Includes are refused in a cycle or deeper than
//!   Mitsuba's limit ([`MAX_INCLUDE_DEPTH`]), past [`limits::MAX_INCLUDES`] in one load (each
//!   time a file is included), and when they would take the scene text read past
//!   [`limits::MAX_SCENE_TEXT_BYTES`] (refused by the file's length before it is read); errors
//!   inside an included file name that file. What a load read is tallied
//!   ([`crate::scene::LoadTally`]).
//! - **Versions**: the root's `version` is read as Mitsuba's `util::Version` reads it
//!   ([`parse_version`]); each object of a file older than 2.0.0 is upgraded when it is complete
//!   ([`super::upgrade`]), an included file by its own version.
//! - Media, `<alias>` and the like are refused where they appear; so are the Mitsuba 0.x
//!   elements Mitsuba 3.9.1 refuses in every file (`<lookAt>`, `<srgb>`, `<blackbody>`).

use std::cell::Cell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::{DMat4, DVec3};

use super::Result;
use super::defaults;
use super::resolver::{FileResolver, NoFile, file_name};
use super::tf;
use crate::limits;
use crate::scene::LoadTally;
use crate::scene::error::SceneErrorKind as Kind;
use crate::scene::error::{SceneError, echo, echo_path};
use crate::scene::spectrum::Spectrum;

/// The deepest nesting of XML elements the loader reads.
const MAX_NESTING: usize = 64;

/// Mitsuba's `max_include_depth` (`parser.h`): a file included at this depth (the scene file
/// is at depth 0) is refused.
pub(super) const MAX_INCLUDE_DEPTH: usize = 15;

/// How far a rotation axis's length may be from 1 before refray notes that it is not a unit
/// vector (the rotation is computed from the axis as given either way).
const UNIT_AXIS_TOLERANCE: f64 = 1e-6;

#[derive(Clone, Copy, Debug)]
pub(super) struct Loc {
    pub(super) line: u32,
    pub(super) column: u32,
    /// The included file the element is in; `None` for the scene file itself.
    pub(super) file: Option<&'static str>,
}

/// Why an attribute value could not be substituted.
pub(super) enum Unsubstituted {
    /// A `$name` with no definition.
    Undefined(String),
    /// The value would grow past [`limits::MAX_SUBSTITUTED_BYTES`], or all values together
    /// past [`limits::MAX_SUBSTITUTION_GROWTH`].
    TooLong,
}

/// A parameter for `$name` substitution.
#[derive(Debug)]
pub(super) struct Param {
    /// Without the `$`.
    pub(super) name: String,
    pub(super) value: String,
    pub(super) used: bool,
}

/// The parameters `$name` substitution replaces (`-D` definitions and `<default>`s), by name.
/// A `$` tries the names that fit after it, longest first, among the lengths some name has
/// (names are at most [`limits::MAX_PARAMETER_NAME_BYTES`] long and hold no `$`), so that
/// substituting costs a few lookups per `$` however many parameters there are.
#[derive(Debug, Default)]
pub(super) struct Params {
    /// In the order they were defined.
    list: Vec<Param>,
    by_name: HashMap<String, usize>,
    /// `has_length[n]`: some name is `n` bytes long.
    has_length: Vec<bool>,
}

impl Params {
    /// Why `name` cannot be a parameter's name, if it cannot.
    pub(super) fn invalid_name(name: &str) -> Option<String> {
        if name.is_empty() {
            Some("a parameter name must not be empty".into())
        } else if name.contains('$') {
            Some(format!("parameter name \"{name}\" holds a '$'"))
        } else if name.len() > limits::MAX_PARAMETER_NAME_BYTES {
            Some(format!(
                "a parameter name of {} bytes; refray takes names of at most {} bytes",
                name.len(),
                limits::MAX_PARAMETER_NAME_BYTES
            ))
        } else {
            None
        }
    }

    /// Defines `name` (a valid name) as `value`, replacing an earlier definition.
    pub(super) fn set(&mut self, name: &str, value: &str, used: bool) {
        let param = Param {
            name: name.to_owned(),
            value: value.to_owned(),
            used,
        };
        if let Some(&i) = self.by_name.get(name) {
            self.list[i] = param;
            return;
        }
        if self.has_length.len() <= name.len() {
            self.has_length.resize(name.len() + 1, false);
        }
        self.has_length[name.len()] = true;
        self.by_name.insert(param.name.clone(), self.list.len());
        self.list.push(param);
    }

    pub(super) fn contains(&self, name: &str) -> bool {
        self.by_name.contains_key(name)
    }

    /// The first parameter, in the order of definition, that no substitution used.
    pub(super) fn unused(&self) -> Option<&Param> {
        self.list.iter().find(|p| !p.used)
    }

    /// The index of the longest parameter whose name `after` (the text after a `$`) starts
    /// with; `lookups` counts the names tried.
    fn longest_at(&self, after: &str, lookups: &mut u64) -> Option<usize> {
        let run = after.find('$').unwrap_or(after.len());
        let longest = run.min(self.has_length.len().saturating_sub(1));
        (1..=longest).rev().find_map(|n| {
            if !self.has_length[n] || !after.is_char_boundary(n) {
                return None;
            }
            *lookups += 1;
            self.by_name.get(&after[..n]).copied()
        })
    }
}

#[derive(Debug)]
pub(super) enum Value {
    Int(i64),
    Float(f64),
    Bool(bool),
    Str(String),
    Rgb(DVec3),
    /// A `<spectrum value>`, converted to RGB by the property's reader, which knows its role.
    Spectrum(Spectrum),
    Vec3(DVec3),
    Transform(DMat4),
}

/// A property element (`<float name=... value=...>`, `<transform name=...>`, ...).
#[derive(Debug)]
pub(super) struct Prop {
    /// The name the plugin reads it by (upgraded, in a file older than version 2.0.0).
    pub(super) name: String,
    /// The name as written in the file, when the upgrade of an old file changed it
    /// ([`super::upgrade`]); for `to_uv` made from `uoffset` and the like, the names it was made of.
    pub(super) written: Option<String>,
    /// The element name: float, integer, rgb, point, ...
    pub(super) tag: String,
    pub(super) value: Value,
    pub(super) loc: Loc,
    /// The element as written (after substitution), for messages.
    pub(super) desc: String,
}

/// An object element (`<bsdf>`, `<shape>`, ...) or the `<scene>`.
#[derive(Debug)]
pub(super) struct Node {
    pub(super) tag: String,
    /// The `type` attribute; empty for the scene.
    pub(super) plugin: String,
    pub(super) id: Option<String>,
    pub(super) name: Option<String>,
    pub(super) loc: Loc,
    pub(super) desc: String,
    pub(super) props: Vec<Prop>,
    pub(super) children: Vec<Child>,
}

#[derive(Debug)]
pub(super) struct RefNode {
    pub(super) id: String,
    pub(super) name: Option<String>,
    pub(super) loc: Loc,
    pub(super) desc: String,
}

#[derive(Debug)]
pub(super) enum Child {
    Object(Node),
    Ref(RefNode),
}

pub(super) fn error(
    file: &str,
    kind: Kind,
    loc: Loc,
    element: &str,
    message: impl Into<String>,
) -> SceneError {
    SceneError {
        kind,
        file: loc.file.unwrap_or(file).to_string(),
        line: loc.line,
        column: loc.column,
        element: element.to_string(),
        message: message.into(),
    }
}

impl Node {
    pub(super) fn err(&self, file: &str, kind: Kind, message: impl Into<String>) -> SceneError {
        error(file, kind, self.loc, &self.desc, message)
    }
}

impl Prop {
    /// The name for a message: `intIOR (int_ior)` when the upgrade of an old file renamed it,
    /// else the name.
    pub(super) fn shown(&self) -> String {
        super::upgrade::shown(&self.name, self.written.as_deref())
    }

    pub(super) fn err(&self, file: &str, kind: Kind, message: impl Into<String>) -> SceneError {
        error(file, kind, self.loc, &self.desc, message)
    }
}

impl RefNode {
    pub(super) fn err(&self, file: &str, kind: Kind, message: impl Into<String>) -> SceneError {
        error(file, kind, self.loc, &self.desc, message)
    }
}

impl Child {
    /// Where the child element is and how it is written, for errors.
    pub(super) fn loc_desc(&self) -> (Loc, &str) {
        match self {
            Child::Object(n) => (n.loc, &n.desc),
            Child::Ref(r) => (r.loc, &r.desc),
        }
    }

    /// An error at this child element, in `file` unless the child came from an included one.
    pub(super) fn err(&self, file: &str, kind: Kind, message: impl Into<String>) -> SceneError {
        let (loc, desc) = self.loc_desc();
        error(file, kind, loc, desc, message)
    }
}

/// An element as a message shows it, each name and value cut by [`echo`].
fn describe(tag: &str, attrs: &[(String, String)]) -> String {
    let mut s = format!("<{}", echo(tag));
    for (k, v) in attrs {
        s.push_str(&format!(" {}=\"{}\"", echo(k), echo(v)));
    }
    s.push('>');
    s
}

/// A number for a message, as a person writes it: `0.25`, `32`, but `1e-50` and `1e300` rather
/// than their fifty zeros.
pub(super) fn number(v: f64) -> String {
    if v == 0.0 || (1e-4..1e16).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Parses a finite float, or says what is wrong with the text.
pub(super) fn parse_float(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!(
            "\"{}\" is not a finite number; refray needs finite values",
            echo(s)
        )),
        Err(_) => Err(format!(
            "could not parse \"{}\" as a floating-point number",
            echo(s)
        )),
    }
}

/// A list of numbers as Mitsuba writes them (`"1, 2 3"`), split at commas and whitespace as its
/// `tokenize` does. Every list-valued attribute (`rgb`, `point`/`vector` `value`, `lookat`,
/// `matrix`, `translate`/`scale`/`rotate` `value`) is read through it. The count is known before
/// the numbers are parsed, so a reader can refuse a wrong count before a malformed number.
pub(super) struct FloatList<'s> {
    tokens: Vec<&'s str>,
}

impl<'s> FloatList<'s> {
    pub(super) fn new(text: &'s str) -> Self {
        Self {
            tokens: text
                .split(|c: char| c == ',' || c.is_whitespace())
                .filter(|t| !t.is_empty())
                .collect(),
        }
    }

    /// How many numbers the text holds.
    pub(super) fn len(&self) -> usize {
        self.tokens.len()
    }

    /// The numbers, each finite, or what is wrong with the first one that is not.
    pub(super) fn parse(&self) -> std::result::Result<Vec<f64>, String> {
        self.tokens.iter().map(|t| parse_float(t)).collect()
    }
}

/// Line and column of byte offsets in a text, as roxmltree's `text_pos_at` counts them (1-based;
/// lines end at `\n`; a column counts characters), in O(log lines) instead of a scan from the
/// start of the text for every element, which made loading quadratic in the file's length.
pub(super) struct LineIndex<'t> {
    text: &'t str,
    /// Byte offset of the first character of each line.
    starts: Vec<usize>,
    /// The last offset asked for and its column: elements are asked for in document order, so
    /// the next column on the same line is counted from there (a file on one line stays linear).
    last: Cell<(usize, u32)>,
    /// The work of the lookups so far: one per lookup plus the bytes scanned to count its
    /// column ([`LoadTally::location_steps`]).
    steps: Cell<u64>,
}

impl<'t> LineIndex<'t> {
    pub(super) fn new(text: &'t str) -> Self {
        let starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        Self {
            text,
            starts,
            last: Cell::new((0, 1)),
            steps: Cell::new(0),
        }
    }

    /// [`LineIndex::steps`] so far.
    pub(super) fn steps(&self) -> u64 {
        self.steps.get()
    }

    /// The line and column of byte offset `at` (a character boundary).
    pub(super) fn loc(&self, at: usize) -> Loc {
        let at = at.min(self.text.len());
        let line = self.starts.partition_point(|&s| s <= at);
        let start = self.starts[line - 1];
        let (last_at, last_column) = self.last.get();
        let (from, column) = if (start..=at).contains(&last_at) {
            (last_at, last_column)
        } else {
            (start, 1)
        };
        let column = column + self.text[from..at].chars().count() as u32;
        self.last.set((at, column));
        self.steps.set(self.steps.get() + 1 + (at - from) as u64);
        Loc {
            line: line as u32,
            column,
            file: None,
        }
    }
}

pub(super) struct Builder<'a, 'input> {
    /// The file being read, for errors.
    pub(super) file: &'a str,
    /// `None` for the scene file, the interned name for an included file (see [`Loc::file`]).
    pub(super) origin: Option<&'static str>,
    pub(super) doc: &'a roxmltree::Document<'input>,
    /// The directory of the file being read.
    pub(super) dir: PathBuf,
    /// The search directories while this file is read; `<path>` prepends to them. The scene
    /// file's final list resolves the plugins' files.
    pub(super) resolver: FileResolver,
    /// The files being read, outermost first (the scene file, then each `<include>`d file):
    /// refuses include cycles and bounds the depth.
    pub(super) chain: Vec<PathBuf>,
    /// How deep in objects of this file the element being read is (0: a child of its root).
    pub(super) nesting: usize,
    /// The parameters defined so far ([`Builder::substitute`]).
    pub(super) params: Params,
    pub(super) notes: Vec<String>,
    pub(super) ids: HashMap<String, Loc>,
    /// Where each line starts, for element locations.
    pub(super) lines: LineIndex<'a>,
    /// Bytes `$name` substitution has added to the file's attribute values so far.
    pub(super) substituted_growth: usize,
    /// What the load has read and done so far, over all files.
    pub(super) tally: LoadTally,
    /// The property and child names of each object being read, innermost last, with where
    /// each was given: a name may occur once per object.
    pub(super) names: Vec<HashMap<String, Loc>>,
    /// The file's version is older than 2.0.0: each object read from it is upgraded as
    /// Mitsuba upgrades it ([`super::upgrade`]). Set by the root's version.
    pub(super) upgrade: bool,
}

impl Builder<'_, '_> {
    pub(super) fn loc(&self, node: roxmltree::Node) -> Loc {
        Loc {
            file: self.origin,
            ..self.lines.loc(node.range().start)
        }
    }

    pub(super) fn err(
        &self,
        node: roxmltree::Node,
        attrs: &[(String, String)],
        kind: Kind,
        msg: impl Into<String>,
    ) -> SceneError {
        error(
            self.file,
            kind,
            self.loc(node),
            &describe(node.tag_name().name(), attrs),
            msg,
        )
    }

    /// Replaces `$name`s in `value` as Mitsuba does: each `$` not escaped as `\$` starts the
    /// longest parameter name that follows it, which is replaced by its value (and that value
    /// is not substituted again); `\$` gives `$`.
    pub(super) fn substitute(&mut self, value: &str) -> std::result::Result<String, Unsubstituted> {
        if !value.contains('$') {
            return Ok(value.to_string());
        }
        let bytes = value.as_bytes();
        let mut out = String::with_capacity(value.len());
        // `value[copied..at]` is still to be copied to `out`.
        let mut copied = 0;
        let mut from = 0;
        while let Some(off) = value[from..].find('$') {
            let at = from + off;
            if at > 0 && bytes[at - 1] == b'\\' {
                out.push_str(&value[copied..at - 1]);
                copied = at;
                from = at + 1;
                continue;
            }
            let after = &value[at + 1..];
            let Some(i) = self.params.longest_at(after, &mut self.tally.name_lookups) else {
                let name: String = after
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                return Err(Unsubstituted::Undefined(name));
            };
            let p = &mut self.params.list[i];
            let end = at + 1 + p.name.len();
            self.substituted_growth += p.value.len().saturating_sub(p.name.len() + 1);
            if out.len() + (at - copied) + p.value.len() + (value.len() - end)
                > limits::MAX_SUBSTITUTED_BYTES
                || self.substituted_growth > limits::MAX_SUBSTITUTION_GROWTH
            {
                return Err(Unsubstituted::TooLong);
            }
            out.push_str(&value[copied..at]);
            out.push_str(&p.value);
            p.used = true;
            copied = end;
            from = end;
        }
        out.push_str(&value[copied..]);
        Ok(out)
    }

    /// The element's attributes after substitution.
    pub(super) fn attrs(&mut self, node: roxmltree::Node) -> Result<Vec<(String, String)>> {
        let raw: Vec<(String, String)> = node
            .attributes()
            .map(|a| (a.name().to_string(), a.value().to_string()))
            .collect();
        let mut out = Vec::with_capacity(raw.len());
        for (k, v) in &raw {
            match self.substitute(v) {
                Ok(s) => out.push((k.clone(), s)),
                Err(Unsubstituted::TooLong) => {
                    return Err(self.err(
                        node,
                        &raw,
                        Kind::InvalidValue,
                        format!(
                            "attribute \"{}\": substituting its $parameters makes it longer \
                             than {} bytes, or all substituted values together longer than {} \
                             (parameters defined by repeating earlier ones grow exponentially); \
                             refray allows at most that",
                            echo(k),
                            limits::MAX_SUBSTITUTED_BYTES,
                            limits::MAX_SUBSTITUTION_GROWTH
                        ),
                    ));
                }
                Err(Unsubstituted::Undefined(name)) => {
                    let name = echo(&name);
                    return Err(self.err(
                        node,
                        &raw,
                        Kind::UndefinedVariable,
                        format!(
                            "undefined parameter ${name}: define it with <default name=\"{name}\" value=\"...\"/> \
                             before this element, or on the command line with -D {name}=..."
                        ),
                    ));
                }
            }
        }
        Ok(out)
    }

    /// Mitsuba's `check_attributes`: no attribute outside `allowed`, all of `required` present.
    pub(super) fn check_attrs(
        &self,
        node: roxmltree::Node,
        attrs: &[(String, String)],
        allowed: &[&str],
        required: &[&str],
    ) -> Result<()> {
        let tag = node.tag_name().name();
        for (k, _) in attrs {
            if !allowed.contains(&k.as_str()) && !required.contains(&k.as_str()) {
                return Err(self.err(
                    node,
                    attrs,
                    Kind::UnknownProperty,
                    format!(
                        "unexpected attribute \"{}\" in <{}>; it takes {}",
                        echo(k),
                        echo(tag),
                        join_names(required, allowed)
                    ),
                ));
            }
        }
        for r in required {
            if !attrs.iter().any(|(k, _)| k == r) {
                return Err(self.err(
                    node,
                    attrs,
                    Kind::Missing,
                    format!("<{}> needs a \"{r}\" attribute", echo(tag)),
                ));
            }
        }
        Ok(())
    }

    pub(super) fn no_element_children(
        &self,
        node: roxmltree::Node,
        attrs: &[(String, String)],
    ) -> Result<()> {
        if let Some(c) = node.children().find(|c| c.is_element()) {
            return Err(self.err(
                node,
                attrs,
                Kind::UnknownProperty,
                format!(
                    "<{}> cannot occur inside a property element",
                    c.tag_name().name()
                ),
            ));
        }
        Ok(())
    }

    pub(super) fn root(&mut self) -> Result<Node> {
        let xml = self.doc.root_element();
        let attrs = self.attrs(xml)?;
        let tag = xml.tag_name().name();
        if tag != "scene" {
            return Err(self.err(
                xml,
                &attrs,
                Kind::Unsupported,
                "the root element must be <scene version=\"3.x.y\">",
            ));
        }
        self.check_attrs(xml, &attrs, &["type", "id", "name"], &["version"])?;
        self.check_version(xml, &attrs)?;
        let mut node = Node {
            tag: "scene".into(),
            plugin: String::new(),
            id: None,
            name: None,
            loc: self.loc(xml),
            desc: describe(tag, &attrs),
            props: Vec::new(),
            children: Vec::new(),
        };
        self.names.push(HashMap::new());
        for c in xml.children().filter(|c| c.is_element()) {
            self.element(c, &mut node)?;
        }
        self.names.pop();
        if self.upgrade {
            super::upgrade::upgrade_object(&mut node, self.file)?;
        }
        Ok(node)
    }

    /// The root's `version`, read as Mitsuba 3.9.1 reads it ([`parse_version`]): a file older
    /// than 2.0.0 is upgraded ([`Builder::upgrade`]), any other is read as it is.
    fn check_version(&mut self, xml: roxmltree::Node, attrs: &[(String, String)]) -> Result<()> {
        let Some(version) = attrs.iter().find(|(k, _)| k == "version").map(|(_, v)| v) else {
            return Err(self.err(
                xml,
                attrs,
                Kind::Missing,
                format!(
                    "the root element <{}> needs a \"version\" attribute (e.g. version=\"3.0.0\")",
                    echo(xml.tag_name().name())
                ),
            ));
        };
        let v = parse_version(version).map_err(|why| {
            self.err(
                xml,
                attrs,
                Kind::InvalidValue,
                format!(
                    "invalid version number \"{}\": {why}; Mitsuba 3.9.1 reads a version as three \
                     numbers separated by periods, e.g. version=\"3.0.0\" (or \"0.6.0\" for a \
                     Mitsuba 0.6 file, which is upgraded)",
                    echo(version)
                ),
            )
        })?;
        let loc = self.loc(xml);
        let at = format!(
            "{}:{}:{}",
            loc.file.unwrap_or(self.file),
            loc.line,
            loc.column
        );
        let [major, minor, patch] = v.numbers;
        if !v.plain {
            self.notes.push(format!(
                "{at}: version \"{}\" is read as {major}.{minor}.{patch}, as Mitsuba 3.9.1 reads \
                 it (each part up to its first character that is not a digit)",
                echo(version)
            ));
        }
        self.upgrade = v.numbers < [2, 0, 0];
        if self.upgrade {
            self.notes.push(format!(
                "{at}: a version {major}.{minor}.{patch} file (older than 2.0.0): its property \
                 names are upgraded as Mitsuba 3.9.1 upgrades them (camelCase to snake_case, a \
                 diffuse BSDF's diffuse_reflectance to reflectance, uoffset/voffset/uscale/vscale \
                 to to_uv)"
            ));
        } else if major > 3 {
            self.notes.push(format!(
                "{at}: version {major}.{minor}.{patch} is newer than Mitsuba 3.9.1; the file is \
                 read as a 3.x file, as Mitsuba 3.9.1 reads it"
            ));
        }
        Ok(())
    }

    /// `<path value>`: a directory put first in the search list (Mitsuba's `Resource` tag).
    fn path(&mut self, xml: roxmltree::Node, attrs: &[(String, String)]) -> Result<()> {
        self.check_attrs(xml, attrs, &[], &["value"])?;
        self.no_element_children(xml, attrs)?;
        if self.nesting > 0 {
            return Err(self.err(
                xml,
                attrs,
                Kind::InvalidValue,
                "<path> can only be a child of the root element",
            ));
        }
        let value = attrs
            .iter()
            .find(|(k, _)| k == "value")
            .map_or("", |(_, v)| v);
        let given = Path::new(value);
        // Mitsuba: a relative directory is tried beside the file, then through the resolver.
        let dir = if given.is_absolute() {
            given.to_path_buf()
        } else {
            let beside = self.dir.join(given);
            if beside.exists() {
                beside
            } else {
                self.resolver.find_dir(given)
            }
        };
        if !dir.is_dir() {
            return Err(self.err(
                xml,
                attrs,
                Kind::Io,
                format!(
                    "<path>: directory \"{}\" not found (a relative path is tried beside {} \
                     and then in {})",
                    echo(value),
                    self.file,
                    self.resolver.describe()
                ),
            ));
        }
        if !self.resolver.lists(&dir) && self.resolver.len() >= limits::MAX_SEARCH_DIRS {
            return Err(self.err(
                xml,
                attrs,
                Kind::InvalidValue,
                format!(
                    "<path>: the search list already holds {} directories; refray searches at \
                     most {} (each relative file name is looked for in every one)",
                    self.resolver.len(),
                    limits::MAX_SEARCH_DIRS
                ),
            ));
        }
        self.resolver.prepend(dir);
        Ok(())
    }

    /// `<include filename [name]>`: the file's objects become children of `parent` — all the
    /// children of a `<scene>` root, or the root object itself (named `name`).
    fn include(
        &mut self,
        xml: roxmltree::Node,
        attrs: &[(String, String)],
        parent: &mut Node,
    ) -> Result<()> {
        self.check_attrs(xml, attrs, &["name"], &["filename"])?;
        self.no_element_children(xml, attrs)?;
        let get = |k: &str| attrs.iter().find(|(a, _)| a == k).map(|(_, v)| v.clone());
        let filename = get("filename").unwrap_or_default();
        let name = get("name");
        let mut resolver = self.resolver.clone();
        resolver.prepend(self.dir.clone());
        let path = match resolver.find_file(Path::new(&filename)) {
            Ok(path) => path,
            Err(NoFile::Missing(_)) => {
                return Err(self.err(
                    xml,
                    attrs,
                    Kind::Io,
                    format!(
                        "included file \"{}\" not found (searched {})",
                        echo(&filename),
                        resolver.describe()
                    ),
                ));
            }
            Err(e) => {
                return Err(self.err(xml, attrs, Kind::Io, format!("the included file {e}")));
            }
        };
        let canonical = path.canonicalize().unwrap_or_else(|_| path.clone());
        let chain_text = |chain: &[PathBuf], last: &Path| {
            let mut names: Vec<String> = chain.iter().map(|p| p.display().to_string()).collect();
            names.push(last.display().to_string());
            names.join(" → ")
        };
        if self.chain.contains(&canonical) {
            return Err(self.err(
                xml,
                attrs,
                Kind::InvalidValue,
                format!("include cycle: {}", chain_text(&self.chain, &canonical)),
            ));
        }
        if self.chain.len() >= MAX_INCLUDE_DEPTH {
            return Err(self.err(
                xml,
                attrs,
                Kind::InvalidValue,
                format!(
                    "includes are nested deeper than Mitsuba allows ({} files below the scene \
                     file; its max_include_depth is {MAX_INCLUDE_DEPTH}): {}",
                    MAX_INCLUDE_DEPTH - 1,
                    chain_text(&self.chain, &canonical)
                ),
            ));
        }
        if self.tally.includes >= limits::MAX_INCLUDES {
            return Err(self.err(
                xml,
                attrs,
                Kind::InvalidValue,
                format!(
                    "this would be include number {} of the load; refray follows at most {} \
                     includes in all (each time a file is included, so includes that fan out \
                     multiply)",
                    self.tally.includes + 1,
                    limits::MAX_INCLUDES
                ),
            ));
        }
        let included_name = path.display().to_string();
        let too_much_text = |this: &Self, len: u64| {
            this.err(
                xml,
                attrs,
                Kind::InvalidValue,
                format!(
                    "included file {included_name} is {len} bytes, which would bring the scene \
                     text read to {} bytes, more than the limit of {} bytes for the scene file \
                     and every file it includes, each time",
                    this.tally.bytes + len,
                    limits::MAX_SCENE_TEXT_BYTES
                ),
            )
        };
        // A regular file is refused by its length before it is read.
        let len = std::fs::metadata(&path).map_or(0, |m| m.len());
        if self.tally.bytes.saturating_add(len) > limits::MAX_SCENE_TEXT_BYTES {
            return Err(too_much_text(self, len));
        }
        let text = read_scene_text(&path, &included_name)?;
        if self.tally.bytes + text.len() as u64 > limits::MAX_SCENE_TEXT_BYTES {
            return Err(too_much_text(self, text.len() as u64));
        }
        let doc = parse_document(&text, &included_name)?;
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let mut chain = self.chain.clone();
        chain.push(canonical);
        let mut sub = Builder {
            file: &included_name,
            origin: Some(file_name(&included_name)),
            doc: &doc,
            resolver: {
                // Mitsuba: an included file's relative names start at its own directory, and a
                // `<path>` inside it lasts while it is read.
                let mut r = self.resolver.clone();
                r.prepend(dir.clone());
                r
            },
            dir,
            chain,
            nesting: 0,
            params: std::mem::take(&mut self.params),
            notes: std::mem::take(&mut self.notes),
            ids: std::mem::take(&mut self.ids),
            lines: LineIndex::new(&text),
            substituted_growth: self.substituted_growth,
            tally: LoadTally {
                bytes: self.tally.bytes + text.len() as u64,
                includes: self.tally.includes + 1,
                files_read: self.tally.files_read + 1,
                ..self.tally
            },
            names: std::mem::take(&mut self.names),
            upgrade: false,
        };
        let result = sub.included_root(parent, name.as_deref());
        self.substituted_growth = sub.substituted_growth;
        self.tally = LoadTally {
            location_steps: sub.tally.location_steps + sub.lines.steps(),
            ..sub.tally
        };
        self.names = std::mem::take(&mut sub.names);
        self.params = std::mem::take(&mut sub.params);
        self.notes = std::mem::take(&mut sub.notes);
        self.ids = std::mem::take(&mut sub.ids);
        result.map_err(|mut e| {
            let at = self.loc(xml);
            e.message.push_str(&format!(
                " (in a file included at {}:{})",
                self.file, at.line
            ));
            e
        })
    }

    /// The root element of an included file, added to `parent`.
    fn included_root(&mut self, parent: &mut Node, name: Option<&str>) -> Result<()> {
        let xml = self.doc.root_element();
        let attrs = self.attrs(xml)?;
        self.check_version(xml, &attrs)?;
        if xml.tag_name().name() == "scene" {
            self.check_attrs(xml, &attrs, &["type", "id", "name"], &["version"])?;
            for c in xml.children().filter(|c| c.is_element()) {
                self.element(c, parent)?;
            }
            return Ok(());
        }
        if let Some(name) = name {
            self.check_unique(xml, &attrs, parent, name)?;
        }
        let before = parent.children.len();
        self.element(xml, parent)?;
        if let (Some(name), Some(Child::Object(n))) = (name, parent.children.get_mut(before)) {
            // The include's name replaces the object's own.
            if let (Some(own), Some(names)) = (&n.name, self.names.last_mut())
                && own != name
            {
                names.remove(own);
            }
            n.name = Some(name.to_string());
        }
        Ok(())
    }

    /// Adds one child element of `parent` (an object, a property, a reference or a default).
    pub(super) fn element(&mut self, xml: roxmltree::Node, parent: &mut Node) -> Result<()> {
        let attrs = self.attrs(xml)?;
        let tag = xml.tag_name().name();
        let get = |k: &str| attrs.iter().find(|(a, _)| a == k).map(|(_, v)| v.clone());
        match tag {
            "integrator" | "sensor" | "film" | "sampler" | "rfilter" | "shape" | "bsdf"
            | "emitter" | "texture" => {
                // The root object of an included file carries its `version`.
                let allowed: &[&str] = if xml.parent_element().is_none() {
                    &["id", "name", "version"]
                } else {
                    &["id", "name"]
                };
                self.check_attrs(xml, &attrs, allowed, &["type"])?;
                // Objects nest a few levels deep (scene, shape, twosided, bsdf); the limit keeps
                // the recursive readers' stack bounded on hostile input.
                if xml.ancestors().count() > MAX_NESTING {
                    return Err(self.err(
                        xml,
                        &attrs,
                        Kind::InvalidValue,
                        format!("objects are nested more than {MAX_NESTING} levels deep"),
                    ));
                }
                let node = Node {
                    tag: tag.to_string(),
                    plugin: get("type").unwrap_or_default(),
                    id: get("id"),
                    name: get("name"),
                    loc: self.loc(xml),
                    desc: describe(tag, &attrs),
                    props: Vec::new(),
                    children: Vec::new(),
                };
                if let Some(id) = &node.id {
                    self.tally.name_lookups += 1;
                    if let Some(prev) = self.ids.get(id) {
                        return Err(self.err(
                            xml,
                            &attrs,
                            Kind::InvalidValue,
                            format!(
                                "duplicate id \"{}\" (first used at line {})",
                                echo(id),
                                prev.line
                            ),
                        ));
                    }
                    self.ids.insert(id.clone(), node.loc);
                }
                if let Some(name) = &node.name {
                    self.check_unique(xml, &attrs, parent, name)?;
                }
                let mut node = node;
                self.nesting += 1;
                self.names.push(HashMap::new());
                for c in xml.children().filter(|c| c.is_element()) {
                    self.element(c, &mut node)?;
                }
                self.names.pop();
                self.nesting -= 1;
                if self.upgrade {
                    super::upgrade::upgrade_object(&mut node, self.file)?;
                }
                parent.children.push(Child::Object(node));
            }
            "scene" => {
                return Err(self.err(
                    xml,
                    &attrs,
                    Kind::Unsupported,
                    "<scene> can only be the root element",
                ));
            }
            "spectrum" if get("type").as_deref() == Some("blackbody") => {
                return Err(self.err(
                    xml,
                    &attrs,
                    Kind::Unsupported,
                    "blackbody spectra have no RGB value: Mitsuba's RGB variants load them but \
                     fail when rendering (\"Not implemented for non-spectral modes\"); give \
                     the emission as <rgb>, <float> or <spectrum value=\"wavelength:value, ...\">",
                ));
            }
            "spectrum" if get("type").is_some() => {
                return Err(self.err(
                    xml,
                    &attrs,
                    Kind::Unsupported,
                    "refray reads spectra as <spectrum name=\"...\" value=\"...\"> or \
                     filename=\"....spd\" (no spectrum plugins)",
                ));
            }
            "blackbody" => {
                return Err(self.err(
                    xml,
                    &attrs,
                    Kind::Unsupported,
                    "<blackbody> is Mitsuba 0.6 syntax, and Mitsuba 3's blackbody spectrum has no \
                     RGB value (its RGB variants fail when rendering it); give the emission as \
                     <rgb>, <float> or <spectrum value=\"wavelength:value, ...\">",
                ));
            }
            "srgb" => {
                return Err(self.err(
                    xml,
                    &attrs,
                    Kind::Unsupported,
                    "<srgb> is Mitsuba 0.x syntax, which Mitsuba 3.9.1 refuses in files of every \
                     version (its upgrade of old files renames properties, not elements); write \
                     <rgb> with linear values (Mitsuba 0.x's <srgb> took gamma-encoded ones)",
                ));
            }
            "medium" | "phase" | "volume" => {
                return Err(self.err(
                    xml,
                    &attrs,
                    Kind::Unsupported,
                    format!(
                        "participating media (<{tag}>) are not supported: {}",
                        super::refusals::Reason::Medium.text()
                    ),
                ));
            }
            "include" => self.include(xml, &attrs, parent)?,
            "path" => self.path(xml, &attrs)?,
            "alias" => {
                return Err(self.err(
                    xml,
                    &attrs,
                    Kind::Unsupported,
                    "<alias> is not supported; give the object the id it is referenced by",
                ));
            }
            "translate" | "rotate" | "scale" | "lookat" | "matrix" => {
                return Err(self.err(
                    xml,
                    &attrs,
                    Kind::InvalidValue,
                    format!("<{tag}> can only appear inside a <transform>"),
                ));
            }
            "default" => {
                self.check_attrs(xml, &attrs, &[], &["name", "value"])?;
                self.no_element_children(xml, &attrs)?;
                let name = get("name").unwrap_or_default();
                if let Some(why) = Params::invalid_name(&name) {
                    return Err(self.err(
                        xml,
                        &attrs,
                        Kind::InvalidValue,
                        format!("<default>: {why}"),
                    ));
                }
                self.tally.name_lookups += 1;
                if !self.params.contains(&name) {
                    self.params
                        .set(&name, &get("value").unwrap_or_default(), true);
                }
            }
            "ref" => {
                self.check_attrs(xml, &attrs, &["name"], &["id"])?;
                self.no_element_children(xml, &attrs)?;
                let name = get("name");
                if let Some(name) = &name {
                    self.check_unique(xml, &attrs, parent, name)?;
                }
                parent.children.push(Child::Ref(RefNode {
                    id: get("id").unwrap_or_default(),
                    name,
                    loc: self.loc(xml),
                    desc: describe(tag, &attrs),
                }));
            }
            "float" | "integer" | "boolean" | "string" | "rgb" | "spectrum" | "point"
            | "vector" | "transform" => {
                let value = self.property(xml, &attrs, tag)?;
                let name = get("name").unwrap_or_default();
                self.check_unique(xml, &attrs, parent, &name)?;
                parent.props.push(Prop {
                    name,
                    written: None,
                    tag: tag.to_string(),
                    value,
                    loc: self.loc(xml),
                    desc: describe(tag, &attrs),
                });
            }
            _ => {
                return Err(self.err(
                    xml,
                    &attrs,
                    Kind::Unsupported,
                    format!(
                        "unknown element <{}>; refray reads integrator, sensor, film, sampler, rfilter, \
                         shape, bsdf, emitter, texture, default, ref, include, path and the properties integer, \
                         float, boolean, string, rgb, point, vector, transform",
                        echo(tag)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// A `<spectrum filename>`: resolved now (Mitsuba's parser reads it while parsing, so
    /// only the `<path>`s before it apply), a `.spd` file of `wavelength value` lines
    /// ([`Spectrum::parse_spd`]).
    fn spectrum_file(&mut self, filename: &str) -> std::result::Result<Spectrum, String> {
        let spd = Path::new(filename)
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("spd"));
        if !spd {
            return Err(format!(
                "spectrum file \"{}\": Mitsuba reads spectra only from .spd files \
                 (one \"wavelength value\" pair per line)",
                echo(filename)
            ));
        }
        let path = self
            .resolver
            .find_file(Path::new(filename))
            .map_err(|e| match e {
                NoFile::Missing(_) => format!(
                    "cannot read the spectrum file \"{}\": not found (searched {})",
                    echo(filename),
                    self.resolver.describe()
                ),
                e => format!("cannot read the spectrum file: {e}"),
            })?;
        let bytes = crate::limits::read_bounded(&path, crate::limits::MAX_SCENE_FILE_BYTES)
            .map_err(|e| format!("cannot read the spectrum file {}: {e}", echo_path(&path)))?;
        let total = self.tally.bytes + bytes.len() as u64;
        if total > limits::MAX_SCENE_TEXT_BYTES {
            return Err(format!(
                "the spectrum file {} is {} bytes, which would bring the scene text read to \
                 {total} bytes, more than the limit of {} bytes",
                echo_path(&path),
                bytes.len(),
                limits::MAX_SCENE_TEXT_BYTES
            ));
        }
        self.tally.bytes = total;
        self.tally.files_read += 1;
        let text = String::from_utf8(bytes)
            .map_err(|_| format!("the spectrum file {} is not text", echo_path(&path)))?;
        Spectrum::parse_spd(&text)
            .map_err(|e| format!("the spectrum file {}: {e}", echo_path(&path)))
    }

    /// Mitsuba: a property name may occur once per object. `parent` is the object being read
    /// (its names are the innermost of [`Builder::names`]).
    pub(super) fn check_unique(
        &mut self,
        xml: roxmltree::Node,
        attrs: &[(String, String)],
        parent: &Node,
        name: &str,
    ) -> Result<()> {
        debug_assert!(!self.names.is_empty(), "{} has no names", parent.desc);
        self.tally.name_lookups += 1;
        let loc = self.loc(xml);
        let Some(names) = self.names.last_mut() else {
            return Ok(());
        };
        let Some(first) = names.get(name).map(|l| l.line) else {
            names.insert(name.to_string(), loc);
            return Ok(());
        };
        Err(self.err(
            xml,
            attrs,
            Kind::InvalidValue,
            format!(
                "property \"{}\" was specified multiple times (first at line {first})",
                echo(name)
            ),
        ))
    }

    pub(super) fn property(
        &mut self,
        xml: roxmltree::Node,
        attrs: &[(String, String)],
        tag: &str,
    ) -> Result<Value> {
        let get = |k: &str| attrs.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str());
        let invalid = |msg: String| self.err(xml, attrs, Kind::InvalidValue, msg);
        if tag == "transform" {
            self.check_attrs(xml, attrs, &[], &["name"])?;
            return self.transform(xml, attrs).map(Value::Transform);
        }
        self.no_element_children(xml, attrs)?;
        match tag {
            "spectrum" if get("filename").is_some() => {
                self.check_attrs(xml, attrs, &["value"], &["name", "filename"])?;
                if get("value").is_some() {
                    return Err(invalid(
                        "<spectrum> takes either \"value\" or \"filename\", not both".into(),
                    ));
                }
                let filename = get("filename").unwrap_or_default();
                let read = self.spectrum_file(filename);
                read.map_err(|m| self.err(xml, attrs, Kind::InvalidValue, m))
                    .map(Value::Spectrum)
            }
            "point" | "vector" => {
                self.check_attrs(xml, attrs, &["value", "x", "y", "z"], &["name"])?;
                let v = self.xyz(xml, attrs, None)?;
                Ok(Value::Vec3(v))
            }
            _ => {
                self.check_attrs(xml, attrs, &[], &["name", "value"])?;
                let value = get("value").unwrap_or_default();
                match tag {
                    "float" => parse_float(value).map(Value::Float).map_err(invalid),
                    "integer" => value.trim().parse::<i64>().map(Value::Int).map_err(|_| {
                        invalid(format!("could not parse \"{}\" as an integer", echo(value)))
                    }),
                    "boolean" => match value.trim().to_lowercase().as_str() {
                        "true" => Ok(Value::Bool(true)),
                        "false" => Ok(Value::Bool(false)),
                        _ => Err(invalid(format!(
                            "could not parse \"{}\" as a boolean: must be \"true\" or \"false\"",
                            echo(value)
                        ))),
                    },
                    "string" => Ok(Value::Str(value.to_string())),
                    "spectrum" => Spectrum::parse(value).map(Value::Spectrum).map_err(invalid),
                    "rgb" => {
                        let list = FloatList::new(value);
                        if list.len() != 1 && list.len() != 3 {
                            return Err(invalid(format!(
                                "<rgb> needs one or three values, got {}",
                                list.len()
                            )));
                        }
                        let v = list.parse().map_err(invalid)?;
                        Ok(Value::Rgb(if v.len() == 1 {
                            DVec3::splat(v[0])
                        } else {
                            DVec3::new(v[0], v[1], v[2])
                        }))
                    }
                    _ => unreachable!("property tags are matched by the caller"),
                }
            }
        }
    }

    /// x, y, z attributes (or `value` with one or three numbers, which Mitsuba expands to them).
    /// `default` = None makes all three required (points and vectors).
    pub(super) fn xyz(
        &self,
        xml: roxmltree::Node,
        attrs: &[(String, String)],
        default: Option<f64>,
    ) -> Result<DVec3> {
        let get = |k: &str| attrs.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str());
        let invalid = |msg: String| self.err(xml, attrs, Kind::InvalidValue, msg);
        let mut c: [Option<f64>; 3] = [None; 3];
        if let Some(value) = get("value") {
            if get("x").is_some() || get("y").is_some() || get("z").is_some() {
                return Err(invalid(
                    "cannot mix \"value\" and \"x\"/\"y\"/\"z\" attributes".into(),
                ));
            }
            let v = FloatList::new(value).parse().map_err(invalid)?;
            match v.len() {
                1 => c = [Some(v[0]); 3],
                3 => c = [Some(v[0]), Some(v[1]), Some(v[2])],
                n => {
                    return Err(invalid(format!(
                        "\"value\" must hold 1 or 3 numbers, got {n}"
                    )));
                }
            }
        } else {
            for (i, k) in ["x", "y", "z"].iter().enumerate() {
                if let Some(s) = get(k) {
                    c[i] = Some(parse_float(s).map_err(invalid)?);
                }
            }
        }
        let mut out = [0.0; 3];
        for (i, k) in ["x", "y", "z"].iter().enumerate() {
            out[i] = match (c[i], default) {
                (Some(v), _) => v,
                (None, Some(d)) => d,
                (None, None) => {
                    return Err(self.err(
                        xml,
                        attrs,
                        Kind::Missing,
                        format!(
                            "<{}> needs \"{k}\" (or value=\"x, y, z\")",
                            xml.tag_name().name()
                        ),
                    ));
                }
            };
        }
        Ok(DVec3::from_array(out))
    }

    /// A `<transform>`: its operations composed in document order, each after the previous.
    pub(super) fn transform(
        &mut self,
        xml: roxmltree::Node,
        attrs: &[(String, String)],
    ) -> Result<DMat4> {
        let mut m = DMat4::IDENTITY;
        for op in xml.children().filter(|c| c.is_element()) {
            let a = self.attrs(op)?;
            self.no_element_children(op, &a)?;
            let get = |k: &str| a.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str());
            let invalid = |msg: String| self.err(op, &a, Kind::InvalidValue, msg);
            let vec3 = |s: &str| -> Result<DVec3> {
                let list = FloatList::new(s);
                if list.len() != 3 {
                    return Err(invalid(format!(
                        "expected 3 values in \"{}\", got {}",
                        echo(s),
                        list.len()
                    )));
                }
                let v = list.parse().map_err(invalid)?;
                Ok(DVec3::new(v[0], v[1], v[2]))
            };
            let tag = op.tag_name().name();
            let step = match tag {
                "translate" => {
                    self.check_attrs(op, &a, &["value", "x", "y", "z"], &[])?;
                    tf::translate(self.xyz(op, &a, Some(defaults::TRANSLATE_COMPONENT))?)
                }
                "scale" => {
                    self.check_attrs(op, &a, &["value", "x", "y", "z"], &[])?;
                    tf::scale(self.xyz(op, &a, Some(defaults::SCALE_COMPONENT))?)
                }
                "rotate" => {
                    self.check_attrs(op, &a, &["value", "x", "y", "z"], &["angle"])?;
                    let axis = self.xyz(op, &a, Some(defaults::ROTATE_AXIS_COMPONENT))?;
                    if axis == DVec3::ZERO {
                        return Err(invalid("rotation axis cannot be zero".into()));
                    }
                    let angle = parse_float(get("angle").unwrap_or_default()).map_err(invalid)?;
                    if (axis.length() - 1.0).abs() > UNIT_AXIS_TOLERANCE {
                        let loc = self.loc(op);
                        self.notes.push(format!(
                            "{}:{}:{}: rotation axis ({}, {}, {}) is not unit length; Mitsuba uses it as \
                             given (the matrix is then not a rotation), and so does refray",
                            loc.file.unwrap_or(self.file), loc.line, loc.column, axis.x, axis.y, axis.z
                        ));
                    }
                    tf::rotate(axis, angle)
                }
                "lookat" => {
                    self.check_attrs(op, &a, &["up"], &["origin", "target"])?;
                    let origin = vec3(get("origin").unwrap_or_default())?;
                    let target = vec3(get("target").unwrap_or_default())?;
                    let up = match get("up") {
                        Some(s) if !s.trim().is_empty() => vec3(s)?,
                        _ => DVec3::ZERO,
                    };
                    tf::look_at(origin, target, up).ok_or_else(|| {
                        invalid("invalid lookat transformation: target equals origin, or up is parallel to the viewing direction".into())
                    })?
                }
                "matrix" => {
                    self.check_attrs(op, &a, &[], &["value"])?;
                    let list = FloatList::new(get("value").unwrap_or_default());
                    if list.len() != 16 && list.len() != 9 {
                        return Err(invalid(format!(
                            "matrix must have 9 or 16 values, got {}",
                            list.len()
                        )));
                    }
                    let v = list.parse().map_err(invalid)?;
                    let n = if v.len() == 16 { 4 } else { 3 };
                    let mut rows = [
                        [0.0, 0.0, 0.0, 0.0],
                        [0.0, 0.0, 0.0, 0.0],
                        [0.0, 0.0, 0.0, 0.0],
                        [0.0, 0.0, 0.0, 1.0],
                    ];
                    rows[0][0] = 1.0;
                    rows[1][1] = 1.0;
                    rows[2][2] = 1.0;
                    for i in 0..n {
                        for j in 0..n {
                            rows[i][j] = v[i * n + j];
                        }
                    }
                    let m = tf::from_rows4(rows);
                    if !tf::is_affine(&m) {
                        return Err(invalid("the last row of a matrix must be 0 0 0 1 (projective transforms are not supported)".into()));
                    }
                    m
                }
                "lookAt" => {
                    return Err(self.err(
                        op,
                        &a,
                        Kind::Unsupported,
                        "<lookAt> is Mitsuba 0.x spelling, which Mitsuba 3.9.1 refuses in files of \
                         every version (its upgrade of old files renames properties, not \
                         elements); write <lookat>",
                    ));
                }
                _ => {
                    return Err(self.err(
                        op,
                        &a,
                        Kind::Unsupported,
                        format!("unexpected <{}> inside <transform>; it takes translate, rotate, scale, lookat, matrix", echo(tag)),
                    ));
                }
            };
            m = step * m;
        }
        if !m.is_finite() {
            return Err(self.err(
                xml,
                attrs,
                Kind::InvalidValue,
                "the transform is not finite",
            ));
        }
        if tf::is_singular(&m) {
            return Err(self.err(
                xml,
                attrs,
                Kind::InvalidValue,
                format!("singular transform (determinant {}): it flattens space, and normals are undefined", tf::linear(&m).determinant()),
            ));
        }
        Ok(m)
    }
}

/// A scene file's version as Mitsuba 3.9.1's `util::Version` reads it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Version {
    /// Major, minor, patch.
    pub(super) numbers: [u32; 3],
    /// The text was three plain numbers `a.b.c` (nothing Mitsuba skips or wraps).
    pub(super) plain: bool,
}

/// Mitsuba 3.9.1's version reading (`util::Version`, include/mitsuba/core/util.h): the text split
/// at spaces and periods, empty parts dropped, must give exactly three parts, each read by
/// C's `stoul` (leading whitespace, an optional sign, at least one decimal digit; what follows
/// the digits is ignored; a value past 64 bits is refused; a minus sign negates modulo 2⁶⁴)
/// and kept modulo 2³² (an `unsigned int`). Returns why the text is no version otherwise.
pub(super) fn parse_version(text: &str) -> std::result::Result<Version, String> {
    let parts: Vec<&str> = text.split([' ', '.']).filter(|p| !p.is_empty()).collect();
    if parts.len() != 3 {
        return Err(format!(
            "it has {} part{}",
            parts.len(),
            if parts.len() == 1 { "" } else { "s" }
        ));
    }
    let mut numbers = [0u32; 3];
    let mut plain = true;
    for (k, part) in parts.iter().enumerate() {
        let s = part.trim_start_matches(['\t', '\n', '\u{b}', '\u{c}', '\r']);
        let (negative, s) = match s.as_bytes().first() {
            Some(b'-') => (true, &s[1..]),
            Some(b'+') => (false, &s[1..]),
            _ => (false, s),
        };
        let digits = s.bytes().take_while(u8::is_ascii_digit).count();
        if digits == 0 {
            return Err(format!("\"{}\" is not a number", echo(part)));
        }
        let value: u64 = s[..digits]
            .parse()
            .map_err(|_| format!("{} does not fit in 64 bits", echo(&s[..digits])))?;
        let value = if negative {
            value.wrapping_neg()
        } else {
            value
        };
        numbers[k] = value as u32;
        plain &= digits == part.len() && u64::from(numbers[k]) == value;
    }
    let canonical = text.split('.').count() == 3 && text.split('.').all(|p| !p.is_empty());
    Ok(Version {
        numbers,
        plain: plain && canonical,
    })
}

fn join_names(required: &[&str], allowed: &[&str]) -> String {
    let names: Vec<&str> = required.iter().chain(allowed).copied().collect();
    if names.is_empty() {
        "no attributes".into()
    } else {
        names.join(", ")
    }
}

pub(super) fn collect_ids<'n>(node: &'n Node, ids: &mut HashMap<String, &'n Node>) {
    for c in &node.children {
        if let Child::Object(n) = c {
            if let Some(id) = &n.id {
                ids.insert(id.clone(), n);
            }
            collect_ids(n, ids);
        }
    }
}

/// Reads a scene or included file as UTF-8 text; `name` is how errors name it.
pub(super) fn read_scene_text(path: &Path, name: &str) -> Result<String> {
    let file_error = |message: String| SceneError {
        kind: Kind::Io,
        file: name.to_string(),
        line: 0,
        column: 0,
        element: String::new(),
        message,
    };
    let bytes = crate::limits::read_bounded(path, crate::limits::MAX_SCENE_FILE_BYTES)
        .map_err(|e| file_error(format!("cannot read the scene file: {e}")))?;
    String::from_utf8(bytes).map_err(|_| file_error("the scene file is not valid UTF-8".into()))
}

/// Parses `text` as XML (a DTD allowed, as Mitsuba's parser allows one); `name` is the file.
pub(super) fn parse_document<'t>(text: &'t str, name: &str) -> Result<roxmltree::Document<'t>> {
    let options = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    roxmltree::Document::parse_with_options(text, options).map_err(|e| {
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
    })
}

#[cfg(test)]
mod tests {
    use super::LineIndex;

    /// The index gives roxmltree's own line and column for every element, in document order
    /// and out of it, across multi-byte characters, CRLF line ends and a long single line.
    #[test]
    fn line_index_agrees_with_roxmltree() {
        let text = "<a>\r\n  <b x=\"é\"/><c/>\n\n\t<d>ü<e/></d><f/>  <g/>\n</a>";
        let doc = roxmltree::Document::parse(text).unwrap();
        let index = LineIndex::new(text);
        let nodes: Vec<_> = doc.descendants().filter(|n| n.is_element()).collect();
        let order = (0..nodes.len()).chain((0..nodes.len()).rev());
        for k in order {
            let at = nodes[k].range().start;
            let want = doc.text_pos_at(at);
            let got = index.loc(at);
            assert_eq!((got.line, got.column), (want.row, want.col), "element {k}");
        }
    }
}
