//! Spectra to RGB, as Mitsuba 3.9.1's RGB variants convert them when a scene is loaded
//! (`core/properties.cpp` `get_texture_impl`, `core/spectrum.cpp` `spectrum_list_to_srgb`).
//!
//! refray renders in RGB; a `<spectrum>` in a scene is turned into one RGB triple at load time,
//! the way Mitsuba's `*_rgb` variants do, which depends on what the value is for
//! ([`SpectrumStyle`]):
//!
//! | value | reflectance | unbounded (conductor `eta`, `k`) | emission |
//! |---|---|---|---|
//! | `value="v"` (uniform) | `v` | `v` | `v · xyz_to_srgb(1, 1, 1)` = `v · (1.204794, 0.948291, 0.908916)` |
//! | `value="λ:v, …"` | `S`, D65-weighted, clipped to `[0, 1]` | `S`, D65-weighted, negatives → 0 | `S`, no D65, negatives → 0 |
//!
//! `S` ([`spectrum_list_to_rgb`]) integrates the piecewise-linear spectrum against the CIE 1931
//! colour matching functions (times the D65 illuminant where weighted) at 1000 wavelengths
//! evenly spaced from 360 to 830 nm, skipping those outside the listed range, normalised so that
//! a unit spectrum has luminance 1, then maps XYZ to linear sRGB (Rec. 709 primaries). The
//! tables are the CIE's 5 nm data as Mitsuba stores them ([`super::cie_tables`]), interpolated
//! linearly. The sums are in f64 as in Mitsuba; the result is rounded to f32 (its `Color3f`).
//!
//! refray's own rule: a spectrum whose wavelengths or values, or whose RGB before the clipping,
//! are beyond f32's range is refused ([`Spectrum::to_rgb`]'s error): in f32 it becomes ∞ or
//! NaN, which clipping would silently turn into white or black.

use glam::DVec3;

use super::cie_tables::{CIE_D65, CIE_SAMPLES, CIE1931_X, CIE1931_Y, CIE1931_Z};
use super::error::echo;

/// Shortest wavelength of the CIE tables, nm.
pub const CIE_MIN: f64 = 360.0;
/// Longest wavelength of the CIE tables, nm.
pub const CIE_MAX: f64 = 830.0;
/// Mitsuba's `MI_CIE_Y_NORMALIZATION`: one over the integral of ȳ, so a unit spectrum has
/// luminance 1.
const CIE_Y_NORMALIZATION: f64 = 1.0 / 106.750_259_399_414_06;
/// Mitsuba's `MI_CIE_D65_NORMALIZATION`: one over the integral of D65 · ȳ.
const CIE_D65_NORMALIZATION: f64 = 1.0 / 98.997_417_518_762_55;
/// Wavelengths at which a spectrum is integrated.
const STEPS: usize = 1000;

/// XYZ → linear sRGB (Rec. 709), Mitsuba's `xyz_to_srgb` (its f32 constants).
const XYZ_TO_SRGB: [[f32; 3]; 3] = [
    [3.240479, -1.537_15, -0.498535],
    [-0.969256, 1.875991, 0.041556],
    [0.055648, -0.204043, 1.057311],
];

/// What a spectral value is for, which decides how Mitsuba's RGB variants convert it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpectrumStyle {
    /// A BSDF reflectance or transmittance: D65-weighted, clipped to `[0, 1]`.
    Reflectance,
    /// A reflectance-style value without bounds (a conductor's `eta`, `k`): D65-weighted,
    /// negatives clamped to 0.
    Unbounded,
    /// An emitter's radiance, intensity or irradiance: not D65-weighted, negatives clamped to 0;
    /// a uniform spectrum becomes `v · xyz_to_srgb(1, 1, 1)`.
    Emission,
}

