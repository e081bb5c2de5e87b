//! Where a ray gets its colour: Whitted-style radiance (DESIGN §1), identical in meaning to the
//! `whitted` integrator the validation suite registers in Mitsuba 3.
//!
//! * A ray that escapes sees the `constant` background (or black).
//! * At a diffuse surface, the radiance is the sum over point lights of
//!   `ρ/π · |cos θi| · I / d²` for each unoccluded light, and the path ends there.
//! * At a conductor or dielectric, every non-zero specular lobe is traced (both reflection and
//!   refraction at a dielectric: deterministic splitting, no Russian roulette, no clamping).
//! * `max_depth` bounds the number of specular bounces: a path that would need one more
//!   contributes 0.
//!
//! Secondary rays start at [`offset_ray_origin`], on the side of the geometric normal they leave
//! through; shadow rays end exactly at the light (`t_max = 1` on the unnormalized direction).

use glam::Vec3;

use crate::accel::Intersector;
use crate::bsdf::{Bsdf, Scatter, diffuse_eval};
use crate::methods::{Methods, Mutation, OffsetMethod};
use crate::ray::{Ray, offset_ray_origin};
use crate::scene::{Interaction, Scene};
use crate::shape::Aabb;

/// Counts of rays cast, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RayCounts {
    pub camera: u64,
    /// Reflected and refracted rays.
    pub specular: u64,
    pub shadow: u64,
}

impl RayCounts {
    #[must_use]
    pub fn total(&self) -> u64 {
        self.camera + self.specular + self.shadow
    }

    pub fn add(&mut self, o: &RayCounts) {
        self.camera += o.camera;
        self.specular += o.specular;
        self.shadow += o.shadow;
    }
}

/// Whitted radiance over one scene and one intersector.
pub struct Whitted<'a> {
    pub scene: &'a Scene,
    pub accel: &'a dyn Intersector,
    methods: Methods,
    /// The distance of a fixed or scene-relative ray offset; unused for the error-bound offset.
    fixed_offset: f32,
}

impl std::fmt::Debug for Whitted<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Whitted")
            .field("max_depth", &self.scene.max_depth)
            .finish_non_exhaustive()
    }
}

impl<'a> Whitted<'a> {
    #[must_use]
    pub fn new(scene: &'a Scene, accel: &'a dyn Intersector, methods: Methods) -> Self {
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
            scene,
            accel,
            methods,
            fixed_offset,
        }
    }

    /// The origin of a ray leaving the surface at `it` in direction `w` (the one place the
    /// offset method is chosen).
    #[inline]
    fn spawn_origin(&self, it: &Interaction, w: Vec3) -> Vec3 {
        match self.methods.offset {
            OffsetMethod::ErrorBound => offset_ray_origin(it.p, it.p_error, it.n_geo, w),
            _ => {
                let side = if w.dot(it.n_geo) < 0.0 { -1.0 } else { 1.0 };
                it.p + (side * self.fixed_offset) * it.n_geo
            }
        }
    }

    /// Radiance along a camera ray with `t` in `(0, t_max)`.
    #[must_use]
    pub fn camera_radiance(&self, ray: &Ray, t_max: f32, counts: &mut RayCounts) -> Vec3 {
        counts.camera += 1;
        self.radiance(ray, t_max, 0, counts)
    }

    /// Radiance arriving along `ray` after `depth` specular bounces.
    fn radiance(&self, ray: &Ray, t_max: f32, depth: u32, counts: &mut RayCounts) -> Vec3 {
        let Some(hit) = self.accel.intersect(ray, t_max) else {
            return self.scene.background;
        };
        let it = self.scene.interaction(ray, &hit);
        let wo = -ray.d;
        let bsdf = self.scene.bsdf(it.shape);
        let mut scatter = bsdf.scatter(wo, it.n_shading, self.methods.fresnel);
        if let Some(m) = self.methods.mutation {
            scatter = mutate(m, bsdf, wo, it.n_shading, scatter);
        }
        match scatter {
            Scatter::Black => Vec3::ZERO,
            Scatter::Diffuse { reflectance, n } => {
                let mut l = Vec3::ZERO;
                for light in &self.scene.lights {
                    let to_light = light.position - it.p;
                    let dist2 = to_light.length_squared();
                    let wi = to_light / dist2.sqrt();
                    let f = diffuse_eval(reflectance, n, wi);
                    if f == Vec3::ZERO {
                        continue;
                    }
                    let o = self.spawn_origin(&it, wi);
                    let shadow = Ray::new(o, light.position - o);
                    counts.shadow += 1;
                    if !self.accel.occluded(&shadow, 1.0) {
                        let falloff = match self.methods.mutation {
                            Some(Mutation::InverseDistanceFalloff) => dist2.sqrt(),
                            _ => dist2,
                        };
                        l += f * light.intensity / falloff;
                    }
                }
                l
            }
            Scatter::Specular { lobes } => {
                if depth >= self.scene.max_depth {
                    return Vec3::ZERO;
                }
                let mut l = Vec3::ZERO;
                for lobe in lobes.into_iter().flatten() {
                    if lobe.weight == Vec3::ZERO {
                        continue;
                    }
                    let o = self.spawn_origin(&it, lobe.wi);
                    let next = Ray::new(o, lobe.wi);
                    counts.specular += 1;
                    l += lobe.weight * self.radiance(&next, f32::INFINITY, depth + 1, counts);
                }
                l
            }
        }
    }
}

/// Applies a deliberate error (validation mutation tests only) to what a dielectric does.
fn mutate(m: Mutation, bsdf: &Bsdf, wo: Vec3, n: Vec3, scatter: Scatter) -> Scatter {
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
