//! Mitsuba's own `.serialized` meshes for the `serialized` shape, read as Mitsuba 3.9.1 reads
//! them (`src/shapes/serialized.cpp`).
//!
//! Layout, all little-endian (`serialized.cpp:88-178` documents it, `:262-356` reads it):
//! - per shape: `u16` format id `0x041C`, `u16` version 3 or 4, then one zlib stream holding
//!   `u32` flags; (version 4 only) the shape's name, NUL-terminated; `u64` vertex count; `u64`
//!   triangle count; positions `xyz` per vertex; normals `xyz` if flag `0x0001`; texture
//!   coordinates `uv` if `0x0002`; colours `rgb` if `0x0008`; triangles as three `u32` each.
//!   Vertex data is `f64` if flag `0x2000` is set, else `f32`.
//! - at the end of the file: one file offset per shape (`u64` in version 4, `u32` in version 3),
//!   then the `u32` number of shapes. Shape 0 is read from the start of the file without
//!   looking at this table, as Mitsuba does (`serialized.cpp:273`).
//!
//! Mitsuba conventions followed: colours are read and discarded (`serialized.cpp:353`, a
//! "TODO" there), so they become no attribute; the face-normals flag `0x0010` does not change
//! Mitsuba's shading (only the `face_normals` property does), so it is reported in
//! [`SerializedShape::face_normals_flag`] and left to the loader to ignore; triangles are always
//! `u32` (`serialized.cpp:356`, although the format description allows `u64` for more than
//! 2³² vertices, which a `u32`-indexed mesh cannot have anyway).
//!
//! Stricter than Mitsuba: a shape index equal to the shape count is refused (Mitsuba's check is
//! `shape_index > count`, `serialized.cpp:283`), each shape's header is checked, and
//! non-finite positions, normals or texture coordinates and out-of-range indices are errors.
//!
//! The decompressed size is not known in advance, so the counts in a shape's header are checked
//! before anything is inflated into memory: each against the primitive limit
//! ([`ReadLimits::max_elements`]), and the bytes they take against what the compressed bytes
//! could expand to at most (DEFLATE's limit is about 1032:1) and against
//! [`crate::limits::MAX_INFLATED_BYTES`]; arrays then grow only as data actually arrives.

use std::io::Read;
use std::path::Path;

use flate2::read::ZlibDecoder;

use super::{Location, Mesh, MeshError, MeshFormat, ReadLimits};
use crate::limits::MAX_INFLATED_BYTES;

const FORMAT_ID: u16 = 0x041C;
const HAS_NORMALS: u32 = 0x0001;
const HAS_TEXCOORDS: u32 = 0x0002;
const HAS_COLORS: u32 = 0x0008;
const FACE_NORMALS: u32 = 0x0010;
const DOUBLE_PRECISION: u32 = 0x2000;

/// The largest factor by which DEFLATE can expand its input, rounded up.
const MAX_INFLATE_RATIO: u64 = 1100;
/// Values read per step, so that a lying count costs no more memory than the data behind it.
const CHUNK: usize = 1 << 14;
/// Shape names are short; a longer run without NUL is a broken file.
const MAX_NAME_BYTES: usize = 1 << 16;

/// One shape of a serialized file.
#[derive(Clone, Debug, PartialEq)]
pub struct SerializedShape {
    /// The shape's name (version 4 files), or empty (version 3).
    pub name: String,
    /// The raw flags word.
    pub flags: u32,
    /// Flag `0x0010`. Mitsuba 3.9.1 ignores it: face normals follow the XML `face_normals`.
    pub face_normals_flag: bool,
    pub mesh: Mesh,
}

/// Reads shape `shape_index` of a serialized file from disk, within `limits`.
pub fn read_serialized_file(
    path: &Path,
    shape_index: u32,
    limits: &ReadLimits,
) -> Result<SerializedShape, MeshError> {
    read_serialized_within(
        &super::read_file(path, MeshFormat::Serialized)?,
        shape_index,
        limits,
    )
}

fn err(at: Location, message: impl Into<String>) -> MeshError {
    MeshError::new(MeshFormat::Serialized, at, message)
}

