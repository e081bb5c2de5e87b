//! The `<bsdf>` family: `diffuse`, `dielectric`, `conductor`, `twosided`, `plastic`,
//! `thindielectric`, `blendbsdf`, `normalmap` and `bumpmap`.
//!
//! Each function reads one plugin's properties into a [`Bsdf`]. Mitsuba 3.9.1 conventions
//! followed (its plugins of the same names; defaults in [`defaults`]):
//! - **Colours** are `<rgb>`, `<float>` or `<spectrum>` (converted as Mitsuba's RGB variants
//!   do, [`crate::scene::spectrum`]), non-negative, or textures ([`textures::colour`]); an
//!   `<rgb>` reflectance outside [0, 1] is refused, as Mitsuba does.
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
//! - **plastic**: `int_ior` polypropylene (1.49), `ext_ior` air, `diffuse_reflectance` 0.5,
//!   `specular_reflectance` 1, `nonlinear` false; Fdr_int = Fdr(1/η) computed once, in f32.
//! - **thindielectric**: the parameters and defaults of `dielectric`.
//! - **normalmap**: one nested BSDF and a colour `normalmap` (a texture, usually a `raw`
//!   bitmap; required); `flip_invalid_normals` and `use_shadowing_function` both true by
//!   default, as in Mitsuba 3.9.1.
//! - **bumpmap**: one nested BSDF and one texture of any name, which must be a `bitmap` (the
//!   only texture with a gradient in Mitsuba 3.9.1); `scale` 1, and the two switches of
//!   `normalmap` with its defaults.
//! - **blendbsdf**: exactly two nested BSDFs and a **required** `weight` (a `<float>` or a
//!   texture, read as a scalar): Mitsuba's documentation gives it a default of 0.5, but its
//!   code has none and refuses a blend without one. Nested blends may hold at most
//!   [`MAX_LOBES`] delta lobes and [`MAX_DIFFUSE_PARTS`] diffuse parts in all.

use glam::Vec3;

use super::defaults;
use super::props::{IorSpec, Props, Rgb};
use super::syntax::{Child, Node};
use super::textures::{self, Nested};
use super::{Interp, Result};
use crate::bsdf::{Bsdf, MAX_DIFFUSE_PARTS, MAX_LOBES, Perturbation, fresnel_diffuse_reflectance};
use crate::scene::error::SceneErrorKind as Kind;
use crate::scene::error::echo;
use crate::scene::ior::{conductor_ior, conductor_names};
use crate::scene::ior::{ior_names, lookup_ior};
use crate::texture::Texture;

/// `diffuse`: a Lambertian reflector.
pub(super) fn diffuse<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    mut props: Props<'n>,
) -> Result<Bsdf> {
    let mut nested = Nested::new(node);
    let reflectance = textures::colour(
        ld,
        &mut props,
        &mut nested,
        "reflectance",
        defaults::DIFFUSE_REFLECTANCE,
        true,
    )?;
    props.finish(&["reflectance"])?;
    nested.finish(ld)?;
    Ok(Bsdf::Diffuse { reflectance })
}

/// The BSDF Mitsuba gives a shape that has none: a default `diffuse`.
pub(super) fn default_diffuse() -> Bsdf {
    Bsdf::Diffuse {
        reflectance: Vec3::splat(defaults::DIFFUSE_REFLECTANCE).into(),
    }
}

/// The BSDF Mitsuba gives a shape with an emitter and no BSDF: a diffuse of reflectance 0.
pub(super) fn black_diffuse() -> Bsdf {
    Bsdf::Diffuse {
        reflectance: Vec3::ZERO.into(),
    }
}

/// `dielectric`: a smooth interface between two media, reflecting and refracting.
pub(super) fn dielectric<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    mut props: Props<'n>,
) -> Result<Bsdf> {
    let (eta, specular_reflectance, specular_transmittance) = dielectric_params(
        ld,
        node,
        &mut props,
        defaults::DIELECTRIC_INT_IOR,
        defaults::DIELECTRIC_EXT_IOR,
    )?;
    props.finish(&DIELECTRIC_PROPERTIES)?;
    Ok(Bsdf::Dielectric {
        eta,
        specular_reflectance,
        specular_transmittance,
    })
}

/// The properties of `dielectric` and `thindielectric`.
const DIELECTRIC_PROPERTIES: [&str; 4] = [
    "int_ior",
    "ext_ior",
    "specular_reflectance",
    "specular_transmittance",
];