/// A spectrum as a scene gives it.
#[derive(Clone, Debug, PartialEq)]
pub enum Spectrum {
    /// `value="v"`: the same value at every wavelength.
    Uniform(f64),
    /// `value="λ₁:v₁, λ₂:v₂, …"` (or a `.spd` file): at least two pairs, wavelengths in nm,
    /// strictly increasing; linear in between, nothing outside.
    List {
        wavelengths: Vec<f64>,
        values: Vec<f64>,
    },
}

impl Spectrum {
    /// Parses a `<spectrum value=…>` attribute as Mitsuba does: one number (uniform), or
    /// `λ:v` pairs separated by commas or spaces. The error says what is wrong.
    pub fn parse(text: &str) -> Result<Spectrum, String> {
        let tokens: Vec<&str> = text
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|t| !t.is_empty())
            .collect();
        let number = |s: &str| -> Result<f64, String> {
            let v: f64 = s
                .parse()
                .map_err(|_| format!("could not parse \"{}\" as a number", echo(s)))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(format!("\"{}\" is not a finite number", echo(s)))
            }
        };
        match tokens.as_slice() {
            [] => Err("a <spectrum> value needs a number or wavelength:value pairs".into()),
            [one] if !one.contains(':') => Ok(Spectrum::Uniform(number(one)?)),
            _ => {
                let mut wavelengths = Vec::with_capacity(tokens.len());
                let mut values = Vec::with_capacity(tokens.len());
                for t in &tokens {
                    let Some((w, v)) = t.split_once(':').filter(|(_, v)| !v.contains(':')) else {
                        return Err(format!(
                            "invalid spectrum entry \"{}\" (expected wavelength:value pairs)",
                            echo(t)
                        ));
                    };
                    wavelengths.push(number(w)?);
                    values.push(number(v)?);
                }
                Spectrum::list(wavelengths, values)
            }
        }
    }

    /// Parses a `.spd` file's text: one `wavelength value` pair per line, `#` starts a comment.
    pub fn parse_spd(text: &str) -> Result<Spectrum, String> {
        let mut wavelengths = Vec::new();
        let mut values = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let data = line.split('#').next().unwrap_or("");
            let fields: Vec<&str> = data.split_whitespace().collect();
            match fields.as_slice() {
                [] => {}
                [w, v] => {
                    let parse = |s: &str| {
                        s.parse::<f64>()
                            .ok()
                            .filter(|x| x.is_finite())
                            .ok_or_else(|| {
                                format!("line {}: \"{}\" is not a number", i + 1, echo(s))
                            })
                    };
                    wavelengths.push(parse(w)?);
                    values.push(parse(v)?);
                }
                _ => {
                    return Err(format!(
                        "line {}: expected \"wavelength value\", got {} fields",
                        i + 1,
                        fields.len()
                    ));
                }
            }
        }
        Spectrum::list(wavelengths, values)
    }

    fn list(wavelengths: Vec<f64>, values: Vec<f64>) -> Result<Spectrum, String> {
        if wavelengths.len() < 2 {
            return Err("a spectrum needs at least two wavelength:value pairs".into());
        }
        if let Some(w) = wavelengths.windows(2).find(|w| w[1] <= w[0]) {
            return Err(format!(
                "wavelengths must be strictly increasing ({} is followed by {})",
                w[0], w[1]
            ));
        }
        Ok(Spectrum::List {
            wavelengths,
            values,
        })
    }

    /// The RGB value Mitsuba's RGB variants use for this spectrum in the role `style`.
    ///
    /// # Errors
    /// If a wavelength or value, or the RGB before Mitsuba clips or clamps it, is beyond f32's
    /// range (refray's rule for every number: the RGB variants hold them in f32, where such a
    /// spectrum becomes ∞ or NaN): says which number.
    pub fn to_rgb(&self, style: SpectrumStyle) -> Result<DVec3, String> {
        if let Some(v) = self.numbers().find(|v| !(*v as f32).is_finite()) {
            return Err(format!(
                "{v:e} does not fit in f32, the precision refray renders in (magnitudes up to \
                 {:e})",
                f32::MAX
            ));
        }
        let (rgb, bounded) = match self {
            Spectrum::Uniform(v) => match style {
                SpectrumStyle::Reflectance | SpectrumStyle::Unbounded => {
                    return Ok(DVec3::splat(*v));
                }
                SpectrumStyle::Emission => {
                    let white = uniform_emission_rgb();
                    // Mitsuba: `value * xyz_to_srgb(Color3f(1))`, a Color3f.
                    let rgb = DVec3::new(
                        f64::from((*v as f32) * white[0]),
                        f64::from((*v as f32) * white[1]),
                        f64::from((*v as f32) * white[2]),
                    );
                    if !rgb.is_finite() {
                        // The product in f64, to say what it would be.
                        return Err(rgb_beyond_f32(DVec3::from(white.map(f64::from)) * *v));
                    }
                    (rgb, false)
                }
            },
            Spectrum::List {
                wavelengths,
                values,
            } => match style {
                SpectrumStyle::Reflectance => (unclipped_rgb(wavelengths, values, true), true),
                SpectrumStyle::Unbounded => (unclipped_rgb(wavelengths, values, true), false),
                SpectrumStyle::Emission => {
                    (unclipped_rgb(wavelengths, values, emission_d65()), false)
                }
            },
        };
        if !rgb.as_vec3().is_finite() {
            return Err(rgb_beyond_f32(rgb));
        }
        Ok(clip(rgb, bounded))
    }

    /// Every number the spectrum is given as: its value, or its wavelengths and values.
    fn numbers(&self) -> impl Iterator<Item = f64> + '_ {
        let (a, b): (&[f64], &[f64]) = match self {
            Spectrum::Uniform(v) => (std::slice::from_ref(v), &[]),
            Spectrum::List {
                wavelengths,
                values,
            } => (wavelengths, values),
        };
        a.iter().chain(b).copied()
    }
}

