//! The one seam for method variants: the classic alternatives refray can be asked for, to chart
//! where each method fails (`--anchor`, `--offset`, `--sphere`, `--triangle`, `--fresnel`), and, in builds
//! with the `mutations` feature only, the deliberate errors the validation suite uses to prove it
//! catches mistakes (`--mutate`).
//!
//! The defaults are the robust, exact methods, and a default render never sees this module's
//! types on its hot path: [`Methods::build_intersector`] injects the chosen primitive tests where
//! the intersector is built ([`crate::accel::RobustTests`] unless a classic test is asked for),
//! and [`Methods::policy`] hands the integrator its transport policy as one small type
//! ([`crate::integrator::Robust`], zero-sized, unless an alternative is asked for; then
//! [`Variants`]). Nothing below this module imports it; the job ([`crate::job`]) applies it.

use glam::Vec3;

use crate::accel::{self, AccelKind, Intersector, PrimitiveTests};
use crate::fresnel::{
    DielectricFresnel, FresnelModel, fresnel_conductor, fresnel_dielectric, schlick_conductor,
    schlick_dielectric,
};
use crate::integrator::Policy;
use crate::ray::{Ray, offset_ray_origin};
use crate::scene::{Interaction, Scene};
use crate::shape::{Aabb, PrimHit, Primitive, TriRay};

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

/// Where the scene's coordinates are rounded to f32 (`--anchor`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AnchorMethod {
    /// Relative to the scene's anchor, a point near its geometry.
    #[default]
    Auto,
    /// In world coordinates, as f32 renderers hold a scene (for comparison only).
    Off,
}

impl AnchorMethod {
    fn is_auto(&self) -> bool {
        *self == Self::Auto
    }

    /// The loader's policy.
    #[must_use]
    pub fn policy(self) -> crate::scene::anchor::AnchorPolicy {
        match self {
            Self::Auto => crate::scene::anchor::AnchorPolicy::Auto,
            Self::Off => crate::scene::anchor::AnchorPolicy::Off,
        }
    }
}

/// How rays are intersected with spheres.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SphereMethod {
    /// Haines et al.'s stable quadratic in f64.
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

/// The primitive tests of one render; as [`PrimitiveTests`], the classic ones where asked for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct PrimitiveMethods {
    pub sphere: SphereMethod,
    pub triangle: TriangleMethod,
}

// Not `RobustTests`, so the BVH runs these primitive by primitive (`accel::replays_robust`).
impl PrimitiveTests for PrimitiveMethods {
    #[inline]
    fn intersect(&self, prim: &Primitive, ray: &Ray, pre: &TriRay, t_max: f32) -> Option<PrimHit> {
        match (prim, self.sphere, self.triangle) {
            (Primitive::Sphere(s), SphereMethod::Quadratic, _) => s.intersect_quadratic(ray, t_max),
            (Primitive::Triangle(t), _, TriangleMethod::MollerTrumbore) => {
                t.intersect_moller_trumbore(ray, t_max)
            }
            _ => prim.intersect(ray, pre, t_max),
        }
    }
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

impl FresnelModel for FresnelMethod {
    fn dielectric(&self, cos_theta_i: f32, eta: f32) -> DielectricFresnel {
        let mut fr = fresnel_dielectric(cos_theta_i, eta);
        if *self == Self::Schlick {
            // Only the reflectance is approximated; the refracted direction stays Snell's.
            fr.f = schlick_dielectric(cos_theta_i, eta);
        }
        fr
    }

