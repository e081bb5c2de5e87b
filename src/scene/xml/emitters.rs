//! The `<emitter>` family at scene level: `point` lights and the `constant` environment.
//!
//! Mitsuba 3.9.1 conventions followed (its `point` and `constant` plugins; defaults in
//! [`defaults`]):
//! - **point**: `intensity` (W/sr, `<rgb>` or `<float>`, non-negative) 1; the position is
//!   `position` or the translation of `to_world` (giving both is an error), else the origin.
//! - **constant**: `radiance` 1, seen by every ray that escapes the scene; at most one per scene.
//!
//! Area emitters are refused wherever they appear: nested in a shape ([`super::shapes`]),
//! referenced from one, or as `type="area"` at scene level (the registration in [`super`]).

use glam::{DMat4, DVec3, Vec3};

use super::defaults;
use super::props::Props;
use super::syntax::Node;
use super::{Interp, Result};
use crate::light::PointLight;
use crate::scene::error::SceneErrorKind as Kind;

/// The scene's emitters, as the plugins add them in document order.
#[derive(Default)]
pub(super) struct SceneEmitters<'n> {
    pub(super) lights: Vec<PointLight>,
    /// The environment's radiance, with the element that gave it (to point at a second one).
    pub(super) environment: Option<(Vec3, &'n Node)>,
}

/// `point`: an isotropic point light.
pub(super) fn point<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    out: &mut SceneEmitters<'n>,
) -> Result<()> {
    let mut props = Props::new(ld.file, node);
    let position = props.get::<DVec3>("position")?;
    let to_world = props.get::<DMat4>("to_world")?;
    let position = match (position, to_world) {
        (Some(_), Some((_, p))) => {
            return Err(p.err(
                ld.file,
                Kind::InvalidValue,
                "only one of position and to_world can be given for a point emitter",
            ));
        }
        (Some((v, _)), None) => v,
        (None, Some((m, _))) => m.w_axis.truncate(),
        (None, None) => defaults::POINT_POSITION,
    };
    let intensity = props.nonnegative_rgb("intensity", defaults::POINT_INTENSITY)?;
    props.finish(&["position", "to_world", "intensity"])?;
    ld.no_children(node)?;
    out.lights.push(PointLight {
        position: position.as_vec3(),
        intensity,
    });
    Ok(())
}

/// `constant`: a uniform environment, the radiance of every escaping ray.
pub(super) fn constant<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    out: &mut SceneEmitters<'n>,
) -> Result<()> {
    if let Some((_, prev)) = out.environment {
        return Err(node.err(
            ld.file,
            Kind::InvalidValue,
            format!(
                "only one environment emitter can be specified per scene (first at line {})",
                prev.loc.line
            ),
        ));
    }
    let mut props = Props::new(ld.file, node);
    let radiance = props.nonnegative_rgb("radiance", defaults::CONSTANT_RADIANCE)?;
    props.finish(&["radiance"])?;
    ld.no_children(node)?;
    out.environment = Some((radiance, node));
    Ok(())
}