/// Whether emission spectra get D65 weighting: never, but in a build with the `mutations`
/// feature the validation suite's `spectrum_emission_d65` error turns it on for one process
/// (the loader converts spectra as it reads them, before any render setting is applied).
#[cfg(feature = "mutations")]
pub static EMISSION_D65_MUTATION: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

#[inline]
fn emission_d65() -> bool {
    #[cfg(feature = "mutations")]
    {
        EMISSION_D65_MUTATION.load(std::sync::atomic::Ordering::Relaxed)
    }
    #[cfg(not(feature = "mutations"))]
    {
        false
    }
}

/// `xyz_to_srgb(1, 1, 1)` in f32, as Mitsuba computes it: the RGB of a uniform unit emission
/// spectrum (sRGB's white is D65, not the equal-energy spectrum).
#[must_use]
pub fn uniform_emission_rgb() -> [f32; 3] {
    XYZ_TO_SRGB.map(|row| row[0] + row[1] + row[2])
}

/// Linear interpolation in one of the 5 nm tables at wavelength `w` (nm); 0 outside
/// `[CIE_MIN, CIE_MAX]`. Mitsuba's `cie1931_xyz` / `cie_d65` evaluated in f64.
fn table_lookup(table: &[f32; CIE_SAMPLES], w: f64) -> f64 {
    if !(CIE_MIN..=CIE_MAX).contains(&w) {
        return 0.0;
    }
    let t = (w - CIE_MIN) * ((CIE_SAMPLES - 1) as f64 / (CIE_MAX - CIE_MIN));
    let i0 = (t as usize).min(CIE_SAMPLES - 2);
    let w1 = t - i0 as f64;
    let w0 = 1.0 - w1;
    w0 * f64::from(table[i0]) + w1 * f64::from(table[i0 + 1])
}

/// The CIE 1931 colour matching functions (x̄, ȳ, z̄) at `w` nm.
#[must_use]
pub fn cie1931_xyz(w: f64) -> DVec3 {
    DVec3::new(
        table_lookup(&CIE1931_X, w),
        table_lookup(&CIE1931_Y, w),
        table_lookup(&CIE1931_Z, w),
    )
}