    fn conductor(&self, cos_theta_i: f32, eta: Vec3, k: Vec3) -> Vec3 {
        match self {
            Self::Exact => fresnel_conductor(cos_theta_i, eta, k),
            Self::Schlick => schlick_conductor(cos_theta_i, eta, k),
        }
    }
}

/// A deliberate error, for the validation suite's mutation tests only: each makes refray wrong
/// in one known way so the suite can show that it notices. The names are the suite's own.
#[cfg(feature = "mutations")]
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
pub enum Mutation {
    /// Radiance refracted through a dielectric is not scaled by η_ti².
    #[value(name = "no_eta2")]
    #[serde(rename = "no_eta2")]
    NoEta2,
    /// Dielectrics are black when hit from behind their normal, like a one-sided BSDF.
    #[value(name = "one_sided_dielectric")]
    #[serde(rename = "one_sided_dielectric")]
    OneSidedDielectric,
    /// Point lights fall off as 1/d instead of 1/d².
    #[value(name = "falloff_1_over_d")]
    #[serde(rename = "falloff_1_over_d")]
    Falloff1OverD,
    /// Spot lights fade linearly in cos θ between beam and cutoff instead of linearly in θ.
    #[value(name = "spot_falloff_cos")]
    #[serde(rename = "spot_falloff_cos")]
    SpotFalloffCos,
    /// Plastic's diffuse base lacks the 1/(1 − Fdr_int) of light reflected inside the coat.
    #[value(name = "plastic_no_internal_reflection")]
    #[serde(rename = "plastic_no_internal_reflection")]
    PlasticNoInternalReflection,
    /// A spot light's texture is read upside down (v ↦ 1 − v).
    #[value(name = "spot_texture_v_flipped")]
    #[serde(rename = "spot_texture_v_flipped")]
    SpotTextureVFlipped,
    /// A projector's image is read as if it were square (aspect 1), whatever its size.
    #[value(name = "projector_aspect_ignored")]
    #[serde(rename = "projector_aspect_ignored")]
    ProjectorAspectIgnored,
    /// `mesh_attribute` reads a vertex attribute at each triangle's first corner instead of
    /// interpolating it.
    #[value(name = "mesh_attribute_not_interpolated")]
    #[serde(rename = "mesh_attribute_not_interpolated")]
    MeshAttributeNotInterpolated,
    /// The gaussian filter is cut off at 3σ (a common habit elsewhere) instead of Mitsuba's 4σ.
    #[value(name = "gaussian_radius_3sigma")]
    #[serde(rename = "gaussian_radius_3sigma")]
    GaussianRadius3Sigma,
    /// Cylinders are closed by a disk at each end (Mitsuba's have no caps).
    #[value(name = "cylinder_caps")]
    #[serde(rename = "cylinder_caps")]
    CylinderCaps,
    /// Emission spectra (`λ:v` lists and spectrum files on emitters) are converted to RGB with
    /// the D65 weighting reflectances get, where Mitsuba's RGB variants use none.
    #[value(name = "spectrum_emission_d65")]
    #[serde(rename = "spectrum_emission_d65")]
    SpectrumEmissionD65,
    /// Normal maps without Mitsuba's shadowing term (as if `use_shadowing_function` were off).
    #[value(name = "normalmap_no_shadowing")]
    #[serde(rename = "normalmap_no_shadowing")]
    NormalmapNoShadowing,
    /// Normal maps never mirror a map normal that faces away from the viewer (as if
    /// `flip_invalid_normals` were off).
    #[value(name = "normalmap_no_flip")]
    #[serde(rename = "normalmap_no_flip")]
    NormalmapNoFlip,
    /// JPEG files are decoded as a draft: libjpeg's fast integer IDCT and chroma upsampled by
    /// replication, where Mitsuba uses the accurate IDCT and fancy upsampling.
    #[value(name = "jpeg_draft_decode")]
    #[serde(rename = "jpeg_draft_decode")]
    JpegDraftDecode,
    /// The perspective camera's principal point offsets are read on the other axis (x ↔ y).
    #[value(name = "principal_point_axes_swapped")]
    #[serde(rename = "principal_point_axes_swapped")]
    PrincipalPointAxesSwapped,
    /// `sample_border` is ignored: only the film's own samples are traced.
    #[value(name = "sample_border_dropped")]
    #[serde(rename = "sample_border_dropped")]
    SampleBorderDropped,
    /// Bump maps with their height gradient's sign flipped (as if `scale` were negated).
    #[value(name = "bumpmap_gradient_flipped")]
    #[serde(rename = "bumpmap_gradient_flipped")]
    BumpmapGradientFlipped,
}

#[cfg(feature = "mutations")]
impl Mutation {
    /// The film's filter under this error.
    #[must_use]
    pub fn filter(self, filter: crate::filter::Filter) -> crate::filter::Filter {
        use crate::filter::Filter;
        /// The wrong cut-off, in standard deviations.
        const WRONG_RADIUS_IN_STDDEVS: f32 = 3.0;
        match (self, filter) {
            (Mutation::GaussianRadius3Sigma, Filter::Gaussian(g)) => {
                Filter::gaussian_with_radius(g.stddev, WRONG_RADIUS_IN_STDDEVS * g.stddev)
            }
            _ => filter,
        }
    }

    /// The scene's camera and film under this error: [`Mutation::PrincipalPointAxesSwapped`]
    /// swaps the principal point offset's axes, [`Mutation::SampleBorderDropped`] traces no
    /// border samples.
    pub fn camera_and_film(self, scene: &mut crate::scene::Scene) {
        match self {
            Mutation::PrincipalPointAxesSwapped => {
                let [x, y] = scene.camera.principal_point_offset();
                scene.camera = scene.camera.clone().with_principal_point_offset([y, x]);
            }
            Mutation::SampleBorderDropped => scene.sample_border = 0,
            _ => {}
        }
    }

