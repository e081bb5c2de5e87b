//! Triangle meshes read from Mitsuba's binary mesh formats: `ply` ([`ply`]) and `serialized`
//! ([`serialized`]).
//!
//! This module owns the common in-memory [`Mesh`] both readers produce and the [`MeshError`] they
//! return. A `Mesh` is the file's content in object space, before `to_world`: positions are kept
//! in `f64` (a `double` PLY or serialized file keeps its precision; Mitsuba 3.9.1 rounds every
//! input to `float`), normals, texture coordinates and named attributes in `f32` as Mitsuba
//! stores them. Transforming, normalising normals, flipping texture coordinates
//! (`flip_tex_coords`) and computing missing vertex normals are left to the scene loader, which
//! knows the shape's properties.
//!
//! Both readers take the whole file as a byte slice and never panic: every count read from a file
//! is checked against the bytes that remain, and against the primitive limit
//! ([`ReadLimits::max_elements`]), before anything is allocated for it, so a short file claiming
//! a billion vertices is refused rather than allocated, and so is a small compressed one that
//! would inflate to more than a scene may hold. Attributes no texture reads are not kept
//! ([`ReadLimits::keep_attributes`]).

pub mod ply;
pub mod serialized;

use std::collections::HashSet;
use std::fmt;

/// A named per-vertex or per-face attribute, as Mitsuba's `mesh_attribute` texture looks it up
/// (`vertex_color`, `face_foo`, ...).
#[derive(Clone, Debug, PartialEq)]
pub struct Attribute {
    /// Components per vertex (or face): 1, 3 or 4.
    pub dim: usize,
    /// `dim` values per vertex (or face), interleaved.
    pub values: Vec<f32>,
}

/// An indexed triangle mesh in object space.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<[f64; 3]>,
    /// Per-vertex normals as stored in the file (not normalised).
    pub normals: Option<Vec<[f32; 3]>>,
    /// Per-vertex texture coordinates as stored in the file (not flipped).
    pub uvs: Option<Vec<[f32; 2]>>,
    /// Vertex indices, each `< positions.len()`, in the file's winding order.
    pub triangles: Vec<[u32; 3]>,
    /// Extra attributes named with Mitsuba's `vertex_` / `face_` prefix. A `vertex_` attribute
    /// has one entry per vertex, a `face_` attribute one per triangle (a PLY polygon's values
    /// are repeated for each triangle of its fan).
    pub attributes: Vec<(String, Attribute)>,
    /// Remarks about the file that are not errors: ignored properties, triangulated polygons,
    /// data Mitsuba would discard. The loader may pass them on as scene notes.
    pub notes: Vec<String>,
    /// The names of the file's attributes that were not kept (no texture reads them,
    /// [`ReadLimits::keep_attributes`]), for messages.
    pub skipped_attributes: Vec<String>,
}

/// What a reader may allocate and keep of one mesh file.
#[derive(Clone, Copy, Debug)]
pub struct ReadLimits<'a> {
    /// The most vertices, and the most triangles, the mesh may have: the scene's primitive
    /// limit ([`crate::limits::LoadLimits::primitives`]), checked against the counts the file
    /// declares before anything is read into memory.
    pub max_elements: u64,
    /// The attributes to keep, by their full name (`vertex_color`); `None` keeps them all.
    /// The others are read past and named in [`Mesh::skipped_attributes`].
    pub keep_attributes: Option<&'a HashSet<String>>,
}

impl Default for ReadLimits<'_> {
    fn default() -> Self {
        Self {
            max_elements: crate::limits::DEFAULT_MAX_PRIMITIVES,
            keep_attributes: None,
        }
    }
}

impl ReadLimits<'_> {
    /// Whether the attribute `name` is kept.
    pub(crate) fn keeps(&self, name: &str) -> bool {
        self.keep_attributes.is_none_or(|k| k.contains(name))
    }

    /// Refuses `count` `what`s (vertices, triangles) past [`ReadLimits::max_elements`].
    pub(crate) fn check(&self, count: u64, what: &str) -> Result<(), String> {
        if count > self.max_elements {
            return Err(format!(
                "the mesh has {count} {what}, more than the limit of {} (--max-primitives \
                 raises it)",
                self.max_elements
            ));
        }
        Ok(())
    }
}

impl Mesh {
    /// The attribute called `name`, if the file had it.
    pub fn attribute(&self, name: &str) -> Option<&Attribute> {
        self.attributes
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, a)| a)
    }
}

/// Which reader an error comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    Ply,
    Serialized,
}

/// Where in the file a [`MeshError`] was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Location {
    /// The file as a whole (e.g. it cannot be read, or a mesh-wide check failed).
    File,
    /// A 1-based line of a text file or of a PLY header.
    Line(u64),
    /// A byte offset from the start of the file.
    Byte(u64),
    /// A byte offset into the decompressed data of one shape of a serialized file.
    Decompressed { shape: u32, offset: u64 },
}

/// Why a mesh file could not be read: the format, where, and what was wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MeshError {
    pub format: MeshFormat,
    pub at: Location,
    pub message: String,
}

impl MeshError {
    pub(crate) fn new(format: MeshFormat, at: Location, message: impl Into<String>) -> Self {
        Self {
            format,
            at,
            message: message.into(),
        }
    }
}

impl fmt::Display for MeshError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let format = match self.format {
            MeshFormat::Ply => "PLY",
            MeshFormat::Serialized => "serialized",
        };
        match self.at {
            Location::File => write!(f, "{format} file: {}", self.message),
            Location::Line(l) => write!(f, "{format} file, line {l}: {}", self.message),
            Location::Byte(b) => write!(f, "{format} file, byte {b}: {}", self.message),
            Location::Decompressed { shape, offset } => write!(
                f,
                "{format} file, shape {shape}, byte {offset} of its decompressed data: {}",
                self.message
            ),
        }
    }
}

impl std::error::Error for MeshError {}

/// Reads a whole file for one of the readers, as a [`MeshError`] at [`Location::File`].
pub(crate) fn read_file(path: &std::path::Path, format: MeshFormat) -> Result<Vec<u8>, MeshError> {
    crate::limits::read_bounded(path, crate::limits::MAX_MESH_FILE_BYTES).map_err(|e| {
        MeshError::new(
            format,
            Location::File,
            format!("cannot read {}: {e}", path.display()),
        )
    })
}

// The tests install a counting allocator (the one `unsafe` use) to check that lying counts in
// damaged files cost no large allocation.
#[cfg(test)]
#[allow(unsafe_code)]
mod tests;