fn u16_at(bytes: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(bytes.get(at..at + 2)?.try_into().ok()?))
}

fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(bytes.get(at..at + 4)?.try_into().ok()?))
}

fn u64_at(bytes: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(bytes.get(at..at + 8)?.try_into().ok()?))
}

/// Checks the header at `offset` and returns the file's version.
fn header(bytes: &[u8], offset: usize) -> Result<u16, MeshError> {
    let at = Location::Byte(offset as u64);
    let (Some(format), Some(version)) = (u16_at(bytes, offset), u16_at(bytes, offset + 2)) else {
        return Err(err(at, "the file ends inside a shape header"));
    };
    if format != FORMAT_ID {
        return Err(err(
            at,
            format!("not a serialized mesh: format id {format:#06x}, expected 0x041c"),
        ));
    }
    if version != 3 && version != 4 {
        return Err(err(
            at,
            format!("unsupported serialized version {version} (3 and 4 are supported)"),
        ));
    }
    Ok(version)
}

/// The end-of-file table: the start offset of each shape, and where the table begins.
fn shape_table(bytes: &[u8], version: u16) -> Result<(Vec<u64>, usize), MeshError> {
    let len = bytes.len();
    let Some(count) = len.checked_sub(4).and_then(|at| u32_at(bytes, at)) else {
        return Err(err(Location::File, "the file has no shape table"));
    };
    let entry = if version == 4 { 8 } else { 4 };
    let table_at = (count as usize)
        .checked_mul(entry)
        .and_then(|n| n.checked_add(4))
        .and_then(|n| len.checked_sub(n))
        .filter(|&start| start >= 4);
    let Some(table_at) = table_at else {
        return Err(err(
            Location::Byte((len - 4) as u64),
            format!("the shape table claims {count} shapes, more than the file can hold"),
        ));
    };
    let offsets = (0..count as usize)
        .map(|i| {
            let at = table_at + i * entry;
            if version == 4 {
                u64_at(bytes, at)
            } else {
                u32_at(bytes, at).map(u64::from)
            }
            .unwrap_or(u64::MAX)
        })
        .collect();
    Ok((offsets, table_at))
}

/// The number of shapes in a serialized file, from its end-of-file table.
pub fn serialized_shape_count(bytes: &[u8]) -> Result<u32, MeshError> {
    let version = header(bytes, 0)?;
    let (offsets, _) = shape_table(bytes, version)?;
    Ok(offsets.len() as u32)
}

/// Reads shape `shape_index` of a serialized file held in memory, within the default limits.
pub fn read_serialized(bytes: &[u8], shape_index: u32) -> Result<SerializedShape, MeshError> {
    read_serialized_within(bytes, shape_index, &ReadLimits::default())
}

/// Reads shape `shape_index` of a serialized file held in memory, within `limits`.
pub fn read_serialized_within(
    bytes: &[u8],
    shape_index: u32,
    limits: &ReadLimits,
) -> Result<SerializedShape, MeshError> {
    let version = header(bytes, 0)?;
    let (start, end) = if shape_index == 0 {
        (0, bytes.len())
    } else {
        let (offsets, table_at) = shape_table(bytes, version)?;
        let Some(&offset) = offsets.get(shape_index as usize) else {
            return Err(err(
                Location::File,
                format!(
                    "shape index {shape_index} is out of range: the file has {} shapes",
                    offsets.len()
                ),
            ));
        };
        let start = usize::try_from(offset)
            .ok()
            .filter(|&o| o.checked_add(4).is_some_and(|e| e <= table_at));
        let Some(start) = start else {
            return Err(err(
                Location::File,
                format!("shape {shape_index} starts at byte {offset}, outside the file"),
            ));
        };
        if header(bytes, start)? != version {
            return Err(err(
                Location::Byte(start as u64),
                format!("shape {shape_index} has a different version than the file"),
            ));
        }
        (start, table_at)
    };
    let compressed = &bytes[start + 4..end];
    let mut z = Inflate {
        dec: ZlibDecoder::new(compressed),
        offset: 0,
        shape: shape_index,
        compressed: compressed.len() as u64,
    };
    read_shape(&mut z, version, limits)
}

