//! Every bound refray puts on what one input may cost, in one place: sizes, counts, depths and
//! file lengths past which input is refused with an error before any resource is spent on it,
//! rather than overflowing an integer, exhausting the stack or memory, or running for ever.
//!
//! Two kinds of limit:
//! - **hard** limits keep refray's own arithmetic and memory sound (an image row index in `u32`,
//!   one stack frame per specular bounce); nothing overrides them;
//! - **default** limits guard against an input that is merely far bigger than anyone meant
//!   (a 3.6-gigapixel film, 10¹⁹ rays, 10⁸ instanced triangles); a command-line flag raises
//!   each (`--max-pixels`, `--max-rays`, and for what a scene loads `--max-primitives`,
//!   `--max-texels`, `--max-scene-texels`, carried to the loader as [`LoadLimits`]).
//!
//! Every count a file declares (vertices, triangles, texels, records) is checked against
//! these and against what the file can hold before anything is allocated for it, so a small
//! file that claims, inflates or is instanced to something huge is refused in its header.
//!
//! The README's usage section lists them; keep the two in step.

use std::io::Read;
use std::path::Path;

/// Hard: the largest film `width` or `height`, in pixels. 65 536² pixels still index in `u32`
/// (row-major, `y·width + x`), and the largest films in use are a few times 10⁴ wide.
pub const MAX_FILM_SIDE: u32 = 1 << 16;

/// Default: the most pixels one render (the film, or its `--crop` window) may have, unless
/// `--max-pixels` raises it: 2²⁸ ≈ 268 M pixels, 3.2 GB of float RGB in memory.
pub const DEFAULT_MAX_PIXELS: u64 = 1 << 28;

/// Hard: the most pixels `--max-pixels` may allow, so that every pixel index fits in `u32`.
pub const MAX_PIXELS: u64 = u32::MAX as u64;

/// Hard: the most samples per pixel (`--spp` or the sampler's `sample_count`): 256² = 65 536.
/// N×N is then far inside `u32`, and a pixel's f64 sum of N² samples loses nothing.
pub const MAX_SAMPLES_PER_PIXEL: u32 = 1 << 16;

/// Hard: the most worker threads (`--threads`). Each thread owns a stack sized for `max_depth`
/// ([`stack_bytes`]); past a few hundred threads the machine, not the renderer, is the limit.
pub const MAX_THREADS: usize = 256;

/// Hard: the largest `max_depth` (specular bounces). A bounce is one level of recursion in the
/// integrator, so the render threads' stacks are sized from `max_depth` ([`stack_bytes`]); this
/// keeps that at most about 200 MB of address space per thread in an optimised build (400 MB
/// unoptimised); the stack is committed only as deep as a path actually goes.
pub const MAX_DEPTH: u32 = 100_000;

/// Stack used by one level of the integrator's recursion (one specular bounce), with about 2.5×
/// margin for frames that grow as shading does. Measured as the smallest stack that renders a
/// closed mirror sphere at two depths (the slope between them): 590 bytes per bounce in the
/// release build with refray's own methods, 720 with the method variants, 510–540 in the test
/// profile (opt-level 2) and 1.7 KB unoptimised (`cargo build`).
const STACK_PER_BOUNCE: usize = if cfg!(debug_assertions) { 4096 } else { 2048 };

/// Stack besides the recursion: the thread's own frames, an intersector's traversal, the
/// shading of the deepest bounce. Rust's default thread stack is 2 MiB.
const STACK_BASE: usize = 4 << 20;

/// The stack a render thread needs to trace paths of up to `max_depth` specular bounces.
#[must_use]
pub fn stack_bytes(max_depth: u32) -> usize {
    STACK_BASE + (max_depth as usize).saturating_mul(STACK_PER_BOUNCE)
}

/// Default: the most rays one render may cast, unless `--max-rays` raises it: 10¹¹, one to two
/// hours on two cores at refray's 15–20 Mrays/s. Dielectric splitting doubles the rays per
/// bounce, so a deep `max_depth` about glass can ask for 2⁶⁴ rays per pixel; the render is
/// estimated before it starts ([`crate::budget`]) and stopped if it reaches the limit anyway.
pub const DEFAULT_MAX_RAYS: u64 = 100_000_000_000;

