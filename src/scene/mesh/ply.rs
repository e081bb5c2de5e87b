//! Stanford PLY meshes for Mitsuba's `ply` shape, read as Mitsuba 3.9.1 reads them
//! (`src/shapes/ply.cpp`, `src/shapes/ply.h`).
//!
//! # Why a reader of our own
//! `ply-rs` has not been released since 0.1.3 and lives on as the fork `ply-rs-bw` (4.x), which
//! is maintained and caps its preallocation. Neither fits here: they hand back generic
//! per-element property maps (or ask for a `PropertyAccess` implementation as long as this
//! reader), and what Mitsuba does *on top of* the property layout — which names are positions,
//! normals and texture coordinates, how the other properties are grouped into `vertex_*` /
//! `face_*` attributes, integer values normalised and linearised, Mitsuba's extra type names
//! (`half`, `long`, ...) — has to be written against that layout anyway. A direct reader is
//! about as long, and lets every error name the header line, data line or byte offset, the
//! element and the record.
//!
//! # Mitsuba conventions followed
//! - Header (`ply.h:35-169`): `ply`, `format ascii|binary_little_endian|binary_big_endian 1.0`,
//!   `element NAME COUNT`, `property TYPE NAME`, `property list COUNT_TYPE ITEM_TYPE NAME`,
//!   `comment`, `end_header`. Types `char uchar short ushort int uint float double`, the aliases
//!   `int8 uint8 int16 uint16 int32 uint32 float32 float64`, and Mitsuba's extensions `long`,
//!   `ulong` (64-bit) and `half`/`float16`. refray also takes `obj_info` lines as comments
//!   (Mitsuba refuses them).
//! - ASCII data is a stream of whitespace-separated tokens, not lines (`ply.h:171-271`), and
//!   ASCII or binary, anything after the last element is an error (`ply.h:266-268`,
//!   `ply.cpp:418`).
//! - `vertex`: `x y z`; normals only if all of `nx ny nz` exist (`ply.cpp:201-210`); texture
//!   coordinates from `u v`, else `texture_u texture_v`, else `s t` (`ply.cpp:212-227`).
//! - `face`: the list `vertex_index`, else `vertex_indices` (`ply.cpp:333-339`). Mitsuba 3.9.1
//!   accepts only triangles (the list length must be 3, `ply.h:140`, `ply.cpp:387`); refray also
//!   takes polygons and splits them into fans `(v0, v(i−1), v(i))`, the order Mitsuba's OBJ
//!   reader uses (`obj.cpp:324-333`), and says so in [`Mesh::notes`].
//! - Other elements are skipped (`ply.cpp:412-415`).
//! - Every other scalar property becomes part of a named attribute as `find_other_fields` groups
//!   them (`ply.h:273-423`): `r g b [a]` or `red green blue [alpha]` make `vertex_color` /
//!   `face_color`; runs of `PREFIX_x PREFIX_y PREFIX_z` (or `_r _g _b`, `_0 _1 _2`, `_1 _2 _3`,
//!   or a single `PREFIX_x`, ...) make `vertex_PREFIX` (`vertex_PREFIX_color` for `_r _g _b`).
//!   Runs of 2 or 4 fields, names without `_`, and broken sequences are ignored with a note, as
//!   Mitsuba ignores them with a warning — including Mitsuba's habit of also skipping the
//!   property that ends a skipped run.
//! - Integer-typed scalar properties are converted to float the way Mitsuba's struct converter
//!   does for fields flagged normalised + gamma (`ply.h:149-153`): divided by the type's maximum
//!   and mapped from sRGB to linear. This applies to every integer scalar, positions included,
//!   but `uchar`, which Mitsuba 3.9.1 keeps raw (0 … 255; it warns that colours are expected
//!   in [0, 1]), so a `uchar` vertex colour used as a reflectance is 255 times too bright there
//!   and here alike.
//!   List items (vertex indices) are taken as integers.
//!
//! Stricter than Mitsuba: out-of-range vertex indices, faces with fewer than 3 vertices,
//! non-finite normals or texture coordinates and duplicate property names are errors (Mitsuba
//! checks only that positions are finite, `ply.cpp:280`).

use std::collections::{HashMap, HashSet};
use std::path::Path;

use super::{Attribute, Location, Mesh, MeshError, MeshFormat, ReadLimits};
use crate::scene::error::echo;

/// Reads a PLY file from disk, within `limits`.
pub fn read_ply_file(path: &Path, limits: &ReadLimits) -> Result<Mesh, MeshError> {
    read_ply_within(&super::read_file(path, MeshFormat::Ply)?, limits)
}

/// Reads a PLY file held in memory, within the default limits (every attribute kept).
pub fn read_ply(bytes: &[u8]) -> Result<Mesh, MeshError> {
    read_ply_within(bytes, &ReadLimits::default())
}

