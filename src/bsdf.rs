//! The closed set of BSDFs refray renders, and the specular directions they scatter into.
//!
//! Conventions follow Mitsuba 3: `wo` points from the surface towards the viewer (Mitsuba's
//! `si.wi`), `wi` towards the light; both are unit vectors in world space, and `n` is the unit
//! shading normal. `diffuse` and `conductor` are **one-sided**: seen from behind their normal they
//! are black, unless wrapped in `twosided`, which shows the back BSDF about the flipped normal.
//! `dielectric` is two-sided by nature; `eta` = interior / exterior IOR, interior being the side
//! the normal points away from.

use glam::Vec3;
use std::f32::consts::FRAC_1_PI;

use crate::fresnel::{FresnelModel, fresnel_dielectric};

/// A BSDF with its parameters in linear RGB.
#[derive(Clone, Debug, PartialEq)]
pub enum Bsdf {
    /// Lambertian: `reflectance / π`.
    Diffuse { reflectance: Vec3 },
    /// A smooth dielectric interface with exact Fresnel; `eta` = int_ior / ext_ior.
    Dielectric {
        eta: f32,
        specular_reflectance: Vec3,
        specular_transmittance: Vec3,
    },
    /// A smooth conductor with complex IOR `eta + i·k` per channel (relative to the exterior).
    /// `eta = None` is Mitsuba's `material="none"`: a perfect mirror (F = 1).
    Conductor {
        eta_k: Option<(Vec3, Vec3)>,
        specular_reflectance: Vec3,
    },
    /// Mitsuba's `twosided`: `front` on the normal's side, `back` (about −n) behind it.
    TwoSided { front: Box<Bsdf>, back: Box<Bsdf> },
}

/// The mirror direction of `wo` about `n`.
#[inline]
#[must_use]
pub fn reflect(wo: Vec3, n: Vec3) -> Vec3 {
    2.0 * wo.dot(n) * n - wo
}

/// The refracted direction of `wo` through an interface with normal `n` and relative IOR `eta`
/// (the side `n` points away from over the side it points to), and the factor η_ti by which the
/// ray's IOR ratio scales radiance (as η_ti²). `None` under total internal reflection.
#[must_use]
pub fn refract(wo: Vec3, n: Vec3, eta: f32) -> Option<(Vec3, f32)> {
    let cos_theta_i = wo.dot(n);
    let fr = fresnel_dielectric(cos_theta_i, eta);
    if fr.f >= 1.0 && fr.cos_theta_t == 0.0 {
        return None;
    }
    Some((
        refract_with(wo, n, cos_theta_i, fr.cos_theta_t, fr.eta_ti),
        fr.eta_ti,
    ))
}

/// The refracted direction given the cosines Fresnel already computed.
#[inline]
#[must_use]
pub fn refract_with(wo: Vec3, n: Vec3, cos_theta_i: f32, cos_theta_t: f32, eta_ti: f32) -> Vec3 {
    -eta_ti * wo + (eta_ti * cos_theta_i + cos_theta_t) * n
}

/// A specular direction with its throughput weight (RGB, including Fresnel and η_ti²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpecularLobe {
    pub wi: Vec3,
    pub weight: Vec3,
}

/// What a BSDF does at a surface point, seen from `wo`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scatter {
    /// Nothing leaves towards `wo` (the back of a one-sided BSDF).
    Black,
    /// Lambertian reflection about `n` (possibly the flipped normal of a twosided back face).
    Diffuse { reflectance: Vec3, n: Vec3 },
    /// Up to two delta lobes (reflection, then refraction); zero-weight lobes are omitted.
    Specular { lobes: [Option<SpecularLobe>; 2] },
}

impl Bsdf {
    /// How light scatters towards `wo` at a point with unit shading normal `n`, with the Fresnel
    /// reflectance of `fresnel` (refray's is [`crate::fresnel::Exact`]).
    #[must_use]
    pub fn scatter(&self, wo: Vec3, n: Vec3, fresnel: &impl FresnelModel) -> Scatter {
        let cos_o = wo.dot(n);
        match self {
            Bsdf::Diffuse { reflectance } => {
                if cos_o > 0.0 {
                    Scatter::Diffuse {
                        reflectance: *reflectance,
                        n,
                    }
                } else {
                    Scatter::Black
                }
            }
            Bsdf::Conductor {
                eta_k,
                specular_reflectance,
            } => {
                if cos_o <= 0.0 {
                    return Scatter::Black;
                }
                let f = match eta_k {
                    Some((eta, k)) => fresnel.conductor(cos_o, *eta, *k),
                    None => Vec3::ONE,
                };
                let lobe = SpecularLobe {
                    wi: reflect(wo, n),
                    weight: *specular_reflectance * f,
                };
                Scatter::Specular {
                    lobes: [Some(lobe), None],
                }
            }
            Bsdf::Dielectric {
                eta,
                specular_reflectance,
                specular_transmittance,
            } => {
                let fr = fresnel.dielectric(cos_o, *eta);
                let r = (fr.f > 0.0).then(|| SpecularLobe {
                    wi: reflect(wo, n),
                    weight: *specular_reflectance * fr.f,
                });
                let t = (fr.f < 1.0).then(|| SpecularLobe {
                    wi: refract_with(wo, n, cos_o, fr.cos_theta_t, fr.eta_ti),
                    weight: *specular_transmittance * ((1.0 - fr.f) * fr.eta_ti * fr.eta_ti),
                });
                Scatter::Specular { lobes: [r, t] }
            }
            Bsdf::TwoSided { front, back } => {
                if cos_o >= 0.0 {
                    front.scatter(wo, n, fresnel)
                } else {
                    back.scatter(wo, -n, fresnel)
                }
            }
        }
    }
}

/// The Lambertian BRDF value times the cosine, `ρ/π · cos θi`, for `wi` on `n`'s side; else 0.
#[inline]
#[must_use]
pub fn diffuse_eval(reflectance: Vec3, n: Vec3, wi: Vec3) -> Vec3 {
    let cos_i = n.dot(wi);
    if cos_i > 0.0 {
        reflectance * (FRAC_1_PI * cos_i)
    } else {
        Vec3::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fresnel::Exact;

    #[test]
    fn one_sided_diffuse_is_black_from_behind() {
        let b = Bsdf::Diffuse {
            reflectance: Vec3::splat(0.5),
        };
        assert_eq!(b.scatter(-Vec3::Z, Vec3::Z, &Exact), Scatter::Black);
        let two = Bsdf::TwoSided {
            front: Box::new(b.clone()),
            back: Box::new(b),
        };
        assert_eq!(
            two.scatter(-Vec3::Z, Vec3::Z, &Exact),
            Scatter::Diffuse {
                reflectance: Vec3::splat(0.5),
                n: -Vec3::Z
            }
        );
    }

    #[test]
    fn dielectric_lobes_sum_to_one_before_eta_scaling() {
        let b = Bsdf::Dielectric {
            eta: 1.5,
            specular_reflectance: Vec3::ONE,
            specular_transmittance: Vec3::ONE,
        };
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let Scatter::Specular {
            lobes: [Some(r), Some(t)],
        } = b.scatter(wo, Vec3::Z, &Exact)
        else {
            panic!()
        };
        // Entering glass, the transmitted weight carries 1/η².
        let sum = r.weight.x + t.weight.x * 1.5 * 1.5;
        assert!((sum - 1.0).abs() < 1e-6, "{sum}");
        assert!(t.wi.z < 0.0 && r.wi.z > 0.0);
    }
}
