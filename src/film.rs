//! The film's pixel grid: a window of its pixels, and where the camera samples lie in them.
//!
//! Below everything that renders, estimates or writes an image ([`crate::render`],
//! [`crate::budget`], [`crate::output`], [`crate::compare`], [`crate::assemble`]), so that each
//! of them places samples and crops alike without importing another.

/// A pixel rectangle `[x, x + width) × [y, y + height)` of the full image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Window {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

/// The raster position of camera sample (i, j) of pixel (x, y) with N×N samples:
/// `(x + (i + ½)/N, y + (j + ½)/N)`, computed in f32 as `x + (i + ½)·(1/N)`, the operations of
/// Mitsuba's non-jittered stratified sampler (`validation/mitsuba_whitted.py` traces the same
/// positions; the validation's exact check fails if the two ever differ).
#[inline]
#[must_use]
pub fn cell_centre(x: u32, y: u32, i: u32, j: u32, n: u32) -> (f32, f32) {
    cell_centre_at(i64::from(x), i64::from(y), i, j, n)
}

/// [`cell_centre`] of a pixel anywhere on the film's plane, beyond its edges too (the border
/// `sample_border` samples): the same f32 operations, so a pixel of the film gets the same
/// positions from both.
#[inline]
#[must_use]
pub fn cell_centre_at(x: i64, y: i64, i: u32, j: u32, n: u32) -> (f32, f32) {
    (x as f32 + cell_offset(i, n), y as f32 + cell_offset(j, n))
}

/// The offset `(i + ½)·(1/N)` of cell `i` of `n` in its pixel ([`cell_centre`]).
#[inline]
pub(crate) fn cell_offset(i: u32, n: u32) -> f32 {
    (i as f32 + 0.5) * (1.0 / n as f32)
}