/// Reads a PLY file held in memory, within `limits`: the `vertex` and `face` counts of the
/// header (and the triangles its polygons split into) at most [`ReadLimits::max_elements`],
/// checked before anything is allocated for them, and only the attributes
/// [`ReadLimits::keep_attributes`] names kept.
pub fn read_ply_within(bytes: &[u8], limits: &ReadLimits) -> Result<Mesh, MeshError> {
    let header = parse_header(bytes)?;
    let body = &bytes[header.data_start..];
    match header.encoding {
        Encoding::Ascii => {
            let mut src = Ascii {
                data: body,
                pos: 0,
                line: header.data_line,
            };
            read_body(&mut src, &header, limits)
        }
        Encoding::Binary { big_endian } => {
            let mut src = Binary {
                data: bytes,
                pos: header.data_start,
                big_endian,
            };
            read_body(&mut src, &header, limits)
        }
    }
}

fn err(at: Location, message: impl Into<String>) -> MeshError {
    MeshError::new(MeshFormat::Ply, at, message)
}

// ---------------------------------------------------------------------------------------------
// Header

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ScalarType {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F16,
    F32,
    F64,
}

impl ScalarType {
    /// Mitsuba's `fmt_map` (`ply.h:41-63`).
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "long" => Self::I64,
            "ulong" => Self::U64,
            "half" | "float16" => Self::F16,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 | Self::F16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::I64 | Self::U64 | Self::F64 => 8,
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Self::F16 | Self::F32 | Self::F64)
    }

    fn name(self) -> &'static str {
        match self {
            Self::I8 => "char",
            Self::U8 => "uchar",
            Self::I16 => "short",
            Self::U16 => "ushort",
            Self::I32 => "int",
            Self::U32 => "uint",
            Self::I64 => "long",
            Self::U64 => "ulong",
            Self::F16 => "half",
            Self::F32 => "float",
            Self::F64 => "double",
        }
    }

    /// The inclusive range of an integer type.
    fn int_range(self) -> (i128, i128) {
        match self {
            Self::I8 => (i8::MIN.into(), i8::MAX.into()),
            Self::U8 => (0, u8::MAX.into()),
            Self::I16 => (i16::MIN.into(), i16::MAX.into()),
            Self::U16 => (0, u16::MAX.into()),
            Self::I32 => (i32::MIN.into(), i32::MAX.into()),
            Self::U32 => (0, u32::MAX.into()),
            Self::I64 => (i64::MIN.into(), i64::MAX.into()),
            Self::U64 => (0, u64::MAX.into()),
            Self::F16 | Self::F32 | Self::F64 => (0, 0),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Scalar(ScalarType),
    List { count: ScalarType, item: ScalarType },
}

#[derive(Clone, Debug)]
struct Property {
    name: String,
    kind: Kind,
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: u64,
    props: Vec<Property>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Encoding {
    Ascii,
    Binary { big_endian: bool },
}

#[derive(Debug)]
struct Header {
    encoding: Encoding,
    elements: Vec<Element>,
    /// Byte offset of the first byte after `end_header`'s newline.
    data_start: usize,
    /// 1-based line number of the first data line (ASCII).
    data_line: u64,
}

fn parse_header(bytes: &[u8]) -> Result<Header, MeshError> {
    let mut pos = 0usize;
    let mut line_no = 0u64;
    let mut ply_seen = false;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    // The property names of the last element, to refuse a duplicate in constant time.
    let mut prop_names: HashSet<String> = HashSet::new();
    loop {
        if pos >= bytes.len() {
            let what = if ply_seen {
                "the header has no end_header line"
            } else {
                "the file is empty"
            };
            return Err(err(Location::Line(line_no.max(1)), what));
        }
        line_no += 1;
        let at = Location::Line(line_no);
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |i| pos + i);
        let raw = &bytes[pos..end];
        pos = (end + 1).min(bytes.len());
        let Ok(text) = std::str::from_utf8(raw) else {
            return Err(if ply_seen {
                err(at, "the header line is not text")
            } else {
                err(at, "not a PLY file: it does not start with \"ply\"")
            });
        };
        let mut tokens = text.split_ascii_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        let rest: Vec<&str> = tokens.collect();
        if !ply_seen && !matches!(keyword, "ply" | "comment") {
            return Err(err(at, "not a PLY file: it does not start with \"ply\""));
        }
        let excess = |what: &str| err(at, format!("excess tokens after \"{}\"", echo(what)));
        match keyword {
            "comment" | "obj_info" => {}
            "ply" => {
                if ply_seen {
                    return Err(err(at, "duplicate \"ply\" line"));
                }
                if !rest.is_empty() {
                    return Err(excess("ply"));
                }
                ply_seen = true;
            }
            "format" => {
                if encoding.is_some() {
                    return Err(err(at, "duplicate \"format\" line"));
                }
                let enc = match rest.first().copied() {
                    Some("ascii") => Encoding::Ascii,
                    Some("binary_little_endian") => Encoding::Binary { big_endian: false },
                    Some("binary_big_endian") => Encoding::Binary { big_endian: true },
                    Some(other) => {
                        return Err(err(at, format!("unknown format \"{}\"", echo(other))));
                    }
                    None => return Err(err(at, "\"format\" without an encoding")),
                };
                match rest.get(1).copied() {
                    Some("1.0") => {}
                    Some(v) => {
                        return Err(err(at, format!("unknown PLY version \"{}\"", echo(v))));
                    }
                    None => return Err(err(at, "\"format\" without a version")),
                }
                if rest.len() > 2 {
                    return Err(excess("format"));
                }
                encoding = Some(enc);
            }
            "element" => {
                if encoding.is_none() {
                    return Err(err(at, "\"element\" before \"format\""));
                }
                let [name, count] = rest[..] else {
                    return Err(err(at, "expected \"element NAME COUNT\""));
                };
                let Ok(count) = count.parse::<u64>() else {
                    return Err(err(
                        at,
                        format!(
                            "element \"{}\": invalid count \"{}\"",
                            echo(name),
                            echo(count)
                        ),
                    ));
                };
                if (name == "vertex" || name == "face") && elements.iter().any(|e| e.name == name) {
                    return Err(err(at, format!("duplicate element \"{}\"", echo(name))));
                }
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
                prop_names.clear();
            }
            "property" => {
                let Some(element) = elements.last_mut() else {
                    return Err(err(at, "\"property\" before any \"element\""));
                };
                let type_of = |t: &str| {
                    ScalarType::parse(t)
                        .ok_or_else(|| err(at, format!("unknown type \"{}\"", echo(t))))
                };
                let (kind, name) = match rest[..] {
                    ["list", count, item, name] => {
                        let count = type_of(count)?;
                        if !count.is_integer() {
                            return Err(err(
                                at,
                                format!(
                                    "list \"{}\": the count type must be an integer type",
                                    echo(name)
                                ),
                            ));
                        }
                        let item = type_of(item)?;
                        (Kind::List { count, item }, name)
                    }
                    ["list", ..] => {
                        return Err(err(
                            at,
                            "expected \"property list COUNT_TYPE ITEM_TYPE NAME\"",
                        ));
                    }
                    [ty, name] => (Kind::Scalar(type_of(ty)?), name),
                    _ => return Err(err(at, "expected \"property TYPE NAME\"")),
                };
                if !prop_names.insert(name.to_string()) {
                    return Err(err(
                        at,
                        format!(
                            "element \"{}\": duplicate property \"{}\"",
                            echo(&element.name),
                            echo(name)
                        ),
                    ));
                }
                element.props.push(Property {
                    name: name.to_string(),
                    kind,
                });
            }
            "end_header" => {
                if !rest.is_empty() {
                    return Err(excess("end_header"));
                }
                let Some(encoding) = encoding else {
                    return Err(err(at, "no \"format\" line before \"end_header\""));
                };
                return Ok(Header {
                    encoding,
                    elements,
                    data_start: pos,
                    data_line: line_no + 1,
                });
            }
            other => {
                return Err(err(
                    at,
                    format!("unknown header keyword \"{}\"", echo(other)),
                ));
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Data sources

#[derive(Clone, Copy, Debug)]
enum Num {
    Int(i128),
    Float(f64),
}

/// Where the element data comes from: ASCII tokens or binary values.
trait Source {
    fn read(&mut self, ty: ScalarType) -> Result<Num, String>;
    /// Where the next value starts (or, after a failed read, where the failure was).
    fn location(&self) -> Location;
    /// Where the next value starts: for ASCII, past any whitespace and line breaks.
    fn mark(&mut self) -> Location {
        self.location()
    }
    fn remaining(&self) -> usize;
    /// The fewest bytes one value of `ty` can take.
    fn min_size(&self, ty: ScalarType) -> usize;
    /// Skips `n` values of `ty`; `n` has been checked against [`Source::remaining`].
    fn skip(&mut self, ty: ScalarType, n: usize) -> Result<(), String>;
    /// Err with a description if anything but whitespace (ASCII) is left.
    fn check_end(&mut self) -> Result<(), String>;
}

struct Binary<'a> {
    /// The whole file, so that offsets are file offsets.
    data: &'a [u8],
    pos: usize,
    big_endian: bool,
}

impl Binary<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let Some(bytes) = self.data.get(self.pos..self.pos + N) else {
            return Err("the file ends in the middle of the data".into());
        };
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        if self.big_endian {
            out.reverse();
        }
        self.pos += N;
        Ok(out)
    }
}

impl Source for Binary<'_> {
    fn read(&mut self, ty: ScalarType) -> Result<Num, String> {
        // Bytes are put in little-endian order by `take`.
        Ok(match ty {
            ScalarType::I8 => Num::Int(i8::from_le_bytes(self.take()?).into()),
            ScalarType::U8 => Num::Int(u8::from_le_bytes(self.take()?).into()),
            ScalarType::I16 => Num::Int(i16::from_le_bytes(self.take()?).into()),
            ScalarType::U16 => Num::Int(u16::from_le_bytes(self.take()?).into()),
            ScalarType::I32 => Num::Int(i32::from_le_bytes(self.take()?).into()),
            ScalarType::U32 => Num::Int(u32::from_le_bytes(self.take()?).into()),
            ScalarType::I64 => Num::Int(i64::from_le_bytes(self.take()?).into()),
            ScalarType::U64 => Num::Int(u64::from_le_bytes(self.take()?).into()),
            ScalarType::F16 => Num::Float(f16_to_f64(u16::from_le_bytes(self.take()?))),
            ScalarType::F32 => Num::Float(f32::from_le_bytes(self.take()?).into()),
            ScalarType::F64 => Num::Float(f64::from_le_bytes(self.take()?)),
        })
    }

    fn location(&self) -> Location {
        Location::Byte(self.pos as u64)
    }

    fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }

    fn min_size(&self, ty: ScalarType) -> usize {
        ty.size()
    }

    fn skip(&mut self, ty: ScalarType, n: usize) -> Result<(), String> {
        match n.checked_mul(ty.size()) {
            Some(len) if len <= self.remaining() => {
                self.pos += len;
                Ok(())
            }
            _ => Err("the file ends in the middle of the data".into()),
        }
    }

    fn check_end(&mut self) -> Result<(), String> {
        match self.remaining() {
            0 => Ok(()),
            n => Err(format!("{n} bytes of trailing data after the last element")),
        }
    }
}