    /// The scene's geometry under this error: for [`Mutation::CylinderCaps`], a disk over each
    /// end of every cylinder (its object frame moved to z = 0 and z = 1), in the cylinder's
    /// shape, appended after the other primitives.
    pub fn geometry(self, scene: &mut crate::scene::Scene) {
        use crate::shape::{Disk, Primitive};
        use glam::{DAffine3, DVec3};
        if self != Mutation::CylinderCaps {
            return;
        }
        let mut caps = Vec::new();
        for (p, &shape) in scene.primitives.iter().zip(&scene.prim_shape) {
            if let Primitive::Cylinder(c) = p {
                for z in [0.0, 1.0] {
                    let m = *c.frame.world_from_object()
                        * DAffine3::from_translation(DVec3::new(0.0, 0.0, z));
                    if let Ok(d) = Disk::new(m) {
                        caps.push((Primitive::Disk(Box::new(d)), shape));
                    }
                }
            }
        }
        for (p, shape) in caps {
            scene.primitives.push(p);
            scene.prim_shape.push(shape);
        }
    }
}

/// The method choices of one render.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Methods {
    /// Whether the loader anchors the scene ([`crate::scene::anchor`]); recorded only when it
    /// does not.
    #[serde(skip_serializing_if = "AnchorMethod::is_auto")]
    pub anchor: AnchorMethod,
    pub offset: OffsetMethod,
    #[serde(flatten)]
    pub primitives: PrimitiveMethods,
    pub fresnel: FresnelMethod,
    #[cfg(feature = "mutations")]
    pub mutation: Option<Mutation>,
}

impl Methods {
    /// Builds the chosen intersector over `prims` with the primitive tests these methods ask
    /// for: the one place where the sphere and triangle tests are switched. Primitive ids and
    /// surface points are those of `prims` whatever the tests.
    ///
    /// # Errors
    /// As [`accel::build`]; and if a classic test is asked of Embree, which intersects
    /// triangles its own way.
    pub fn build_intersector(
        &self,
        kind: AccelKind,
        prims: &[Primitive],
    ) -> anyhow::Result<Box<dyn Intersector>> {
        if self.primitives == PrimitiveMethods::default() {
            return accel::build(kind, prims);
        }
        if kind == AccelKind::Embree {
            anyhow::bail!(
                "--sphere and --triangle alternatives need a native intersector (--accel bvh or \
                 brute): Embree intersects triangles its own way"
            );
        }
        accel::build_native(kind, prims, self.primitives)
    }

    /// The integrator's transport policy for `scene`: `None` for refray's own
    /// ([`crate::integrator::Robust`]), else the [`Variants`] these methods ask for.
    #[must_use]
    pub fn policy(&self, scene: &Scene) -> Option<Variants> {
        (*self
            != Self {
                primitives: self.primitives,
                ..Self::default()
            })
        .then(|| Variants::new(*self, scene))
    }
}

/// A transport policy that picks the offset, Fresnel and (with `mutations`) deliberate errors
/// at run time: the atlas's and the validation suite's, never a default render's.
#[derive(Clone, Copy, Debug)]
pub struct Variants {
    methods: Methods,
    /// The distance of a fixed or scene-relative ray offset; unused for the error-bound offset.
    fixed_offset: f32,
}

impl Variants {
    /// The policy of `methods` for `scene` (a scene-relative offset is scaled by its bounds).
    #[must_use]
    pub fn new(methods: Methods, scene: &Scene) -> Self {
        let fixed_offset = match methods.offset {
            OffsetMethod::ErrorBound => 0.0,
            OffsetMethod::Fixed(eps) => eps,
            OffsetMethod::SceneRelative(fraction) => {
                let b = scene
                    .primitives
                    .iter()
                    .fold(Aabb::EMPTY, |b, p| b.union(p.bounds()));
                if b.is_empty() {
                    fraction
                } else {
                    fraction * (b.max - b.min).length()
                }
            }
        };
        Self {
            methods,
            fixed_offset,
        }
    }
}

