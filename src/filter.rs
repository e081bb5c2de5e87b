//! Reconstruction filters: the weight a camera sample gets in a pixel, as Mitsuba 3.9.1's
//! `box`, `gaussian`, `tent`, `mitchell`, `catmullrom` and `lanczos` `<rfilter>` plugins and
//! its film's splatting define it.
//!
//! Conventions (Mitsuba's `ImageBlock::put` and `hdrfilm::develop`, LLVM variants):
//! - A sample at raster position `s` (pixels, row 0 at the top) splats into every pixel `p`
//!   with `|p − ⌊s⌋| ≤ n` per axis, `n = ⌈r − ½⌉` ([`Filter::reach`]), with the separable
//!   weight `w(p + ½ − s_x) · w(p_y + ½ − s_y)`. A pixel is `Σ w·L / Σ w` over the samples it
//!   receives, or 0 if `Σ w = 0`.
//! - Only samples inside the film exist (Mitsuba's `sample_border` off), so pixels near the
//!   edge see fewer samples; the normalisation makes them the weighted mean of those. With
//!   `sample_border` the samples of the pixels up to [`Filter::border_size`] beyond each edge
//!   exist too, and splat into the film's pixels by the same rule.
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
//!   up to those amounts; refray matches the LLVM one. Below σ ≈ 0.00197 the fit's
//!   coefficients scaled by `σ^−2k` overflow f32 (to +∞ and −∞) and Mitsuba's polynomial is
//!   NaN at every x, so its weights mean nothing; refray
//!   then evaluates the unscaled fit in `(x/σ)²` and 0 beyond `r` (the same curve), so that
//!   such a gaussian keeps its meaning: the sample nearest each pixel's centre, if one is
//!   within `r`.
//! - `tent` (`radius` r, default 1): `max(0, 1 − |x · (1/r)|)` in f32; for a subnormal r,
//!   whose `1/r` overflows, `max(0, 1 − |x|/r)` in f64.
//! - A filter that gives none of the samples within a pixel's reach any weight (narrower than
//!   the samples' spacing: a pixel's N×N samples lie `1/2N` and more from its centre if N is
//!   even) would make every pixel black; [`Filter::weighs_its_samples`] finds it and the
//!   render refuses it.
//! - `mitchell` (`B`, `C`, default ⅓, ⅓) and `catmullrom` (B = 0, C = ½): the Mitchell–
//!   Netravali cubic of radius 2, `(1/6)·((12 − 9B − 6C)|x|³ + (−18 + 12B + 6C)x² + 6 − 2B)`
//!   below 1 and `(1/6)·((−B − 6C)|x|³ + (6B + 30C)x² + (−12B − 48C)|x| + 8B + 24C)` below 2,
//!   with its coefficients in f32; `mitchell` evaluates the polynomials with fused
//!   multiply-adds (Horner), `catmullrom` with separate products and sums, as in Mitsuba.
//!   The coefficients are rounded to f32 as written; Mitsuba's compiled code fuses some of
//!   their products and sums, so for B, C that are not small binary fractions the weights
//!   differ from Mitsuba's by the coefficients' rounding (`catmullrom`'s are exact and its
//!   weights equal Mitsuba's bit for bit). Both have negative lobes: a pixel's weight sum can be small, and its value is still
//!   `Σ w·L / Σ w`, as Mitsuba's film divides.
//! - `lanczos` (`lobes` a, default 3, the radius): `sin(πx)·sin(πx/a) / (πx · πx/a)`, 1 below
//!   f32's ε and 0 beyond `a`; `π|x|` and the quotient in f32, the sines in f64 rounded to f32
//!   (Dr.Jit's f32 sine differs by a few ulps, so the weights agree with Mitsuba's to within
//!   an ulp of the peak weight, not bit for bit).

use crate::film::cell_centre;

/// A film's reconstruction filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Filter {
    /// Each sample counts in its own pixel with weight 1: pixels are plain means.
    Box,
    /// Mitsuba's windowed Gaussian (see the module doc for how it is evaluated).
    Gaussian(Gaussian),
    /// The tent (linear B-spline) `max(0, 1 − |x|/r)`.
    Tent(Tent),
    /// A Mitchell–Netravali cubic of radius 2 (`mitchell`, `catmullrom`).
    Cubic(Cubic),
    /// The Lanczos-windowed sinc with `lobes` lobes (its radius).
    Lanczos { lobes: f32 },
}

