//! Emitters: isotropic point lights and the constant environment.
//!
//! A `point` emitter's `intensity` is radiant intensity in W/sr per RGB channel (Mitsuba's
//! convention), so a surface at distance d receives irradiance `I·cos θ / d²`. The `constant`
//! environment is a background only: it is seen by rays that escape, and lights nothing.

use glam::Vec3;

/// An isotropic point light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLight {
    pub position: Vec3,
    /// Radiant intensity, W/sr.
    pub intensity: Vec3,
}
