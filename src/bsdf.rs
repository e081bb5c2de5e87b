//! The closed set of BSDFs refray renders, and the specular directions they scatter into.
//!
//! Conventions follow Mitsuba 3: `wo` points from the surface towards the viewer (Mitsuba's
//! `si.wi`), `wi` towards the light; both are unit vectors in world space, and `n` is the unit
//! shading normal. `diffuse` and `conductor` are **one-sided**: seen from behind their normal they
//! are black, unless wrapped in `twosided`, which shows the back BSDF about the flipped normal.
//! `dielectric` is two-sided by nature; `eta` = interior / exterior IOR, interior being the side
//! the normal points away from.
//!
//! Colour parameters are [`Texture`]s, evaluated at the hit's [`TexPoint`] (its uv and, on a
//! mesh, its triangle). The smooth BSDFs beyond the
//! first three follow Mitsuba 3.9.1's plugins of the same names:
//! - `plastic`: a Fresnel coat over a diffuse base, one-sided. A delta reflection of weight
//!   `F(cos θo)·R_s` and the diffuse term `ρ/(1 − Fdr_int)·η⁻²·(1 − F(cos θi))(1 − F(cos θo))
//!   ·cos θi/π`, with Fdr_int Mitsuba's fit of the diffuse Fresnel reflectance seen from inside
//!   (`fresnel_diffuse_reflectance(1/η)`); `nonlinear` makes the denominator `1 − ρ·Fdr_int`.
//! - `thindielectric`: a thin pane, two-sided. With R = F(|cos θo|, η), reflection weighs
//!   `R′ = 2R/(1 + R)` (the sum over inter-reflections) and light passes straight through
//!   (`wi = −wo`) with `1 − R′`.
//! - `blendbsdf`: `(1 − w)·first + w·second`, `w` the weight texture's scalar value clipped to
//!   [0, 1] (so weight 0 is the first child), for diffuse parts and delta lobes alike.
//! - `normalmap`: its nested BSDF about the normal `m = 2·texel − 1` the map gives in the
//!   hit's shading frame `(s, t, n)` ([`normal_map_frame`]); light and lobes count only where
//!   a direction is on the same side of both normals, weighed by Mitsuba's shadowing term
//!   ([`Bump`]).
//! - `bumpmap`: the same, about the normal of the surface displaced by its height map
//!   ([`bump_map_normal`], [`Perturbation::Bump`]).

use glam::Vec3;
use std::f32::consts::FRAC_1_PI;

use crate::fresnel::{DielectricFresnel, FresnelModel, fresnel_dielectric};
use crate::ray::{coordinate_system, dot};
use crate::texture::{SurfaceDerivs, TexPoint, Texture};

/// A BSDF with its parameters in linear RGB.
#[derive(Clone, Debug, PartialEq)]
pub enum Bsdf {
    /// Lambertian: `reflectance / π`.
    Diffuse { reflectance: Texture },
    /// A smooth dielectric interface with exact Fresnel; `eta` = int_ior / ext_ior.
    Dielectric {
        eta: f32,
        specular_reflectance: Texture,
        specular_transmittance: Texture,
    },
    /// A smooth conductor with complex IOR `eta + i·k` per channel (relative to the exterior).
    /// `eta = None` is Mitsuba's `material="none"`: a perfect mirror (F = 1).
    Conductor {
        eta_k: Option<(Vec3, Vec3)>,
        specular_reflectance: Texture,
    },
    /// Mitsuba's `twosided`: `front` on the normal's side, `back` (about −n) behind it.
    TwoSided { front: Box<Bsdf>, back: Box<Bsdf> },
    /// Mitsuba's smooth `plastic` (module doc); `fdr_int` = Fdr(1/η).
    Plastic {
        eta: f32,
        diffuse_reflectance: Texture,
        specular_reflectance: Texture,
        nonlinear: bool,
        fdr_int: f32,
    },
    /// Mitsuba's `thindielectric` (module doc); `eta` = int_ior / ext_ior.
    ThinDielectric {
        eta: f32,
        specular_reflectance: Texture,
        specular_transmittance: Texture,
    },
    /// Mitsuba's `blendbsdf`: `(1 − w)·bsdfs[0] + w·bsdfs[1]`, `w` = `weight`'s scalar value.
    Blend {
        weight: Texture,
        bsdfs: Box<[Bsdf; 2]>,
    },
    /// Mitsuba's `normalmap` (module doc): `nested` about the normal `normalmap` gives.
    /// `flip_invalid_normals` mirrors a map normal facing away from the viewer; `shadowing`
    /// applies the shadowing term (`use_shadowing_function`).
    ///
    /// A `bumpmap` is this same wrapper with the normal made from its height map's gradient
    /// ([`Perturbation::Bump`]): everything after the perturbed normal is shared.
    NormalMap {
        map: Perturbation,
        nested: Box<Bsdf>,
        flip_invalid_normals: bool,
        shadowing: bool,
    },
}