/// The D65 illuminant at `w` nm, normalised so that D65 · ȳ integrates to 1.
#[must_use]
pub fn cie_d65(w: f64) -> f64 {
    table_lookup(&CIE_D65, w) * CIE_D65_NORMALIZATION
}

/// XYZ to linear sRGB with Mitsuba's matrix.
#[must_use]
pub fn xyz_to_srgb(xyz: DVec3) -> DVec3 {
    let row =
        |r: [f32; 3]| f64::from(r[0]) * xyz.x + f64::from(r[1]) * xyz.y + f64::from(r[2]) * xyz.z;
    DVec3::new(
        row(XYZ_TO_SRGB[0]),
        row(XYZ_TO_SRGB[1]),
        row(XYZ_TO_SRGB[2]),
    )
}

/// Mitsuba's `spectrum_list_to_srgb` for a piecewise-linear spectrum (wavelengths strictly
/// increasing, at least two): weighted by D65 if `d65`, clipped to `[0, 1]` if `bounded`, else
/// with negatives clamped to 0; rounded to f32. (Mitsuba's named conductor data use
/// `bounded = false, d65 = false`.)
#[must_use]
pub fn spectrum_list_to_rgb(
    wavelengths: &[f64],
    values: &[f64],
    bounded: bool,
    d65: bool,
) -> DVec3 {
    clip(unclipped_rgb(wavelengths, values, d65), bounded)
}

/// Why a spectrum whose RGB is `rgb` is refused.
fn rgb_beyond_f32(rgb: DVec3) -> String {
    format!(
        "a spectrum whose RGB, ({:.5e}, {:.5e}, {:.5e}), does not fit in f32, the precision \
         refray renders in (magnitudes up to {:e})",
        rgb.x,
        rgb.y,
        rgb.z,
        f32::MAX
    )
}

/// [`spectrum_list_to_rgb`] before the RGB is clipped and rounded to f32.
fn unclipped_rgb(wavelengths: &[f64], values: &[f64], d65: bool) -> DVec3 {
    assert!(
        wavelengths.len() >= 2 && wavelengths.len() == values.len(),
        "a spectrum list needs at least two (wavelength, value) pairs"
    );
    let (first, last) = (wavelengths[0], wavelengths[wavelengths.len() - 1]);
    let mut xyz = DVec3::ZERO;
    for i in 0..STEPS {
        let w = CIE_MIN + (i as f64 / (STEPS - 1) as f64) * (CIE_MAX - CIE_MIN);
        if w < first || w > last {
            continue;
        }
        // The interval [w0, w1] holding w: the last index whose wavelength is ≤ w, at most
        // len − 2 (so the last wavelength itself uses the last interval).
        let index = wavelengths[..wavelengths.len() - 1]
            .partition_point(|&x| x <= w)
            .saturating_sub(1);
        let (w0, w1) = (wavelengths[index], wavelengths[index + 1]);
        let (v0, v1) = (values[index], values[index + 1]);
        let v = ((w - w1) * v0 + (w0 - w) * v1) / (w0 - w1);
        let weight = if d65 { cie_d65(w) } else { 1.0 };
        xyz += cie1931_xyz(w) * v * weight;
    }
    xyz *= (CIE_MAX - CIE_MIN) * CIE_Y_NORMALIZATION / STEPS as f64;
    xyz_to_srgb(xyz)
}