/// η = int_ior/ext_ior and the two tints of a (thin) dielectric; refuses unused children.
fn dielectric_params<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    props: &mut Props<'n>,
    int_default: &str,
    ext_default: &str,
) -> Result<(f32, Texture, Texture)> {
    let int_ior = ior(props, "int_ior", int_default)?;
    let ext_ior = ior(props, "ext_ior", ext_default)?;
    let mut nested = Nested::new(node);
    let specular_reflectance = textures::colour(
        ld,
        props,
        &mut nested,
        "specular_reflectance",
        defaults::SPECULAR_REFLECTANCE,
        true,
    )?;
    let specular_transmittance = textures::colour(
        ld,
        props,
        &mut nested,
        "specular_transmittance",
        defaults::SPECULAR_TRANSMITTANCE,
        true,
    )?;
    nested.finish(ld)?;
    let eta = int_ior / ext_ior;
    // Each IOR fits f32, but their ratio can leave it (1e30 / 1e-30), and refraction divides
    // by it: refuse what would render as ∞ or 0 rather than as glass.
    if !eta.is_normal() {
        return Err(node.err(
            ld.file,
            Kind::InvalidValue,
            format!(
                "int_ior / ext_ior = {int_ior:e} / {ext_ior:e} = {eta:e} leaves f32's normal range \
                 (about 1.2e-38 to 3.4e38), the precision refray renders in"
            ),
        ));
    }
    Ok((eta, specular_reflectance, specular_transmittance))
}

/// `thindielectric`: a thin pane of dielectric, reflecting and passing light straight through.
pub(super) fn thindielectric<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    mut props: Props<'n>,
) -> Result<Bsdf> {
    let (eta, specular_reflectance, specular_transmittance) = dielectric_params(
        ld,
        node,
        &mut props,
        defaults::THIN_INT_IOR,
        defaults::THIN_EXT_IOR,
    )?;
    props.finish(&DIELECTRIC_PROPERTIES)?;
    Ok(Bsdf::ThinDielectric {
        eta,
        specular_reflectance,
        specular_transmittance,
    })
}

/// `plastic`: a smooth Fresnel coat over a diffuse base.
pub(super) fn plastic<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    mut props: Props<'n>,
) -> Result<Bsdf> {
    let int_ior = ior(&mut props, "int_ior", defaults::PLASTIC_INT_IOR)?;
    let ext_ior = ior(&mut props, "ext_ior", defaults::PLASTIC_EXT_IOR)?;
    let nonlinear = props.get_or("nonlinear", defaults::PLASTIC_NONLINEAR)?;
    let mut nested = Nested::new(node);
    let diffuse_reflectance = textures::colour(
        ld,
        &mut props,
        &mut nested,
        "diffuse_reflectance",
        defaults::PLASTIC_DIFFUSE_REFLECTANCE,
        true,
    )?;
    let specular_reflectance = textures::colour(
        ld,
        &mut props,
        &mut nested,
        "specular_reflectance",
        defaults::SPECULAR_REFLECTANCE,
        true,
    )?;
    props.finish(&[
        "int_ior",
        "ext_ior",
        "diffuse_reflectance",
        "specular_reflectance",
        "nonlinear",
    ])?;
    nested.finish(ld)?;
    let eta = int_ior / ext_ior;
    Ok(Bsdf::Plastic {
        eta,
        diffuse_reflectance,
        specular_reflectance,
        nonlinear,
        fdr_int: fresnel_diffuse_reflectance(1.0 / eta),
    })
}

/// `blendbsdf`: `(1 − weight)·first + weight·second`.
pub(super) fn blendbsdf<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    mut props: Props<'n>,
) -> Result<Bsdf> {
    let mut children = Vec::new();
    let mut weight_child = None;
    for c in &node.children {
        let is_weight = match c {
            Child::Object(n) => n.tag == "texture",
            Child::Ref(r) => r.name.as_deref() == Some("weight"),
        };
        if is_weight {
            weight_child = Some(c);
            continue;
        }
        if let Child::Object(n) = c
            && n.tag != "bsdf"
        {
            return Err(n.err(
                ld.file,
                Kind::UnknownProperty,
                format!(
                    "unexpected {} inside {}; it holds two BSDFs and a weight",
                    n.desc, node.desc
                ),
            ));
        }
        if children.len() == 2 {
            return Err(c.err(
                ld.file,
                Kind::InvalidValue,
                "a blendbsdf holds exactly two nested BSDFs",
            ));
        }
        children.push(ld.bsdf_child(c, node)?);
    }
    let weight = match (weight_child, props.get::<f64>("weight")?) {
        (Some(c), None) => {
            if let Child::Object(n) = c
                && n.name.as_deref() != Some("weight")
            {
                return Err(n.err(
                    ld.file,
                    Kind::InvalidValue,
                    "a texture inside a blendbsdf must be its weight (name=\"weight\")",
                ));
            }
            ld.texture_child(c, node)?
        }
        (None, Some((w, _))) => Texture::Constant(Vec3::splat(w as f32)),
        (Some(c), Some(_)) => {
            return Err(c.err(
                ld.file,
                Kind::InvalidValue,
                "\"weight\" is given twice (as a property and as a texture)",
            ));
        }
        (None, None) => {
            return Err(node.err(
                ld.file,
                Kind::Missing,
                "a blendbsdf needs a weight (<float name=\"weight\"> or a texture): Mitsuba's \
                 code has no default for it, whatever its documentation says",
            ));
        }
    };
    props.finish(&["weight"])?;
    let [first, second] = children[..] else {
        return Err(node.err(
            ld.file,
            Kind::Missing,
            format!(
                "a blendbsdf needs two nested BSDFs, found {}",
                children.len()
            ),
        ));
    };
    let bsdf = Bsdf::Blend {
        weight,
        bsdfs: Box::new([
            ld.bsdfs[first as usize].clone(),
            ld.bsdfs[second as usize].clone(),
        ]),
    };
    let (parts, lobes) = bsdf.capacity_needed();
    if parts > MAX_DIFFUSE_PARTS || lobes > MAX_LOBES {
        return Err(node.err(
            ld.file,
            Kind::Unsupported,
            format!(
                "this blendbsdf has up to {parts} diffuse parts and {lobes} delta lobes at a \
                 point; refray evaluates at most {MAX_DIFFUSE_PARTS} and {MAX_LOBES}"
            ),
        ));
    }
    Ok(bsdf)
}