/// `mitchell` and `catmullrom`: B, C and the f32 coefficients of the two cubic pieces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cubic {
    pub b: f32,
    pub c: f32,
    /// `x³, x², 1` coefficients on `[0, 1)`.
    inner: [f32; 3],
    /// `x³, x², x, 1` coefficients on `[1, 2)`.
    outer: [f32; 4],
    /// Horner's scheme with fused multiply-adds (`mitchell`), else plain sums of products
    /// (`catmullrom`).
    fused: bool,
}

/// `gaussian`: σ, the radius 4σ and the f32 polynomial Mitsuba evaluates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gaussian {
    pub stddev: f32,
    pub radius: f32,
    /// Coefficients of the polynomial in `x²` (in `(x/σ)²` if `in_stddevs`), lowest order
    /// first.
    coeffs: [f32; REMEZ_EXP_HALF.len()],
    /// σ is so small that the coefficients scaled to it overflow f32 (see
    /// [`Filter::gaussian_with_radius`]): the polynomial is the fit's own, in `(x/σ)²`.
    in_stddevs: bool,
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
    ///
    /// Mitsuba scales the fit's coefficients by `σ^−2k`; below σ ≈ 0.00197 the highest ones
    /// overflow f32 and its polynomial is NaN at every x. For such σ refray evaluates the same
    /// fit in `(x/σ)²` (in f64, rounded to f32), which is the filter Mitsuba's coefficients
    /// describe: nearly 1 at the centre, 0 beyond `r`.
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
        if coeffs.iter().all(|c| c.is_finite()) {
            return Filter::Gaussian(Gaussian {
                stddev,
                radius,
                coeffs,
                in_stddevs: false,
            });
        }
        let mut coeffs = REMEZ_EXP_HALF.map(|fit| fit as f32);
        coeffs[0] -= estrin(Gaussian::squared_stddevs(radius, stddev), &coeffs);
        Filter::Gaussian(Gaussian {
            stddev,
            radius,
            coeffs,
            in_stddevs: true,
        })
    }

    /// `tent` with radius `radius` (> 0); a box if the radius is ½. Below `1/f32::MAX` (a
    /// subnormal radius) Mitsuba's reciprocal `1/r` is infinite and its weights NaN; refray
    /// then divides by `r` in f64 instead ([`Filter::eval`]).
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

    /// `mitchell` with Mitsuba's parameters `B` and `C`.
    #[must_use]
    pub fn new_mitchell(b: f32, c: f32) -> Filter {
        Filter::Cubic(Cubic::new(b, c, true))
    }

    /// `catmullrom`: the Mitchell–Netravali cubic with B = 0, C = ½.
    #[must_use]
    pub fn new_catmull_rom() -> Filter {
        Filter::Cubic(Cubic::new(0.0, 0.5, false))
    }

    /// `lanczos` with `lobes` lobes (≥ 1).
    #[must_use]
    pub fn new_lanczos(lobes: u32) -> Filter {
        Filter::Lanczos {
            lobes: lobes as f32,
        }
    }

    /// The filter's radius in pixels.
    #[must_use]
    pub fn radius(&self) -> f32 {
        match self {
            Filter::Box => BOX_RADIUS,
            Filter::Gaussian(g) => g.radius,
            Filter::Tent(t) => t.radius,
            Filter::Cubic(_) => CUBIC_RADIUS,
            Filter::Lanczos { lobes } => *lobes,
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

    /// Mitsuba's `border_size`, `⌈r − ½ − 2·RayEpsilon⌉` in f32 (`RayEpsilon = 1500·2⁻²⁴`),
    /// at least 0: how many pixels beyond each edge of the film `sample_border` traces samples
    /// in (0 for the box and any filter of radius ½). It is [`Filter::reach`] except where
    /// `r − ½` lies within `2·RayEpsilon` above a whole number, where it is one less.
    #[must_use]
    pub fn border_size(&self) -> u32 {
        /// Mitsuba's `math::RayEpsilon<float>`.
        const MITSUBA_RAY_EPSILON: f32 = 1500.0 / (1u32 << 24) as f32;
        match self {
            Filter::Box => 0,
            f => (f.radius() - 0.5 - 2.0 * MITSUBA_RAY_EPSILON)
                .ceil()
                .max(0.0) as u32,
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
            Filter::Gaussian(g) => g.eval(x),
            Filter::Tent(t) if t.inv_radius.is_finite() => {
                (1.0 - (x * t.inv_radius).abs()).max(0.0)
            }
            Filter::Tent(t) => (1.0 - f64::from(x.abs()) / f64::from(t.radius)).max(0.0) as f32,
            Filter::Cubic(c) => c.eval(x),
            Filter::Lanczos { lobes } => lanczos(x, *lobes),
        }
    }

    /// Whether a pixel inside the film gets any weight from the N×N samples within its
    /// reach: the sum of their weights along an axis is not 0. If it is, every such pixel is
    /// black (`Σ w = 0`) whatever the scene: a filter narrower than the spacing of the
    /// samples, e.g. a tent of radius 0.1 with 2×2 samples, whose samples all lie 0.25 pixels
    /// from the centre.
    #[must_use]
    pub fn weighs_its_samples(&self, n: u32) -> bool {
        let reach = self.reach();
        let mut sum = 0.0f64;
        for q in 0..=2 * reach {
            for i in 0..n {
                let (s, _) = cell_centre(q, 0, i, 0, n);
                sum += f64::from(self.weight(reach, s));
            }
        }
        sum != 0.0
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

impl Gaussian {
    /// `(a/σ)²` in f64, rounded to f32 (0 for `a` = 0 whatever σ).
    fn squared_stddevs(a: f32, stddev: f32) -> f32 {
        let u = f64::from(a) / f64::from(stddev);
        (u * u) as f32
    }

    fn eval(&self, x: f32) -> f32 {
        if !self.in_stddevs {
            return estrin(x * x, &self.coeffs).max(0.0);
        }
        // Beyond r the fit is meaningless (and `(x/σ)²` may be 1e80): the window ends there.
        if x.abs() > self.radius {
            return 0.0;
        }
        estrin(Gaussian::squared_stddevs(x, self.stddev), &self.coeffs).max(0.0)
    }
}

/// The filter as a scene names it, with its parameters: `tent filter (radius 0.1)`.
impl std::fmt::Display for Filter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Filter::Box => write!(f, "box filter"),
            Filter::Gaussian(g) => write!(f, "gaussian filter (stddev {})", g.stddev),
            Filter::Tent(t) => write!(f, "tent filter (radius {})", t.radius),
            Filter::Cubic(c) if !c.fused => write!(f, "catmullrom filter"),
            Filter::Cubic(c) => write!(f, "mitchell filter (B {}, C {})", c.b, c.c),
            Filter::Lanczos { lobes } => write!(f, "lanczos filter ({lobes} lobes)"),
        }
    }
}

