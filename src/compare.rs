//! Image comparison for renderer variants tested against refray's references: error metrics,
//! a false-colour difference image, and pass/fail thresholds.
//!
//! Metrics are over all pixels and the three channels of linear RGB:
//! - `mae`: mean |t − r|; `rmse`: √mean (t − r)²; `max_abs`: max |t − r|;
//! - `rel_mse`: mean (t − r)² / (r² + c), the relative MSE of Rousselle et al., with the offset
//!   c = [`rel_mse_offset`] (defined in `conventions.json`, which the Python scripts read too)
//!   keeping black reference pixels from dominating;
//! - `psnr`: 10·log₁₀(peak² / MSE) with `peak` the reference's largest value (∞ when equal);
//! - `fraction_over`: the fraction of pixels where any channel differs by more than
//!   `tolerance_abs + tolerance_rel·|r|`.
//!
//! Images are placed by their EXR windows: crop tiles of one display window are compared where
//! their data windows overlap ([`overlap`]), and locations are in display coordinates.

use glam::Vec3;

use crate::film::Window;
use crate::render::Image;

/// An image as an EXR places it: its pixels, its data window, and the display window's size.
#[derive(Clone, Copy, Debug)]
pub struct Placed<'a> {
    pub image: &'a Image,
    pub window: Window,
    pub full: (u32, u32),
}

/// The parts of `test` and `reference` over their common pixels, and where that lies in the
/// display window.
///
/// # Errors
/// If the display windows differ in size, or the data windows share no pixel.
pub fn overlap(test: Placed<'_>, reference: Placed<'_>) -> Result<(Image, Image, Window), String> {
    if test.full != reference.full {
        return Err(format!(
            "image sizes differ: test is {}×{}, reference is {}×{}",
            test.full.0, test.full.1, reference.full.0, reference.full.1
        ));
    }
    let (a, b) = (test.window, reference.window);
    let x0 = a.x.max(b.x);
    let y0 = a.y.max(b.y);
    let x1 = (u64::from(a.x) + u64::from(a.width)).min(u64::from(b.x) + u64::from(b.width));
    let y1 = (u64::from(a.y) + u64::from(a.height)).min(u64::from(b.y) + u64::from(b.height));
    if x1 <= u64::from(x0) || y1 <= u64::from(y0) {
        return Err(format!(
            "the images cover different pixels: test {}×{} at ({}, {}), reference {}×{} at ({}, {}) \
             of the {}×{} image; nothing to compare",
            a.width, a.height, a.x, a.y, b.width, b.height, b.x, b.y, test.full.0, test.full.1
        ));
    }
    let common = Window {
        x: x0,
        y: y0,
        width: (x1 - u64::from(x0)) as u32,
        height: (y1 - u64::from(y0)) as u32,
    };
    let cut = |p: Placed<'_>| {
        let pixels = (0..common.height)
            .flat_map(|y| {
                (0..common.width)
                    .map(move |x| (common.x + x - p.window.x, common.y + y - p.window.y))
            })
            .map(|(x, y)| p.image.get(x, y))
            .collect();
        Image {
            width: common.width,
            height: common.height,
            pixels,
        }
    };
    Ok((cut(test), cut(reference), common))
}

/// The denominator offset of the relative MSE (defined in `conventions.json`).
#[must_use]
pub fn rel_mse_offset() -> f64 {
    crate::conventions::get().rel_mse_offset
}

/// Per-pixel tolerance used by `fraction_over`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Tolerance {
    pub abs: f64,
    pub rel: f64,
}

/// The metrics of one comparison.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Metrics {
    pub mae: f64,
    pub rmse: f64,
    pub rel_mse: f64,
    pub psnr: f64,
    pub max_abs: f64,
    /// Where `max_abs` occurs (x, y).
    pub max_abs_at: (u32, u32),
    pub fraction_over: f64,
    pub pixels_over: u64,
    pub tolerance: Tolerance,
    /// Pixels left out of every metric (`compare --trust-margin`: the reference's map says a
    /// correct renderer may differ there); the metrics are over the others.
    pub excluded: u64,
}

/// Why two images cannot be compared.
#[derive(Debug, PartialEq)]
pub enum CompareError {
    SizeMismatch {
        test: (u32, u32),
        reference: (u32, u32),
    },
    NonFinite {
        which: &'static str,
        x: u32,
        y: u32,
        channel: char,
        value: f32,
    },
}

impl std::fmt::Display for CompareError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CompareError::SizeMismatch { test, reference } => write!(
                f,
                "image sizes differ: test is {}×{}, reference is {}×{}",
                test.0, test.1, reference.0, reference.1
            ),
            CompareError::NonFinite {
                which,
                x,
                y,
                channel,
                value,
            } => {
                write!(
                    f,
                    "{which} image has a non-finite value {value} at pixel ({x}, {y}), channel {channel}"
                )
            }
        }
    }
}