/// The decompressed stream of one shape, with the offset reached for error messages.
struct Inflate<'a> {
    dec: ZlibDecoder<&'a [u8]>,
    offset: u64,
    shape: u32,
    /// The length of the compressed stream.
    compressed: u64,
}

impl Inflate<'_> {
    fn at(&self) -> Location {
        Location::Decompressed {
            shape: self.shape,
            offset: self.offset,
        }
    }

    fn fill(&mut self, buf: &mut [u8], what: &str) -> Result<(), MeshError> {
        match self.dec.read_exact(buf) {
            Ok(()) => {
                self.offset += buf.len() as u64;
                Ok(())
            }
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Err(err(
                self.at(),
                format!("the compressed data ends inside the {what}"),
            )),
            Err(e) => Err(err(
                self.at(),
                format!("corrupt compressed data in the {what}: {e}"),
            )),
        }
    }

    fn u32(&mut self, what: &str) -> Result<u32, MeshError> {
        let mut b = [0; 4];
        self.fill(&mut b, what)?;
        Ok(u32::from_le_bytes(b))
    }

    fn u64(&mut self, what: &str) -> Result<u64, MeshError> {
        let mut b = [0; 8];
        self.fill(&mut b, what)?;
        Ok(u64::from_le_bytes(b))
    }

    /// Reads `count` groups of `D` floats (`f64` or `f32` in the file), `CHUNK` values at a time.
    fn floats<const D: usize>(
        &mut self,
        count: usize,
        double: bool,
        what: &str,
    ) -> Result<Vec<[f64; D]>, MeshError> {
        let size = if double { 8 } else { 4 };
        let mut out: Vec<[f64; D]> = Vec::with_capacity(count.min(CHUNK));
        let mut buf = vec![0u8; CHUNK.min(count.max(1)) * D * size];
        let mut left = count;
        while left > 0 {
            let n = left.min(CHUNK);
            let bytes = &mut buf[..n * D * size];
            self.fill(bytes, what)?;
            for group in bytes.chunks_exact(D * size) {
                let mut v = [0.0; D];
                for (slot, b) in v.iter_mut().zip(group.chunks_exact(size)) {
                    *slot = if double {
                        f64::from_le_bytes(b.try_into().unwrap_or_default())
                    } else {
                        f32::from_le_bytes(b.try_into().unwrap_or_default()).into()
                    };
                }
                out.push(v);
            }
            left -= n;
        }
        Ok(out)
    }

    fn triangles(&mut self, count: usize) -> Result<Vec<[u32; 3]>, MeshError> {
        let mut out = Vec::with_capacity(count.min(CHUNK));
        let mut buf = vec![0u8; CHUNK.min(count.max(1)) * 12];
        let mut left = count;
        while left > 0 {
            let n = left.min(CHUNK);
            let bytes = &mut buf[..n * 12];
            self.fill(bytes, "triangles")?;
            for t in bytes.chunks_exact(12) {
                let idx = |k: usize| {
                    u32::from_le_bytes(t[4 * k..4 * k + 4].try_into().unwrap_or_default())
                };
                out.push([idx(0), idx(1), idx(2)]);
            }
            left -= n;
        }
        Ok(out)
    }
}

