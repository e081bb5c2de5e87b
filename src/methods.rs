//! The classic alternatives refray can be asked for, to chart where each method fails
//! (`--offset`, `--sphere`, `--triangle`, `--fresnel`), and the deliberate errors the validation suite uses to prove it
//! catches mistakes (`--mutate`). The defaults are the robust, exact methods; every alternative
//! is switched in exactly one place.

/// How a secondary ray's origin is moved off the surface it starts on.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OffsetMethod {
    /// Past the hit point's rounding-error bound along the geometric normal (pbrt-v4).
    #[default]
    ErrorBound,
    /// A fixed distance along the geometric normal, whatever the scene's scale (the course
    /// report's 1e-3).
    Fixed(f32),
    /// A fixed fraction of the scene's bounding-box diagonal along the geometric normal.
    SceneRelative(f32),
}

/// How rays are intersected with spheres.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SphereMethod {
    /// Haines et al.'s stable quadratic in f64 (see [`crate::shape`]).
    #[default]
    Robust,
    /// The textbook quadratic in f32: `b² − 4ac` and `(−b ± √Δ) / 2a`, which cancels for
    /// spheres that are small or far away (for comparison only).
    Quadratic,
}

/// How rays are intersected with triangles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TriangleMethod {
    /// Woop, Benthin & Wald's watertight test with a conservative `t` error bound.
    #[default]
    Watertight,
    /// Möller & Trumbore's test in f32, which can let rays slip through an edge shared by two
    /// triangles (for comparison only).
    MollerTrumbore,
}

/// The primitive tests of one render. Applied by [`crate::accel::build_with`], the one place
/// where a primitive's test is chosen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct PrimitiveMethods {
    pub sphere: SphereMethod,
    pub triangle: TriangleMethod,
}

/// Which Fresnel reflectance dielectrics and conductors use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FresnelMethod {
    /// The exact unpolarized Fresnel equations (complex IOR for conductors).
    #[default]
    Exact,
    /// Schlick's approximation (for comparison only).
    Schlick,
}

/// A deliberate error, for the validation suite's mutation tests only: each makes refray wrong
/// in one known way so the suite can show that it notices. Never set in normal use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mutation {
    /// Radiance refracted through a dielectric is not scaled by η_ti².
    NoEta2,
    /// Dielectrics are black when hit from behind their normal, like a one-sided BSDF.
    OneSidedDielectric,
    /// Point lights fall off as 1/d instead of 1/d².
    InverseDistanceFalloff,
}

/// The method choices of one render.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Methods {
    pub offset: OffsetMethod,
    #[serde(flatten)]
    pub primitives: PrimitiveMethods,
    pub fresnel: FresnelMethod,
    pub mutation: Option<Mutation>,
}

impl OffsetMethod {
    /// Parses `error-bound`, `fixed` (= `fixed:1e-3`), `fixed:EPS` or `scene:FRACTION`.
    ///
    /// # Errors
    /// A message naming the accepted forms.
    pub fn parse(s: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "{s:?}: expected error-bound, fixed, fixed:EPS or scene:FRACTION (EPS, FRACTION > 0)"
            )
        };
        let positive = |v: &str| {
            v.parse::<f32>()
                .ok()
                .filter(|e| e.is_finite() && *e > 0.0)
                .ok_or_else(bad)
        };
        match s.split_once(':') {
            None if s == "error-bound" => Ok(Self::ErrorBound),
            None if s == "fixed" => Ok(Self::Fixed(1e-3)),
            Some(("fixed", v)) => Ok(Self::Fixed(positive(v)?)),
            Some(("scene", v)) => Ok(Self::SceneRelative(positive(v)?)),
            _ => Err(bad()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offset_methods_parse() {
        assert_eq!(
            OffsetMethod::parse("error-bound"),
            Ok(OffsetMethod::ErrorBound)
        );
        assert_eq!(OffsetMethod::parse("fixed"), Ok(OffsetMethod::Fixed(1e-3)));
        assert_eq!(
            OffsetMethod::parse("scene:1e-5"),
            Ok(OffsetMethod::SceneRelative(1e-5))
        );
        assert!(
            OffsetMethod::parse("fixed:-1")
                .unwrap_err()
                .contains("expected error-bound")
        );
        assert!(OffsetMethod::parse("epsilon").is_err());
    }
}