struct Ascii<'a> {
    /// The data after the header.
    data: &'a [u8],
    pos: usize,
    /// Line of `pos`.
    line: u64,
}

impl<'a> Ascii<'a> {
    fn skip_space(&mut self) {
        while let Some(&b) = self.data.get(self.pos) {
            if !b.is_ascii_whitespace() && b != 0x0b {
                break;
            }
            if b == b'\n' {
                self.line += 1;
            }
            self.pos += 1;
        }
    }

    fn next_token(&mut self) -> Option<&'a [u8]> {
        self.skip_space();
        let start = self.pos;
        while let Some(&b) = self.data.get(self.pos) {
            if b.is_ascii_whitespace() || b == 0x0b {
                break;
            }
            self.pos += 1;
        }
        (self.pos > start).then(|| &self.data[start..self.pos])
    }
}

impl Source for Ascii<'_> {
    fn read(&mut self, ty: ScalarType) -> Result<Num, String> {
        let Some(token) = self.next_token() else {
            return Err("the file ends in the middle of the data".into());
        };
        let text = std::str::from_utf8(token).unwrap_or("");
        let bad = || {
            format!(
                "\"{}\" is not a {} value",
                String::from_utf8_lossy(&token[..token.len().min(40)]),
                ty.name()
            )
        };
        if ty.is_integer() {
            let v: i128 = text.parse().map_err(|_| bad())?;
            let (lo, hi) = ty.int_range();
            if v < lo || v > hi {
                return Err(format!("{v} is out of range for {}", ty.name()));
            }
            Ok(Num::Int(v))
        } else if ty == ScalarType::F64 {
            text.parse::<f64>().map(Num::Float).map_err(|_| bad())
        } else {
            // `float` is parsed straight to single precision, as Mitsuba's stream does; `half`
            // is kept at single precision (Mitsuba rounds it to half, a rarity not followed).
            text.parse::<f32>()
                .map(|v| Num::Float(v.into()))
                .map_err(|_| bad())
        }
    }

    fn location(&self) -> Location {
        Location::Line(self.line)
    }

    fn mark(&mut self) -> Location {
        self.skip_space();
        self.location()
    }

    fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }

    fn min_size(&self, _ty: ScalarType) -> usize {
        1
    }

    fn skip(&mut self, ty: ScalarType, n: usize) -> Result<(), String> {
        for _ in 0..n {
            self.read(ty)?;
        }
        Ok(())
    }

    fn check_end(&mut self) -> Result<(), String> {
        match self.next_token() {
            None => Ok(()),
            Some(_) => Err("trailing values after the last element".into()),
        }
    }
}

