//! Emitters: the delta lights that illuminate diffuse surfaces, and the background seen by
//! escaping rays.
//!
//! Every light is a delta light, evaluated exactly as Mitsuba 3.9.1's `sample_direction` of the
//! plugin of the same name evaluates it (one deterministic sample: there is nothing to
//! sample). [`Light::incident`] answers, for a surface point, the three things the integrator's
//! light loop needs: the direction towards the light, where the shadow ray ends, and what
//! arrives.
//!
//! * `point` (`point.cpp`): radiant intensity `I` in W/sr; irradiance `I cos θ / d²`, no
//!   cosine at the light.
//! * `directional` (`directional.cpp`): irradiance `E` (W/m² normal to the light's direction)
//!   arriving along `d = world_from_light · ẑ` from infinitely far away. Mitsuba does not
//!   renormalise `d` when `to_world` scales, and neither does refray.
//! * `spot` (`spot.cpp`): a point light at the light frame's origin facing `+z`, with
//!   intensity `I · falloff(θ)`; the falloff is 1 inside `beam_width`, 0 outside
//!   `cutoff_angle` and, in between, **linear in the angle**, `(cutoff − θ)/(cutoff − beam)`.
//!   An optional `texture` multiplies the intensity by its value (`eval`, three channels) at
//!   `uv = (½ + ½·l_x/(l_z·tan cutoff), ½ + ½·l_y/(l_z·tan cutoff))`, `l` the light-frame
//!   direction towards the point: the cutoff cone's tangent square fills the image, +x of
//!   the light frame towards larger u, +y towards larger v (the image's lower rows).
//! * `projector` (`projector.cpp`): a pinhole projecting an image of irradiance `E · scale`
//!   onto the plane one unit in front of it, as Mitsuba's perspective camera maps its film:
//!   `uv = (½ − ½·cot(fov_x/2)·x_l/z_l, ½ − ½·aspect·cot(fov_x/2)·y_l/z_l)`, aspect the
//!   image's width / height (1 for a constant), so the light frame's +x ("left") goes to
//!   smaller u and the image's top row (v = 0) to +y. A point `x_l` of the light frame with
//!   uv in [0, 1]² and `z_l > 0` receives `π · scale · E(uv) / (z_l² · cos θ)` (Mitsuba's
//!   normalisation; the image itself is not rescaled), nothing outside.
//!
//! The choices a validation mutation may replace (the spot's falloff and uv, the projector's
//! uv) go through [`LightModel`]; [`Mitsuba`] is the model every render uses.
//!
//! The background ([`Background`]) is the `constant` or `envmap` environment: it is seen by
//! rays that escape the scene and **lights nothing** (`docs/design.md` §1). In Mitsuba an
//! environment also lights the scene; refray's Whitted radiance, and the validation
//! integrator, use it as a background only.

use glam::{Mat3, Vec2, Vec3};

use crate::envmap::EnvMap;
use crate::ray::dot;
use crate::texture::Texture;

/// The parts of the lights' evaluation a validation mutation may replace (each defaults to
/// Mitsuba's own).
pub trait LightModel {
    /// A spot light's angular falloff for the light-frame direction `local`.
    #[inline(always)]
    fn spot_falloff(&self, spot: &SpotLight, local: Vec3) -> f32 {
        spot.falloff(local)
    }

    /// Where a spot light's texture is read for the light-frame direction `local`.
    #[inline(always)]
    fn spot_uv(&self, spot: &SpotLight, local: Vec3) -> Vec2 {
        spot.uv(local)
    }

    /// Where a projector's image is read for the light-frame point `x_l` (`z_l > 0`).
    #[inline(always)]
    fn projector_uv(&self, projector: &ProjectorLight, x_l: Vec3) -> Vec2 {
        projector.uv(x_l)
    }
}

/// Mitsuba 3.9.1's lights, every default of [`LightModel`].
#[derive(Clone, Copy, Debug, Default)]
pub struct Mitsuba;

impl LightModel for Mitsuba {}

/// An isotropic point light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLight {
    pub position: Vec3,
    /// Radiant intensity, W/sr.
    pub intensity: Vec3,
}

/// A light infinitely far away, arriving along one direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectionalLight {
    /// The direction light travels in, `world_from_light · ẑ` (unit unless `to_world` scales).
    pub direction: Vec3,
    /// Irradiance normal to `direction`, W/m².
    pub irradiance: Vec3,
}

