//! The `<integrator>` family: what refray reads of the rendering algorithm.
//!
//! refray renders Whitted radiance only (`whitted`). Mitsuba 3.9.1 ships
//! no such integrator; the one refray is validated with is registered in Mitsuba by
//! `validation/mitsuba_whitted.py`, and its `max_depth` has the same meaning and default
//! ([`WHITTED_MAX_DEPTH`](super::defaults::WHITTED_MAX_DEPTH)). Unlike Mitsuba's path tracers,
//! `max_depth = −1` (unbounded) is refused: a Whitted path needs a finite number of specular
//! bounces.

use super::defaults;
use super::props::Props;
use super::syntax::Node;
use super::{Interp, Result};
use crate::limits;
use crate::scene::error::SceneErrorKind as Kind;

/// `whitted`: the largest number of specular bounces on a path.
pub(super) fn whitted<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<u32> {
    let mut props = Props::new(ld.file, node);
    let max_depth = match props.get::<i64>("max_depth")? {
        None => defaults::WHITTED_MAX_DEPTH,
        Some((v, p)) => {
            if v < 0 {
                return Err(p.err(
                    ld.file,
                    Kind::InvalidValue,
                    format!("max_depth must be ≥ 0 (got {v}); refray needs a finite number of specular bounces, not Mitsuba's −1"),
                ));
            }
            match u32::try_from(v) {
                Ok(depth) if depth <= limits::MAX_DEPTH => depth,
                _ => {
                    return Err(p.err(
                        ld.file,
                        Kind::InvalidValue,
                        format!(
                            "max_depth {v} exceeds refray's limit of {} specular bounces",
                            limits::MAX_DEPTH
                        ),
                    ));
                }
            }
        }
    };
    props.finish(&["max_depth"])?;
    ld.no_children(node)?;
    Ok(max_depth)
}