/// The radius of the Mitchell–Netravali cubics.
const CUBIC_RADIUS: f32 = 2.0;

impl Cubic {
    fn new(b: f32, c: f32, fused: bool) -> Self {
        Cubic {
            b,
            c,
            inner: [
                12.0 - 9.0 * b - 6.0 * c,
                -18.0 + 12.0 * b + 6.0 * c,
                6.0 - 2.0 * b,
            ],
            outer: [
                -b - 6.0 * c,
                6.0 * b + 30.0 * c,
                -12.0 * b - 48.0 * c,
                8.0 * b + 24.0 * c,
            ],
            fused,
        }
    }

    fn eval(&self, x: f32) -> f32 {
        let x = x.abs();
        if x >= CUBIC_RADIUS {
            return 0.0;
        }
        let (x2, [i3, i2, i0], [o3, o2, o1, o0]) = (x * x, self.inner, self.outer);
        let x3 = x2 * x;
        let p = match (x < 1.0, self.fused) {
            (true, true) => i3.mul_add(x3, i2.mul_add(x2, i0)),
            (false, true) => o3.mul_add(x3, o2.mul_add(x2, o1.mul_add(x, o0))),
            (true, false) => i3 * x3 + i2 * x2 + i0,
            (false, false) => o3 * x3 + o2 * x2 + o1 * x + o0,
        };
        (1.0 / 6.0) * p
    }
}