/// A spot light: a point light whose intensity falls off with the angle from its axis.
#[derive(Clone, Debug, PartialEq)]
pub struct SpotLight {
    pub position: Vec3,
    /// The linear part of the inverse of `to_world`: world directions into the light frame,
    /// whose `+z` is the spot's axis.
    pub light_from_world: Mat3,
    /// Radiant intensity on the axis, W/sr.
    pub intensity: Vec3,
    /// `cutoff_angle` in radians.
    pub cutoff: f32,
    pub cos_cutoff: f32,
    pub cos_beam: f32,
    /// `1 / (cutoff − beam_width)`, radians⁻¹ (infinite when they are equal: a hard edge).
    pub inv_transition: f32,
    /// `tan(cutoff)`: the half-width of the texture's square at unit distance along the axis.
    pub uv_factor: f32,
    /// The projected `texture`, if any (it varies: Mitsuba refuses a constant one).
    pub texture: Option<Texture>,
}

/// A projector: Mitsuba's `projector`, an image of irradiance thrown through a pinhole.
#[derive(Clone, Debug, PartialEq)]
pub struct ProjectorLight {
    pub position: Vec3,
    /// The inverse of `to_world`, linear part: `x_l = light_from_world · (x − position)`.
    pub light_from_world: Mat3,
    /// `world_from_light · ẑ`, not renormalised (as in Mitsuba).
    pub axis: Vec3,
    /// `cot(fov_x / 2)`: maps `x_l/z_l` to the image's half-width.
    pub cot_half_fov: f32,
    /// The image's width / height (1 for a constant irradiance).
    pub aspect: f32,
    /// `π · scale`: the irradiance's factor at unit depth on the axis.
    pub pi_scale: f32,
    /// The irradiance `E` (a constant or an image, linear RGB).
    pub irradiance: Texture,
}

/// One of the scene's delta lights: a closed set, each evaluated as its Mitsuba plugin.
#[derive(Clone, Debug, PartialEq)]
pub enum Light {
    Point(PointLight),
    Directional(DirectionalLight),
    Spot(SpotLight),
    Projector(ProjectorLight),
}

impl From<PointLight> for Light {
    fn from(p: PointLight) -> Self {
        Light::Point(p)
    }
}

/// Where a shadow ray towards a light ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ShadowEnd {
    /// At the light's position: the ray goes from the spawned origin to this point, `t_max = 1`.
    At(Vec3),
    /// Nowhere: the light is infinitely far away along `wi`, and the shadow ray has
    /// `t_max = ∞`. Mitsuba ends it at `x + wi · 2 max(R, |x − c|)` (`R`, `c` the scene's
    /// bounding sphere), which is past every primitive; an unbounded ray is blocked by exactly
    /// the same primitives and needs no scene bound.
    Infinity,
}

/// What arrives at a surface point from one light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Arriving {
    /// Radiant intensity (W/sr) from a point at squared distance `dist2`; the irradiance normal
    /// to `wi` is `intensity / dist2` (the integrator's policy owns the falloff).
    Intensity { intensity: Vec3, dist2: f32 },
    /// Irradiance normal to `wi`, W/m², already at the surface.
    Irradiance(Vec3),
}

/// A light as seen from one surface point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Incident {
    /// Direction from the surface point towards the light (unit for every light but a
    /// directional light whose `to_world` scales).
    pub wi: Vec3,
    pub shadow: ShadowEnd,
    pub arriving: Arriving,
}

/// The unit direction from `p` towards `position` and the squared distance between them:
/// `t = position − p`, `d² = t · t`, `t / √d²`. The one formula, for [`Light::incident`] and for
/// the lane kernels, which call it lane by lane.
#[inline(always)]
#[must_use]
pub fn towards(position: [f32; 3], p: [f32; 3]) -> ([f32; 3], f32) {
    let mut t = [0.0; 3];
    for a in 0..3 {
        t[a] = position[a] - p[a];
    }
    let dist2 = dot(t, t);
    let len = dist2.sqrt();
    let mut wi = [0.0; 3];
    for a in 0..3 {
        wi[a] = t[a] / len;
    }
    (wi, dist2)
}

/// The term a light of `intensity` gives a surface whose BSDF value times the cosine is `f`,
/// at falloff `falloff` (the squared distance, under refray's policy): `f · I / falloff`. The
/// one formula, for the integrator's light terms and for the lane kernels.
#[inline(always)]
#[must_use]
pub fn intensity_term(f: [f32; 3], intensity: [f32; 3], falloff: f32) -> [f32; 3] {
    let mut l = [0.0; 3];
    for a in 0..3 {
        l[a] = (f[a] * intensity[a]) / falloff;
    }
    l
}

