//! The `<integrator>` family: what refray reads of the rendering algorithm.
//!
//! refray renders Whitted radiance only (`whitted`). Mitsuba 3.9.1 ships no such integrator;
//! the one refray is validated with is registered in Mitsuba by `validation/mitsuba_whitted.py`,
//! and its `max_depth` has the same meaning and default
//! ([`WHITTED_MAX_DEPTH`](super::defaults::WHITTED_MAX_DEPTH)). Unlike Mitsuba's path tracers,
//! `whitted` refuses `max_depth = −1` (unbounded): a Whitted path needs a finite number of
//! specular bounces.
//!
//! # Substituting another integrator (`refray render --whitted`)
//! Published Mitsuba scenes name `path`, `volpath`, `direct`, `prb`, … Without `--whitted` they
//! are refused, naming the flag; with it, [`substitute`] replaces the integrator by `whitted`
//! and records an [`IntegratorSubstitution`] (the render's sidecar and stderr show it):
//! - **Wrappers** ([`WRAPPERS`]): `moment`, `aov` and `stokes` render their first (`stokes`:
//!   their one) nested `<integrator>` as the image (Mitsuba's `moment.cpp`, `aov.cpp`,
//!   `stokes.cpp`), so that one is substituted, however deep the wrappers nest, and its depth
//!   is the one used; a wrapper without one has no radiance to stand in for and is refused. A
//!   nested `whitted` keeps its own `max_depth`.
//! - **Depth**: Mitsuba counts path *vertices* (`path.cpp`: `max_depth = 1` shows only emitters
//!   seen directly, `2` adds direct light at the first hit, each further unit one more
//!   bounce). refray's `max_depth` counts specular bounces after which a diffuse hit still
//!   receives direct light, which is Mitsuba's depth − 2: `whitted max_depth = D − 2`. `D = 0`
//!   or `1` (no direct light in Mitsuba) becomes 0 with a note — refray always lights the
//!   first hit. `direct` (no `max_depth`; direct light at the first hit only) becomes 0.
//! - **Unbounded** (`max_depth = −1`, Mitsuba's default) becomes refray's default
//!   [`WHITTED_MAX_DEPTH`](super::defaults::WHITTED_MAX_DEPTH) = 5: every dielectric hit doubles
//!   the paths refray traces (both lobes are followed), so a deep bound costs 2^depth.
//! - **No integrator**: Mitsuba 3.9.1 has no default integrator (its scene keeps none, and
//!   both `mitsuba` and `mi.render` stop with "No integrator specified"), and neither does
//!   refray without `--whitted`; with it, the scene is rendered with `whitted` at its default
//!   depth, recorded as replacing no integrator.
//! - Every other parameter (`rr_depth`, `hide_emitters`, `samples_per_pass`, …) concerns
//!   Monte Carlo estimation refray does not do, and is ignored; the record lists it.

use serde::{Deserialize, Serialize};

use super::defaults;
use super::props::Props;
use super::syntax::{Child, Node, Value};
use super::{Interp, Result};
use crate::limits;
use crate::scene::error::SceneErrorKind as Kind;
use crate::scene::error::echo;

/// Mitsuba's path depth that corresponds to 0 specular bounces: the first hit and its light.
const MITSUBA_DEPTH_OF_DIRECT_LIGHT: i64 = 2;

/// Mitsuba's integrators whose image is the radiance of their first nested `<integrator>`.
pub(super) const WRAPPERS: [&str; 3] = ["moment", "aov", "stokes"];

/// The record of a scene integrator replaced by refray's `whitted`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct IntegratorSubstitution {
    /// The integrator as written, wrappers first (`moment > path`), or `path (Mitsuba's default;
    /// the scene has none)`.
    pub replaced: String,
    /// Where it is (`file:line`), empty for Mitsuba's default.
    pub at: String,
    /// Its `max_depth` as written (`None`: not given or not a parameter of it).
    pub given_max_depth: Option<i64>,
    /// The `whitted` `max_depth` used.
    pub max_depth: u32,
    /// How `max_depth` was derived, and what was ignored.
    pub explanation: String,
}

impl std::fmt::Display for IntegratorSubstitution {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let at = if self.at.is_empty() {
            String::new()
        } else {
            format!(" at {}", self.at)
        };
        write!(
            f,
            "--whitted: integrator {}{at} replaced by whitted with max_depth {} ({})",
            self.replaced, self.max_depth, self.explanation
        )
    }
}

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