impl crate::light::LightModel for Variants {
    #[cfg(feature = "mutations")]
    fn spot_falloff(&self, spot: &crate::light::SpotLight, local: Vec3) -> f32 {
        let cos_theta = local.normalize().z;
        match self.methods.mutation {
            Some(Mutation::SpotFalloffCos)
                if cos_theta > spot.cos_cutoff && cos_theta < spot.cos_beam =>
            {
                (cos_theta - spot.cos_cutoff) / (spot.cos_beam - spot.cos_cutoff)
            }
            _ => spot.falloff(local),
        }
    }

    #[cfg(feature = "mutations")]
    fn spot_uv(&self, spot: &crate::light::SpotLight, local: Vec3) -> glam::Vec2 {
        let uv = spot.uv(local);
        match self.methods.mutation {
            Some(Mutation::SpotTextureVFlipped) => glam::Vec2::new(uv.x, 1.0 - uv.y),
            _ => uv,
        }
    }

    #[cfg(feature = "mutations")]
    fn projector_uv(&self, projector: &crate::light::ProjectorLight, x_l: Vec3) -> glam::Vec2 {
        match self.methods.mutation {
            Some(Mutation::ProjectorAspectIgnored) => {
                let half = 0.5 * projector.cot_half_fov / x_l.z;
                glam::Vec2::new(0.5 - half * x_l.x, 0.5 - half * x_l.y)
            }
            _ => projector.uv(x_l),
        }
    }
}

impl Policy for Variants {
    type Fresnel = FresnelMethod;

    fn fresnel(&self) -> &FresnelMethod {
        &self.methods.fresnel
    }

    fn spawn_origin(&self, it: &Interaction, w: Vec3) -> Vec3 {
        match self.methods.offset {
            OffsetMethod::ErrorBound => offset_ray_origin(it.p, it.p_error, it.n_geo, w),
            OffsetMethod::Fixed(_) | OffsetMethod::SceneRelative(_) => {
                let side = if w.dot(it.n_geo) < 0.0 { -1.0 } else { 1.0 };
                it.p + (side * self.fixed_offset) * it.n_geo
            }
        }
    }

    #[cfg(feature = "mutations")]
    fn falloff(&self, dist2: f32) -> f32 {
        match self.methods.mutation {
            Some(Mutation::Falloff1OverD) => dist2.sqrt(),
            _ => dist2,
        }
    }

    #[cfg(feature = "mutations")]
    fn scatter(
        &self,
        out: &mut crate::bsdf::Scatter,
        bsdf: &crate::bsdf::Bsdf,
        wo: Vec3,
        n: Vec3,
        mut at: crate::texture::TexPoint<'_>,
    ) {
        if let (Some(Mutation::MeshAttributeNotInterpolated), Some(m)) =
            (self.methods.mutation, at.mesh.as_mut())
        {
            // Every attribute read at the triangle's first corner: flat per face.
            (m.b1, m.b2) = (0.0, 0.0);
        }
        let scatter = match self.methods.mutation {
            Some(
                m @ (Mutation::NormalmapNoShadowing
                | Mutation::NormalmapNoFlip
                | Mutation::BumpmapGradientFlipped),
            ) if bsdf.uses_frame() => {
                normal_maps_mutated(bsdf, m).scatter(wo, n, at, self.fresnel())
            }
            _ => bsdf.scatter(wo, n, at, self.fresnel()),
        };
        *out = match self.methods.mutation {
            Some(m) => mutate(m, bsdf, wo, n, scatter),
            None => scatter,
        };
    }
}

/// `bsdf` with every normal map's shadowing term or flip turned off by `m`, or every bump
/// map's gradient negated.
#[cfg(feature = "mutations")]
fn normal_maps_mutated(bsdf: &crate::bsdf::Bsdf, m: Mutation) -> crate::bsdf::Bsdf {
    use crate::bsdf::Bsdf;
    match bsdf {
        Bsdf::NormalMap {
            map,
            nested,
            flip_invalid_normals,
            shadowing,
        } => Bsdf::NormalMap {
            map: match map {
                crate::bsdf::Perturbation::Bump { height, scale }
                    if m == Mutation::BumpmapGradientFlipped =>
                {
                    crate::bsdf::Perturbation::Bump {
                        height: height.clone(),
                        scale: -scale,
                    }
                }
                other => other.clone(),
            },
            nested: Box::new(normal_maps_mutated(nested, m)),
            flip_invalid_normals: *flip_invalid_normals && m != Mutation::NormalmapNoFlip,
            shadowing: *shadowing && m != Mutation::NormalmapNoShadowing,
        },
        Bsdf::TwoSided { front, back } => Bsdf::TwoSided {
            front: Box::new(normal_maps_mutated(front, m)),
            back: Box::new(normal_maps_mutated(back, m)),
        },
        Bsdf::Blend { weight, bsdfs } => Bsdf::Blend {
            weight: weight.clone(),
            bsdfs: Box::new([
                normal_maps_mutated(&bsdfs[0], m),
                normal_maps_mutated(&bsdfs[1], m),
            ]),
        },
        other => other.clone(),
    }
}