/// Where a [`Bsdf::NormalMap`]'s perturbed normal comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Perturbation {
    /// `normalmap`: the texture's colour `c` encodes the normal `2c − 1` ([`map_normal`]).
    Normal(Texture),
    /// `bumpmap`: the normal of the surface displaced by `height` (its `eval_1_grad` times
    /// `scale`, [`bump_map_normal`]).
    Bump { height: Texture, scale: f32 },
}

impl Perturbation {
    /// The perturbed normal at `at` in the shading frame `(s, t, n)` of the hit (not
    /// normalised), or `None` where it has no direction.
    #[must_use]
    pub fn local_normal(&self, at: TexPoint<'_>, [s, t]: [Vec3; 2], n: Vec3) -> Option<Vec3> {
        match self {
            Perturbation::Normal(map) => Some(map_normal(map.eval(at))),
            Perturbation::Bump { height, scale } => {
                let derivs = at.derivs.unwrap_or(SurfaceDerivs {
                    dp_du: s,
                    dp_dv: t,
                    n,
                    n_geo: n,
                });
                bump_map_normal(*scale * height.eval_1_grad(at), derivs, [s, t])
            }
        }
    }

    /// The texture the normal is read from.
    #[must_use]
    pub fn texture(&self) -> &Texture {
        match self {
            Perturbation::Normal(t) | Perturbation::Bump { height: t, .. } => t,
        }
    }
}

/// Mitsuba 3.9.1's `bumpmap` normal (`bumpmap.cpp`, `frame`) for the height gradient `grad`
/// (`scale` applied) at a surface with derivatives `d`: each derivative's component along the
/// shading normal replaced by the gradient, `dp_du′ = dp_du + n(grad.u − n·dp_du)` (likewise
/// v), `n_b = normalize(dp_du′ × dp_dv′)`, turned towards the geometric normal, and taken to
/// the shading frame `(s, t, n)`. `None` where the cross product is zero.
#[must_use]
pub fn bump_map_normal(grad: glam::Vec2, d: SurfaceDerivs, [s, t]: [Vec3; 2]) -> Option<Vec3> {
    let n = d.n;
    let dp_du = n * (grad.x - n.dot(d.dp_du)) + d.dp_du;
    let dp_dv = n * (grad.y - n.dot(d.dp_dv)) + d.dp_dv;
    let mut nb = dp_du.cross(dp_dv).try_normalize()?;
    if d.n_geo.dot(nb) < 0.0 {
        nb = -nb;
    }
    Some(Vec3::new(nb.dot(s), nb.dot(t), nb.dot(n)))
}

/// The shading frame a `normalmap` makes at a hit, in world space: the nested BSDF's normal
/// `n` and tangents `s`, `t`, and the squared roughness `alpha2` of the shadowing term.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormalMapFrame {
    pub n: Vec3,
    pub s: Vec3,
    pub t: Vec3,
    pub alpha2: f32,
}

/// Mitsuba 3.9.1's `normalmap` frame (`normalmap.cpp`, `frame`; `bumpmap.cpp` likewise) for
/// the perturbed normal `m` (in the shading frame `(s, t, n)`: `2·texel − 1` for a normal map,
/// [`bump_map_normal`] for a bump map) at a point seen from `wo`;
/// under `flip_invalid` it becomes `(−m_x, −m_y, m_z)` when `wo` is not on the same side of
/// `m` as of `n` (`(wo·n)·(wo_local·m) ≤ 0`); then `m` is normalised, its tangent is
/// `ŝ = normalize((1, 0, 0) − m·m_x)`, `t̂ = m × ŝ`, and all three go to world space as
/// `x·s + y·t + z·n`. `alpha2 = min(tan²θ_m / 8, 1)` when `shadowing` (else 0, which makes the
/// term 1). `None` where the map's normal is zero (Mitsuba's is then NaN and shades nothing).
#[must_use]
pub fn normal_map_frame(
    m: Vec3,
    wo: Vec3,
    [s, t]: [Vec3; 2],
    n: Vec3,
    flip_invalid: bool,
    shadowing: bool,
) -> Option<NormalMapFrame> {
    let mut m = m;
    let wo_local = Vec3::new(wo.dot(s), wo.dot(t), wo.dot(n));
    if flip_invalid && wo_local.z * wo_local.dot(m) <= 0.0 {
        m = Vec3::new(-m.x, -m.y, m.z);
    }
    let m = m.try_normalize()?;
    let s_local = (Vec3::X - m * m.x).try_normalize()?;
    let t_local = m.cross(s_local);
    let world = |v: Vec3| s * v.x + t * v.y + n * v.z;
    let alpha2 = if shadowing {
        (0.125 * tan2_theta(m.z)).min(1.0)
    } else {
        0.0
    };
    Some(NormalMapFrame {
        n: world(m),
        s: world(s_local),
        t: world(t_local),
        alpha2,
    })
}