fn f16_to_f64(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1f);
    let frac = f64::from(h & 0x3ff);
    match exp {
        0 => sign * frac * 2f64.powi(-24),
        31 if frac == 0.0 => sign * f64::INFINITY,
        31 => f64::NAN,
        e => sign * (1.0 + frac / 1024.0) * 2f64.powi(e - 15),
    }
}

fn srgb_to_linear(v: f64) -> f64 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// A scalar property's value as Mitsuba converts it to float: integers are normalised by the
/// type's maximum and linearised from sRGB (`ply.h:149-153`) — except `uchar`, which Mitsuba
/// 3.9.1's struct converter leaves as it is (0 … 255: checked in its scalar and LLVM RGB
/// variants, for positions, texture coordinates and colours alike).
fn to_float(ty: ScalarType, n: Num) -> f64 {
    match n {
        Num::Float(v) => v,
        Num::Int(i) if ty == ScalarType::U8 => i as f64,
        Num::Int(i) => srgb_to_linear(i as f64 / ty.int_range().1 as f64),
    }
}

// ---------------------------------------------------------------------------------------------
// What each property is for

/// Mitsuba's attribute postfix categories: `[x y z w]`, `[r g b a]`, `[0 1 2 3]`, `[1 2 3 4]`
/// (`ply.h:309-314`), indexed `[position in the run][category]`.
const POSTFIXES: [&[u8; 4]; 4] = [b"xr01", b"yg12", b"zb23", b"wa34"];

