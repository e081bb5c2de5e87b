//! Properties of refraction and Fresnel reflectance: Snell's law, total internal reflection,
//! energy conservation, reciprocity, exact values from independent formulas, and the documented
//! error of Schlick's approximation.
//!
//! References are written out here in f64, in formulations different from the library's.

mod common;

use std::f64::consts::TAU;

use glam::{DVec3, Vec3};
use proptest::prelude::*;
use refray::bsdf::{Bsdf, Scatter, refract};
use refray::fresnel::Exact;
use refray::fresnel::{
    fresnel_conductor, fresnel_conductor_scalar, fresnel_dielectric, schlick_conductor,
    schlick_dielectric,
};

/// The f32 rounding unit (half an ulp of 1).
const EPS: f64 = f32::EPSILON as f64 * 0.5;

fn unit_vector() -> impl Strategy<Value = Vec3> {
    common::unit_vector().prop_map(|v| v.normalize().as_vec3())
}

fn d(v: Vec3) -> DVec3 {
    v.as_dvec3()
}

/// IORs `(η_i, η_t)` of the incident and transmitted sides for `wo` against normal `n`.
fn iors(wo: Vec3, n: Vec3, eta: f32) -> (f64, f64) {
    if wo.dot(n) >= 0.0 {
        (1.0, f64::from(eta))
    } else {
        (f64::from(eta), 1.0)
    }
}

// ---------------------------------------------------------------------------------------------
// Snell's law

proptest! {
    #![proptest_config(common::proptest_config(10_000))]

    /// For random directions on both sides (entering and leaving) and η in [1.0001, 3]: a unit
    /// vector with η_i sin θ_i = η_t sin θ_t, in the plane of incidence, on the other side; and
    /// refracting it back returns `wo`. `None` only beyond the critical angle.
    #[test]
    fn refraction_obeys_snell(wo in unit_vector(), n in unit_vector(), eta in 1.0001f32..3.0) {
        let (eta_i, eta_t) = iors(wo, n, eta);
        let (wo64, n64) = (d(wo), d(n));
        let sin_i = wo64.cross(n64).length();
        let Some((wt, eta_ti)) = refract(wo, n, eta) else {
            // Leaving, beyond the critical angle (to rounding; the exact threshold is below).
            prop_assert!(eta_i > eta_t && eta_i * sin_i > eta_t * (1.0 - 1e-6), "sin θi = {sin_i}");
            return Ok(());
        };
        prop_assert!((f64::from(eta_ti) - eta_i / eta_t).abs() <= 1e-7 * eta_i / eta_t);
        let wt64 = d(wt);
        prop_assert!((wt64.length() - 1.0).abs() <= 1e-6, "|wt| = {}", wt64.length());
        // Relative 1e-5; near normal incidence sin θ is tiny and the floor is the rounding of a
        // unit f32 vector's components.
        let sin_t = wt64.cross(n64).length() / wt64.length();
        let tol = 1e-5 * eta_i * sin_i + 1e-6 * eta_t;
        prop_assert!(
            (eta_i * sin_i - eta_t * sin_t).abs() <= tol,
            "η_i sin θi = {:e}, η_t sin θt = {:e}", eta_i * sin_i, eta_t * sin_t
        );
        let coplanar = wo64.dot(n64.cross(wt64));
        prop_assert!(coplanar.abs() <= 1e-6, "det(wo, n, wt) = {coplanar:e}");
        if wo.dot(n) != 0.0 {
            prop_assert!(
                wt64.dot(n64) * wo64.dot(n64) < 0.0,
                "wo·n = {:e}, wt·n = {:e}", wo64.dot(n64), wt64.dot(n64)
            );
        }
        // Entering at grazing incidence, wt lies at the critical angle and may round beyond it.
        let Some((wo_back, eta_ti_back)) = refract(wt, n, eta) else {
            prop_assert!(eta_t * sin_t >= eta_i * (1.0 - 1e-6), "no way back from {wt:?}");
            return Ok(());
        };
        // Back from near grazing incidence is ill-conditioned: cos θi then comes from a
        // cancelling 1 − η² sin²θt, and the rounding of wt alone moves it by ~η²ε / cos θi.
        let eta2 = f64::from(eta).powi(2);
        let tol = 1e-5 + 4.0 * eta2 * EPS / wo64.dot(n64).abs();
        prop_assert!(
            (d(wo_back) - wo64).length() <= tol,
            "back: {wo_back:?} vs {wo:?} (tolerance {tol:e})"
        );
        prop_assert!((f64::from(eta_ti * eta_ti_back) - 1.0).abs() <= 1e-6);
    }

    /// Total internal reflection happens exactly beyond the critical angle: at incidence angles
    /// stepped ulp by ulp of sin θ_i around sin θ_c = 1/η, `refract` returns `None` for every
    /// angle more than 4 ulps beyond and `Some` for every angle more than 4 ulps inside. (`wo`
    /// is taken as the unit vector its cosine with `n` implies, as the library does.)
    #[test]
    fn total_internal_reflection_exactly_beyond_the_critical_angle(
        eta in 1.0001f32..3.0,
        steps in -64i32..=64,
        phi in 0.0..TAU,
    ) {
        let sin_c = 1.0 / f64::from(eta);
        let ulp = f64::from(next_up(sin_c as f32) - sin_c as f32);
        let sin_wanted = sin_c + f64::from(steps) * ulp;
        prop_assume!(sin_wanted < 1.0);
        // Leaving the medium: wo on the side opposite the normal n = +z.
        let cos_i = -((1.0 - sin_wanted * sin_wanted).sqrt() as f32);
        let sin_i = (1.0 - f64::from(cos_i).powi(2)).sqrt();
        let wo = Vec3::new(sin_i as f32 * phi.cos() as f32, sin_i as f32 * phi.sin() as f32, cos_i);
        let ulps_beyond = (sin_i - sin_c) / ulp;
        let refracted = refract(wo, Vec3::Z, eta);
        if ulps_beyond > 4.0 {
            prop_assert!(refracted.is_none(), "{ulps_beyond} ulps beyond θc: {refracted:?}");
            prop_assert_eq!(fresnel_dielectric(cos_i, eta).f, 1.0);
        } else if ulps_beyond < -4.0 {
            prop_assert!(refracted.is_some(), "{} ulps inside θc: TIR", -ulps_beyond);
            prop_assert!(fresnel_dielectric(cos_i, eta).f < 1.0);
        }
        // Entering, there is no critical angle.
        prop_assert!(refract(Vec3::new(wo.x, wo.y, -wo.z), Vec3::Z, eta).is_some());
    }
}