/// Hard: the longest scene file read, in bytes (256 MiB; a 100k-sphere scene is about 15 MB).
/// Larger files and endless ones (`/dev/zero`) are refused after at most this much reading.
pub const MAX_SCENE_FILE_BYTES: u64 = 256 << 20;

/// Hard: the longest mesh file read (OBJ, PLY, serialized), in bytes: 4 GiB, tens of millions
/// of triangles.
pub const MAX_MESH_FILE_BYTES: u64 = 4 << 30;

/// Hard: the most scene text one load reads: the scene file, every file it includes (each
/// time it is included) and every spectrum file, together (256 MiB, as for one scene file).
/// A file included many times is parsed each time, so includes that fan out multiply.
pub const MAX_SCENE_TEXT_BYTES: u64 = MAX_SCENE_FILE_BYTES;

/// Hard: the most `<include>`s one load follows, counted each time a file is included
/// (10 000). Ten files each including the next ten times would otherwise be 10¹⁰ parses.
pub const MAX_INCLUDES: u32 = 10_000;

/// Hard: the most directories `<path>` may put in a scene's search list (each distinct one
/// once): a relative file name is looked for in each.
pub const MAX_SEARCH_DIRS: usize = 256;

/// Hard: the longest `<default>` or `-D` parameter name, in bytes. `$name` substitution tries
/// the names that fit at each `$`, longest first, so this bounds the work per `$`.
pub const MAX_PARAMETER_NAME_BYTES: usize = 128;

/// Default: the most primitives (triangles, spheres, disks, cylinders) a scene may hold after
/// instancing, and the most vertices or triangles one mesh file may declare, unless
/// `--max-primitives` raises it: 2²⁴ ≈ 16.8 M, about 4 GB with the BVH (a flattened triangle
/// costs about 250 bytes). Counted before a mesh is read into memory and before any instance
/// is flattened.
pub const DEFAULT_MAX_PRIMITIVES: u64 = 1 << 24;

/// Hard: the most bytes one shape of a serialized mesh may inflate to, as much as a mesh file
/// may hold ([`MAX_MESH_FILE_BYTES`]). Its header's counts are checked against this, against
/// what its compressed bytes can expand to (DEFLATE's 1032:1) and against the primitive
/// limit before anything is inflated into memory.
pub const MAX_INFLATED_BYTES: u64 = MAX_MESH_FILE_BYTES;

/// Hard: the most mesh attributes (`vertex_*`, `face_*`) one shape's BSDF may read. Each is
/// copied to every corner of every triangle (at most 4 floats a corner), so they count with
/// the triangles.
pub const MAX_SHAPE_ATTRIBUTES: usize = 4;

/// Hard: the largest image side refray decodes, in texels (a texture or an environment map,
/// checked from the header before decoding).
pub const MAX_IMAGE_SIDE: u32 = 1 << 15;

/// Default: the most texels one image file may hold (every part of a multipart EXR counted),
/// unless `--max-texels` raises it: 2²⁵, 384 MiB as linear f32 RGB.
pub const DEFAULT_MAX_TEXELS: u64 = 1 << 25;

/// Default: the most texels all the image files a scene reads may hold together (a bitmap
/// file named by several textures is read and counted once), unless `--max-scene-texels`
/// raises it: 2²⁷, 1.5 GiB as linear f32 RGB.
pub const DEFAULT_MAX_SCENE_TEXELS: u64 = 1 << 27;

/// The longest image file read when images may hold `max_texels` texels: 16 bytes a texel (an
/// uncompressed float RGBA EXR) and 1 MiB of header. A device such as `/dev/zero` named as a
/// texture is refused after that much.
#[must_use]
pub fn max_image_file_bytes(max_texels: u64) -> u64 {
    max_texels.saturating_mul(16).saturating_add(1 << 20)
}

/// The default limits of one scene load, which the command line raises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadLimits {
    /// [`DEFAULT_MAX_PRIMITIVES`], `--max-primitives`.
    pub primitives: u64,
    /// [`DEFAULT_MAX_TEXELS`], `--max-texels`.
    pub texels: u64,
    /// [`DEFAULT_MAX_SCENE_TEXELS`], `--max-scene-texels`.
    pub scene_texels: u64,
}