/// Groups an element's non-reserved scalar properties into named attributes the way
/// `find_other_fields` does (`ply.h:273-423`). `names` are the property names after Mitsuba's
/// renaming (`texture_u` → `u`, `red` → `r`, ...), with `true` for list properties. Returns the
/// attributes as `(name, property indices)`, with the colour attribute first.
fn group_attributes(
    prefix_kind: &str,
    names: &[(String, bool)],
    reserved: &HashSet<&str>,
    notes: &mut Vec<String>,
) -> Result<Vec<(String, Vec<usize>)>, String> {
    let mut scalars: HashMap<&str, usize> = HashMap::with_capacity(names.len());
    for (i, (m, list)) in names.iter().enumerate() {
        if !list {
            scalars.entry(m.as_str()).or_insert(i);
        }
    }
    let find = |n: &str| scalars.get(n).copied();
    let mut groups = Vec::new();
    if let (Some(r), Some(g), Some(b)) = (find("r"), find("g"), find("b")) {
        let mut idx = vec![r, g, b];
        idx.extend(find("a"));
        groups.push((format!("{prefix_kind}color"), idx));
    }

    struct Run {
        prefix: String,
        category: usize,
        level: usize,
        reading: bool,
    }
    let mut run = Run {
        prefix: String::new(),
        category: 0,
        level: 0,
        reading: false,
    };
    let mut seen: HashSet<String> = HashSet::new();
    let mut ignored: Vec<String> = Vec::new();
    let reset = |run: &mut Run| {
        run.prefix.clear();
        run.category = 0;
        run.level = 0;
        run.reading = false;
    };
    let flush = |run: &mut Run,
                 groups: &mut Vec<(String, Vec<usize>)>,
                 seen: &mut HashSet<String>,
                 notes: &mut Vec<String>|
     -> Result<(), String> {
        let name = format!("{prefix_kind}{}", run.prefix);
        if run.level != 1 && run.level != 3 {
            notes.push(format!(
                "attribute \"{}\" has {} fields, not 1 or 3: ignored, as Mitsuba does",
                echo(&name),
                run.level
            ));
            reset(run);
            return Ok(());
        }
        let mut idx = Vec::with_capacity(run.level);
        for row in POSTFIXES.iter().take(run.level) {
            let field = format!("{}_{}", run.prefix, char::from(row[run.category]));
            // Mitsuba's converter fails on a field it cannot find.
            idx.push(find(&field).ok_or_else(|| {
                format!(
                    "attribute \"{}\" needs property \"{}\", which is absent",
                    echo(&name),
                    echo(&field)
                )
            })?);
        }
        let suffix = if run.category == 1 { "_color" } else { "" };
        groups.push((format!("{name}{suffix}"), idx));
        seen.insert(run.prefix.clone());
        reset(run);
        Ok(())
    };

    let n = names.len();
    let mut i = 0;
    while i < n {
        let (name, is_list) = (&names[i].0, names[i].1);
        if !is_list && reserved.contains(name.as_str()) {
            i += 1;
            continue;
        }
        let split = if is_list { None } else { name.rfind('_') };
        let Some(pos) = split else {
            ignored.push(name.clone());
            if run.reading {
                flush(&mut run, &mut groups, &mut seen, notes)?;
            }
            i += 1;
            continue;
        };
        let postfix = &name.as_bytes()[pos + 1..];
        if postfix.len() != 1 {
            ignored.push(name.clone());
            if run.reading {
                flush(&mut run, &mut groups, &mut seen, notes)?;
            }
            i += 1;
            continue;
        }
        let prefix = &name[..pos];
        if run.reading && prefix != run.prefix {
            flush(&mut run, &mut groups, &mut seen, notes)?;
        }
        if !run.reading && seen.contains(prefix) {
            notes.push(format!(
                "attribute prefix \"{}\" seen twice: \"{}\" ignored, as Mitsuba does",
                echo(prefix),
                echo(name)
            ));
            while i < n && names[i].0.starts_with(prefix) {
                i += 1;
            }
            // Mitsuba's loop also steps over the property that ended the run.
            i += 1;
            continue;
        }
        let c = postfix[0];
        if !run.reading {
            let Some(category) = POSTFIXES[0].iter().position(|&p| p == c) else {
                ignored.push(name.clone());
                i += 1;
                continue;
            };
            run.reading = true;
            run.category = category;
            run.prefix = prefix.to_string();
        } else if POSTFIXES.get(run.level).map(|row| row[run.category]) != Some(c) {
            notes.push(format!(
                "attribute \"{prefix_kind}{prefix}\" has an invalid postfix sequence: ignored, \
                 as Mitsuba does"
            ));
            reset(&mut run);
            while i < n && names[i].0.starts_with(prefix) {
                i += 1;
            }
            if i == n {
                break;
            }
            // Mitsuba then counts one more field and steps over the property that ended the
            // run; the next attribute starts one field in, as it does in Mitsuba.
        }
        run.level += 1;
        i += 1;
    }
    if run.reading {
        flush(&mut run, &mut groups, &mut seen, notes)?;
    }
    if !ignored.is_empty() {
        notes.push(format!(
            "properties of element \"{}\" not used, as Mitsuba does not use them: {}",
            prefix_kind.trim_end_matches('_'),
            ignored.join(", ")
        ));
    }
    Ok(groups)
}