/// A `normalmap`'s or `bumpmap`'s frame at a hit with shading normal `n` seen from `wo`
/// ([`normal_map_frame`]), and the map's normal in world space before `flip_invalid_normals`
/// (not normalised); `None` where the map gives no direction.
fn map_frame(
    map: &Perturbation,
    wo: Vec3,
    n: Vec3,
    uv: TexPoint<'_>,
    flip_invalid: bool,
    shadowing: bool,
) -> Option<(NormalMapFrame, Vec3)> {
    // Without tangents (a point made by hand), Mitsuba's basis for a surface with no dp/du.
    let tangents = uv.tangents.unwrap_or_else(|| {
        let (s, t) = coordinate_system(n.as_dvec3());
        [s.as_vec3(), t.as_vec3()]
    });
    // The map's normal is in the hit's own frame, whose normal is `n` or, on the back of a
    // `twosided`, `−n`: read it about the unflipped one.
    let n_hit = uv.derivs.map_or(n, |d| d.n);
    let m = map.local_normal(uv, tangents, n_hit)?;
    let frame = normal_map_frame(m, wo, tangents, n, flip_invalid, shadowing)?;
    Some((frame, tangents[0] * m.x + tangents[1] * m.y + n * m.z))
}

/// The normals a normal or bump map decides by at a hit ([`Bsdf::map_normals`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapNormals {
    /// The map's normal before `flip_invalid_normals` (unit): `wo` on its side or not decides
    /// the flip.
    pub unflipped: Vec3,
    /// The normal the nested BSDF is shaded about (unit): a lobe or light on its side or not
    /// decides whether it counts.
    pub n_map: Vec3,
}

/// The normal a normal map's texel encodes: each channel `c ↦ 2c − 1`.
#[inline]
#[must_use]
pub fn map_normal(texel: Vec3) -> Vec3 {
    texel * 2.0 - Vec3::ONE
}

/// Mitsuba's `Frame::tan_theta_2` of a unit vector with `cos θ = z`: `max(1 − z², 0) / z²`.
#[inline]
#[must_use]
pub fn tan2_theta(z: f32) -> f32 {
    (1.0 - z * z).max(0.0) / (z * z)
}

/// What a `normalmap` does to the light of its nested BSDF (Mitsuba's `eval` and `sample`):
/// a direction `wi` counts only if it is on the same side of the unperturbed normal `n` as of
/// the map's `n_map` (`(n·wi)(n_map·wi) > 0`), and is weighed by the shadowing term of Estevez
/// et al. (`normalmap_helpers.h`), `2 / (1 + √(1 + alpha2·tan²θ))`, θ the angle between `wi`
/// and `n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bump {
    pub n: Vec3,
    pub n_map: Vec3,
    pub alpha2: f32,
}

impl Bump {
    /// The factor on the nested BSDF's value towards `wi`, `None` where it is 0.
    #[inline]
    #[must_use]
    pub fn factor(&self, wi: Vec3) -> Option<f32> {
        let cos = self.n.dot(wi);
        if cos * self.n_map.dot(wi) > 0.0 {
            Some(2.0 / (1.0 + (1.0 + self.alpha2 * tan2_theta(cos)).sqrt()))
        } else {
            None
        }
    }

    /// `scatter` (the nested BSDF's, about `n_map`) as the `normalmap` makes it: every diffuse
    /// part carries this, and every lobe is weighed by [`Bump::factor`] (dropped where 0).
    #[must_use]
    pub fn apply(&self, scatter: Scatter) -> Scatter {
        let lobe = |l: Option<SpecularLobe>| {
            let l = l?;
            let g = self.factor(l.wi)?;
            Some(SpecularLobe {
                weight: l.weight * g,
                ..l
            })
        };
        let part = |p: Option<DiffusePart>| {
            p.map(|p| DiffusePart {
                bump: Some(*self),
                ..p
            })
        };
        match scatter {
            Scatter::Black => Scatter::Black,
            Scatter::Diffuse { reflectance, n } => Scatter::Mixed {
                diffuse: [
                    part(Some(DiffusePart {
                        scale: reflectance,
                        n,
                        coat_eta: None,
                        bump: None,
                    })),
                    None,
                ],
                lobes: [None; MAX_LOBES],
            },
            Scatter::Specular { lobes } => Scatter::Specular {
                lobes: lobes.map(lobe),
            },
            Scatter::Mixed { diffuse, lobes } => Scatter::Mixed {
                diffuse: diffuse.map(part),
                lobes: lobes.map(lobe),
            },
        }
    }
}

/// Mitsuba's fit of the diffuse Fresnel reflectance (the hemispherical average of F) for
/// relative IOR `eta` (`fresnel_diffuse_reflectance`, after d'Eon & Irving for η < 1 and
/// Egan & Hilgeman otherwise).
#[must_use]
pub fn fresnel_diffuse_reflectance(eta: f32) -> f32 {
    if eta < 1.0 {
        -1.4399 * eta * eta + 0.7099 * eta + 0.6681 + 0.0636 / eta
    } else {
        const C: [f32; 6] = [0.919_317, -3.4793, 6.753_35, -7.809_89, 4.985_54, -1.368_81];
        let inv = 1.0 / eta;
        let mut x = 1.0;
        let mut sum = 0.0;
        for c in C {
            sum += c * x;
            x *= inv;
        }
        sum
    }
}