/// An RGB clipped to `[0, 1]` if `bounded`, else with negatives clamped to 0; rounded to f32.
fn clip(rgb: DVec3, bounded: bool) -> DVec3 {
    let rgb = if bounded {
        rgb.clamp(DVec3::ZERO, DVec3::ONE)
    } else {
        rgb.max(DVec3::ZERO)
    };
    rgb.as_vec3().as_dvec3()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Expected values computed by Mitsuba 3.9.1 itself (`tests/fixtures/spectra.json`, made by
    /// `validation/spectrum_fixture.py`).
    const FIXTURE: &str = include_str!("../../tests/fixtures/spectra.json");

    fn fixture() -> serde_json::Value {
        serde_json::from_str(FIXTURE).expect("the fixture is JSON")
    }

    fn style(name: &str) -> SpectrumStyle {
        match name {
            "reflectance" => SpectrumStyle::Reflectance,
            "unbounded" => SpectrumStyle::Unbounded,
            "emission" => SpectrumStyle::Emission,
            _ => panic!("unknown style {name}"),
        }
    }

    fn rgb(v: &serde_json::Value) -> DVec3 {
        let a: Vec<f64> = v
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        DVec3::new(a[0], a[1], a[2])
    }

    /// Every spectrum of the fixture converts to Mitsuba's RGB, in every role, to within a few
    /// f32 ulps (Mitsuba evaluates the same sums; only the order of a few additions differs).
    #[test]
    fn conversions_match_mitsuba() {
        let f = fixture();
        let cases = f["spectra"].as_array().unwrap();
        assert!(cases.len() >= 10, "the fixture holds the cases");
        for case in cases {
            let text = case["value"].as_str().unwrap();
            let s = Spectrum::parse(text).unwrap();
            let got = s.to_rgb(style(case["style"].as_str().unwrap())).unwrap();
            let want = rgb(&case["rgb"]);
            let err = (got - want).abs().max_element();
            assert!(
                err <= 4e-7 * want.abs().max_element().max(1.0),
                "{text} as {}: refray {got}, Mitsuba {want}",
                case["style"]
            );
        }
    }

    #[test]
    fn uniform_emission_is_purple_ish() {
        let w = uniform_emission_rgb();
        let want = [1.204794, 0.948291, 0.908916];
        for c in 0..3 {
            assert!((w[c] - want[c]).abs() < 1e-6, "{w:?}");
        }
        let s = Spectrum::Uniform(2.0);
        assert_eq!(s.to_rgb(SpectrumStyle::Reflectance), Ok(DVec3::splat(2.0)));
        assert_eq!(
            s.to_rgb(SpectrumStyle::Emission).unwrap().x,
            f64::from(2.0 * w[0])
        );
    }

    /// A flat spectrum over the whole range with D65 weighting is (almost) sRGB white: D65 is
    /// sRGB's white point. Without the weighting it is the purple-ish uniform emission colour.
    #[test]
    fn flat_spectrum_white_points() {
        let flat = Spectrum::parse("360:1, 830:1").unwrap();
        let r = flat.to_rgb(SpectrumStyle::Unbounded).unwrap();
        assert!((r - DVec3::ONE).abs().max_element() < 2e-3, "{r}");
        let e = flat.to_rgb(SpectrumStyle::Emission).unwrap();
        let w = uniform_emission_rgb();
        assert!((e.x - f64::from(w[0])).abs() < 5e-3, "{e}");
        assert!(e.x > e.y && e.y > e.z);
    }

    #[test]
    fn bad_spectra_are_refused() {
        for bad in [
            "",
            "500:0.5",
            "500:1, 400:2",
            "a:1, b:2",
            "400:1:2, 500:1",
            "x",
        ] {
            assert!(Spectrum::parse(bad).is_err(), "{bad:?} parsed");
        }
        assert_eq!(Spectrum::parse(" 0.25 ").unwrap(), Spectrum::Uniform(0.25));
        assert!(matches!(
            Spectrum::parse("400:0.1 500:0.5,600:0.8").unwrap(),
            Spectrum::List { .. }
        ));
    }

    #[test]
    fn spd_files_parse() {
        let s = Spectrum::parse_spd("# comment\n400 0.5\n  500 1.0 # tail\n\n600 0\n").unwrap();
        assert_eq!(
            s,
            Spectrum::List {
                wavelengths: vec![400.0, 500.0, 600.0],
                values: vec![0.5, 1.0, 0.0]
            }
        );
        assert!(Spectrum::parse_spd("400 1 2\n").is_err());
    }
}
