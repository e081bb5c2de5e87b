//! The `<emitter>` family at scene level: the delta lights `point`, `directional`, `spot` and
//! `projector`, and the backgrounds `constant` and `envmap`.
//!
//! Mitsuba 3.9.1 conventions followed (its plugins of the same names, `src/emitters/*.cpp`;
//! defaults in [`defaults`]). Emitted quantities are `<rgb>`, `<float>` (all channels) or
//! `<spectrum>` converted as emission ([`crate::scene::spectrum`]), non-negative.
//! - **point**: `intensity` (W/sr) 1; the position is `position` or the translation of
//!   `to_world` (giving both is an error), else the origin.
//! - **directional**: `irradiance` (W/m²) 1; light travels along `direction` (normalised) or
//!   along `to_world · ẑ` (not renormalised), not both; default `+z`.
//! - **spot**: `intensity` 1 (a constant: Mitsuba refuses a spatially varying one),
//!   `cutoff_angle` 20°, `beam_width` ¾ of the cutoff, `to_world` (the spot sits at its origin
//!   and faces its `+z`), `texture` (optional): a `bitmap` or `checkerboard` nested or
//!   referenced under that name, read as a reflectance texture (Mitsuba's `get_texture`:
//!   an RGB bitmap's linear values as they are) and multiplying the intensity, which stays as
//!   given. A constant `texture` is refused, as Mitsuba refuses it ("must be spatially
//!   varying"), and so is a `mesh_attribute` (a light has no mesh).
//! - **projector**: `irradiance` 1, a constant or a `bitmap` / `checkerboard` texture (read
//!   as emission: an image's linear values as they are, not normalised); the image's aspect
//!   ratio width / height (1 for anything but a bitmap, Mitsuba's resolution of a constant)
//!   shapes the frustum and converts `fov` along `fov_axis` (as the perspective sensor);
//!   `scale` 1, `to_world`. Mitsuba's `focal_length` alternative is refused.
//! - **constant**: `radiance` 1, seen by every ray that escapes the scene.
//! - **envmap**: `filename` (EXR, HDR or PNG, relative to the scene file), `scale` 1,
//!   `to_world`; seen by escaping rays ([`crate::envmap`]).
//!
//! Positions and frames (point, spot, projector) are moved to the scene's local coordinates
//! (`−anchor`, [`crate::scene::anchor`]) in f64 before they are rounded to f32; directions are
//! not moved.
//!
//! The environments are backgrounds: they light nothing (`docs/design.md` §1). At most one per
//! scene, as in Mitsuba. Area emitters are refused wherever they appear: nested in a shape
//! ([`super::shapes`]), referenced from one, or as `type="area"` at scene level (the
//! registration in [`super`]).

use glam::{DMat3, DMat4, DVec3};

use super::defaults;
use super::props::Props;
use super::resolver::NoFile;
use super::syntax::{Child, Node};
use super::textures::Nested;
use super::{Interp, Result};
use crate::envmap::{self, EnvMap};
use crate::light::{Background, DirectionalLight, Light, PointLight, ProjectorLight, SpotLight};
use crate::scene::error::SceneErrorKind as Kind;
use crate::scene::error::{echo, echo_path};
use crate::texture::Texture;

/// The scene's emitters, as the plugins add them in document order.
#[derive(Default)]
pub(super) struct SceneEmitters<'n> {
    pub(super) lights: Vec<Light>,
    /// The environment, with the element that gave it (to point at a second one).
    pub(super) environment: Option<(Background, &'n Node)>,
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
    let intensity = props.emission_rgb("intensity", defaults::POINT_INTENSITY)?;
    props.finish(&["position", "to_world", "intensity"])?;
    ld.no_children(node)?;
    out.lights.push(Light::Point(PointLight {
        position: (position - ld.anchor).as_vec3(),
        intensity,
    }));
    Ok(())
}