impl Default for LoadLimits {
    fn default() -> Self {
        Self {
            primitives: DEFAULT_MAX_PRIMITIVES,
            texels: DEFAULT_MAX_TEXELS,
            scene_texels: DEFAULT_MAX_SCENE_TEXELS,
        }
    }
}

/// The most raw pixel bytes an EXR file of `compressed` bytes can expand to under
/// `compression`: the bound a header's claims are checked against before anything is
/// allocated. Deflate (ZIP, PXR24, DWA) expands at most 1032:1; run-length coding 64:1 (two
/// bytes for a run of 128); B44 at most 32:3 (a flat 4 × 4 block of halves in 3 bytes). PIZ's
/// Huffman code with its run-length symbols is bounded here at 2048:1, which real images are
/// far below.
#[must_use]
pub fn exr_max_expansion(compression: exr::compression::Compression) -> u64 {
    use exr::compression::Compression;
    const DEFLATE: u64 = 1032;
    match compression {
        Compression::Uncompressed => 1,
        Compression::RLE => 64,
        Compression::ZIP1 | Compression::ZIP16 | Compression::DWAA(_) | Compression::DWAB(_) => {
            DEFLATE
        }
        // PXR24 first packs 32-bit floats into 24 bits.
        Compression::PXR24 => DEFLATE * 4 / 3 + 1,
        Compression::B44 | Compression::B44A => 11,
        Compression::PIZ => 2048,
        #[allow(unreachable_patterns)]
        _ => 2048,
    }
}

/// Hard: the longest attribute value `$name` substitution may produce, in bytes. Defaults may
/// refer to earlier defaults, so `$a$a` chains double at each step; real values are short.
pub const MAX_SUBSTITUTED_BYTES: usize = 1 << 20;

/// Hard: the most bytes `$name` substitution may add to all of a file's attribute values
/// together (64 MiB), so that a long value used in many places cannot multiply either.
pub const MAX_SUBSTITUTION_GROWTH: usize = 64 << 20;

/// Reads the file at `path` whole, refusing one longer than `max_bytes`: a regular file by its
/// length before reading, anything else (a pipe, a device such as `/dev/zero`) after reading
/// one byte past the limit. The error says what was wrong and the limit.
///
/// # Errors
/// If the file cannot be opened or read, or is longer than `max_bytes`.
pub fn read_bounded(path: &Path, max_bytes: u64) -> Result<Vec<u8>, String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let meta = file.metadata().map_err(|e| e.to_string())?;
    let limit = format!("refray reads at most {} MiB here", max_bytes >> 20);
    if meta.is_dir() {
        return Err("it is a directory".into());
    }
    if meta.is_file() && meta.len() > max_bytes {
        return Err(format!("the file is {} bytes long; {limit}", meta.len()));
    }
    let mut bytes = Vec::with_capacity(if meta.is_file() {
        meta.len() as usize
    } else {
        0
    });
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > max_bytes {
        return Err(format!(
            "it is not a regular file, and it gives more than {max_bytes} bytes; {limit}"
        ));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endless_device_is_refused_after_the_limit() {
        let err = read_bounded(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert!(
            err.contains("not a regular file") && err.contains("at most 1 MiB"),
            "{err}"
        );
    }

    #[test]
    fn a_regular_file_over_the_limit_is_refused_by_its_length() {
        let path = std::env::temp_dir().join(format!("refray-limits-{}", std::process::id()));
        std::fs::write(&path, vec![b'x'; (1 << 20) + 1]).unwrap();
        let over = read_bounded(&path, 1 << 20);
        let at = read_bounded(&path, (1 << 20) + 1);
        std::fs::remove_file(&path).unwrap();
        assert!(over.unwrap_err().contains("1048577 bytes long"));
        assert_eq!(at.unwrap().len(), (1 << 20) + 1);
    }

    #[test]
    fn the_stack_grows_with_max_depth() {
        assert!(stack_bytes(MAX_DEPTH) > stack_bytes(5000));
        assert!(stack_bytes(5000) >= 5000 * STACK_PER_BOUNCE);
    }
}
