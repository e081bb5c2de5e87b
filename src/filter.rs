//! Reconstruction filters: the weight a camera sample gets in a pixel, as Mitsuba 3.9.1's
//! `box`, `gaussian` and `tent` `<rfilter>` plugins and its film's splatting define it.
//!
//! Conventions (Mitsuba's `ImageBlock::put` and `hdrfilm::develop`, LLVM variants):
//! - A sample at raster position `s` (pixels, row 0 at the top) splats into every pixel `p`
//!   with `|p − ⌊s⌋| ≤ n` per axis, `n = ⌈r − ½⌉` ([`Filter::reach`]), with the separable
//!   weight `w(p + ½ − s_x) · w(p_y + ½ − s_y)`. A pixel is `Σ w·L / Σ w` over the samples it
//!   receives, or 0 if `Σ w = 0`.
//! - Only samples inside the film exist (Mitsuba's `sample_border` off), so pixels near the
//!   edge see fewer samples; the normalisation makes them the weighted mean of those.
//! - `box` (radius ½) is a special case: each sample goes to pixel `⌊s⌋` with weight 1. Mitsuba
//!   treats *any* filter of radius exactly ½ as a box (`is_box_filter`), e.g. `tent` with
//!   `radius` 0.5 or `gaussian` with `stddev` 0.125; [`Filter::new_tent`] and
//!   [`Filter::new_gaussian`] do too.
//! - `gaussian` (`stddev` σ, radius 4σ) is evaluated as Mitsuba's CPU variants evaluate it: not
//!   `exp`, but a degree-9 Remez fit of `e^(−y/2)` in `y = x²/σ²`, its constant term lowered so
//!   that the f32 polynomial vanishes at `r`, evaluated in f32 by Estrin's scheme with fused
//!   multiply-adds and clamped at 0. This is what `llvm_ad_rgb` (the validation variant)
//!   computes. Its values differ from the Gaussian by up to 7.5e-4 (`w(0) = 0.99925`) and it is
//!   slightly positive (< 2e-5, rounding noise) just beyond `r`, which the splatting rule above includes.
//!   Mitsuba's CUDA variants use `exp(−x²/2σ²) − exp(−r²/2σ²)` instead, and its scalar variants
//!   a 31-step table of the same function, so Mitsuba's own images differ between variants by
//!   up to those amounts; refray matches the LLVM one.
//! - `tent` (`radius` r, default 1): `max(0, 1 − |x · (1/r)|)` in f32.

/// A film's reconstruction filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Filter {
    /// Each sample counts in its own pixel with weight 1: pixels are plain means.
    Box,
    /// Mitsuba's windowed Gaussian (see the module doc for how it is evaluated).
    Gaussian(Gaussian),
    /// The tent (linear B-spline) `max(0, 1 − |x|/r)`.
    Tent(Tent),
}

/// `gaussian`: σ, the radius 4σ and the f32 polynomial Mitsuba evaluates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gaussian {
    pub stddev: f32,
    pub radius: f32,
    /// Coefficients of the polynomial in `x²`, lowest order first.
    coeffs: [f32; REMEZ_EXP_HALF.len()],
}

/// `tent`: its radius and the f32 reciprocal Mitsuba multiplies by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tent {
    pub radius: f32,
    inv_radius: f32,
}

/// Mitsuba's minimax (Remez) fit of `e^(−y/2)` on `y ∈ [0, 16]`, degree 9 (`gaussian.cpp`):
/// the Gaussian of unit σ out to 4σ, in powers of `y = x²`.
const REMEZ_EXP_HALF: [f64; 10] = [
    9.992604880e-1,
    -4.977025247e-1,
    1.222248550e-1,
    -1.932406282e-2,
    2.136713061e-3,
    -1.679873860e-4,
    9.202145248e-6,
    -3.329417433e-7,
    7.128382794e-9,
    -6.821193280e-11,
];

/// The gaussian's radius in standard deviations (Mitsuba cuts it off at 4σ).
const GAUSSIAN_RADIUS_IN_STDDEVS: f32 = 4.0;

/// The radius of the box filter, and of any filter Mitsuba treats as one.
pub const BOX_RADIUS: f32 = 0.5;