impl std::error::Error for CompareError {}

/// The first NaN or infinite value in `img`, if any.
fn check_finite(img: &Image, which: &'static str) -> Result<(), CompareError> {
    for (i, p) in img.pixels.iter().enumerate() {
        for (c, &v) in p.to_array().iter().enumerate() {
            if !v.is_finite() {
                let (x, y) = (i as u32 % img.width, i as u32 / img.width);
                return Err(CompareError::NonFinite {
                    which,
                    x,
                    y,
                    channel: ['R', 'G', 'B'][c],
                    value: v,
                });
            }
        }
    }
    Ok(())
}

/// Compares `test` against `reference`.
///
/// # Errors
/// If the sizes differ or either image holds NaN or ±∞ (the location is reported).
pub fn compare(
    test: &Image,
    reference: &Image,
    tolerance: Tolerance,
) -> Result<Metrics, CompareError> {
    compare_except(test, reference, tolerance, None)
}

/// [`compare`] over the pixels not marked in `excluded` (row-major, one flag per pixel).
///
/// # Errors
/// As [`compare`]; `excluded` of another length is a size mismatch.
pub fn compare_except(
    test: &Image,
    reference: &Image,
    tolerance: Tolerance,
    excluded: Option<&[bool]>,
) -> Result<Metrics, CompareError> {
    if excluded.is_some_and(|e| e.len() != reference.pixels.len()) {
        return Err(CompareError::SizeMismatch {
            test: (test.width, test.height),
            reference: (reference.width, reference.height),
        });
    }
    if (test.width, test.height) != (reference.width, reference.height) {
        return Err(CompareError::SizeMismatch {
            test: (test.width, test.height),
            reference: (reference.width, reference.height),
        });
    }
    check_finite(test, "test")?;
    check_finite(reference, "reference")?;
    let (mut sum_abs, mut sum_sq, mut sum_rel) = (0.0f64, 0.0f64, 0.0f64);
    let (mut max_abs, mut max_at, mut over, mut peak) = (0.0f64, (0, 0), 0u64, 0.0f64);
    let offset = rel_mse_offset();
    let mut left_out = 0u64;
    for (i, (t, r)) in test.pixels.iter().zip(&reference.pixels).enumerate() {
        if excluded.is_some_and(|e| e[i]) {
            left_out += 1;
            continue;
        }
        let mut pixel_over = false;
        for c in 0..3 {
            let (tv, rv) = (f64::from(t[c]), f64::from(r[c]));
            let d = tv - rv;
            sum_abs += d.abs();
            sum_sq += d * d;
            sum_rel += d * d / (rv * rv + offset);
            peak = peak.max(rv.abs());
            if d.abs() > max_abs {
                max_abs = d.abs();
                max_at = (i as u32 % test.width, i as u32 / test.width);
            }
            pixel_over |= d.abs() > tolerance.abs + tolerance.rel * rv.abs();
        }
        over += u64::from(pixel_over);
    }
    let kept = test.pixels.len() - left_out as usize;
    let n = (kept * 3).max(1) as f64;
    let mse = sum_sq / n;
    let psnr = if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (peak.max(1e-30).powi(2) / mse).log10()
    };
    Ok(Metrics {
        mae: sum_abs / n,
        rmse: mse.sqrt(),
        rel_mse: sum_rel / n,
        psnr,
        max_abs,
        max_abs_at: max_at,
        fraction_over: over as f64 / kept.max(1) as f64,
        pixels_over: over,
        tolerance,
        excluded: left_out,
    })
}

/// A false-colour map of the per-pixel largest channel difference |t − r|, scaled so that
/// `scale` (e.g. the tolerance or the maximum error) is the top of the colour ramp
/// (black → blue → magenta → yellow → white); returned as linear RGB in [0, 1]. With a `scale`
/// of 0 (or below) every differing pixel is white and only equal ones are black.
#[must_use]
pub fn difference_image(test: &Image, reference: &Image, scale: f64) -> Image {
    difference_image_except(test, reference, scale, None)
}

/// The colour [`difference_image_except`] paints the excluded pixels: cyan, outside the ramp.
pub const EXCLUDED_COLOUR: Vec3 = Vec3::new(0.0, 0.8, 0.8);