/// Where each value of a `vertex` record goes.
struct VertexPlan {
    position: [usize; 3],
    normal: Option<[usize; 3]>,
    uv: Option<[usize; 2]>,
    attributes: Vec<(String, Vec<usize>)>,
}

fn scalar_index(el: &Element, name: &str) -> Option<usize> {
    el.props
        .iter()
        .position(|p| p.name == name && matches!(p.kind, Kind::Scalar(_)))
}

fn vertex_plan(el: &Element, notes: &mut Vec<String>) -> Result<VertexPlan, String> {
    let mut position = [0; 3];
    for (slot, axis) in position.iter_mut().zip(["x", "y", "z"]) {
        *slot = scalar_index(el, axis)
            .ok_or_else(|| format!("element \"vertex\" has no scalar property \"{axis}\""))?;
    }
    let normal = match (
        scalar_index(el, "nx"),
        scalar_index(el, "ny"),
        scalar_index(el, "nz"),
    ) {
        (Some(x), Some(y), Some(z)) => Some([x, y, z]),
        _ => None,
    };
    let mut names: Vec<(String, bool)> = el
        .props
        .iter()
        .map(|p| (p.name.clone(), matches!(p.kind, Kind::List { .. })))
        .collect();
    let has = |names: &[(String, bool)], n: &str| names.iter().any(|(m, l)| !l && m == n);
    let rename = |names: &mut Vec<(String, bool)>, from: &str, to: &str| {
        if let Some(entry) = names.iter_mut().find(|(m, l)| !l && m == from) {
            entry.0 = to.to_string();
        }
    };
    // Texture coordinates: u v, else texture_u texture_v, else s t (`ply.cpp:212-222`).
    if !(has(&names, "u") && has(&names, "v")) {
        for (a, b) in [("texture_u", "texture_v"), ("s", "t")] {
            if has(&names, a) && has(&names, b) {
                if has(&names, "u") || has(&names, "v") {
                    return Err(format!(
                        "element \"vertex\": \"{a}\"/\"{b}\" and a lone \"u\" or \"v\" make the \
                         texture coordinates ambiguous"
                    ));
                }
                rename(&mut names, a, "u");
                rename(&mut names, b, "v");
                break;
            }
        }
    }
    rename_colors(&mut names)?;
    let find = |n: &str| names.iter().position(|(m, l)| !l && m == n);
    let uv = match (find("u"), find("v")) {
        (Some(u), Some(v)) => Some([u, v]),
        _ => None,
    };
    let reserved: HashSet<&str> = [
        "x", "y", "z", "nx", "ny", "nz", "u", "v", "r", "g", "b", "a",
    ]
    .into_iter()
    .collect();
    let attributes = group_attributes("vertex_", &names, &reserved, notes)?;
    Ok(VertexPlan {
        position,
        normal,
        uv,
        attributes,
    })
}

/// `red green blue [alpha]` stand for `r g b [a]` when those are absent (`ply.h:276-286`).
fn rename_colors(names: &mut [(String, bool)]) -> Result<(), String> {
    let has = |names: &[(String, bool)], n: &str| names.iter().any(|(m, l)| !l && m == n);
    if has(names, "r") && has(names, "g") && has(names, "b") {
        return Ok(());
    }
    if !(has(names, "red") && has(names, "green") && has(names, "blue")) {
        return Ok(());
    }
    let mut targets = vec![("red", "r"), ("green", "g"), ("blue", "b")];
    if has(names, "alpha") {
        targets.push(("alpha", "a"));
    }
    for (from, to) in targets {
        if has(names, to) {
            return Err(format!(
                "properties \"{from}\" and \"{to}\" make the colour ambiguous"
            ));
        }
        if let Some(entry) = names.iter_mut().find(|(m, l)| !l && m == from) {
            entry.0 = to.to_string();
        }
    }
    Ok(())
}

/// Where each value of a `face` record goes.
struct FacePlan {
    indices: usize,
    attributes: Vec<(String, Vec<usize>)>,
}

fn face_plan(el: &Element, notes: &mut Vec<String>) -> Result<FacePlan, String> {
    let list = |name: &str| {
        el.props.iter().position(|p| p.name == name).map(|i| {
            if matches!(el.props[i].kind, Kind::List { item, .. } if item.is_integer()) {
                Ok(i)
            } else {
                Err(format!(
                    "element \"face\": \"{name}\" must be a list of an integer type"
                ))
            }
        })
    };
    let indices = list("vertex_index")
        .or_else(|| list("vertex_indices"))
        .ok_or("element \"face\" has no list \"vertex_index\" or \"vertex_indices\"")??;
    let mut names: Vec<(String, bool)> = el
        .props
        .iter()
        .map(|p| (p.name.clone(), matches!(p.kind, Kind::List { .. })))
        .collect();
    // The index list is reserved: it neither joins nor ends an attribute run.
    names[indices].1 = false;
    let index_name = names[indices].0.clone();
    rename_colors(&mut names)?;
    let reserved: HashSet<&str> = [index_name.as_str(), "r", "g", "b", "a"]
        .into_iter()
        .collect();
    let attributes = group_attributes("face_", &names, &reserved, notes)?;
    Ok(FacePlan {
        indices,
        attributes,
    })
}

