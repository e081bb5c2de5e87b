//! Fresnel reflectance of smooth interfaces: exact dielectric and conductor formulas (Mitsuba 3's
//! conventions) and Schlick's approximation, kept only as a comparison method.
//!
//! Conventions (as Mitsuba's `fresnel`): `cos_theta_i` is measured against the surface normal,
//! positive on the side the normal points to ("outside"); `eta` is the relative IOR
//! interior / exterior. All values are unpolarized reflectances in [0, 1].
//!
//! BSDFs ask a [`FresnelModel`] for their reflectance: [`Exact`] is refray's (zero-sized, so a
//! default render calls the exact formulas directly); the comparison model that can also answer
//! with Schlick's approximation is [`crate::methods::FresnelMethod`].

use glam::Vec3;

/// Which Fresnel reflectance a BSDF evaluates (see the module doc).
pub trait FresnelModel {
    /// Reflectance, refracted cosine and IOR ratios of a dielectric interface, as
    /// [`fresnel_dielectric`].
    fn dielectric(&self, cos_theta_i: f32, eta: f32) -> DielectricFresnel;

    /// Per-channel reflectance of a conductor with complex IOR `eta + i·k`, as
    /// [`fresnel_conductor`].
    fn conductor(&self, cos_theta_i: f32, eta: Vec3, k: Vec3) -> Vec3;
}

/// The exact Fresnel equations: refray's model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Exact;

impl FresnelModel for Exact {
    #[inline(always)]
    fn dielectric(&self, cos_theta_i: f32, eta: f32) -> DielectricFresnel {
        fresnel_dielectric(cos_theta_i, eta)
    }

    #[inline(always)]
    fn conductor(&self, cos_theta_i: f32, eta: Vec3, k: Vec3) -> Vec3 {
        fresnel_conductor(cos_theta_i, eta, k)
    }
}

/// The result of [`fresnel_dielectric`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DielectricFresnel {
    /// Reflectance F; 1 under total internal reflection.
    pub f: f32,
    /// Cosine of the refracted direction, with the sign opposite to `cos_theta_i` (the refracted
    /// ray continues to the other side); 0 under total internal reflection.
    pub cos_theta_t: f32,
    /// Relative IOR of the transmitted over the incident side, η_t/η_i.
    pub eta_it: f32,
    /// Its reciprocal η_i/η_t. Radiance refracted into the incident side is scaled by `eta_ti²`.
    pub eta_ti: f32,
}

/// Exact unpolarized Fresnel reflectance of a dielectric interface.
///
/// `eta` = interior / exterior IOR, `cos_theta_i` signed as in the module doc. The one formula,
/// for one hit at a time ([`Exact`]) and for the lane kernels, which call it lane by lane: no
/// branch (total internal reflection is a select), so that their loops stay vectorisable.
#[inline(always)]
#[must_use]
pub fn fresnel_dielectric(cos_theta_i: f32, eta: f32) -> DielectricFresnel {
    let outside = cos_theta_i >= 0.0;
    let inv_eta = 1.0 / eta;
    let (eta_it, eta_ti) = if outside {
        (eta, inv_eta)
    } else {
        (inv_eta, eta)
    };
    // Evaluated in f64: near the critical angle cos²θt = 1 − η_ti²·sin²θi cancels, and f32 would
    // lose most of its digits there (an error of ~1e-5 in F at 41.8° for glass).
    let ci = f64::from(cos_theta_i.abs());
    let e = f64::from(eta);
    let inv_e = 1.0 / e;
    let (e_it, e_ti) = if outside { (e, inv_e) } else { (inv_e, e) };
    let cos_t2 = 1.0 - e_ti * e_ti * (1.0 - ci * ci).max(0.0);
    // Total internal reflection where cos²θt ≤ 0: F = 1 and no refracted ray (the values made
    // from the square root of a negative number are dropped).
    let tir = cos_t2 <= 0.0;
    let ct = cos_t2.sqrt();
    let a_s = (ci - e_it * ct) / (ci + e_it * ct);
    let a_p = (ct - e_it * ci) / (ct + e_it * ci);
    let f = if tir {
        1.0
    } else {
        (0.5 * (a_s * a_s + a_p * a_p)) as f32
    };
    let ct = ct as f32;
    let cos_theta_t = if tir {
        0.0
    } else if outside {
        -ct
    } else {
        ct
    };
    DielectricFresnel {
        f,
        cos_theta_t,
        eta_it,
        eta_ti,
    }
}

/// A complex number, just enough for the conductor Fresnel equations.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Complex {
    re: f64,
    im: f64,
}

