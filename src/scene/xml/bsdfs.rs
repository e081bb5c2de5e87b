//! The `<bsdf>` family: `diffuse`, `dielectric`, `conductor` and `twosided`.
//!
//! Each function reads one plugin's properties into a [`Bsdf`]. Mitsuba 3.9.1 conventions
//! followed (its plugins of the same names; defaults in [`defaults`]):
//! - **Colours** are `<rgb>`, `<float>` or `<spectrum>` (converted as Mitsuba's RGB variants
//!   do, [`crate::scene::spectrum`]), non-negative; textures are refused by the syntax.
//! - **diffuse**: `reflectance` 0.5. A shape without a BSDF gets this same diffuse.
//! - **dielectric**: `int_ior` bk7 (1.5046) and `ext_ior` air (1.000277) by default, each a
//!   number or a name from Mitsuba's IOR table ([`crate::scene::ior`]), positive; the relative
//!   IOR η = int/ext is computed in f32, as Mitsuba does.
//! - **conductor**: `eta`/`k` as `<rgb>` (`eta` 0 and `k` 1 when only the other is given);
//!   without either, or with `material="none"`, a perfect mirror. A named `material` (Mitsuba's
//!   measured spectra, e.g. `Au`) takes the RGB `eta`, `k` Mitsuba's RGB variants use
//!   ([`crate::scene::ior::conductor_ior`]).
//! - **twosided**: one BSDF for both sides, or front and back. Like Mitsuba, nesting a BSDF
//!   with transmission (a dielectric) is refused unless `allow_transmission` is set.

use glam::Vec3;

use super::defaults;
use super::props::{IorSpec, Props, Rgb};
use super::syntax::{Child, Node, error};
use super::{Interp, Result};
use crate::bsdf::Bsdf;
use crate::scene::error::SceneErrorKind as Kind;
use crate::scene::ior::{conductor_ior, conductor_names};
use crate::scene::ior::{ior_names, lookup_ior};

/// `diffuse`: a Lambertian reflector.
pub(super) fn diffuse<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    mut props: Props<'n>,
) -> Result<Bsdf> {
    let reflectance = props.nonnegative_rgb("reflectance", defaults::DIFFUSE_REFLECTANCE)?;
    props.finish(&["reflectance"])?;
    ld.no_children(node)?;
    Ok(Bsdf::Diffuse { reflectance })
}

/// The BSDF Mitsuba gives a shape that has none: a default `diffuse`.
pub(super) fn default_diffuse() -> Bsdf {
    Bsdf::Diffuse {
        reflectance: Vec3::splat(defaults::DIFFUSE_REFLECTANCE),
    }
}

/// `dielectric`: a smooth interface between two media, reflecting and refracting.
pub(super) fn dielectric<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    mut props: Props<'n>,
) -> Result<Bsdf> {
    let int_ior = ior(&mut props, "int_ior", defaults::DIELECTRIC_INT_IOR)?;
    let ext_ior = ior(&mut props, "ext_ior", defaults::DIELECTRIC_EXT_IOR)?;
    let specular_reflectance =
        props.nonnegative_rgb("specular_reflectance", defaults::SPECULAR_REFLECTANCE)?;
    let specular_transmittance =
        props.nonnegative_rgb("specular_transmittance", defaults::SPECULAR_TRANSMITTANCE)?;
    props.finish(&[
        "int_ior",
        "ext_ior",
        "specular_reflectance",
        "specular_transmittance",
    ])?;
    ld.no_children(node)?;
    Ok(Bsdf::Dielectric {
        eta: int_ior / ext_ior,
        specular_reflectance,
        specular_transmittance,
    })
}