/// The most delta lobes one surface point may have (a blend of two two-lobe BSDFs).
pub const MAX_LOBES: usize = 4;
/// The most diffuse parts one surface point may have (a blend of two).
pub const MAX_DIFFUSE_PARTS: usize = 2;

/// The mirror direction of `wo` about `n` ([`reflected`]).
#[inline]
#[must_use]
pub fn reflect(wo: Vec3, n: Vec3) -> Vec3 {
    Vec3::from(reflected(wo.to_array(), n.to_array()))
}

/// [`reflect`] on coordinates, `2 (wo · n) n − wo`: the one formula, for one hit at a time and
/// for the lane kernels.
#[inline(always)]
#[must_use]
pub fn reflected(wo: [f32; 3], n: [f32; 3]) -> [f32; 3] {
    let two_cos = 2.0 * dot(wo, n);
    let mut out = [0.0; 3];
    for a in 0..3 {
        out[a] = two_cos * n[a] - wo[a];
    }
    out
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

/// The refracted direction given the cosines Fresnel already computed ([`refracted`]).
#[inline]
#[must_use]
pub fn refract_with(wo: Vec3, n: Vec3, cos_theta_i: f32, cos_theta_t: f32, eta_ti: f32) -> Vec3 {
    Vec3::from(refracted(
        wo.to_array(),
        n.to_array(),
        cos_theta_i,
        cos_theta_t,
        eta_ti,
    ))
}

/// [`refract_with`] on coordinates, `−η_ti wo + (η_ti cos θi + cos θt) n`: the one formula, for
/// one hit at a time and for the lane kernels.
#[inline(always)]
#[must_use]
pub fn refracted(
    wo: [f32; 3],
    n: [f32; 3],
    cos_theta_i: f32,
    cos_theta_t: f32,
    eta_ti: f32,
) -> [f32; 3] {
    let bend = eta_ti * cos_theta_i + cos_theta_t;
    let mut out = [0.0; 3];
    for a in 0..3 {
        out[a] = -eta_ti * wo[a] + bend * n[a];
    }
    out
}

/// A smooth dielectric's two lobes on coordinates: reflection, then refraction, each with
/// whether it exists, its direction and its weight. See [`dielectric_lobes`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DielectricLobes {
    pub exists: [bool; 2],
    pub wi: [[f32; 3]; 2],
    pub weight: [[f32; 3]; 2],
}

/// The lobes of a smooth dielectric seen from `wo` about `n` (`cos_o = wo · n`), with the
/// Fresnel parts `fr` of `cos_o` and the reflectance and transmittance there: the reflected
/// direction with weight `ρ_s · F` where `F > 0`, and the refracted one with weight
/// `τ_s · ((1 − F) · η_ti · η_ti)` where `F < 1`. The one formula, for `Bsdf::scatter` (with
/// its Fresnel model's `fr`) and for the lane kernels (with [`fresnel_dielectric`]'s); no
/// branch, the directions and weights are made whether or not the lobes exist.
#[inline(always)]
#[must_use]
pub fn dielectric_lobes(
    wo: [f32; 3],
    n: [f32; 3],
    cos_o: f32,
    fr: &DielectricFresnel,
    reflectance: [f32; 3],
    transmittance: [f32; 3],
) -> DielectricLobes {
    let scale = (1.0 - fr.f) * fr.eta_ti * fr.eta_ti;
    let mut weight = [[0.0; 3]; 2];
    for a in 0..3 {
        weight[0][a] = reflectance[a] * fr.f;
        weight[1][a] = transmittance[a] * scale;
    }
    DielectricLobes {
        exists: [fr.f > 0.0, fr.f < 1.0],
        wi: [
            reflected(wo, n),
            refracted(wo, n, cos_o, fr.cos_theta_t, fr.eta_ti),
        ],
        weight,
    }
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
    /// Diffuse parts lit by the lights and delta lobes traced, both (plastic, blendbsdf).
    Mixed {
        diffuse: [Option<DiffusePart>; MAX_DIFFUSE_PARTS],
        lobes: [Option<SpecularLobe>; MAX_LOBES],
    },
}

impl Scatter {
    /// The delta lobes to trace, in lobe order (none for `Black` and `Diffuse`). The integrator
    /// bounds every lobe by one depth and ray budget, whatever the BSDF that made it.
    #[inline(always)]
    #[must_use]
    pub fn lobes(&self) -> &[Option<SpecularLobe>] {
        match self {
            Scatter::Black | Scatter::Diffuse { .. } => &[],
            Scatter::Specular { lobes } => lobes,
            Scatter::Mixed { lobes, .. } => lobes,
        }
    }
}