/// Applies a deliberate error to what a dielectric does.
#[cfg(feature = "mutations")]
fn mutate(
    m: Mutation,
    bsdf: &crate::bsdf::Bsdf,
    wo: Vec3,
    n: Vec3,
    scatter: crate::bsdf::Scatter,
) -> crate::bsdf::Scatter {
    use crate::bsdf::{Bsdf, Scatter};
    if let (Mutation::PlasticNoInternalReflection, Bsdf::Plastic { fdr_int, .. }) = (m, bsdf) {
        let Scatter::Mixed { mut diffuse, lobes } = scatter else {
            return scatter;
        };
        // Drop the 1/(1 − Fdr_int) of light reflected back inside the coat.
        for part in diffuse.iter_mut().flatten() {
            part.scale *= 1.0 - fdr_int;
        }
        return Scatter::Mixed { diffuse, lobes };
    }
    let Bsdf::Dielectric { eta, .. } = bsdf else {
        return scatter;
    };
    match (m, scatter) {
        (Mutation::OneSidedDielectric, _) if wo.dot(n) < 0.0 => Scatter::Black,
        (
            Mutation::NoEta2,
            Scatter::Specular {
                lobes: [r, Some(mut t)],
            },
        ) => {
            let eta_ti = if wo.dot(n) >= 0.0 { 1.0 / eta } else { *eta };
            t.weight /= eta_ti * eta_ti;
            Scatter::Specular {
                lobes: [r, Some(t)],
            }
        }
        _ => scatter,
    }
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

    #[test]
    fn classic_tests_swap_only_the_test() {
        use crate::shape::{Sphere, Triangle};
        let classic = PrimitiveMethods {
            sphere: SphereMethod::Quadratic,
            triangle: TriangleMethod::MollerTrumbore,
        };
        let s = Primitive::Sphere(Sphere {
            center: Vec3::new(0.0, 0.0, -5.0),
            radius: 1.0,
        });
        let tri = Primitive::Triangle(Triangle {
            p: [
                Vec3::new(-1.0, -1.0, -3.0),
                Vec3::new(1.0, -1.0, -3.0),
                Vec3::new(0.0, 1.0, -3.0),
            ],
        });
        let ray = Ray::new(Vec3::new(0.1, 0.0, 0.0), -Vec3::Z);
        let pre = TriRay::new(ray.d);
        for p in [s.clone(), tri] {
            let robust = p.intersect(&ray, &pre, f32::INFINITY).unwrap();
            let hit = classic.intersect(&p, &ray, &pre, f32::INFINITY).unwrap();
            assert!(
                (hit.t - robust.t).abs() < 1e-5,
                "{p:?}: {hit:?} vs {robust:?}"
            );
        }
        let robust = PrimitiveMethods::default();
        assert_eq!(
            robust.intersect(&s, &ray, &pre, f32::INFINITY),
            s.intersect(&ray, &pre, f32::INFINITY)
        );
    }

    #[test]
    fn default_methods_take_the_robust_policy() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/diffuse-plane.xml");
        let scene = crate::scene::xml::load_file(std::path::Path::new(path), &[]).unwrap();
        assert!(Methods::default().policy(&scene).is_none());
        let classic_tests_only = Methods {
            primitives: PrimitiveMethods {
                sphere: SphereMethod::Quadratic,
                triangle: TriangleMethod::Watertight,
            },
            ..Methods::default()
        };
        assert!(classic_tests_only.policy(&scene).is_none());
        let schlick = Methods {
            fresnel: FresnelMethod::Schlick,
            ..Methods::default()
        };
        assert!(schlick.policy(&scene).is_some());
    }

    /// One vocabulary: `--mutate` takes, and the sidecar records, the suite's own names.
    #[cfg(feature = "mutations")]
    #[test]
    fn mutation_names_are_the_suites() {
        use clap::ValueEnum;
        let suite = include_str!("../validation/mutations.py");
        for m in Mutation::value_variants() {
            let value = m.to_possible_value().unwrap();
            let name = value.get_name();
            assert!(
                suite.contains(&format!("\"{name}\"")),
                "{name} is not a mutation of validation/mutations.py"
            );
            assert_eq!(serde_json::to_value(m).unwrap(), name);
        }
    }
}