/// [`difference_image`], with the pixels marked in `excluded` painted [`EXCLUDED_COLOUR`].
#[must_use]
pub fn difference_image_except(
    test: &Image,
    reference: &Image,
    scale: f64,
    excluded: Option<&[bool]>,
) -> Image {
    let ramp = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(0.05, 0.05, 0.6),
        Vec3::new(0.7, 0.05, 0.6),
        Vec3::new(1.0, 0.8, 0.05),
        Vec3::new(1.0, 1.0, 1.0),
    ];
    let pixels = test
        .pixels
        .iter()
        .zip(&reference.pixels)
        .enumerate()
        .map(|(i, (t, r))| {
            if excluded.is_some_and(|e| e[i]) {
                return EXCLUDED_COLOUR.powf(2.2);
            }
            let d = f64::from((*t - *r).abs().max_element());
            let x = if scale > 0.0 {
                (d / scale).clamp(0.0, 1.0) as f32
            } else if d > 0.0 {
                1.0
            } else {
                0.0
            };
            let s = x * (ramp.len() - 1) as f32;
            let i = (s as usize).min(ramp.len() - 2);
            let c = ramp[i].lerp(ramp[i + 1], s - i as f32);
            // The ramp is designed in display values; linearize for the sRGB encoder.
            c.powf(2.2)
        })
        .collect();
    Image {
        width: test.width,
        height: test.height,
        pixels,
    }
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;

    fn img(vals: &[f32]) -> Image {
        Image {
            width: vals.len() as u32,
            height: 1,
            pixels: vals.iter().map(|&v| Vec3::splat(v)).collect(),
        }
    }

    #[test]
    fn metrics_of_a_known_difference() {
        let tol = Tolerance {
            abs: 0.05,
            rel: 0.0,
        };
        let m = compare(
            &img(&[1.0, 0.5, 0.0, 0.0]),
            &img(&[1.0, 0.4, 0.0, 0.0]),
            tol,
        )
        .unwrap();
        // One pixel of four differs by 0.1 in every channel, against a reference of 0.4.
        let d2 = 0.1f64 * 0.1;
        assert_abs_diff_eq!(m.mae, 0.1 / 4.0, epsilon = 1e-7);
        assert_abs_diff_eq!(m.rmse, (d2 / 4.0).sqrt(), epsilon = 1e-7);
        assert_abs_diff_eq!(
            m.rel_mse,
            d2 / (0.4 * 0.4 + rel_mse_offset()) / 4.0,
            epsilon = 1e-6
        );
        assert_abs_diff_eq!(m.max_abs, 0.1, epsilon = 1e-6);
        assert_eq!(m.max_abs_at, (1, 0));
        assert_eq!(m.pixels_over, 1);
        assert_abs_diff_eq!(m.psnr, 10.0 * (1.0 / (d2 / 4.0)).log10(), epsilon = 1e-4);
    }

    #[test]
    fn a_zero_scale_shows_every_difference() {
        let d = difference_image(&img(&[1.0, 0.5]), &img(&[1.0, 0.4]), 0.0);
        assert_eq!(d.pixels[0], Vec3::ZERO);
        assert_eq!(d.pixels[1], Vec3::ONE);
    }

    #[test]
    fn tiles_are_compared_where_they_overlap() {
        let row = |x: u32, vals: &[f32]| {
            (
                img(vals),
                Window {
                    x,
                    y: 0,
                    width: vals.len() as u32,
                    height: 1,
                },
            )
        };
        let (a, wa) = row(0, &[1.0, 2.0, 3.0]);
        let (b, wb) = row(1, &[2.0, 3.5]);
        let place = |image, window| Placed {
            image,
            window,
            full: (4, 1),
        };
        let (t, r, common) = overlap(place(&a, wa), place(&b, wb)).unwrap();
        assert_eq!((common.x, common.width), (1, 2));
        assert_eq!((t.pixels[1].x, r.pixels[1].x), (3.0, 3.5));
        let (c, wc) = row(3, &[1.0]);
        let e = overlap(place(&a, wa), place(&c, wc)).unwrap_err();
        assert!(e.contains("nothing to compare"), "{e}");
        let other = Placed {
            image: &c,
            window: wc,
            full: (5, 1),
        };
        assert!(
            overlap(place(&a, wa), other)
                .unwrap_err()
                .contains("sizes differ")
        );
    }

    #[test]
    fn identical_images_have_infinite_psnr() {
        let m = compare(
            &img(&[0.3, 0.2]),
            &img(&[0.3, 0.2]),
            Tolerance { abs: 0.0, rel: 0.0 },
        )
        .unwrap();
        assert_eq!((m.mae, m.pixels_over, m.psnr), (0.0, 0, f64::INFINITY));
    }

    #[test]
    fn mismatches_and_nan_are_errors_that_say_where() {
        let tol = Tolerance { abs: 0.0, rel: 0.0 };
        assert!(matches!(
            compare(&img(&[1.0]), &img(&[1.0, 2.0]), tol),
            Err(CompareError::SizeMismatch { .. })
        ));
        let e = compare(&img(&[1.0, f32::NAN]), &img(&[1.0, 2.0]), tol).unwrap_err();
        assert_eq!(
            e.to_string(),
            "test image has a non-finite value NaN at pixel (1, 0), channel R"
        );
        let e = compare(&img(&[1.0, 2.0]), &img(&[f32::INFINITY, 2.0]), tol).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("reference image has a non-finite value inf at pixel (0, 0)")
        );
    }
}