impl Light {
    /// The light as seen from `p`, or `None` where it sends nothing there (outside a spot's
    /// cone or a projector's frustum), evaluated with `model` ([`Mitsuba`], unless a
    /// validation mutation swaps in another).
    #[inline(always)]
    #[must_use]
    pub fn incident(&self, p: Vec3, model: &impl LightModel) -> Option<Incident> {
        match self {
            Light::Point(l) => {
                let (wi, dist2) = towards(l.position.to_array(), p.to_array());
                Some(Incident {
                    wi: Vec3::from(wi),
                    shadow: ShadowEnd::At(l.position),
                    arriving: Arriving::Intensity {
                        intensity: l.intensity,
                        dist2,
                    },
                })
            }
            Light::Directional(l) => Some(Incident {
                wi: -l.direction,
                shadow: ShadowEnd::Infinity,
                arriving: Arriving::Irradiance(l.irradiance),
            }),
            Light::Spot(l) => {
                let (wi, dist2) = towards(l.position.to_array(), p.to_array());
                let wi = Vec3::from(wi);
                let local = l.light_from_world * -wi;
                let falloff = model.spot_falloff(l, local);
                if falloff <= 0.0 {
                    return None;
                }
                let intensity = match &l.texture {
                    // Mitsuba: intensity · texture, then · falloff / d².
                    Some(t) => l.intensity * t.eval(model.spot_uv(l, local)) * falloff,
                    None => l.intensity * falloff,
                };
                Some(Incident {
                    wi,
                    shadow: ShadowEnd::At(l.position),
                    arriving: Arriving::Intensity { intensity, dist2 },
                })
            }
            Light::Projector(l) => {
                let x_l = l.light_from_world * (p - l.position);
                if x_l.z <= 0.0 {
                    return None;
                }
                let uv = model.projector_uv(l, x_l);
                if !((0.0..=1.0).contains(&uv.x) && (0.0..=1.0).contains(&uv.y)) {
                    return None;
                }
                let wi = Vec3::from(towards(l.position.to_array(), p.to_array()).0);
                let cos_theta = -l.axis.dot(wi);
                Some(Incident {
                    wi,
                    shadow: ShadowEnd::At(l.position),
                    arriving: Arriving::Irradiance(
                        l.irradiance.eval(uv) * l.pi_scale / (x_l.z * x_l.z * cos_theta),
                    ),
                })
            }
        }
    }

    /// How near `p` lies to an edge where this light's value jumps, for the decision margins
    /// (`crate::margins`): the angle between the direction from the light to `p` and the
    /// edge, and `p`'s distance from the light. A spot light's cone has such an edge only when
    /// `beam_width` equals `cutoff_angle` (else its falloff reaches 0 continuously); a
    /// projector's frustum always has one. Point and directional lights have none.
    #[must_use]
    pub fn hard_edge(&self, p: Vec3) -> Option<(f64, f64)> {
        match self {
            Light::Point(_) | Light::Directional(_) => None,
            Light::Spot(l) => {
                if l.inv_transition.is_finite() {
                    return None;
                }
                let local = (l.light_from_world.as_dmat3()) * (p - l.position).as_dvec3();
                let theta = (local.z / local.length()).clamp(-1.0, 1.0).acos();
                let dist = (p - l.position).as_dvec3().length();
                Some(((theta - f64::from(l.cutoff)).abs(), dist))
            }
            Light::Projector(l) => {
                let x = l.light_from_world.as_dmat3() * (p - l.position).as_dvec3();
                if x.z <= 0.0 {
                    return None;
                }
                // The frustum's half-widths in tangent units, and the point's tangents.
                let half_x = 1.0 / f64::from(l.cot_half_fov);
                let half_y = half_x / f64::from(l.aspect);
                let (tx, ty) = (x.x / x.z, x.y / x.z);
                let gap = (half_x - tx.abs()).abs().min((half_y - ty.abs()).abs());
                let angle = gap / (1.0 + tx * tx + ty * ty);
                Some((angle, (p - l.position).as_dvec3().length()))
            }
        }
    }
}

impl ProjectorLight {
    /// Mitsuba's image coordinates of the light-frame point `x_l` (module doc).
    #[inline]
    #[must_use]
    pub fn uv(&self, x_l: Vec3) -> Vec2 {
        let half = 0.5 * self.cot_half_fov / x_l.z;
        Vec2::new(0.5 - half * x_l.x, 0.5 - half * self.aspect * x_l.y)
    }
}

impl SpotLight {
    /// Mitsuba's `direction_to_uv` for the light-frame direction `local` (any length).
    #[inline]
    #[must_use]
    pub fn uv(&self, local: Vec3) -> Vec2 {
        Vec2::new(
            0.5 + 0.5 * local.x / (local.z * self.uv_factor),
            0.5 + 0.5 * local.y / (local.z * self.uv_factor),
        )
    }