fn read_shape(
    z: &mut Inflate,
    version: u16,
    limits: &ReadLimits,
) -> Result<SerializedShape, MeshError> {
    let flags = z.u32("flags")?;
    let mut name = Vec::new();
    if version == 4 {
        loop {
            let mut b = [0u8];
            z.fill(&mut b, "shape name")?;
            if b[0] == 0 {
                break;
            }
            if name.len() == MAX_NAME_BYTES {
                return Err(err(z.at(), "the shape name has no end (no NUL byte)"));
            }
            name.push(b[0]);
        }
    }
    let counts_at = z.at();
    let vertex_count = z.u64("vertex count")?;
    let face_count = z.u64("triangle count")?;

    let double = flags & DOUBLE_PRECISION != 0;
    let has_normals = flags & HAS_NORMALS != 0;
    let has_uvs = flags & HAS_TEXCOORDS != 0;
    let has_colors = flags & HAS_COLORS != 0;
    let size = if double { 8 } else { 4 };
    let per_vertex = size
        * (3 + if has_normals { 3 } else { 0 }
            + if has_uvs { 2 } else { 0 }
            + if has_colors { 3 } else { 0 });
    let need = vertex_count
        .checked_mul(per_vertex)
        .and_then(|v| face_count.checked_mul(12).and_then(|f| v.checked_add(f)));
    let claims = format!("the shape claims {vertex_count} vertices and {face_count} triangles");
    let room = z.compressed.saturating_mul(MAX_INFLATE_RATIO);
    if vertex_count > u64::from(u32::MAX) || need.is_none_or(|n| n > room) {
        return Err(err(
            counts_at,
            format!(
                "{claims}, more than the file's {} bytes of compressed data can hold (they \
                 inflate to at most {room} bytes)",
                z.compressed
            ),
        ));
    }
    if let Err(e) = limits
        .check(vertex_count, "vertices")
        .and_then(|()| limits.check(face_count, "triangles"))
    {
        return Err(err(counts_at, format!("{claims}: {e}")));
    }
    if let Some(need) = need.filter(|&n| n > MAX_INFLATED_BYTES) {
        return Err(err(
            counts_at,
            format!(
                "{claims}, {need} bytes once inflated; refray inflates at most \
                 {MAX_INFLATED_BYTES} bytes of one shape"
            ),
        ));
    }
    // Both counts are now bounded by the compressed size and the limits.
    let (nv, nf) = (vertex_count as usize, face_count as usize);

    let mut mesh = Mesh::default();
    let positions_at = z.at();
    mesh.positions = z.floats::<3>(nv, double, "vertex positions")?;
    if let Some(i) = mesh
        .positions
        .iter()
        .position(|p| !p.iter().all(|v| v.is_finite()))
    {
        return Err(err(
            positions_at,
            format!(
                "vertex #{i} has a non-finite position {:?}",
                mesh.positions[i]
            ),
        ));
    }
    if has_normals {
        let at = z.at();
        let normals = to_f32(z.floats::<3>(nv, double, "vertex normals")?);
        if let Some(i) = first_non_finite(&normals) {
            return Err(err(at, format!("vertex #{i} has a non-finite normal")));
        }
        mesh.normals = Some(normals);
    }
    if has_uvs {
        let at = z.at();
        let uvs = to_f32(z.floats::<2>(nv, double, "texture coordinates")?);
        if let Some(i) = first_non_finite(&uvs) {
            return Err(err(
                at,
                format!("vertex #{i} has non-finite texture coordinates"),
            ));
        }
        mesh.uvs = Some(uvs);
    }
    if has_colors {
        // Read in chunks and dropped, as Mitsuba drops them.
        let mut left = nv;
        while left > 0 {
            let n = left.min(CHUNK);
            z.floats::<3>(n, double, "vertex colours")?;
            left -= n;
        }
        mesh.notes.push(
            "the vertex colours in the file are ignored, as Mitsuba 3.9.1 ignores them".into(),
        );
    }
    let faces_at = z.at();
    mesh.triangles = z.triangles(nf)?;
    if let Some((i, t)) = mesh
        .triangles
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&v| u64::from(v) >= vertex_count))
    {
        return Err(err(
            faces_at,
            format!(
                "triangle #{i} {t:?} has a vertex index out of range ({vertex_count} vertices)"
            ),
        ));
    }
    Ok(SerializedShape {
        name: String::from_utf8_lossy(&name).into_owned(),
        flags,
        face_normals_flag: flags & FACE_NORMALS != 0,
        mesh,
    })
}

fn to_f32<const D: usize>(v: Vec<[f64; D]>) -> Vec<[f32; D]> {
    v.into_iter().map(|a| a.map(|x| x as f32)).collect()
}

fn first_non_finite<const D: usize>(v: &[[f32; D]]) -> Option<usize> {
    v.iter().position(|a| !a.iter().all(|x| x.is_finite()))
}