/// A diffuse part: `scale · cos θi/π` towards a light at `wi` on `n`'s side, times
/// `1 − F(cos θi, coat_eta)` when a Fresnel coat covers it (plastic), and times a normal
/// map's [`Bump::factor`] when one perturbed `n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiffusePart {
    pub scale: Vec3,
    pub n: Vec3,
    pub coat_eta: Option<f32>,
    pub bump: Option<Bump>,
}

impl DiffusePart {
    /// The BSDF value times the cosine towards `wi`.
    #[inline]
    #[must_use]
    pub fn eval(&self, wi: Vec3, fresnel: &impl FresnelModel) -> Vec3 {
        let cos_i = self.n.dot(wi);
        if cos_i <= 0.0 {
            return Vec3::ZERO;
        }
        let coat = self
            .coat_eta
            .map_or(1.0, |eta| 1.0 - fresnel.dielectric(cos_i, eta).f);
        let value = self.scale * (coat * cos_i * FRAC_1_PI);
        match self.bump {
            None => value,
            Some(bump) => bump.factor(wi).map_or(Vec3::ZERO, |g| value * g),
        }
    }
}

/// The sum of the diffuse parts' values towards `wi`.
#[must_use]
pub fn diffuse_parts_eval(
    parts: &[Option<DiffusePart>],
    wi: Vec3,
    fresnel: &impl FresnelModel,
) -> Vec3 {
    parts
        .iter()
        .flatten()
        .fold(Vec3::ZERO, |acc, p| acc + p.eval(wi, fresnel))
}

/// A [`Scatter`] taken apart, for combining (blendbsdf): diffuse parts and delta lobes.
#[derive(Clone, Copy, Debug, Default)]
struct Parts {
    diffuse: [Option<DiffusePart>; MAX_DIFFUSE_PARTS],
    lobes: [Option<SpecularLobe>; MAX_LOBES],
}

impl Parts {
    /// Adds `s` scaled by `w`; parts beyond the capacity (refused at load) are dropped.
    fn add(&mut self, s: Scatter, w: f32) {
        let mut push_part = |p: DiffusePart| {
            if let Some(slot) = self.diffuse.iter_mut().find(|d| d.is_none()) {
                *slot = Some(DiffusePart {
                    scale: p.scale * w,
                    ..p
                });
            }
        };
        let mut lobes_in: [Option<SpecularLobe>; MAX_LOBES] = [None; MAX_LOBES];
        match s {
            Scatter::Black => {}
            Scatter::Diffuse { reflectance, n } => push_part(DiffusePart {
                scale: reflectance,
                n,
                coat_eta: None,
                bump: None,
            }),
            Scatter::Specular { lobes } => lobes_in[..2].copy_from_slice(&lobes),
            Scatter::Mixed { diffuse, lobes } => {
                diffuse.into_iter().flatten().for_each(&mut push_part);
                lobes_in = lobes;
            }
        }
        for lobe in lobes_in.into_iter().flatten() {
            if let Some(slot) = self.lobes.iter_mut().find(|l| l.is_none()) {
                *slot = Some(SpecularLobe {
                    weight: lobe.weight * w,
                    ..lobe
                });
            }
        }
    }
}