/// `Σ c_i y^i` by Estrin's scheme in f32 with fused multiply-adds, the operation order of
/// Dr.Jit's `estrin_impl` (pairs `c_2i + y·c_2i+1`, then in `y²` the same, and so on).
fn estrin(y: f32, coeffs: &[f32; 10]) -> f32 {
    let y2 = y * y;
    let y4 = y2 * y2;
    let y8 = y4 * y4;
    let p: [f32; 5] = std::array::from_fn(|i| y.mul_add(coeffs[2 * i + 1], coeffs[2 * i]));
    let q0 = y2.mul_add(p[1], p[0]);
    let q1 = y2.mul_add(p[3], p[2]);
    let r0 = y4.mul_add(q1, q0);
    y8.mul_add(p[4], r0)
}

impl Filter {
    /// `gaussian` with standard deviation `stddev` (> 0); a box if its radius is ½.
    #[must_use]
    pub fn new_gaussian(stddev: f32) -> Filter {
        let radius = GAUSSIAN_RADIUS_IN_STDDEVS * stddev;
        if radius == BOX_RADIUS {
            return Filter::Box;
        }
        Filter::gaussian_with_radius(stddev, radius)
    }

    /// Mitsuba's gaussian fit cut off at `radius` instead of 4σ: a deliberate error for the
    /// validation suite (and the constructor [`Filter::new_gaussian`] builds on).
    pub(crate) fn gaussian_with_radius(stddev: f32, radius: f32) -> Filter {
        // Scale the fit to σ in f64, round each coefficient to f32, then lower the constant
        // term by the f32 polynomial's value at r, so that it reaches 0 there (as Mitsuba).
        let var = f64::from(stddev) * f64::from(stddev);
        let mut scale = 1.0;
        let mut coeffs = [0.0f32; 10];
        for (c, fit) in coeffs.iter_mut().zip(REMEZ_EXP_HALF) {
            *c = (fit * scale) as f32;
            scale /= var;
        }
        coeffs[0] -= estrin(radius * radius, &coeffs);
        Filter::Gaussian(Gaussian {
            stddev,
            radius,
            coeffs,
        })
    }

    /// `tent` with radius `radius` (> 0); a box if the radius is ½.
    #[must_use]
    pub fn new_tent(radius: f32) -> Filter {
        if radius == BOX_RADIUS {
            return Filter::Box;
        }
        Filter::Tent(Tent {
            radius,
            inv_radius: 1.0 / radius,
        })
    }

    /// The filter's radius in pixels.
    #[must_use]
    pub fn radius(&self) -> f32 {
        match self {
            Filter::Box => BOX_RADIUS,
            Filter::Gaussian(g) => g.radius,
            Filter::Tent(t) => t.radius,
        }
    }

    /// `n = ⌈r − ½⌉`: a sample in pixel `q` splats into the pixels `q − n ..= q + n` along
    /// each axis (0 for the box), so a pixel sees the samples of its neighbours up to `n`
    /// pixels away.
    #[must_use]
    pub fn reach(&self) -> u32 {
        match self {
            Filter::Box => 0,
            // Radii are validated finite and positive, far below u32::MAX.
            f => (f.radius() - 0.5).ceil().max(0.0) as u32,
        }
    }

    /// The weight of a sample at offset `x` (pixels) from a pixel centre, along one axis.
    #[must_use]
    pub fn eval(&self, x: f32) -> f32 {
        match self {
            Filter::Box => {
                if (-BOX_RADIUS..BOX_RADIUS).contains(&x) {
                    1.0
                } else {
                    0.0
                }
            }
            Filter::Gaussian(g) => estrin(x * x, &g.coeffs).max(0.0),
            Filter::Tent(t) => (1.0 - (x * t.inv_radius).abs()).max(0.0),
        }
    }