impl Complex {
    fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: Self) -> Self {
        Self::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
    fn norm_sqr(self) -> f64 {
        self.re * self.re + self.im * self.im
    }
    /// The principal square root (non-negative real part).
    fn sqrt(self) -> Self {
        let r = self.norm_sqr().sqrt();
        let re = (0.5 * (r + self.re)).max(0.0).sqrt();
        let im = (0.5 * (r - self.re)).max(0.0).sqrt();
        Self::new(re, if self.im < 0.0 { -im } else { im })
    }
}

/// Exact unpolarized reflectance of a smooth conductor with complex IOR `eta + i·k` (relative to
/// the exterior medium), for one wavelength band; `cos_theta_i` in [0, 1].
///
/// Evaluated with complex arithmetic from the amplitude coefficients
/// `r_s = (cos θ − w)/(cos θ + w)`, `r_p = (η̃² cos θ − w)/(η̃² cos θ + w)`, `w = √(η̃² − sin²θ)`.
#[must_use]
pub fn fresnel_conductor_scalar(cos_theta_i: f32, eta: f32, k: f32) -> f32 {
    let c = f64::from(cos_theta_i.clamp(0.0, 1.0));
    let sin2 = 1.0 - c * c;
    let n = Complex::new(f64::from(eta), f64::from(k));
    let n2 = n.mul(n);
    let w = n2.sub(Complex::new(sin2, 0.0)).sqrt();
    let cc = Complex::new(c, 0.0);
    let rs = cc.sub(w).norm_sqr() / cc.add(w).norm_sqr();
    let n2c = n2.mul(cc);
    let rp = n2c.sub(w).norm_sqr() / n2c.add(w).norm_sqr();
    let f = 0.5 * (rs + rp);
    if f.is_finite() { f as f32 } else { 1.0 }
}

/// [`fresnel_conductor_scalar`] per RGB channel.
#[must_use]
pub fn fresnel_conductor(cos_theta_i: f32, eta: Vec3, k: Vec3) -> Vec3 {
    Vec3::new(
        fresnel_conductor_scalar(cos_theta_i, eta.x, k.x),
        fresnel_conductor_scalar(cos_theta_i, eta.y, k.y),
        fresnel_conductor_scalar(cos_theta_i, eta.z, k.z),
    )
}

/// Schlick's approximation `R0 + (1 − R0)(1 − cos θ)⁵` for a dielectric, with `R0` from `eta`
/// and the cosine taken on the denser side (so it is 1 beyond the critical angle).
/// A comparison method only: it errs by up to ~0.2 at grazing angles.
#[must_use]
pub fn schlick_dielectric(cos_theta_i: f32, eta: f32) -> f32 {
    let r0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
    let fr = fresnel_dielectric(cos_theta_i, eta);
    if fr.f == 1.0 && fr.cos_theta_t == 0.0 {
        return 1.0;
    }
    // Use the angle in the less dense medium, where Schlick's curve is meant to be evaluated.
    let c = if fr.eta_it >= 1.0 {
        cos_theta_i.abs()
    } else {
        fr.cos_theta_t.abs()
    };
    r0 + (1.0 - r0) * (1.0 - c).powi(5)
}

/// Schlick's approximation for a conductor with complex IOR: `R0` from the normal-incidence
/// exact value.
#[must_use]
pub fn schlick_conductor(cos_theta_i: f32, eta: Vec3, k: Vec3) -> Vec3 {
    let r0 = fresnel_conductor(1.0, eta, k);
    r0 + (Vec3::ONE - r0) * (1.0 - cos_theta_i.clamp(0.0, 1.0)).powi(5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glass_at_normal_incidence_is_four_percent() {
        let f = fresnel_dielectric(1.0, 1.5);
        assert!((f.f - 0.04).abs() < 1e-6, "{f:?}");
        assert!((f.cos_theta_t + 1.0).abs() < 1e-6);
        let inside = fresnel_dielectric(-1.0, 1.5);
        assert!((inside.f - 0.04).abs() < 1e-6 && inside.cos_theta_t > 0.0);
    }

    #[test]
    fn total_internal_reflection_beyond_critical_angle() {
        let crit = (1.0f32 / 1.5).asin().cos();
        assert_eq!(fresnel_dielectric(-(crit * 0.999), 1.5).f, 1.0);
        assert!(fresnel_dielectric(-(crit * 1.001).min(1.0), 1.5).f < 1.0);
    }

    #[test]
    fn conductor_with_zero_k_matches_dielectric() {
        for &c in &[1.0f32, 0.7, 0.3, 0.05] {
            let a = fresnel_conductor_scalar(c, 1.5, 0.0);
            let b = fresnel_dielectric(c, 1.5).f;
            assert!((a - b).abs() < 1e-6, "cos {c}: {a} vs {b}");
        }
    }
}