impl Bsdf {
    /// How light scatters towards `wo` at a point with unit shading normal `n`, with the Fresnel
    /// reflectance of `fresnel` (refray's is [`crate::fresnel::Exact`]).
    /// `at` is where textures are evaluated: a [`TexPoint`], or just a uv.
    #[inline]
    #[must_use]
    pub fn scatter<'a>(
        &self,
        wo: Vec3,
        n: Vec3,
        at: impl Into<TexPoint<'a>>,
        fresnel: &impl FresnelModel,
    ) -> Scatter {
        self.scatter_at(wo, n, at.into(), fresnel)
    }

    /// [`Bsdf::scatter`] into `out`: a diffuse BSDF, the commonest, inline; the others out of
    /// line, so that a diffuse hit does not pay for the setup of the whole match (nor for
    /// moving the largest variant's bytes, as returning a `Scatter` from either would).
    #[inline(always)]
    pub fn scatter_into(
        &self,
        out: &mut Scatter,
        wo: Vec3,
        n: Vec3,
        uv: TexPoint<'_>,
        fresnel: &impl FresnelModel,
    ) {
        match self {
            Bsdf::Diffuse { reflectance } => {
                *out = diffuse_scatter(reflectance, wo, n, uv);
            }
            // Out of line, returned into `out` (only these hits pay for the move).
            _ => *out = self.scatter_other(wo, n, uv, fresnel),
        }
    }

    /// [`Bsdf::scatter`] with its texture point given (for the BSDFs made of others).
    #[inline(always)]
    fn scatter_at(
        &self,
        wo: Vec3,
        n: Vec3,
        uv: TexPoint<'_>,
        fresnel: &impl FresnelModel,
    ) -> Scatter {
        let mut out = Scatter::Black;
        self.scatter_into(&mut out, wo, n, uv, fresnel);
        out
    }

    /// [`Bsdf::scatter_into`] for every BSDF but a plain diffuse one, out of line.
    #[inline(never)]
    fn scatter_other(
        &self,
        wo: Vec3,
        n: Vec3,
        uv: TexPoint<'_>,
        fresnel: &impl FresnelModel,
    ) -> Scatter {
        let cos_o = wo.dot(n);
        match self {
            Bsdf::Diffuse { reflectance } => diffuse_scatter(reflectance, wo, n, uv),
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
                    weight: specular_reflectance.eval(uv) * f,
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
                let l = dielectric_lobes(
                    wo.to_array(),
                    n.to_array(),
                    cos_o,
                    &fr,
                    specular_reflectance.eval(uv).to_array(),
                    specular_transmittance.eval(uv).to_array(),
                );
                let lobe = |k: usize| {
                    l.exists[k].then(|| SpecularLobe {
                        wi: Vec3::from(l.wi[k]),
                        weight: Vec3::from(l.weight[k]),
                    })
                };
                Scatter::Specular {
                    lobes: [lobe(0), lobe(1)],
                }
            }
            Bsdf::TwoSided { front, back } => {
                if cos_o >= 0.0 {
                    front.scatter_at(wo, n, uv, fresnel)
                } else {
                    back.scatter_at(wo, -n, uv, fresnel)
                }
            }
            Bsdf::Plastic {
                eta,
                diffuse_reflectance,
                specular_reflectance,
                nonlinear,
                fdr_int,
            } => {
                if cos_o <= 0.0 {
                    return Scatter::Black;
                }
                let f_o = fresnel.dielectric(cos_o, *eta).f;
                let rho = diffuse_reflectance.eval(uv);
                let denominator = if *nonlinear {
                    Vec3::ONE - rho * *fdr_int
                } else {
                    Vec3::splat(1.0 - fdr_int)
                };
                let scale = rho / denominator * ((1.0 - f_o) / (eta * eta));
                let mut lobes = [None; MAX_LOBES];
                lobes[0] = (f_o > 0.0).then(|| SpecularLobe {
                    wi: reflect(wo, n),
                    weight: specular_reflectance.eval(uv) * f_o,
                });
                Scatter::Mixed {
                    diffuse: [
                        Some(DiffusePart {
                            scale,
                            n,
                            coat_eta: Some(*eta),
                            bump: None,
                        }),
                        None,
                    ],
                    lobes,
                }
            }
            Bsdf::ThinDielectric {
                eta,
                specular_reflectance,
                specular_transmittance,
            } => {
                let r = fresnel.dielectric(cos_o.abs(), *eta).f;
                // The sum over the pane's inter-reflections, as Mitsuba's thindielectric.
                let r = r * 2.0 / (1.0 + r);
                let t = 1.0 - r;
                let reflected = (r > 0.0).then(|| SpecularLobe {
                    wi: reflect(wo, n),
                    weight: specular_reflectance.eval(uv) * r,
                });
                let passed = (t > 0.0).then(|| SpecularLobe {
                    wi: -wo,
                    weight: specular_transmittance.eval(uv) * t,
                });
                Scatter::Specular {
                    lobes: [reflected, passed],
                }
            }
            Bsdf::Blend { weight, bsdfs } => {
                let w = weight.eval_1(uv).clamp(0.0, 1.0);
                // Mitsuba's extremes select one child alone.
                if w <= 0.0 {
                    return bsdfs[0].scatter_at(wo, n, uv, fresnel);
                }
                if w >= 1.0 {
                    return bsdfs[1].scatter_at(wo, n, uv, fresnel);
                }
                let mut parts = Parts::default();
                parts.add(bsdfs[0].scatter_at(wo, n, uv, fresnel), 1.0 - w);
                parts.add(bsdfs[1].scatter_at(wo, n, uv, fresnel), w);
                Scatter::Mixed {
                    diffuse: parts.diffuse,
                    lobes: parts.lobes,
                }
            }
            Bsdf::NormalMap {
                map,
                nested,
                flip_invalid_normals,
                shadowing,
            } => {
                let Some((frame, _)) = map_frame(map, wo, n, uv, *flip_invalid_normals, *shadowing)
                else {
                    return Scatter::Black;
                };
                let at = TexPoint {
                    tangents: Some([frame.s, frame.t]),
                    ..uv
                };
                let bump = Bump {
                    n,
                    n_map: frame.n,
                    alpha2: frame.alpha2,
                };
                bump.apply(nested.scatter_at(wo, frame.n, at, fresnel))
            }
        }
    }

    /// The normals the first normal or bump map in this BSDF decides by at a hit with shading
    /// normal `n` seen from `wo` (a `twosided`'s side as [`Bsdf::scatter_into`] takes it);
    /// `None` without a map. For the decision margins (`crate::margins`).
    #[must_use]
    pub fn map_normals(&self, wo: Vec3, n: Vec3, uv: TexPoint<'_>) -> Option<MapNormals> {
        match self {
            Bsdf::NormalMap {
                map,
                flip_invalid_normals,
                shadowing,
                ..
            } => {
                let (frame, unflipped) =
                    map_frame(map, wo, n, uv, *flip_invalid_normals, *shadowing)?;
                Some(MapNormals {
                    unflipped: unflipped.try_normalize()?,
                    n_map: frame.n,
                })
            }
            Bsdf::TwoSided { front, back } => {
                if wo.dot(n) >= 0.0 {
                    front.map_normals(wo, n, uv)
                } else {
                    back.map_normals(wo, -n, uv)
                }
            }
            Bsdf::Blend { bsdfs, .. } => bsdfs[0]
                .map_normals(wo, n, uv)
                .or_else(|| bsdfs[1].map_normals(wo, n, uv)),
            Bsdf::Diffuse { .. }
            | Bsdf::Dielectric { .. }
            | Bsdf::Conductor { .. }
            | Bsdf::Plastic { .. }
            | Bsdf::ThinDielectric { .. } => None,
        }
    }

    /// The index of refraction (`int_ior / ext_ior`) this BSDF decides total internal
    /// reflection by: the first smooth dielectric in it, if any (for the decision margins).
    #[must_use]
    pub fn refraction_eta(&self) -> Option<f32> {
        match self {
            Bsdf::Dielectric { eta, .. } => Some(*eta),
            Bsdf::TwoSided { front, back } => {
                front.refraction_eta().or_else(|| back.refraction_eta())
            }
            Bsdf::Blend { bsdfs, .. } => bsdfs.iter().find_map(Bsdf::refraction_eta),
            Bsdf::NormalMap { nested, .. } => nested.refraction_eta(),
            Bsdf::Diffuse { .. }
            | Bsdf::Conductor { .. }
            | Bsdf::Plastic { .. }
            | Bsdf::ThinDielectric { .. } => None,
        }
    }

    /// The most (diffuse parts, delta lobes) a surface point of this BSDF can have.
    #[must_use]
    pub fn capacity_needed(&self) -> (usize, usize) {
        match self {
            Bsdf::Diffuse { .. } => (1, 0),
            Bsdf::Conductor { .. } => (0, 1),
            Bsdf::Dielectric { .. } | Bsdf::ThinDielectric { .. } => (0, 2),
            Bsdf::Plastic { .. } => (1, 1),
            Bsdf::TwoSided { front, back } => {
                let (f, b) = (front.capacity_needed(), back.capacity_needed());
                (f.0.max(b.0), f.1.max(b.1))
            }
            Bsdf::Blend { bsdfs, .. } => {
                let (a, b) = (bsdfs[0].capacity_needed(), bsdfs[1].capacity_needed());
                (a.0 + b.0, a.1 + b.1)
            }
            Bsdf::NormalMap { nested, .. } => nested.capacity_needed(),
        }
    }

    /// Whether hits need the tangents of their shading frame ([`TexPoint::tangents`]): a
    /// `normalmap` anywhere in this BSDF.
    #[inline]
    #[must_use]
    pub fn uses_frame(&self) -> bool {
        match self {
            Bsdf::NormalMap { .. } => true,
            Bsdf::TwoSided { front, back } => front.uses_frame() || back.uses_frame(),
            Bsdf::Blend { bsdfs, .. } => bsdfs[0].uses_frame() || bsdfs[1].uses_frame(),
            Bsdf::Diffuse { .. }
            | Bsdf::Dielectric { .. }
            | Bsdf::Conductor { .. }
            | Bsdf::Plastic { .. }
            | Bsdf::ThinDielectric { .. } => false,
        }
    }

    /// Whether any parameter is a texture that varies over the surface (hits then need uv).
    /// The `mesh_attribute` textures among them are listed by [`Bsdf::textures`].
    #[inline]
    #[must_use]
    pub fn uses_uv(&self) -> bool {
        // The leaves inline, so that a hit on an untextured BSDF pays no call for it.
        match self {
            Bsdf::Diffuse { reflectance } => reflectance.varies(),
            Bsdf::Conductor {
                specular_reflectance,
                ..
            } => specular_reflectance.varies(),
            Bsdf::Dielectric {
                specular_reflectance,
                specular_transmittance,
                ..
            }
            | Bsdf::ThinDielectric {
                specular_reflectance,
                specular_transmittance,
                ..
            } => specular_reflectance.varies() || specular_transmittance.varies(),
            Bsdf::Plastic {
                diffuse_reflectance,
                specular_reflectance,
                ..
            } => diffuse_reflectance.varies() || specular_reflectance.varies(),
            Bsdf::TwoSided { .. } | Bsdf::Blend { .. } | Bsdf::NormalMap { .. } => {
                self.nested_uses_uv()
            }
        }
    }

    /// [`Bsdf::uses_uv`] of a BSDF with children.
    #[inline(never)]
    fn nested_uses_uv(&self) -> bool {
        match self {
            Bsdf::TwoSided { front, back } => front.uses_uv() || back.uses_uv(),
            Bsdf::Blend { weight, bsdfs } => {
                weight.varies() || bsdfs[0].uses_uv() || bsdfs[1].uses_uv()
            }
            Bsdf::NormalMap { map, nested, .. } => map.texture().varies() || nested.uses_uv(),
            _ => self.uses_uv(),
        }
    }
}

