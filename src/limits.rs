//! Every bound refray puts on what one input may cost, in one place: sizes, counts, depths and
//! file lengths past which input is refused with an error before any resource is spent on it,
//! rather than overflowing an integer, exhausting the stack or memory, or running for ever.
//!
//! Two kinds of limit:
//! - **hard** limits keep refray's own arithmetic and memory sound (an image row index in `u32`,
//!   one stack frame per specular bounce); nothing overrides them;
//! - **default** limits guard against an input that is merely far bigger than anyone meant
//!   (a 3.6-gigapixel film, 10¹⁹ rays); a command-line flag raises them (`--max-pixels`,
//!   `--max-rays`).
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