// ---------------------------------------------------------------------------------------------
// Element data

fn read_body<S: Source>(
    src: &mut S,
    header: &Header,
    limits: &ReadLimits,
) -> Result<Mesh, MeshError> {
    let mut mesh = Mesh::default();
    let vertex_count = header
        .elements
        .iter()
        .find(|e| e.name == "vertex")
        .map_or(0, |e| e.count);
    for el in &header.elements {
        src.mark();
        check_count(src, el)?;
        match el.name.as_str() {
            "vertex" => {
                let limit = limits.check(el.count, "vertices");
                limit.map_err(|m| err(src.location(), format!("element \"vertex\": {m}")))?;
                read_vertices(src, el, limits, &mut mesh)?;
            }
            "face" => {
                // Each face is at least one triangle.
                let limit = limits.check(el.count, "faces");
                limit.map_err(|m| err(src.location(), format!("element \"face\": {m}")))?;
                read_faces(src, el, vertex_count, limits, &mut mesh)?;
            }
            _ => skip_element(src, el)?,
        }
    }
    src.check_end().map_err(|m| err(src.location(), m))?;
    Ok(mesh)
}

/// Refuses an element whose records cannot fit in what is left of the file, before anything
/// is allocated for them.
fn check_count<S: Source>(src: &S, el: &Element) -> Result<(), MeshError> {
    let min_record: usize = el
        .props
        .iter()
        .map(|p| match p.kind {
            Kind::Scalar(t) => src.min_size(t),
            Kind::List { count, .. } => src.min_size(count),
        })
        .sum();
    let fits = usize::try_from(el.count)
        .ok()
        .and_then(|c| c.checked_mul(min_record))
        .is_some_and(|need| need <= src.remaining());
    if fits {
        Ok(())
    } else {
        Err(err(
            src.location(),
            format!(
                "element \"{}\" claims {} records, more than the {} bytes left in the file can hold",
                echo(&el.name),
                el.count,
                src.remaining()
            ),
        ))
    }
}

fn record_err<S: Source>(src: &S, el: &Element, record: u64, prop: &str, m: String) -> MeshError {
    err(
        src.location(),
        format!(
            "element \"{}\" #{record}, property \"{}\": {m}",
            echo(&el.name),
            echo(prop)
        ),
    )
}

/// Reads a list's length and checks that its items fit in the rest of the file.
fn read_list_len<S: Source>(
    src: &mut S,
    count: ScalarType,
    item: ScalarType,
) -> Result<usize, String> {
    let Num::Int(n) = src.read(count)? else {
        return Err("the list length is not an integer".into());
    };
    let n = usize::try_from(n).map_err(|_| format!("negative list length {n}"))?;
    match n.checked_mul(src.min_size(item)) {
        Some(need) if need <= src.remaining() => Ok(n),
        _ => Err(format!(
            "list length {n} is more than the rest of the file can hold"
        )),
    }
}

/// Reads one record's scalar values into `values` (lists other than `keep_list` are skipped;
/// `keep_list`'s items go to `list`).
fn read_record<S: Source>(
    src: &mut S,
    el: &Element,
    record: u64,
    values: &mut [f64],
    keep_list: Option<usize>,
    list: &mut Vec<i128>,
) -> Result<(), MeshError> {
    for (i, p) in el.props.iter().enumerate() {
        let fail = |src: &S, m: String| record_err(src, el, record, &p.name, m);
        match p.kind {
            Kind::Scalar(t) => {
                let v = src.read(t).map_err(|m| fail(src, m))?;
                values[i] = to_float(t, v);
            }
            Kind::List { count, item } => {
                let n = read_list_len(src, count, item).map_err(|m| fail(src, m))?;
                if Some(i) == keep_list {
                    list.clear();
                    for _ in 0..n {
                        match src.read(item).map_err(|m| fail(src, m))? {
                            Num::Int(v) => list.push(v),
                            Num::Float(_) => list.push(-1),
                        }
                    }
                } else {
                    src.skip(item, n).map_err(|m| fail(src, m))?;
                }
            }
        }
    }
    Ok(())
}