impl Bsdf {
    /// Every texture of this BSDF and its children, with whether it is read as a scalar
    /// (`eval_1`, a blend weight) rather than a colour.
    pub fn textures<'a>(&'a self, out: &mut Vec<(&'a Texture, bool)>) {
        match self {
            Bsdf::Diffuse { reflectance } => out.push((reflectance, false)),
            Bsdf::Conductor {
                specular_reflectance,
                ..
            } => out.push((specular_reflectance, false)),
            Bsdf::Dielectric {
                specular_reflectance,
                specular_transmittance,
                ..
            }
            | Bsdf::ThinDielectric {
                specular_reflectance,
                specular_transmittance,
                ..
            } => {
                out.push((specular_reflectance, false));
                out.push((specular_transmittance, false));
            }
            Bsdf::Plastic {
                diffuse_reflectance,
                specular_reflectance,
                ..
            } => {
                out.push((diffuse_reflectance, false));
                out.push((specular_reflectance, false));
            }
            Bsdf::TwoSided { front, back } => {
                front.textures(out);
                back.textures(out);
            }
            Bsdf::Blend { weight, bsdfs } => {
                out.push((weight, true));
                bsdfs[0].textures(out);
                bsdfs[1].textures(out);
            }
            Bsdf::NormalMap { map, nested, .. } => {
                out.push((map.texture(), matches!(map, Perturbation::Bump { .. })));
                nested.textures(out);
            }
        }
    }
}