fn next_up(v: f32) -> f32 {
    refray::ray::next_float_up(v)
}

#[test]
fn grazing_entry_still_refracts() {
    for eta in [1.0001f32, 1.5, 3.0] {
        let (wt, _) = refract(Vec3::X, Vec3::Z, eta).expect("grazing entry refracts");
        // Into the critical angle on the other side.
        let sin_t = -f64::from(wt.x);
        assert!(
            (sin_t - 1.0 / f64::from(eta)).abs() < 1e-6 && wt.z < 0.0,
            "{wt:?}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Energy and reciprocity

/// Transmittance of a dielectric interface from the Fresnel transmission amplitudes, in f64:
/// T = (η_t cos θt)/(η_i cos θi) · (t_s² + t_p²)/2 — not from 1 − R. `cos_i` > 0; 0 under TIR.
fn transmittance(cos_i: f64, eta_i: f64, eta_t: f64) -> f64 {
    let sin_t = eta_i / eta_t * (1.0 - cos_i * cos_i).sqrt();
    if sin_t >= 1.0 {
        return 0.0;
    }
    let cos_t = (1.0 - sin_t * sin_t).sqrt();
    let t_s = 2.0 * eta_i * cos_i / (eta_i * cos_i + eta_t * cos_t);
    let t_p = 2.0 * eta_i * cos_i / (eta_t * cos_i + eta_i * cos_t);
    eta_t * cos_t / (eta_i * cos_i) * 0.5 * (t_s * t_s + t_p * t_p)
}

/// Bounds on |∂F/∂cos θt| and |∂F/∂cos θi| of F = (a_s² + a_p²)/2 with
/// a_s = (ci − η ct)/(ci + η ct), a_p = (ct − η ci)/(ct + η ci), η = η_t/η_i (|a| ≤ 1).
fn slope_in_cos_t(ci: f64, ct: f64, eta: f64) -> f64 {
    2.0 * eta * ci * ((ci + eta * ct).powi(-2) + (ct + eta * ci).powi(-2))
}

fn slope_in_cos_i(ci: f64, ct: f64, eta: f64) -> f64 {
    2.0 * eta * ct * ((ci + eta * ct).powi(-2) + (ct + eta * ci).powi(-2))
}

proptest! {
    #![proptest_config(common::proptest_config(10_000))]

    /// R + T = 1, with T from the transmission amplitudes. Tolerance 1e-6 plus the f32 error of
    /// cos θt near the critical angle: cos²θt = 1 − η²sin²θ carries ~4ε, so cos θt ~2ε / cos θt,
    /// times |∂F/∂cos θt|.
    #[test]
    fn dielectric_reflectance_plus_transmittance_is_one(
        cos_i in -1.0f32..=1.0,
        eta in 1.0001f32..3.0,
    ) {
        let (eta_i, eta_t) = if cos_i >= 0.0 { (1.0, f64::from(eta)) } else { (f64::from(eta), 1.0) };
        let c = f64::from(cos_i).abs();
        prop_assume!(c > 0.0);
        let fr = fresnel_dielectric(cos_i, eta);
        let t = transmittance(c, eta_i, eta_t);
        let sin_t = eta_i / eta_t * (1.0 - c * c).sqrt();
        let cos_t = (1.0 - sin_t * sin_t).max(0.0).sqrt();
        let tol = 1e-6 + slope_in_cos_t(c, cos_t, eta_t / eta_i) * 2.0 * EPS / cos_t;
        prop_assert!(
            (f64::from(fr.f) + t - 1.0).abs() <= tol,
            "F = {}, T = {t}, F + T − 1 = {:e}", fr.f, f64::from(fr.f) + t - 1.0
        );
    }

    /// In radiance terms the dielectric's lobes carry F and (1 − F)·η_ti²:
    /// weight_R + weight_T / η_ti² = 1, reflection on `wo`'s side, refraction on the other.
    #[test]
    fn dielectric_lobe_weights_conserve_energy(
        wo in unit_vector(),
        n in unit_vector(),
        eta in 1.0001f32..3.0,
    ) {
        let bsdf = Bsdf::Dielectric {
            eta,
            specular_reflectance: Vec3::ONE.into(),
            specular_transmittance: Vec3::ONE.into(),
        };
        prop_assume!(wo.dot(n) != 0.0);
        let Scatter::Specular { lobes: [r, t] } = bsdf.scatter(wo, n, glam::Vec2::ZERO, &Exact) else {
            return Err(TestCaseError::fail("a dielectric scatters specularly"));
        };
        let (eta_i, eta_t) = iors(wo, n, eta);
        let eta_ti = eta_i / eta_t;
        let w_r = r.map_or(0.0, |l| f64::from(l.weight.x));
        let w_t = t.map_or(0.0, |l| f64::from(l.weight.x));
        prop_assert!(
            (w_r + w_t / (eta_ti * eta_ti) - 1.0).abs() <= 1e-6,
            "R = {w_r}, T = {w_t}, η_ti = {eta_ti}"
        );
        if let Some(r) = r {
            prop_assert!(r.wi.dot(n) * wo.dot(n) > 0.0);
            prop_assert!(r.weight.x == r.weight.y && r.weight.y == r.weight.z);
        }
        if let Some(t) = t {
            prop_assert!(t.wi.dot(n) * wo.dot(n) < 0.0);
        } else {
            prop_assert!(eta_i > eta_t, "TIR only when leaving");
        }
    }

    /// F lies in [0, 1] for every cosine and any relative IOR (also η < 1).
    #[test]
    fn dielectric_reflectance_is_a_fraction(
        cos_i in prop_oneof![Just(0.0f32), Just(1.0f32), Just(-1.0f32), -1.0f32..=1.0],
        log_eta in (0.2f64.ln())..(5.0f64.ln()),
    ) {
        let fr = fresnel_dielectric(cos_i, log_eta.exp() as f32);
        prop_assert!((0.0..=1.0).contains(&fr.f), "F = {}", fr.f);
        prop_assert!(fr.cos_theta_t.abs() <= 1.0);
    }

    /// Reciprocity: the interface reflects the same fraction from θ_i on one side as from θ_t on
    /// the other, whether that is written F(θt, 1/η) or F(−cos θt, η). Tolerance 1e-6 plus the
    /// conditioning of the reverse evaluation near grazing: the f32 rounding of cos θt moves the
    /// cos θi it implies by ~2η²ε / cos θi, times |∂F/∂cos θi|.
    #[test]
    fn dielectric_reflectance_is_reciprocal(cos_i in 0.0f32..=1.0, eta in 1.0001f32..3.0) {
        prop_assume!(cos_i > 0.0);
        let c = f64::from(cos_i);
        let sin_t = (1.0 - c * c).sqrt() / f64::from(eta);
        let cos_t64 = (1.0 - sin_t * sin_t).sqrt();
        let cos_t = cos_t64 as f32;
        let forward = f64::from(fresnel_dielectric(cos_i, eta).f);
        // The reverse evaluation's cos θi: from the rounded cos θt, ~4η²ε in cos²θi.
        let tol = 1e-6 + slope_in_cos_i(c, cos_t64, f64::from(eta)) * 2.0 * f64::from(eta).powi(2) * EPS / c;
        for back in [fresnel_dielectric(cos_t, 1.0 / eta).f, fresnel_dielectric(-cos_t, eta).f] {
            prop_assert!(
                (forward - f64::from(back)).abs() <= tol,
                "F(θi, η) = {forward}, from the other side {back}"
            );
        }
    }

    /// 0 ≤ R ≤ 1 for conductors with η in [0.01, 5], k in [0, 10], cos θ in [0, 1].
    #[test]
    fn conductor_reflectance_is_a_fraction(
        cos_i in prop_oneof![Just(0.0f32), Just(1.0f32), 0.0f32..=1.0],
        eta in 0.01f32..5.0,
        k in prop_oneof![Just(0.0f32), 0.0f32..10.0],
    ) {
        let r = fresnel_conductor_scalar(cos_i, eta, k);
        prop_assert!((0.0..=1.0).contains(&r), "R = {r}");
        prop_assert!(
            (fresnel_conductor_scalar(0.0, eta, k) - 1.0).abs() <= 1e-6,
            "R(grazing) = {}", fresnel_conductor_scalar(0.0, eta, k)
        );
    }
}

#[test]
fn glass_reflects_four_percent_at_normal_incidence() {
    for cos_i in [1.0f32, -1.0] {
        let f = fresnel_dielectric(cos_i, 1.5).f;
        assert!(
            (f64::from(f) - 0.04).abs() <= 1e-7,
            "cos θ = {cos_i}: F = {f}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Exact conductor values

/// Unpolarized conductor reflectance from the closed-form a², b² formulation for absorbing media
/// (real arithmetic; the library uses complex amplitudes):
/// a² + b² = √((η² − k² − sin²θ)² + 4η²k²), a = √((a² + b² + η² − k² − sin²θ)/2),
/// R_s = (a² + b² − 2a cos θ + cos²θ)/(a² + b² + 2a cos θ + cos²θ),
/// R_p = R_s · (cos²θ (a² + b²) − 2a cos θ sin²θ + sin⁴θ)/(cos²θ (a² + b²) + 2a cos θ sin²θ + sin⁴θ).
fn conductor_reference(cos_i: f64, eta: f64, k: f64) -> f64 {
    let (c2, s2) = (cos_i * cos_i, 1.0 - cos_i * cos_i);
    let t0 = eta * eta - k * k - s2;
    let a2b2 = (t0 * t0 + 4.0 * eta * eta * k * k).sqrt();
    let a = (0.5 * (a2b2 + t0)).max(0.0).sqrt();
    let t1 = a2b2 + c2;
    let t2 = 2.0 * cos_i * a;
    let rs = (t1 - t2) / (t1 + t2);
    let t3 = c2 * a2b2 + s2 * s2;
    let t4 = t2 * s2;
    let rp = rs * (t3 - t4) / (t3 + t4);
    0.5 * (rs + rp)
}

#[test]
fn conductor_matches_the_a2_b2_formulation() {
    let metals = refray::conventions::get().conductors;
    for (name, metal) in metals.all() {
        let (eta, k) = (metal.eta(), metal.k());
        for degrees in [0.0f64, 45.0, 80.0] {
            let cos_i = degrees.to_radians().cos() as f32;
            let ours = fresnel_conductor(cos_i, eta, k);
            for ch in 0..3 {
                let (e, kk) = (f64::from(eta[ch]), f64::from(k[ch]));
                let reference = conductor_reference(f64::from(cos_i), e, kk);
                assert!(
                    (f64::from(ours[ch]) - reference).abs() <= 1e-6,
                    "{name} channel {ch} at {degrees}°: {} vs {reference}",
                    ours[ch]
                );
                if degrees == 0.0 {
                    // Normal incidence: ((η − 1)² + k²)/((η + 1)² + k²).
                    let r0 = ((e - 1.0).powi(2) + kk * kk) / ((e + 1.0).powi(2) + kk * kk);
                    assert!(
                        (reference - r0).abs() <= 1e-12 && (f64::from(ours[ch]) - r0).abs() <= 1e-6
                    );
                }
            }
        }
    }
    // A few values written out, so that a change of formula in both places is noticed too.
    let gold_normal = fresnel_conductor(1.0, metals.gold.eta(), metals.gold.k());
    assert!(
        (gold_normal - Vec3::new(0.966_663, 0.802_190, 0.324_051))
            .abs()
            .max_element()
            < 2e-6
    );
}

#[test]
fn conductor_without_absorption_is_the_dielectric() {
    for cos_i in [1.0f32, 0.8, 0.5, 0.2, 0.01] {
        let r = conductor_reference(f64::from(cos_i), 1.5, 0.0);
        let f = fresnel_dielectric(cos_i, 1.5).f;
        assert!((r - f64::from(f)).abs() <= 1e-6, "cos {cos_i}: {r} vs {f}");
    }
}

// ---------------------------------------------------------------------------------------------
// Schlick's approximation: its documented error

#[test]
fn schlick_errs_by_the_documented_amounts() {
    // Glass at 55°: exact 0.0697, Schlick 0.0535, 23 % low.
    let cos55 = 55f64.to_radians().cos() as f32;
    let exact = f64::from(fresnel_dielectric(cos55, 1.5).f);
    let schlick = f64::from(schlick_dielectric(cos55, 1.5));
    let relative = (exact - schlick) / exact;
    assert!((0.20..0.26).contains(&relative), "glass at 55°: {relative}");

    // Chromium at grazing angles: errs by more than 0.2 at 80°, at most 0.27 anywhere.
    let chromium = refray::conventions::get().conductors.chromium;
    let (eta, k) = (chromium.eta(), chromium.k());
    let error = |degrees: f64| {
        let cos_i = degrees.to_radians().cos() as f32;
        (schlick_conductor(cos_i, eta, k) - fresnel_conductor(cos_i, eta, k))
            .abs()
            .max_element()
    };
    assert!(error(80.0) > 0.2, "Cr at 80°: {}", error(80.0));
    let worst = (0..=900)
        .map(|i| error(f64::from(i) / 10.0))
        .fold(0.0, f32::max);
    assert!((0.25..0.28).contains(&worst), "Cr worst: {worst}");
    assert!(error(0.0) < 1e-6 && error(30.0) < 0.02);

    // Leaving glass just inside the critical angle: Schlick with the inside cosine is off by
    // nearly 1; the library's variant uses the outside angle and stays close.
    let cos_c = (1.0 - 1.0 / 1.5f64.powi(2)).sqrt();
    let cos_i = -(cos_c * 1.0001) as f32;
    let exact = f64::from(fresnel_dielectric(cos_i, 1.5).f);
    let naive = 0.04 + 0.96 * (1.0 - f64::from(cos_i).abs()).powi(5);
    assert!(
        exact - naive > 0.85,
        "naive inside Schlick: {naive} vs {exact}"
    );
    let ours = f64::from(schlick_dielectric(cos_i, 1.5));
    assert!(
        (ours - exact).abs() < 0.05,
        "schlick_dielectric: {ours} vs {exact}"
    );
    assert_eq!(schlick_dielectric(-(cos_c * 0.999) as f32, 1.5), 1.0);
}