/// `directional`: light from infinitely far away along one direction.
pub(super) fn directional<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    out: &mut SceneEmitters<'n>,
) -> Result<()> {
    let mut props = Props::new(ld.file, node);
    let direction = props.get::<DVec3>("direction")?;
    let to_world = props.get::<DMat4>("to_world")?;
    let direction = match (direction, to_world) {
        (Some(_), Some((_, p))) => {
            return Err(p.err(
                ld.file,
                Kind::InvalidValue,
                "only one of direction and to_world can be given for a directional emitter",
            ));
        }
        (Some((d, p)), None) => d.try_normalize().ok_or_else(|| {
            p.err(
                ld.file,
                Kind::InvalidValue,
                "the direction of a directional emitter must not be zero",
            )
        })?,
        // Mitsuba: d = to_world · ẑ, not renormalised.
        (None, Some((m, p))) => {
            let d = m.z_axis.truncate();
            if d == DVec3::ZERO {
                return Err(p.err(
                    ld.file,
                    Kind::InvalidValue,
                    "to_world maps the emitter's +z to zero",
                ));
            }
            d
        }
        (None, None) => DVec3::Z,
    };
    let irradiance = props.emission_rgb("irradiance", defaults::DIRECTIONAL_IRRADIANCE)?;
    props.finish(&["direction", "to_world", "irradiance"])?;
    ld.no_children(node)?;
    out.lights.push(Light::Directional(DirectionalLight {
        direction: direction.as_vec3(),
        irradiance,
    }));
    Ok(())
}

/// The linear part of the inverse of an invertible `to_world` (the loader refuses singular
/// transforms), as f32.
fn inverse_linear(m: &DMat4) -> glam::Mat3 {
    DMat3::from_mat4(m.inverse()).as_mat3()
}

/// `spot`: a point light with a cone of light about its `+z`.
pub(super) fn spot<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    out: &mut SceneEmitters<'n>,
) -> Result<()> {
    let mut props = Props::new(ld.file, node);
    let mut nested = Nested::new(node);
    if let Some(p) = node.props.iter().find(|p| p.name == "texture") {
        return Err(p.err(
            ld.file,
            Kind::InvalidValue,
            "a spot emitter's texture must be spatially varying (Mitsuba: \"The parameter \
             'texture' must be spatially varying\"); give a bitmap or checkerboard <texture>",
        ));
    }
    if let Some(child) = nested.take("intensity") {
        return Err(child.err(
            ld.file,
            Kind::InvalidValue,
            "a spot emitter's intensity cannot be a texture (Mitsuba: \"cannot be spatially \
             varying\"); give an <rgb>, <float> or <spectrum>, and the pattern as \"texture\"",
        ));
    }
    let texture = match nested.take("texture") {
        Some(child) => Some(light_texture(ld, child, node, "texture")?),
        None => None,
    };
    let intensity = props.emission_rgb("intensity", defaults::SPOT_INTENSITY)?;
    let (cutoff_deg, cutoff_prop) = match props.get::<f64>("cutoff_angle")? {
        Some((v, p)) => (v as f32, Some(p)),
        None => (defaults::SPOT_CUTOFF_ANGLE as f32, None),
    };
    if !(cutoff_deg > 0.0 && cutoff_deg <= 180.0) {
        let msg = format!("cutoff_angle must lie in (0, 180] degrees, got {cutoff_deg}");
        return Err(match cutoff_prop {
            Some(p) => p.err(ld.file, Kind::InvalidValue, msg),
            None => props.node_err(Kind::InvalidValue, msg),
        });
    }
    let beam_deg = match props.get::<f64>("beam_width")? {
        Some((v, p)) => {
            let v = v as f32;
            // Mitsuba asserts beam ≤ cutoff (debug builds only).
            if !(0.0..=cutoff_deg).contains(&v) {
                return Err(p.err(
                    ld.file,
                    Kind::InvalidValue,
                    format!(
                        "beam_width must lie in [0, cutoff_angle = {cutoff_deg}] degrees, got {v}"
                    ),
                ));
            }
            v
        }
        None => cutoff_deg * defaults::SPOT_BEAM_WIDTH_FRACTION,
    };
    let to_world = props
        .get::<DMat4>("to_world")?
        .map_or(DMat4::IDENTITY, |(m, _)| m);
    props.finish(&["intensity", "cutoff_angle", "beam_width", "to_world"])?;
    nested.finish(ld)?;
    let to_world = ld.local_from(to_world);
    // As Mitsuba's constructor, in f32.
    let cutoff = cutoff_deg.to_radians();
    let beam = beam_deg.to_radians();
    out.lights.push(Light::Spot(SpotLight {
        position: to_world.w_axis.truncate().as_vec3(),
        light_from_world: inverse_linear(&to_world),
        intensity,
        cutoff,
        cos_cutoff: cutoff.cos(),
        cos_beam: beam.cos(),
        inv_transition: 1.0 / (cutoff - beam),
        uv_factor: cutoff.tan(),
        texture,
    }));
    Ok(())
}