/// `conductor`: a smooth metal, reflecting by the Fresnel equations of a complex IOR.
pub(super) fn conductor<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    mut props: Props<'n>,
) -> Result<Bsdf> {
    let specular_reflectance =
        props.nonnegative_rgb("specular_reflectance", defaults::SPECULAR_REFLECTANCE)?;
    let material = props.get::<&str>("material")?;
    let eta = props.get::<Rgb>("eta")?;
    let k = props.get::<Rgb>("k")?;
    // A named material: Mitsuba's measured spectra, reduced to RGB ([`conductor_ior`]).
    let named = match material {
        Some((m, p)) if m != "none" => {
            if eta.is_some() || k.is_some() {
                return Err(p.err(
                    ld.file,
                    Kind::InvalidValue,
                    "specify either eta/k or material, not both",
                ));
            }
            Some(conductor_ior(m).ok_or_else(|| {
                p.err(
                    ld.file,
                    Kind::InvalidValue,
                    format!(
                        "unknown conductor material \"{m}\" (names are case-sensitive); Mitsuba's are: none, {}",
                        conductor_names()
                    ),
                )
            })?)
        }
        _ => None,
    };
    props.finish(&["eta", "k", "material", "specular_reflectance"])?;
    ld.no_children(node)?;
    let eta_k = match (named, eta, k) {
        (Some(eta_k), _, _) => Some(eta_k),
        (None, None, None) => None,
        (None, eta, k) => Some((
            eta.map_or(defaults::CONDUCTOR_ETA, |(Rgb(v), _)| v.as_vec3()),
            k.map_or(defaults::CONDUCTOR_K, |(Rgb(v), _)| v.as_vec3()),
        )),
    };
    Ok(Bsdf::Conductor {
        eta_k,
        specular_reflectance,
    })
}

/// `twosided`: one-sided BSDFs for the front and the back (the front's on both sides if only
/// one is given).
pub(super) fn twosided<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    mut props: Props<'n>,
) -> Result<Bsdf> {
    let allow_transmission =
        props.get_or("allow_transmission", defaults::TWOSIDED_ALLOW_TRANSMISSION)?;
    props.finish(&["allow_transmission"])?;
    let mut sides = Vec::new();
    for c in &node.children {
        if let Child::Object(n) = c
            && n.tag != "bsdf"
        {
            return Err(n.err(
                ld.file,
                Kind::UnknownProperty,
                format!(
                    "unexpected {} inside {}; it holds one or two BSDFs",
                    n.desc, node.desc
                ),
            ));
        }
        if sides.len() == 2 {
            let (loc, desc) = c.loc_desc();
            return Err(error(
                ld.file,
                Kind::InvalidValue,
                loc,
                desc,
                "at most two nested BSDFs can be specified in a twosided",
            ));
        }
        let i = ld.bsdf_child(c, node)?;
        sides.push((i, c));
    }
    let Some(&(front, _)) = sides.first() else {
        return Err(node.err(
            ld.file,
            Kind::Missing,
            "twosided needs a nested one-sided BSDF (front, and optionally back)",
        ));
    };
    let back = sides.get(1).map_or(front, |s| s.0);
    for &(i, c) in &sides {
        if !allow_transmission && has_transmission(&ld.bsdfs[i as usize]) {
            let (loc, desc) = c.loc_desc();
            return Err(error(
                ld.file,
                Kind::Unsupported,
                loc,
                desc,
                "a dielectric cannot be nested in twosided (Mitsuba: only materials without a transmission \
                 component can be nested); a dielectric is two-sided already — use it directly",
            ));
        }
    }
    Ok(Bsdf::TwoSided {
        front: Box::new(ld.bsdfs[front as usize].clone()),
        back: Box::new(ld.bsdfs[back as usize].clone()),
    })
}

fn has_transmission(b: &Bsdf) -> bool {
    match b {
        Bsdf::Dielectric { .. } => true,
        Bsdf::TwoSided { front, back } => has_transmission(front) || has_transmission(back),
        _ => false,
    }
}

/// Mitsuba's `lookup_ior`: the property `name` as a number or a name from its IOR table,
/// `default` (a name) if absent; it must be a positive, finite index.
fn ior(props: &mut Props<'_>, name: &str, default: &str) -> Result<f32> {
    let (value, prop) = match props.get::<IorSpec>(name)? {
        None => (
            lookup_ior(default).expect("the default IORs are names in Mitsuba's table"),
            None,
        ),
        Some((IorSpec::Index(v), p)) => (v, Some(p)),
        Some((IorSpec::Named(s), p)) => match lookup_ior(s) {
            Some(v) => (v, Some(p)),
            None => {
                return Err(p.err(
                    props.file,
                    Kind::InvalidValue,
                    format!(
                        "unknown IOR name \"{s}\"; give a number or one of Mitsuba's names: {}",
                        ior_names()
                    ),
                ));
            }
        },
    };
    if !(value > 0.0 && value.is_finite()) {
        let msg = format!("\"{name}\" must be a positive index of refraction, got {value}");
        return Err(match prop {
            Some(p) => p.err(props.file, Kind::InvalidValue, msg),
            None => props.node_err(Kind::InvalidValue, msg),
        });
    }
    Ok(value)
}