/// Whether a one-sided BSDF about `n` is seen from its front from `wo` (`wo · n > 0`; `wo` is
/// the negated ray direction): the one test, for `Bsdf::scatter`'s diffuse BSDF and for the
/// integrator's wave of diffuse hits, lane by lane.
#[inline(always)]
#[must_use]
pub fn sees_front(wo: [f32; 3], n: [f32; 3]) -> bool {
    dot(wo, n) > 0.0
}

/// What a `diffuse` BSDF of `reflectance` does at a point seen from `wo` about `n`.
#[inline(always)]
fn diffuse_scatter(reflectance: &Texture, wo: Vec3, n: Vec3, uv: TexPoint<'_>) -> Scatter {
    if sees_front(wo.to_array(), n.to_array()) {
        Scatter::Diffuse {
            reflectance: reflectance.eval(uv),
            n,
        }
    } else {
        Scatter::Black
    }
}

/// The Lambertian BRDF value times the cosine, `ρ/π · cos θi`, for `wi` on `n`'s side; else 0
/// ([`lambert`]).
#[inline]
#[must_use]
pub fn diffuse_eval(reflectance: Vec3, n: Vec3, wi: Vec3) -> Vec3 {
    Vec3::from(lambert(reflectance.to_array(), n.to_array(), wi.to_array()))
}

/// [`diffuse_eval`] on coordinates: `ρ · (1/π · cos θi)` where `cos θi = n · wi > 0`, else 0.
/// The one formula, for one hit at a time and for the lane kernels; the side is a select.
#[inline(always)]
#[must_use]
pub fn lambert(reflectance: [f32; 3], n: [f32; 3], wi: [f32; 3]) -> [f32; 3] {
    let cos_i = dot(n, wi);
    let c = FRAC_1_PI * cos_i;
    let lit = cos_i > 0.0;
    let mut f = [0.0; 3];
    for a in 0..3 {
        f[a] = if lit { reflectance[a] * c } else { 0.0 };
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fresnel::Exact;
    use glam::Vec2;

    #[test]
    fn one_sided_diffuse_is_black_from_behind() {
        let b = Bsdf::Diffuse {
            reflectance: Vec3::splat(0.5).into(),
        };
        assert_eq!(
            b.scatter(-Vec3::Z, Vec3::Z, Vec2::ZERO, &Exact),
            Scatter::Black
        );
        let two = Bsdf::TwoSided {
            front: Box::new(b.clone()),
            back: Box::new(b),
        };
        assert_eq!(
            two.scatter(-Vec3::Z, Vec3::Z, Vec2::ZERO, &Exact),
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
            specular_reflectance: Vec3::ONE.into(),
            specular_transmittance: Vec3::ONE.into(),
        };
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let Scatter::Specular {
            lobes: [Some(r), Some(t)],
        } = b.scatter(wo, Vec3::Z, Vec2::ZERO, &Exact)
        else {
            panic!()
        };
        // Entering glass, the transmitted weight carries 1/η².
        let sum = r.weight.x + t.weight.x * 1.5 * 1.5;
        assert!((sum - 1.0).abs() < 1e-6, "{sum}");
        assert!(t.wi.z < 0.0 && r.wi.z > 0.0);
    }
}