/// A light's texture parameter `name` (a nested or referenced `<texture>`): one that varies
/// over its image, and not a `mesh_attribute`.
fn light_texture<'n>(
    ld: &mut Interp<'n>,
    child: &'n Child,
    node: &'n Node,
    name: &str,
) -> Result<Texture> {
    let texture = ld.texture_child(child, node)?;
    if texture.mesh_attribute().is_some() {
        return Err(child.err(
            ld.file,
            Kind::Unsupported,
            format!(
                "the {name} of {} cannot be a mesh_attribute texture: a light has no mesh; \
                 give a bitmap or checkerboard",
                node.desc
            ),
        ));
    }
    Ok(texture)
}

/// `projector`: an image (or a constant) of irradiance thrown through a pinhole.
pub(super) fn projector<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    out: &mut SceneEmitters<'n>,
) -> Result<()> {
    let mut props = Props::new(ld.file, node);
    let mut nested = Nested::new(node);
    if let Some(p) = node.props.iter().find(|p| p.name == "focal_length") {
        return Err(p.err(
            ld.file,
            Kind::Unsupported,
            "refray reads a projector's field of view only as fov (with fov_axis)",
        ));
    }
    let irradiance = match nested.take("irradiance") {
        Some(child) => {
            if props.has("irradiance") {
                return Err(child.err(
                    ld.file,
                    Kind::InvalidValue,
                    "\"irradiance\" is given twice (as a property and as a texture)",
                ));
            }
            light_texture(ld, child, node, "irradiance")?
        }
        None => {
            Texture::Constant(props.emission_rgb("irradiance", defaults::PROJECTOR_IRRADIANCE)?)
        }
    };
    // Mitsuba's texture resolution: a bitmap's size, 1 × 1 for anything else.
    let aspect = match &irradiance {
        Texture::Bitmap(b) => f64::from(b.width) / f64::from(b.height),
        _ => 1.0,
    };
    let scale = props.get_or::<f64>("scale", defaults::PROJECTOR_SCALE)?;
    if scale < 0.0 {
        return Err(props.node_err(
            Kind::InvalidValue,
            format!("scale must not be negative, got {scale}"),
        ));
    }
    let Some((fov, fov_prop)) = props.get::<f64>("fov")? else {
        return Err(props.node_err(
            Kind::Missing,
            "refray needs a projector's field of view as fov (degrees); \
             Mitsuba's default from a 50 mm focal length is not supported",
        ));
    };
    if !(fov > 0.0 && fov < 180.0) {
        return Err(fov_prop.err(
            ld.file,
            Kind::InvalidValue,
            format!("fov must lie in (0, 180) degrees, got {fov}"),
        ));
    }
    let axis = super::sensor::fov_axis(ld, &mut props)?;
    let to_world = props
        .get::<DMat4>("to_world")?
        .map_or(DMat4::IDENTITY, |(m, _)| m);
    props.finish(&["irradiance", "scale", "fov", "fov_axis", "to_world"])?;
    nested.finish(ld)?;
    let to_world = ld.local_from(to_world);
    let x_fov = super::sensor::x_fov_degrees(fov, axis, aspect) as f32;
    let cot_half_fov = 1.0 / (0.5 * x_fov).to_radians().tan();
    out.lights.push(Light::Projector(ProjectorLight {
        position: to_world.w_axis.truncate().as_vec3(),
        light_from_world: inverse_linear(&to_world),
        axis: to_world.z_axis.truncate().as_vec3(),
        cot_half_fov,
        aspect: aspect as f32,
        pi_scale: std::f32::consts::PI * scale as f32,
        irradiance,
    }));
    Ok(())
}