    /// The weight along one axis of a sample at raster coordinate `s` in pixel `p`: 0 outside
    /// the splat footprint `|p − ⌊s⌋| ≤ n`, else `w(p + ½ − s)` with the offset in f32 as
    /// Mitsuba computes it.
    #[must_use]
    pub fn weight(&self, p: u32, s: f32) -> f32 {
        let cell = f64::from(s.floor());
        if (f64::from(p) - cell).abs() > f64::from(self.reach()) {
            return 0.0;
        }
        self.eval(((f64::from(p) + 0.5) - f64::from(s)) as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Offsets at which Mitsuba 3.9.1 (`llvm_ad_rgb`) was asked for the gaussian's weight:
    /// k/8 for k = 0..=20, then 1/3, 2/3, 4/3, 5/3, 2.0000002, 2.1, 2.3, 2.5.
    fn offsets() -> Vec<f32> {
        let mut x: Vec<f32> = (0..=20).map(|k| k as f32 / 8.0).collect();
        x.extend([
            1.0 / 3.0,
            2.0 / 3.0,
            4.0 / 3.0,
            5.0 / 3.0,
            2.000_000_2,
            2.1,
            2.3,
            2.5,
        ]);
        x
    }

    #[test]
    fn gaussian_weights_are_mitsubas_bit_for_bit() {
        // `mi.load_dict({"type": "gaussian", "stddev": σ}).eval(x)` in llvm_ad_rgb, as bits.
        let mitsuba: [(f32, [u32; 29]); 2] = [
            (
                0.5,
                [
                    0x3f7fcea9, 0x3f77f70e, 0x3f61d5ae, 0x3f4135d5, 0x3f1b3e8a, 0x3eea4699,
                    0x3ea6031f, 0x3e5d0251, 0x3e0a3315, 0x3da244a5, 0x3d32998c, 0x3cb7d67a,
                    0x3c304334, 0x3b9b690d, 0x3af1941f, 0x3a0f33fa, 0x36000000, 0, 0, 0, 0,
                    0x3f4cf25e, 0x3ed25329, 0x3ce7285b, 0x3b66c5ab, 0, 0, 0, 0,
                ],
            ),
            (
                0.3,
                [
                    0x3f7fcfc5, 0x3f6a9bf4, 0x3f34e26b, 0x3eea48d4, 0x3e7ee6f5, 0x3de91d73,
                    0x3d32aba8, 0x3c635ff2, 0x3b67de00, 0x3a1149c4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                    0, 0x3f0a0ccf, 0x3dacbd82, 0, 0, 0, 0, 0, 0,
                ],
            ),
        ];
        for (stddev, bits) in mitsuba {
            let f = Filter::new_gaussian(stddev);
            for (x, want) in offsets().into_iter().zip(bits) {
                let got = f.eval(x);
                assert_eq!(
                    got.to_bits(),
                    want,
                    "σ {stddev}, x {x}: {got} vs Mitsuba {}",
                    f32::from_bits(want)
                );
            }
        }
    }

    #[test]
    fn gaussian_is_close_to_the_true_gaussian() {
        let f = Filter::new_gaussian(0.5);
        for k in 0..=40 {
            let x = k as f32 / 20.0;
            let exact = (-f64::from(x * x) / (2.0 * 0.25)).exp();
            assert!((f64::from(f.eval(x)) - exact).abs() < 8e-4, "x {x}");
        }
    }

    #[test]
    fn tent_weights() {
        let f = Filter::new_tent(1.3);
        assert_eq!(f.eval(0.0), 1.0);
        assert_eq!(f.eval(1.3), 0.0);
        assert_eq!(f.eval(-2.0), 0.0);
        assert!((f.eval(0.65) - 0.5).abs() < 1e-7);
        assert_eq!(f.eval(0.4), f.eval(-0.4));
    }

    #[test]
    fn radius_one_half_is_a_box_as_in_mitsuba() {
        assert_eq!(Filter::new_tent(0.5), Filter::Box);
        assert_eq!(Filter::new_gaussian(0.125), Filter::Box);
        assert_eq!(Filter::Box.reach(), 0);
    }

    #[test]
    fn reach_is_the_coalesced_footprint() {
        assert_eq!(Filter::new_gaussian(0.5).reach(), 2);
        assert_eq!(Filter::new_tent(1.0).reach(), 1);
        assert_eq!(Filter::new_tent(1.3).reach(), 1);
        assert_eq!(Filter::new_tent(1.6).reach(), 2);
        assert_eq!(Filter::new_tent(0.3).reach(), 0);
    }

    #[test]
    fn weight_uses_the_footprint_of_the_samples_pixel() {
        let f = Filter::new_gaussian(0.5);
        // Beyond r the f32 polynomial is rounding noise (Mitsuba's too: positive at places
        // up to 2.0038), far below the weights that matter.
        for k in 1..=500 {
            let x = 2.0 + k as f32 * 1e-3;
            assert!((0.0..2e-5).contains(&f.eval(x)), "x {x}: {}", f.eval(x));
        }
        assert_eq!(f.weight(0, 2.5), f.eval(-2.0));
        assert_eq!(f.weight(0, 3.0), 0.0); // ⌊s⌋ = 3 > n = 2
        assert_eq!(f.weight(5, 5.5), f.eval(0.0));
    }
}