/// The `whitted` bounce count standing in for Mitsuba path depth `depth` (−1: unbounded), and
/// how it was derived.
pub(super) fn depth_from_mitsuba(depth: Option<i64>) -> (u32, String) {
    match depth {
        None | Some(-1) => (
            defaults::WHITTED_MAX_DEPTH,
            format!(
                "Mitsuba's max_depth {} is unbounded; refray's default of {} specular bounces is used",
                depth.unwrap_or(-1),
                defaults::WHITTED_MAX_DEPTH
            ),
        ),
        Some(d) if d < MITSUBA_DEPTH_OF_DIRECT_LIGHT => (
            0,
            format!(
                "Mitsuba's max_depth {d} shows only emitters seen directly; refray lights the \
                 first hit and follows no specular bounce (max_depth 0)"
            ),
        ),
        Some(d) => {
            let bounces = u32::try_from(d - MITSUBA_DEPTH_OF_DIRECT_LIGHT).unwrap_or(u32::MAX);
            (
                bounces,
                format!(
                    "Mitsuba's path depth {d} counts the camera hit and the light: {d} − 2 = \
                     {bounces} specular bounces"
                ),
            )
        }
    }
}

/// Replaces the integrator `node` (`None`: the scene has none) by `whitted`.
pub(super) fn substitute<'n>(
    ld: &mut Interp<'n>,
    node: Option<&'n Node>,
) -> Result<(u32, IntegratorSubstitution)> {
    let Some(outer) = node else {
        let (max_depth, how) = depth_from_mitsuba(None);
        return Ok((
            max_depth,
            IntegratorSubstitution {
                replaced: "none (the scene has no integrator, which Mitsuba 3.9.1 refuses to \
                           render)"
                    .into(),
                at: String::new(),
                given_max_depth: None,
                max_depth,
                explanation: how,
            },
        ));
    };
    // Unwrap `moment` / `aov` / `stokes` to the integrator whose radiance is the image.
    let mut chain = vec![outer.plugin.clone()];
    let mut node = outer;
    while WRAPPERS.contains(&node.plugin.as_str()) {
        let nested = node.children.iter().find_map(|c| match c {
            Child::Object(n) if n.tag == "integrator" => Some(n),
            _ => None,
        });
        match nested {
            Some(n) => {
                node = n;
                chain.push(n.plugin.clone());
            }
            None => {
                return Err(node.err(
                    ld.file,
                    Kind::Unsupported,
                    format!(
                        "a <integrator type=\"{}\"> without a nested <integrator> renders no \
                         radiance, so --whitted has nothing to stand in for",
                        echo(&node.plugin)
                    ),
                ));
            }
        }
    }
    let file = node.loc.file.unwrap_or(ld.file);
    if node.plugin == "whitted" {
        // refray's own integrator inside a wrapper: its max_depth already counts bounces.
        let max_depth = whitted(ld, node)?;
        return Ok((
            max_depth,
            IntegratorSubstitution {
                replaced: chain.join(" > "),
                at: format!("{file}:{}", node.loc.line),
                given_max_depth: Some(i64::from(max_depth)),
                max_depth,
                explanation: "the nested whitted integrator's own max_depth".into(),
            },
        ));
    }
    let given = node
        .props
        .iter()
        .find(|p| p.name == "max_depth")
        .map(|p| match p.value {
            Value::Int(v) => Ok(v),
            _ => Err(p.err(
                ld.file,
                Kind::InvalidValue,
                "max_depth must be an <integer>",
            )),
        })
        .transpose()?;
    let (max_depth, mut how) = if node.plugin == "direct" {
        (
            0,
            "Mitsuba's direct integrator lights the first hit only: 0 specular bounces".into(),
        )
    } else {
        depth_from_mitsuba(given)
    };
    let ignored: Vec<&str> = node
        .props
        .iter()
        .filter(|p| p.name != "max_depth")
        .map(|p| p.name.as_str())
        .collect();
    if !ignored.is_empty() {
        how.push_str(&format!("; ignored: {}", ignored.join(", ")));
    }
    Ok((
        max_depth,
        IntegratorSubstitution {
            replaced: chain.join(" > "),
            at: format!("{file}:{}", node.loc.line),
            given_max_depth: given,
            max_depth,
            explanation: how,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mitsuba_depth_maps_to_specular_bounces() {
        assert_eq!(depth_from_mitsuba(Some(2)).0, 0);
        assert_eq!(depth_from_mitsuba(Some(3)).0, 1);
        assert_eq!(depth_from_mitsuba(Some(8)).0, 6);
        assert_eq!(depth_from_mitsuba(Some(1)).0, 0);
        assert_eq!(depth_from_mitsuba(Some(0)).0, 0);
        assert_eq!(depth_from_mitsuba(Some(-1)).0, defaults::WHITTED_MAX_DEPTH);
        assert_eq!(depth_from_mitsuba(None).0, defaults::WHITTED_MAX_DEPTH);
    }
}