    /// Mitsuba's `falloff_curve` for the light-frame direction `local` (any length).
    #[inline]
    #[must_use]
    pub fn falloff(&self, local: Vec3) -> f32 {
        let cos_theta = local.normalize().z;
        if cos_theta <= self.cos_cutoff {
            0.0
        } else if cos_theta >= self.cos_beam {
            1.0
        } else {
            (self.cutoff - cos_theta.acos()) * self.inv_transition
        }
    }
}

/// What a ray that escapes the scene sees. It lights nothing (`docs/design.md` §1).
#[derive(Clone, Debug, PartialEq)]
pub enum Background {
    /// The `constant` environment's radiance (zero without an environment emitter).
    Constant(Vec3),
    /// The `envmap` environment.
    EnvMap(Box<EnvMap>),
}

impl Background {
    /// The radiance seen along direction `d` (any length).
    #[inline]
    #[must_use]
    pub fn radiance(&self, d: Vec3) -> Vec3 {
        match self {
            Background::Constant(l) => *l,
            Background::EnvMap(env) => env.radiance(d),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    impl Light {
        fn incident_mitsuba(&self, p: Vec3) -> Option<Incident> {
            self.incident(p, &Mitsuba)
        }
    }

    fn spot(cutoff_deg: f32, beam_deg: f32) -> SpotLight {
        let cutoff = cutoff_deg.to_radians();
        let beam = beam_deg.to_radians();
        SpotLight {
            position: Vec3::ZERO,
            light_from_world: Mat3::IDENTITY,
            intensity: Vec3::ONE,
            cutoff,
            cos_cutoff: cutoff.cos(),
            cos_beam: beam.cos(),
            inv_transition: 1.0 / (cutoff - beam),
            uv_factor: cutoff.tan(),
            texture: None,
        }
    }

    fn at_angle(deg: f32) -> Vec3 {
        let t = deg.to_radians();
        Vec3::new(t.sin(), 0.0, t.cos())
    }

    /// Mitsuba's falloff is linear in the angle (checked in Mitsuba: 16° → 0.8, 17.5° → 0.5,
    /// 20° → 0 for cutoff 20°, beam 15°); a falloff linear in cos θ would give 0.806 at 16°.
    #[test]
    fn spot_falloff_is_linear_in_the_angle() {
        let s = spot(20.0, 15.0);
        assert_eq!(s.falloff(at_angle(0.0)), 1.0);
        assert_eq!(s.falloff(at_angle(14.9)), 1.0);
        assert!((s.falloff(at_angle(16.0)) - 0.8).abs() < 1e-4);
        assert!((s.falloff(at_angle(17.5)) - 0.5).abs() < 1e-4);
        assert_eq!(s.falloff(at_angle(20.01)), 0.0);
        assert_eq!(s.falloff(at_angle(90.0)), 0.0);
        // Behind the light.
        assert_eq!(s.falloff(Vec3::new(0.0, 0.0, -1.0)), 0.0);
    }

    #[test]
    fn spot_outside_the_cone_sends_nothing() {
        let s = Light::Spot(spot(20.0, 15.0));
        // The spot faces +z from the origin: a point at z = 1 on the axis is lit, one at the
        // side is not.
        let inc = s.incident_mitsuba(Vec3::new(0.0, 0.0, 2.0)).unwrap();
        assert_eq!(inc.wi, Vec3::new(0.0, 0.0, -1.0));
        assert_eq!(
            inc.arriving,
            Arriving::Intensity {
                intensity: Vec3::ONE,
                dist2: 4.0
            }
        );
        assert!(s.incident_mitsuba(Vec3::new(2.0, 0.0, 1.0)).is_none());
    }

    #[test]
    fn directional_light_arrives_from_infinity_against_its_direction() {
        let d = Light::Directional(DirectionalLight {
            direction: Vec3::new(0.0, -1.0, 0.0),
            irradiance: Vec3::splat(2.0),
        });
        let inc = d.incident_mitsuba(Vec3::new(5.0, 0.0, 3.0)).unwrap();
        assert_eq!(inc.wi, Vec3::Y);
        assert_eq!(inc.shadow, ShadowEnd::Infinity);
        assert_eq!(inc.arriving, Arriving::Irradiance(Vec3::splat(2.0)));
    }

    /// On the axis at depth z the projector delivers π·scale·E/z² (cos θ = 1); at the edge of
    /// its square image (u = 0) still lit, just past it dark.
    #[test]
    fn projector_frustum_and_normalisation() {
        let p = Light::Projector(ProjectorLight {
            position: Vec3::ZERO,
            light_from_world: Mat3::IDENTITY,
            axis: Vec3::Z,
            cot_half_fov: 1.0, // fov 90°
            aspect: 1.0,
            pi_scale: std::f32::consts::PI,
            irradiance: Texture::Constant(Vec3::ONE),
        });
        let inc = p.incident_mitsuba(Vec3::new(0.0, 0.0, 2.0)).unwrap();
        assert_eq!(
            inc.arriving,
            Arriving::Irradiance(Vec3::splat(std::f32::consts::PI / 4.0))
        );
        assert!(p.incident_mitsuba(Vec3::new(1.99, 0.0, 2.0)).is_some());
        assert!(p.incident_mitsuba(Vec3::new(2.01, 0.0, 2.0)).is_none());
        assert!(p.incident_mitsuba(Vec3::new(0.0, 0.0, -2.0)).is_none());
    }

    /// A 2×1 image (left texel 1, right texel 3) on a projector of fov 90°: aspect 2, so the
    /// frustum is half as tall as wide; the light frame's +x ("left") reads the image's left
    /// half (u < ½). Derived by hand from Mitsuba's perspective projection.
    #[test]
    fn projector_image_aspect_and_orientation() {
        use crate::texture::{Bitmap, Filter, Wrap};
        let image = Bitmap {
            width: 2,
            height: 1,
            channels: 1,
            data: vec![1.0, 3.0].into(),
            filter: Filter::Nearest,
            wrap: Wrap::Clamp,
            to_uv: glam::Affine2::IDENTITY,
        };
        let p = Light::Projector(ProjectorLight {
            position: Vec3::ZERO,
            light_from_world: Mat3::IDENTITY,
            axis: Vec3::Z,
            cot_half_fov: 1.0,
            aspect: 2.0,
            pi_scale: 1.0,
            irradiance: Texture::Bitmap(std::sync::Arc::new(image)),
        });
        let e = |x: f32, y: f32| match p.incident_mitsuba(Vec3::new(x, y, 1.0)) {
            Some(Incident {
                arriving: Arriving::Irradiance(e),
                ..
            }) => Some(e.x),
            _ => None,
        };
        // On the axis z_l = 1, cos θ = 1: the texel itself (u = ½ reads texel 1 with nearest).
        assert_eq!(e(0.0, 0.0), Some(3.0));
        // +x is the image's left texel, −x its right one.
        let cos = |x: f32, y: f32| 1.0 / (1.0 + x * x + y * y).sqrt();
        assert!((e(0.5, 0.0).unwrap() - 1.0 / cos(0.5, 0.0)).abs() < 1e-6);
        assert!((e(-0.5, 0.0).unwrap() - 3.0 / cos(-0.5, 0.0)).abs() < 1e-6);
        // The frustum reaches |x| = 1 but only |y| = ½.
        assert!(e(0.99, 0.0).is_some() && e(1.01, 0.0).is_none());
        assert!(e(0.0, 0.49).is_some() && e(0.0, 0.51).is_none());
    }

    /// Mitsuba's spot uv: the tangent square of the cutoff cone fills the image, the light
    /// frame's +x towards larger u and +y towards larger v.
    #[test]
    fn spot_texture_uv_and_value() {
        use crate::texture::Checkerboard;
        let mut s = spot(45.0, 45.0);
        // color0 on [0, ½]² and (½, 1)², color1 elsewhere.
        s.texture = Some(Texture::Checkerboard(Box::new(Checkerboard {
            color0: Vec3::splat(0.25),
            color1: Vec3::splat(0.75),
            to_uv: glam::Affine2::IDENTITY,
        })));
        let uv = s.uv(Vec3::new(0.5, -0.25, 1.0));
        assert!(
            (uv - Vec2::new(0.75, 0.375)).abs().max_element() < 1e-6,
            "{uv}"
        );
        let l = Light::Spot(s);
        let intensity = |x: f32, y: f32| match l.incident_mitsuba(Vec3::new(x, y, 1.0)) {
            Some(Incident {
                arriving: Arriving::Intensity { intensity, .. },
                ..
            }) => intensity.x,
            _ => f32::NAN,
        };
        assert_eq!(intensity(-0.5, -0.5), 0.25); // u, v < ½
        assert_eq!(intensity(0.5, -0.5), 0.75); // u > ½, v < ½
        assert_eq!(intensity(-0.5, 0.5), 0.75);
        assert_eq!(intensity(0.5, 0.5), 0.25);
    }
}
