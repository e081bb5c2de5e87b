//! Which code shades a hit: decided once per primitive, BSDF and light kind, in this module,
//! from a table built when the integrator is made ([`Routes::new`]).
//!
//! A wave (`Whitted::trace_wave`) takes each hit by the route its primitive and shape have
//! here, and every route gives the values of shading that hit one ray at a time
//! (`Whitted::radiance`) bit for bit: a lane kernel is the one-hit formulas called lane by lane
//! (`super::lanes`), so a route changes where a value is computed, never the value. A kind
//! with no fast kernel is shaded one hit at a time, which is always correct; the matches below
//! name every kind (no catch-all), so a new primitive, BSDF or light does not compile until it
//! is given a route.
//!
//! The lane kernels compute refray's own methods ([`super::Robust`]: the error-bound spawn
//! origin, inverse-square falloff, exact Fresnel, `Bsdf::scatter` itself). They run only when
//! the integrator's policy *is* `Robust` ([`Routes::new`] compares the types), so a policy with
//! other methods (the atlas's classic variants, the validation's mutations) is shaded one hit
//! at a time by its own methods, with no flag to keep in step.

use std::any::TypeId;

use glam::Vec3;

use super::{Policy, Robust};
use crate::bsdf::Bsdf;
use crate::light::Light;
use crate::scene::{Scene, Shape};
use crate::shape::Primitive;
use crate::texture::Texture;

/// How the first pass over a wave's hits (`Whitted::flat_diffuse_hits`) takes a hit, by its
/// primitive: one byte a primitive, read for every hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum HitRoute {
    /// A triangle of a [`ShapeRoute::FlatDiffuse`] shape: into the diffuse blocks straight from
    /// the triangle, its face normal and the reflectance, with no interaction built.
    FlatDiffuse,
    /// A sphere: its surface point is made in lanes with the wave's other sphere hits, then
    /// the hit is shaded by its shape's route.
    Sphere,
    /// Anything else: shaded by its shape's route, its surface point made one hit at a time.
    Other,
}

/// How a wave shades a hit on a shape, by the shape's BSDF and normals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum ShapeRoute {
    /// A plain diffuse shape: a constant reflectance and no vertex normals, so a triangle's
    /// face normal (negated under `flip_normals`) is both normals. Its triangles' hits take
    /// [`HitRoute::FlatDiffuse`]; its other primitives (a sphere's) are shaded as
    /// [`ShapeRoute::Shaded`].
    FlatDiffuse { reflectance: Vec3, flip: bool },
    /// A plain dielectric (constant reflectance and transmittance): deferred to the
    /// dielectric lanes straight from its surface point and the interaction's normals.
    PlainGlass {
        eta: f32,
        reflectance: Vec3,
        transmittance: Vec3,
    },
    /// A dielectric with textures: deferred to the dielectric lanes from its interaction,
    /// its textures evaluated there.
    Glass,
    /// Its interaction built and its BSDF scattered one hit at a time; a diffuse result goes to
    /// the diffuse blocks (its light terms in lanes), any other is traced one hit at a time.
    Shaded,
}

/// How a light's terms at a wave's diffuse hits are made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum LightRoute {
    /// Many hits at a time (`lanes::point_terms`).
    PointLanes,
    /// One hit at a time (`Whitted::light_term`).
    OneAtATime,
}

/// The routes of one scene under one policy.
#[derive(Clone, Debug)]
pub(super) struct Routes {
    /// Whether the lane kernels may run: the policy is [`Robust`].
    pub lanes: bool,
    /// Per primitive.
    pub hit: Vec<HitRoute>,
    /// Per shape.
    pub shape: Vec<ShapeRoute>,
    /// Per light.
    pub light: Vec<LightRoute>,
}

impl Routes {
    /// The routes of `scene` under policy `P`. Without the lane kernels every shape and light
    /// takes the one-hit-at-a-time route (sphere points are still made in lanes: they are
    /// geometry, the same under every policy).
    pub fn new<P: Policy>(scene: &Scene) -> Self {
        let lanes = is_robust::<P>();
        let shape: Vec<ShapeRoute> = scene
            .shapes
            .iter()
            .map(|s| {
                if lanes {
                    shape_route(s, &scene.bsdfs[s.bsdf as usize])
                } else {
                    ShapeRoute::Shaded
                }
            })
            .collect();
        // A sphere's surface point made in lanes is geometry, the same under every policy.
        let hit = scene
            .primitives
            .iter()
            .zip(&scene.prim_shape)
            .map(|(prim, &s)| hit_route(prim, shape[s as usize]))
            .collect();
        let light = scene
            .lights
            .iter()
            .map(|l| {
                if lanes {
                    light_route(l)
                } else {
                    LightRoute::OneAtATime
                }
            })
            .collect();
        Self {
            lanes,
            hit,
            shape,
            light,
        }
    }
}

/// Whether `P` is [`Robust`], the one policy whose methods the lane kernels compute.
fn is_robust<P: Policy>() -> bool {
    TypeId::of::<P>() == TypeId::of::<Robust>()
}

/// A shape's route, by its BSDF: every kind named.
fn shape_route(shape: &Shape, bsdf: &Bsdf) -> ShapeRoute {
    match bsdf {
        Bsdf::Diffuse {
            reflectance: Texture::Constant(rho),
        } if shape.vertex_normals.is_none() => ShapeRoute::FlatDiffuse {
            reflectance: *rho,
            flip: shape.flip_normals,
        },
        Bsdf::Dielectric {
            eta,
            specular_reflectance: Texture::Constant(r),
            specular_transmittance: Texture::Constant(t),
        } => ShapeRoute::PlainGlass {
            eta: *eta,
            reflectance: *r,
            transmittance: *t,
        },
        Bsdf::Dielectric { .. } => ShapeRoute::Glass,
        // Diffuse with a texture or vertex normals: its light terms still go to the lanes
        // once it has scattered (`Scatter::Diffuse`), as a twosided diffuse's do.
        Bsdf::Diffuse { .. }
        | Bsdf::Conductor { .. }
        | Bsdf::TwoSided { .. }
        | Bsdf::Plastic { .. }
        | Bsdf::ThinDielectric { .. }
        | Bsdf::Blend { .. }
        // A normal map's light is weighed by its own terms (`bsdf::Bump`), which the diffuse
        // blocks do not make: its `Scatter::Mixed` is lit one hit at a time.
        | Bsdf::NormalMap { .. } => ShapeRoute::Shaded,
    }
}

/// A primitive's route in the first pass, by its kind and its shape's route: every kind named.
fn hit_route(prim: &Primitive, shape: ShapeRoute) -> HitRoute {
    match (prim, shape) {
        (Primitive::Triangle(_), ShapeRoute::FlatDiffuse { .. }) => HitRoute::FlatDiffuse,
        (Primitive::Triangle(_), _) => HitRoute::Other,
        (Primitive::Sphere(_), _) => HitRoute::Sphere,
        // Surface points made one hit at a time (in the object frame, `shape::analytic`).
        (Primitive::Disk(_) | Primitive::Cylinder(_), _) => HitRoute::Other,
    }
}

/// A light's route: every kind named.
fn light_route(light: &Light) -> LightRoute {
    match light {
        Light::Point(_) => LightRoute::PointLanes,
        // Their incidence has cones, frusta and textures the lanes do not make.
        Light::Directional(_) | Light::Spot(_) | Light::Projector(_) => LightRoute::OneAtATime,
    }
}