/// `lanczos` (see the module doc).
fn lanczos(x: f32, lobes: f32) -> f32 {
    let x = x.abs();
    if x < f32::EPSILON / 2.0 {
        return 1.0;
    }
    if x > lobes {
        return 0.0;
    }
    let x1 = std::f32::consts::PI * x;
    let x2 = x1 / lobes;
    let sin = |v: f32| f64::from(v).sin() as f32;
    (sin(x1) * sin(x2)) / (x1 * x2)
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

    /// Below σ ≈ 0.00197 Mitsuba's scaled coefficients overflow; refray's fit in `(x/σ)²` is
    /// the same curve: close to the Gaussian within r, 0 beyond, whatever σ.
    #[test]
    fn a_tiny_gaussian_is_the_same_curve_in_stddevs() {
        let Filter::Gaussian(g) = Filter::new_gaussian(0.002) else {
            unreachable!()
        };
        assert!(!g.in_stddevs && g.coeffs.iter().all(|c| c.is_finite()));
        for stddev in [0.001_96f32, 1e-3, 1e-20, 1e-40, f32::from_bits(1)] {
            let f = Filter::new_gaussian(stddev);
            let Filter::Gaussian(g) = f else {
                unreachable!()
            };
            assert!(g.in_stddevs, "σ {stddev}");
            assert!(
                (f.eval(0.0) - 0.999_25).abs() < 1e-5,
                "σ {stddev}: {}",
                f.eval(0.0)
            );
            for k in 0..=40 {
                // x in standard deviations, as rounded (a subnormal σ has few multiples).
                let x = k as f32 / 10.0 * stddev;
                let u = f64::from(x) / f64::from(stddev);
                let exact = (-u * u / 2.0).exp();
                assert!(
                    (f64::from(f.eval(x)) - exact).abs() < 8e-4,
                    "σ {stddev}, x {x}"
                );
            }
            for x in [f32::from_bits(g.radius.to_bits() + 1), 0.25, 0.5, 2.0] {
                assert_eq!(f.eval(x), 0.0, "σ {stddev}, x {x}");
            }
        }
    }

    #[test]
    fn a_subnormal_tent_is_still_a_tent() {
        let r = 1e-40f32;
        let f = Filter::new_tent(r);
        assert_eq!(f.eval(0.0), 1.0);
        assert!((f.eval(r / 2.0) - 0.5).abs() < 1e-6);
        assert_eq!(f.eval(r), 0.0);
        assert_eq!(f.eval(0.25), 0.0);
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

    /// `mi.load_dict({"type": ...}).eval(x)` in llvm_ad_rgb at k/8 for k = 0..=25, then 1/3,
    /// 2/3, 4/3, 5/3, 2.9, 3.0, 3.1, as bits.
    fn mitsuba_offsets() -> Vec<f32> {
        let mut x: Vec<f32> = (0..=25).map(|k| k as f32 / 8.0).collect();
        x.extend([1.0 / 3.0, 2.0 / 3.0, 4.0 / 3.0, 5.0 / 3.0, 2.9, 3.0, 3.1]);
        x
    }

    #[test]
    fn cubic_weights_are_mitsubas() {
        let mitsuba: [(Filter, [u32; 33]); 3] = [
            (
                Filter::new_mitchell(1.0 / 3.0, 1.0 / 3.0),
                [
                    0x3f638e3a, 0x3f5c238f, 0x3f4838e4, 0x3f2b4e3a, 0x3f08e38f, 0x3ec8f1c8,
                    0x3e831c73, 0x3e0e8e3b, 0x3d638e40, 0x3bae3904, 0xbcc00000, 0xbd1071a1,
                    0xbd0e38c3, 0xbcd7ffcb, 0xbc71c6d2, 0xbb91c6cc, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                    0x3f35ba78, 0x3eb0fcd7, 0xbd06d8ea, 0xbcb96a7b, 0, 0, 0,
                ],
            ),
            (
                Filter::new_mitchell(0.2, 0.4),
                [
                    0x3f6eeeef, 0x3f66c888, 0x3f50eeee, 0x3f314888, 0x3f0bbbbb, 0x3ec85ddb,
                    0x3e7a221b, 0x3df57760, 0x3d08888b, 0xbc82aaa4, 0xbd2ccccc, 0xbd4eaac8,
                    0xbd3bbbfc, 0xbd08cce0, 0xbc955600, 0xbbb11152, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                    0x3f3cae76, 0x3eae758f, 0xbd4a4584, 0xbce89cd6, 0, 0, 0,
                ],
            ),
            (
                Filter::new_catmull_rom(),
                [
                    0x3f800000, 0x3f76c000, 0x3f5e0000, 0x3f3a4000, 0x3f100000, 0x3ec78000,
                    0x3e680000, 0x3dba0000, 0, 0xbd440000, 0xbd900000, 0xbd960000, 0xbd800000,
                    0xbd340000, 0xbcc00000, 0xbbe00000, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x3f471c72,
                    0x3eaaaaab, 0xbd97b400, 0xbd17b456, 0, 0, 0,
                ],
            ),
        ];
        for (f, bits) in mitsuba {
            let Filter::Cubic(cubic) = f else {
                unreachable!()
            };
            for (x, want) in mitsuba_offsets().into_iter().zip(bits) {
                let (got, want) = (f.eval(x), f32::from_bits(want));
                assert_eq!(f.eval(-x), got);
                if !cubic.fused {
                    assert_eq!(got.to_bits(), want.to_bits(), "catmullrom, x {x}");
                    continue;
                }
                // Rounding the coefficients and the Horner steps: a few ε of
                // (1/6)·Σ|k_i|·|x|^i, the sum of the magnitudes the polynomial adds up.
                let ax = f64::from(x.abs());
                let magnitude = if ax < 1.0 {
                    let [k3, k2, k0] = cubic.inner.map(|k| f64::from(k).abs());
                    k3 * ax.powi(3) + k2 * ax * ax + k0
                } else {
                    let [k3, k2, k1, k0] = cubic.outer.map(|k| f64::from(k).abs());
                    k3 * ax.powi(3) + k2 * ax * ax + k1 * ax + k0
                };
                let bound = 4.0 * f64::from(f32::EPSILON) * magnitude / 6.0;
                assert!(
                    (f64::from(got) - f64::from(want)).abs() <= bound,
                    "{f:?}, x {x}: {got} vs Mitsuba {want} (bound {bound:.2e})"
                );
            }
        }
    }

    #[test]
    fn lanczos_weights_are_mitsubas_to_an_ulp_of_the_peak() {
        let mitsuba: [(u32, [u32; 33]); 2] = [
            (
                3,
                [
                    0x3f800000, 0x3f78c24d, 0x3f63db6f, 0x3f43a36a, 0x3f1ba11c, 0x3ee01344,
                    0x3e8a5652, 0x3df6dad1, 0xb2c5ae87, 0xbdade698, 0xbe080f57, 0xbe16ccad,
                    0xbe0a5652, 0xbdd7f00f, 0xbd8ad62b, 0xbcfa6ac4, 0x3245ae87, 0x3ca76acf,
                    0x3cf5eecb, 0x3cf84862, 0x3cc7349a, 0x3c7f8705, 0x3bf109d8, 0x3af0c3c3,
                    0x24a25fc8, 0, 0x3f4f6fe2, 0x3ec2ed53, 0xbe1552a3, 0xbdbf2218, 0x3a990538,
                    0x24a25fc8, 0,
                ],
            ),
            (
                2,
                [
                    0x3f800000, 0x3f77def5, 0x3f609a48, 0x3f3d593b, 0x3f12ba8f, 0x3ecc089f,
                    0x3e70feb8, 0x3dcb732d, 0xb2982cec, 0xbd76263e, 0xbdad8433, 0xbda89f74,
                    0xbd826cf1, 0xbd21569f, 0xbc92addc, 0xbb8d02d1, 0xa65f328a, 0, 0, 0, 0, 0, 0,
                    0, 0, 0, 0x3f4a2b1e, 0x3eaf153f, 0xbdaf153f, 0xbd016349, 0, 0, 0,
                ],
            ),
        ];
        for (lobes, bits) in mitsuba {
            let f = Filter::new_lanczos(lobes);
            assert_eq!((f.radius(), f.reach()), (lobes as f32, lobes));
            for (x, want) in mitsuba_offsets().into_iter().zip(bits) {
                let (got, want) = (f.eval(x), f32::from_bits(want));
                // Dr.Jit's f32 sine and refray's (f64, rounded) differ by a few ulps of the
                // sines, which the quotient magnifies where the weight is small. What reaches a
                // pixel is the weight's absolute error against the peak weight 1: it must stay
                // within an f32 ulp of that peak.
                assert!(
                    (got - want).abs() <= f32::EPSILON,
                    "lanczos {lobes}, x {x}: {got} vs Mitsuba {want}"
                );
            }
        }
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
    fn border_size_is_mitsubas() {
        assert_eq!(Filter::Box.border_size(), 0);
        assert_eq!(Filter::new_tent(0.5).border_size(), 0);
        assert_eq!(Filter::new_tent(0.3).border_size(), 0);
        assert_eq!(Filter::new_tent(1.0).border_size(), 1);
        assert_eq!(Filter::new_gaussian(0.5).border_size(), 2);
        assert_eq!(Filter::new_lanczos(3).border_size(), 3);
        // Just above a whole number of pixels past ½ the border is one less than the reach.
        let tent = Filter::new_tent(1.5001);
        assert_eq!((tent.reach(), tent.border_size()), (2, 1));
        assert_eq!(Filter::new_tent(1.501).border_size(), 2);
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