fn read_vertices<S: Source>(
    src: &mut S,
    el: &Element,
    limits: &ReadLimits,
    mesh: &mut Mesh,
) -> Result<(), MeshError> {
    let mut plan = vertex_plan(el, &mut mesh.notes).map_err(|m| err(src.location(), m))?;
    keep_attributes(&mut plan.attributes, limits, mesh);
    // `check_count` bounded `count` by the bytes left, so these allocations are bounded too.
    let count = el.count as usize;
    mesh.positions.reserve_exact(count);
    let mut normals = plan.normal.map(|_| Vec::with_capacity(count));
    let mut uvs = plan.uv.map(|_| Vec::with_capacity(count));
    let mut attrs: Vec<Vec<f32>> = plan
        .attributes
        .iter()
        .map(|(_, idx)| Vec::with_capacity(count * idx.len()))
        .collect();
    let mut values = vec![0.0; el.props.len()];
    let mut unused = Vec::new();
    for record in 0..el.count {
        let start = src.mark();
        read_record(src, el, record, &mut values, None, &mut unused)?;
        let p = plan.position.map(|i| values[i]);
        if !p.iter().all(|v| v.is_finite()) {
            return Err(err(
                start,
                format!("vertex #{record} has a non-finite position {p:?}"),
            ));
        }
        mesh.positions.push(p);
        if let (Some(idx), Some(out)) = (plan.normal, normals.as_mut()) {
            let n = idx.map(|i| values[i] as f32);
            if !n.iter().all(|v| v.is_finite()) {
                return Err(err(
                    start,
                    format!("vertex #{record} has a non-finite normal {n:?}"),
                ));
            }
            out.push(n);
        }
        if let (Some(idx), Some(out)) = (plan.uv, uvs.as_mut()) {
            let uv = idx.map(|i| values[i] as f32);
            if !uv.iter().all(|v| v.is_finite()) {
                return Err(err(
                    start,
                    format!("vertex #{record} has non-finite texture coordinates {uv:?}"),
                ));
            }
            out.push(uv);
        }
        for ((_, idx), out) in plan.attributes.iter().zip(attrs.iter_mut()) {
            out.extend(idx.iter().map(|&i| values[i] as f32));
        }
    }
    mesh.normals = normals;
    mesh.uvs = uvs;
    push_attributes(mesh, plan.attributes, attrs);
    Ok(())
}

/// Drops from `plan` the attributes `limits` does not keep, naming them in
/// [`Mesh::skipped_attributes`]; their values are then read past like unused properties.
fn keep_attributes(plan: &mut Vec<(String, Vec<usize>)>, limits: &ReadLimits, mesh: &mut Mesh) {
    plan.retain(|(name, _)| {
        let keep = limits.keeps(name);
        if !keep {
            mesh.skipped_attributes.push(name.clone());
        }
        keep
    });
}

fn push_attributes(mesh: &mut Mesh, plan: Vec<(String, Vec<usize>)>, values: Vec<Vec<f32>>) {
    for ((name, idx), values) in plan.into_iter().zip(values) {
        mesh.attributes.push((
            name,
            Attribute {
                dim: idx.len(),
                values,
            },
        ));
    }
}

fn read_faces<S: Source>(
    src: &mut S,
    el: &Element,
    vertex_count: u64,
    limits: &ReadLimits,
    mesh: &mut Mesh,
) -> Result<(), MeshError> {
    let mut plan = face_plan(el, &mut mesh.notes).map_err(|m| err(src.location(), m))?;
    keep_attributes(&mut plan.attributes, limits, mesh);
    let count = el.count as usize;
    mesh.triangles.reserve(count);
    let mut attrs: Vec<Vec<f32>> = plan
        .attributes
        .iter()
        .map(|(_, idx)| Vec::with_capacity(count * idx.len()))
        .collect();
    let mut values = vec![0.0; el.props.len()];
    let mut list = Vec::new();
    let mut polygons = 0u64;
    let index_name = &el.props[plan.indices].name;
    for record in 0..el.count {
        let start = src.mark();
        read_record(src, el, record, &mut values, Some(plan.indices), &mut list)?;
        let fail = |m: String| {
            err(
                start,
                format!("element \"face\" #{record}, property \"{index_name}\": {m}"),
            )
        };
        if list.len() < 3 {
            return Err(fail(format!(
                "a face needs at least 3 vertices, this one has {}",
                list.len()
            )));
        }
        let mut corners = Vec::with_capacity(list.len());
        for &v in &list {
            match u32::try_from(v) {
                Ok(v) if u64::from(v) < vertex_count => corners.push(v),
                _ => {
                    return Err(fail(format!(
                        "vertex index {v} is out of range (the file has {vertex_count} vertices)"
                    )));
                }
            }
        }
        if corners.len() > 3 {
            polygons += 1;
        }
        let triangles = mesh.triangles.len() as u64 + corners.len() as u64 - 2;
        limits
            .check(triangles, "triangles once its polygons are split")
            .map_err(fail)?;
        // Fan (v0, v(i−1), v(i)), as Mitsuba's OBJ reader splits polygons.
        for k in 2..corners.len() {
            mesh.triangles
                .push([corners[0], corners[k - 1], corners[k]]);
            for ((_, idx), out) in plan.attributes.iter().zip(attrs.iter_mut()) {
                out.extend(idx.iter().map(|&i| values[i] as f32));
            }
        }
    }
    if polygons > 0 {
        mesh.notes.push(format!(
            "{polygons} faces with more than 3 vertices were split into triangle fans \
             (Mitsuba 3.9.1 refuses such PLY files)"
        ));
    }
    push_attributes(mesh, plan.attributes, attrs);
    Ok(())
}

fn skip_element<S: Source>(src: &mut S, el: &Element) -> Result<(), MeshError> {
    if el.props.is_empty() {
        return Ok(());
    }
    // Each record takes at least one byte (`check_count`), so this loop is bounded by the file.
    let mut values = vec![0.0; el.props.len()];
    let mut unused = Vec::new();
    for record in 0..el.count {
        read_record(src, el, record, &mut values, None, &mut unused)?;
    }
    Ok(())
}