/// `conductor`: a smooth metal, reflecting by the Fresnel equations of a complex IOR.
pub(super) fn conductor<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    mut props: Props<'n>,
) -> Result<Bsdf> {
    let mut nested = Nested::new(node);
    let specular_reflectance = textures::colour(
        ld,
        &mut props,
        &mut nested,
        "specular_reflectance",
        defaults::SPECULAR_REFLECTANCE,
        true,
    )?;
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
                        "unknown conductor material \"{}\" (names are case-sensitive); Mitsuba's are: none, {}",
                        echo(m),
                        conductor_names()
                    ),
                )
            })?)
        }
        _ => None,
    };
    props.finish(&["eta", "k", "material", "specular_reflectance"])?;
    nested.finish(ld)?;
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
            return Err(c.err(
                ld.file,
                Kind::InvalidValue,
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
            return Err(c.err(
ld.file,
Kind::Unsupported,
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

/// `normalmap`: one nested BSDF, shaded about the normal its `normalmap` texture gives in the
/// hit's shading frame (`crate::bsdf::normal_map_frame`).
pub(super) fn normalmap<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    mut props: Props<'n>,
) -> Result<Bsdf> {
    let switches = MapSwitches::read(&mut props)?;
    let is_map = |c: &Child| match c {
        Child::Object(o) => o.name.as_deref() == Some("normalmap"),
        Child::Ref(r) => r.name.as_deref() == Some("normalmap"),
    };
    if !props.has("normalmap") && !node.children.iter().any(is_map) {
        return Err(node.err(
            ld.file,
            Kind::Missing,
            "a normalmap needs its map: <texture type=\"bitmap\" name=\"normalmap\"> (usually \
             with <boolean name=\"raw\" value=\"true\"/>), whose colours c encode the normal \
             2c - 1 in the surface's shading frame",
        ));
    }
    let mut nested = Nested::new(node);
    let normalmap = textures::colour(ld, &mut props, &mut nested, "normalmap", 0.5, true)?;
    props.finish(&[
        "normalmap",
        "flip_invalid_normals",
        "use_shadowing_function",
    ])?;
    let mut inner = None;
    for c in node.children.iter().filter(|c| !is_map(c)) {
        if let Child::Object(n) = c
            && n.tag != "bsdf"
        {
            return Err(n.err(
                ld.file,
                Kind::UnknownProperty,
                format!(
                    "unexpected {} inside {}; it holds one BSDF and a texture named \"normalmap\"",
                    n.desc, node.desc
                ),
            ));
        }
        if inner.is_some() {
            return Err(c.err(
                ld.file,
                Kind::InvalidValue,
                "a normalmap holds exactly one nested BSDF",
            ));
        }
        inner = Some((ld.bsdf_child(c, node)?, c));
    }
    switches.wrap(
        ld,
        node,
        "normalmap",
        inner,
        Perturbation::Normal(normalmap),
    )
}

/// `bumpmap`: one nested BSDF and one texture (of any name), the BSDF shaded about the
/// normal the texture's height gradient times `scale` gives (`crate::bsdf::bump_map_normal`).
/// Mitsuba 3.9.1 has a gradient (`eval_1_grad`) only for `bitmap`, so any other texture is
/// refused here (Mitsuba fails when it renders).
pub(super) fn bumpmap<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    mut props: Props<'n>,
) -> Result<Bsdf> {
    let switches = MapSwitches::read(&mut props)?;
    let scale = match props.get::<f64>("scale")? {
        None => defaults::BUMPMAP_SCALE,
        Some((v, p)) => {
            if !v.is_finite() {
                return Err(p.err(
                    ld.file,
                    Kind::InvalidValue,
                    "a bumpmap's \"scale\" must be a finite number",
                ));
            }
            v as f32
        }
    };
    props.finish(&["flip_invalid_normals", "use_shadowing_function", "scale"])?;
    let (mut texture, mut inner) = (None, None);
    for c in &node.children {
        let target = match c {
            Child::Object(n) => n,
            Child::Ref(_) => ld.resolve(c)?,
        };
        match target.tag.as_str() {
            "texture" => {
                if texture.is_some() {
                    return Err(c.err(
                        ld.file,
                        Kind::InvalidValue,
                        "a bumpmap holds exactly one texture (its height map)",
                    ));
                }
                let t = ld.texture_child(c, node)?;
                if !matches!(t, Texture::Bitmap(_)) {
                    return Err(c.err(
                        ld.file,
                        Kind::Unsupported,
                        format!(
                            "a bumpmap's height map must be a bitmap, not {}: Mitsuba 3.9.1 has a \
                             gradient (eval_1_grad) only for bitmap textures",
                            target.desc
                        ),
                    ));
                }
                texture = Some(t);
            }
            "bsdf" => {
                if inner.is_some() {
                    return Err(c.err(
                        ld.file,
                        Kind::InvalidValue,
                        "a bumpmap holds exactly one nested BSDF",
                    ));
                }
                inner = Some((ld.bsdf_child(c, node)?, c));
            }
            _ => {
                return Err(c.err(
                    ld.file,
                    Kind::UnknownProperty,
                    format!(
                        "unexpected {} inside {}; it holds one BSDF and one texture",
                        target.desc, node.desc
                    ),
                ));
            }
        }
    }
    let Some(height) = texture else {
        return Err(node.err(
            ld.file,
            Kind::Missing,
            "a bumpmap needs its height map: a nested <texture type=\"bitmap\"> (usually with \
             <boolean name=\"raw\" value=\"true\"/>)",
        ));
    };
    switches.wrap(
        ld,
        node,
        "bumpmap",
        inner,
        Perturbation::Bump { height, scale },
    )
}

/// The switches `normalmap` and `bumpmap` share, with Mitsuba's defaults.
struct MapSwitches {
    flip_invalid_normals: bool,
    shadowing: bool,
}

impl MapSwitches {
    fn read(props: &mut Props<'_>) -> Result<Self> {
        Ok(Self {
            flip_invalid_normals: props.get_or(
                "flip_invalid_normals",
                defaults::NORMALMAP_FLIP_INVALID_NORMALS,
            )?,
            shadowing: props.get_or(
                "use_shadowing_function",
                defaults::NORMALMAP_USE_SHADOWING_FUNCTION,
            )?,
        })
    }

    /// The `kind` wrapper (`normalmap` or `bumpmap`) of `node` around its one nested BSDF
    /// `inner` (its index and element), perturbing its normal by `map`.
    fn wrap(
        self,
        ld: &Interp<'_>,
        node: &Node,
        kind: &str,
        inner: Option<(u32, &Child)>,
        map: Perturbation,
    ) -> Result<Bsdf> {
        let Some((inner, child)) = inner else {
            return Err(node.err(
                ld.file,
                Kind::Missing,
                format!("a {kind} needs the BSDF it perturbs, nested in it"),
            ));
        };
        let nested = ld.bsdfs[inner as usize].clone();
        if nested.uses_frame() {
            return Err(child.err(
                ld.file,
                Kind::Unsupported,
                format!(
                    "a normalmap or bumpmap nested (at any depth) in a {kind} is not supported; \
                     apply one map"
                ),
            ));
        }
        Ok(Bsdf::NormalMap {
            map,
            nested: Box::new(nested),
            flip_invalid_normals: self.flip_invalid_normals,
            shadowing: self.shadowing,
        })
    }
}

fn has_transmission(b: &Bsdf) -> bool {
    match b {
        Bsdf::Dielectric { .. } | Bsdf::ThinDielectric { .. } => true,
        Bsdf::TwoSided { front, back } => has_transmission(front) || has_transmission(back),
        Bsdf::Blend { bsdfs, .. } => bsdfs.iter().any(has_transmission),
        Bsdf::NormalMap { nested, .. } => has_transmission(nested),
        Bsdf::Diffuse { .. } | Bsdf::Conductor { .. } | Bsdf::Plastic { .. } => false,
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
                        "unknown IOR name \"{}\"; give a number or one of Mitsuba's names: {}",
                        echo(s),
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