/// Refuses a second environment emitter.
fn one_environment(ld: &Interp, node: &Node, out: &SceneEmitters) -> Result<()> {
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
    Ok(())
}

/// `constant`: a uniform environment, the radiance of every escaping ray.
pub(super) fn constant<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    out: &mut SceneEmitters<'n>,
) -> Result<()> {
    one_environment(ld, node, out)?;
    let mut props = Props::new(ld.file, node);
    let radiance = props.emission_rgb("radiance", defaults::CONSTANT_RADIANCE)?;
    props.finish(&["radiance"])?;
    ld.no_children(node)?;
    out.environment = Some((Background::Constant(radiance), node));
    Ok(())
}

/// `envmap`: a latitude-longitude image of the radiance of escaping rays.
pub(super) fn envmap<'n>(
    ld: &mut Interp<'n>,
    node: &'n Node,
    out: &mut SceneEmitters<'n>,
) -> Result<()> {
    one_environment(ld, node, out)?;
    let mut props = Props::new(ld.file, node);
    let Some((filename, file_prop)) = props.get::<&str>("filename")? else {
        return Err(props.node_err(Kind::Missing, "an envmap needs a filename"));
    };
    let scale = props.get_or::<f64>("scale", defaults::ENVMAP_SCALE)?;
    if scale < 0.0 {
        return Err(props.node_err(
            Kind::InvalidValue,
            format!("scale must not be negative, got {scale}"),
        ));
    }
    let to_world = props
        .get::<DMat4>("to_world")?
        .map_or(DMat4::IDENTITY, |(m, _)| m);
    props.finish(&["filename", "scale", "to_world"])?;
    ld.no_children(node)?;
    let path = ld
        .resolver
        .find_file(std::path::Path::new(filename))
        .map_err(|e| match e {
            NoFile::Missing(_) => file_prop.err(
                ld.file,
                Kind::Io,
                format!(
                    "environment map \"{}\" not found (searched {})",
                    echo(filename),
                    ld.resolver.describe()
                ),
            ),
            e => file_prop.err(ld.file, Kind::Io, format!("the environment map {e}")),
        })?;
    ld.tally.files_read += 1;
    let (width, height, texels) =
        envmap::read_linear_rgb(&path, &mut ld.texels).map_err(|why| {
            file_prop.err(
                ld.file,
                Kind::Io,
                format!(
                    "cannot read the environment map {}: {why}",
                    echo_path(&path)
                ),
            )
        })?;
    // Non-finite texels were refused as the file was read, naming them.
    if let Some(k) = texels.iter().position(|t| t.min_element() < 0.0) {
        return Err(file_prop.err(
            ld.file,
            Kind::InvalidValue,
            format!(
                "the environment map {} holds a negative texel {} at ({}, {}); radiance is \
                 never negative",
                echo_path(&path),
                texels[k],
                k % width,
                k / width
            ),
        ));
    }
    let env = EnvMap::new(
        width,
        height,
        texels,
        scale as f32,
        inverse_linear(&to_world),
    )
    .ok_or_else(|| {
        file_prop.err(
            ld.file,
            Kind::InvalidValue,
            format!(
                "the environment map {} is {width} × {height}; refray needs at least {} × {} \
                     (Mitsuba pads smaller images with black)",
                echo_path(&path),
                envmap::MIN_SIZE.0,
                envmap::MIN_SIZE.1
            ),
        )
    })?;
    out.environment = Some((Background::EnvMap(Box::new(env)), node));
    Ok(())
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use crate::light::{Background, Light};
    use crate::scene::xml::load_str;

    fn scene(emitters: &str) -> Result<crate::scene::Scene, crate::scene::SceneError> {
        let text = format!(
            r#"<scene version="3.0.0">
                <integrator type="whitted"/>
                <sensor type="perspective"><float name="fov" value="40"/>
                    <film type="hdrfilm"><integer name="width" value="4"/>
                        <integer name="height" value="4"/><rfilter type="box"/></film></sensor>
                {emitters}
            </scene>"#
        );
        load_str(&text, std::path::Path::new("."), "test.xml", &[])
    }

    #[test]
    fn spot_defaults_are_mitsubas() {
        let s = scene(r#"<emitter type="spot"/>"#).unwrap();
        let Light::Spot(l) = &s.lights[0] else {
            panic!("not a spot")
        };
        assert!((l.cutoff - 20f32.to_radians()).abs() < 1e-7);
        assert!((l.cos_beam - 15f32.to_radians().cos()).abs() < 1e-7);
        assert_eq!(l.intensity, Vec3::ONE);
    }

    #[test]
    fn spectral_emission_is_converted_as_emission() {
        let s = scene(r#"<emitter type="point"><spectrum name="intensity" value="2"/></emitter>"#)
            .unwrap();
        let Light::Point(l) = &s.lights[0] else {
            panic!("not a point")
        };
        // Mitsuba: 2 · xyz_to_srgb(1, 1, 1).
        assert!(
            (l.intensity - 2.0 * Vec3::new(1.204794, 0.948291, 0.908916))
                .abs()
                .max_element()
                < 1e-6
        );
    }

    #[test]
    fn directional_normalises_direction() {
        let s = scene(
            r#"<emitter type="directional"><vector name="direction" x="0" y="-2" z="0"/></emitter>"#,
        )
        .unwrap();
        let Light::Directional(l) = &s.lights[0] else {
            panic!("not directional")
        };
        assert_eq!(l.direction, Vec3::new(0.0, -1.0, 0.0));
    }

    #[test]
    fn refusals_name_the_problem() {
        let cases = [
            (
                r#"<emitter type="spot"><float name="cutoff_angle" value="10"/><float name="beam_width" value="12"/></emitter>"#,
                "beam_width",
            ),
            (
                r#"<emitter type="spot"><texture name="texture" type="bitmap"/></emitter>"#,
                "filename",
            ),
            (
                r#"<emitter type="spot"><rgb name="texture" value="0.5"/></emitter>"#,
                "spatially varying",
            ),
            (
                r#"<emitter type="spot"><texture name="intensity" type="checkerboard"/></emitter>"#,
                "cannot be a texture",
            ),
            (
                r#"<emitter type="spot"><texture name="texture" type="mesh_attribute"><string name="name" value="vertex_color"/></texture></emitter>"#,
                "no mesh",
            ),
            (
                r#"<emitter type="projector"><float name="fov" value="30"/><rgb name="irradiance" value="1"/><texture name="irradiance" type="checkerboard"/></emitter>"#,
                "multiple times",
            ),
            (r#"<emitter type="projector"/>"#, "fov"),
            (
                r#"<emitter type="projector"><string name="focal_length" value="50mm"/></emitter>"#,
                "fov",
            ),
            (r#"<emitter type="envmap"/>"#, "filename"),
            (
                r#"<emitter type="envmap"><string name="filename" value="missing.exr"/></emitter>"#,
                "missing.exr",
            ),
            (
                r#"<emitter type="constant"/><emitter type="constant"/>"#,
                "only one environment",
            ),
            (
                r#"<emitter type="directional"><vector name="direction" x="0" y="0" z="0"/></emitter>"#,
                "zero",
            ),
        ];
        for (xml, want) in cases {
            let err = scene(xml).err().unwrap_or_else(|| panic!("{xml} loaded"));
            assert!(err.to_string().contains(want), "{xml}: {err}");
        }
    }

    #[test]
    fn no_environment_is_black() {
        let s = scene("").unwrap();
        assert_eq!(s.background, Background::Constant(Vec3::ZERO));
    }
}
