//! The `<sensor>` family and what it holds: the `perspective` and `orthographic` cameras,
//! their `hdrfilm` film with the reconstruction filter (`<rfilter>`), and their `<sampler>`.
//!
//! Mitsuba 3.9.1 conventions followed (its `Sensor`/`ProjectiveCamera` base classes, the
//! `perspective`, `hdrfilm` and sampler plugins; defaults in [`defaults`]):
//! - **Field of view**: `fov` along `fov_axis` (x, y, diagonal, smaller, larger), converted in
//!   f64 to the horizontal field of view, which the camera stores as f32. Without `fov`, a
//!   `focal_length` (`"<x>mm"`, 50 mm by default) on a 36 × 24 mm frame, along the diagonal.
//!   Giving both is an error.
//! - **Principal point**: `principal_point_offset_x/y` (0) shift a perspective camera's image
//!   plane by that fraction of the full film ([`crate::camera`]); Mitsuba's `orthographic` has
//!   no such parameter, and neither does refray's.
//! - **Clipping and shutter**: `near_clip` > 0, `near_clip` < `far_clip`, `shutter_open` ≤
//!   `shutter_close`, checked as Mitsuba does. A perspective `to_world` must not scale
//!   (Mitsuba refuses it too); an orthographic one may (its scale sets the view's extent) but
//!   must not be singular. `focus_distance` and the shutter times are accepted and ignored: they cannot change
//!   a pinhole image of a static scene.
//! - **Film**: `hdrfilm` `width` × `height` (768 × 576 by default); the output formats are
//!   checked against Mitsuba's lists and ignored (refray writes float32 RGB). A sensor without
//!   a film gets Mitsuba's default one: `hdrfilm` with its defaults.
//! - **Filter**: `box`, `gaussian` (`stddev`, 0.5 by default) and `tent` (`radius`, 1), read
//!   into a [`Filter`] ([`crate::filter`] has how each weighs a sample); a film without
//!   `<rfilter>` gets Mitsuba's default, a gaussian with σ = 0.5. `sample_border` (false):
//!   the samples of the filter's `border_size` pixels beyond each film edge are traced too
//!   and splat into the film's pixels near the edge ([`crate::filter::Filter::border_size`]).
//! - **Sampling**: N×N cell-centre samples with N = ⌈√sample_count⌉, as Mitsuba's `stratified`
//!   sampler rounds; a rounded count is reported in
//!   [`Scene::notes`](crate::scene::Scene::notes).
//!   Mitsuba's sampler types are accepted, their own properties (`seed`, `jitter`,
//!   `strength`) type-checked and ignored. A sensor without a sampler gets Mitsuba's default
//!   sampler, an `independent` one with 4 samples.

use glam::{Affine3A, DMat4};

use super::defaults;
use super::props::Props;
use super::syntax::{Loc, Node, Prop, error, number, parse_float};
use super::{Interp, Result, tf};
use crate::camera::{Camera, FovAxis};
use crate::filter::Filter;
use crate::limits;
use crate::scene::error::SceneErrorKind as Kind;
use crate::scene::error::echo;

/// What a sensor describes.
pub(super) struct SensorOut {
    pub(super) camera: Camera,
    pub(super) samples_per_axis: u32,
    pub(super) filter: Filter,
    /// Mitsuba's `sample_border`: the pixels beyond each film edge whose samples are traced.
    pub(super) sample_border: u32,
}

/// What a film describes: its size in pixels and its reconstruction filter.
pub(super) struct FilmOut {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) filter: Filter,
    /// The filter's border size with `sample_border=true`, else 0.
    pub(super) sample_border: u32,
}

/// The widest filter refray accepts, in pixels. Every sample is weighed in each of the
/// `(2⌈r − ½⌉ + 1)²` pixels around it, and a tile renders a border of that many pixels' samples
/// twice; wider than this a filter is a blur, not a reconstruction filter.
pub const MAX_FILTER_RADIUS: f32 = 32.0;

/// Samples per pixel along each axis for a requested `sample_count`: the smallest N with
/// N² ≥ `sample_count`, as Mitsuba's `stratified` sampler rounds (at least 1).
#[must_use]
pub fn samples_per_axis(sample_count: u32) -> u32 {
    let n = sample_count.isqrt();
    if u64::from(n) * u64::from(n) < u64::from(sample_count) {
        n + 1
    } else {
        n.max(1)
    }
}

/// A sensor's `<film>` and `<sampler>` children (or `<ref>`s to them): the film's size and
/// filter and the samples per axis, with Mitsuba's defaults for what is missing.
fn film_and_sampler<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<(FilmOut, u32)> {
    // A <ref> names a film or sampler declared elsewhere (Mitsuba keeps scene-level ones for
    // references only).
    let [film, sampler] = one_of_each(ld, node, ["film", "sampler"], "a film and a sampler")?;
    // Without a film, Mitsuba's default: an hdrfilm with its default size and filter.
    let film = match film {
        Some(film) => ld.film(film)?,
        None => FilmOut {
            width: defaults::FILM_WIDTH,
            height: defaults::FILM_HEIGHT,
            filter: Filter::new_gaussian(defaults::GAUSSIAN_STDDEV),
            sample_border: 0,
        },
    };
    let samples_per_axis = match sampler {
        Some(s) => ld.sampler(s)?,
        None => samples_per_axis(defaults::SAMPLE_COUNT),
    };

    Ok((film, samples_per_axis))
}

/// The `ProjectiveCamera` and `Sensor` parameters every camera reads: `near_clip` and
/// `far_clip`, checked as Mitsuba checks them, and the shutter times and `focus_distance`,
/// accepted and ignored (they cannot change a pinhole image of a static scene).
fn clip_and_shutter<'n>(
    ld: &Interp<'n>,
    node: &'n Node,
    props: &mut Props<'n>,
) -> Result<(f64, f64)> {
    let near_clip = props.get::<f64>("near_clip")?;
    let far_clip = props.get::<f64>("far_clip")?;
    let near = near_clip.map_or(defaults::NEAR_CLIP, |(v, _)| v);
    let far = far_clip.map_or(defaults::FAR_CLIP, |(v, _)| v);
    // Where to point an error about a value: its property, or the sensor if defaulted.
    let at = |p: Option<(f64, &'n Prop)>| -> (Loc, &'n str) {
        p.map_or((node.loc, node.desc.as_str()), |(_, p)| {
            (p.loc, p.desc.as_str())
        })
    };
    if near <= 0.0 {
        let (loc, desc) = at(near_clip);
        return Err(error(
            ld.file,
            Kind::InvalidValue,
            loc,
            desc,
            format!("near_clip must be greater than zero, got {near}"),
        ));
    }
    if near >= far {
        let (loc, desc) = at(far_clip.or(near_clip));
        return Err(error(
            ld.file,
            Kind::InvalidValue,
            loc,
            desc,
            format!("near_clip ({near}) must be smaller than far_clip ({far})"),
        ));
    }
    // Accepted and ignored: they cannot change a pinhole image of a static scene.
    let _ = props.get::<f64>("focus_distance")?;
    let open = props.get::<f64>("shutter_open")?;
    let close = props.get::<f64>("shutter_close")?;
    if close.map_or(defaults::SHUTTER_CLOSE, |(v, _)| v)
        < open.map_or(defaults::SHUTTER_OPEN, |(v, _)| v)
    {
        let (loc, desc) = at(close.or(open));
        return Err(error(
            ld.file,
            Kind::InvalidValue,
            loc,
            desc,
            "shutter_open must not be later than shutter_close (which defaults to 0)",
        ));
    }
    Ok((near, far))
}

/// The children of `node` (objects, or `<ref>`s to objects declared elsewhere), at most one of
/// each tag in `tags`, in that order; any other child is an error naming what `node` holds.
fn one_of_each<'n, const N: usize>(
    ld: &Interp<'n>,
    node: &'n Node,
    tags: [&str; N],
    holds: &str,
) -> Result<[Option<&'n Node>; N]> {
    let mut found = [None; N];
    for child in &node.children {
        let c = ld.resolve(child)?;
        let Some(k) = tags.iter().position(|t| *t == c.tag) else {
            return Err(child.err(
                ld.file,
                Kind::UnknownProperty,
                format!(
                    "unexpected {} inside {}; it holds {holds}",
                    c.desc, node.desc
                ),
            ));
        };
        if found[k].is_some() {
            return Err(child.err(
                ld.file,
                Kind::InvalidValue,
                format!("only one <{}> can be specified per <{}>", c.tag, node.tag),
            ));
        }
        found[k] = Some(c);
    }
    Ok(found)
}

/// `perspective`: a pinhole camera, with its film and sampler.
pub(super) fn perspective<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<SensorOut> {
    let (
        FilmOut {
            width,
            height,
            filter,
            sample_border,
        },
        samples_per_axis,
    ) = film_and_sampler(ld, node)?;
    let mut props = Props::new(ld.file, node);
    let aspect = f64::from(width) / f64::from(height);
    let (fov, axis) = if let Some((fov, p)) = props.get::<f64>("fov")? {
        if props.has("focal_length") {
            return Err(p.err(
                ld.file,
                Kind::InvalidValue,
                "specify either a focal length (focal_length) or a field of view (fov), not both",
            ));
        }
        if !(fov > 0.0 && fov < 180.0) {
            return Err(p.err(
                ld.file,
                Kind::InvalidValue,
                format!("fov must lie in (0, 180) degrees, got {fov}"),
            ));
        }
        let axis = fov_axis(ld, &mut props)?;
        (fov, axis)
    } else {
        let (text, prop) = match props.get::<&str>("focal_length")? {
            Some((s, p)) => (s, Some(p)),
            None => (defaults::FOCAL_LENGTH, None),
        };
        let number = text.strip_suffix("mm").unwrap_or(text);
        let f = match parse_float(number) {
            Ok(f) if f > 0.0 => f,
            _ => {
                let msg = format!(
                    "could not parse the focal length \"{}\"; it must be of the form <x>mm with \
                     x > 0",
                    echo(text)
                );
                return Err(match prop {
                    Some(p) => p.err(ld.file, Kind::InvalidValue, msg),
                    None => node.err(ld.file, Kind::InvalidValue, msg),
                });
            }
        };
        let frame_diagonal = (defaults::FOCAL_FRAME_WIDTH_MM * defaults::FOCAL_FRAME_WIDTH_MM
            + defaults::FOCAL_FRAME_HEIGHT_MM * defaults::FOCAL_FRAME_HEIGHT_MM)
            .sqrt();
        (
            2.0 * (frame_diagonal / (2.0 * f)).atan().to_degrees(),
            defaults::FOCAL_FOV_AXIS,
        )
    };
    // Mitsuba converts to the horizontal field of view in f64 and stores it as f32.
    let x_fov = x_fov_degrees(fov, axis, aspect);
    if !(x_fov > 0.0 && x_fov < 180.0) {
        return Err(node.err(
            ld.file,
            Kind::InvalidValue,
            format!("the horizontal field of view must lie in (0, 180) degrees, got {x_fov}"),
        ));
    }

    let to_world = match props.get::<DMat4>("to_world")? {
        None => DMat4::IDENTITY,
        Some((m, p)) => {
            if tf::has_scale(&m) {
                return Err(p.err(
                    ld.file,
                    Kind::InvalidValue,
                    "scale factors in the camera-to-world transformation are not allowed (Mitsuba refuses them too)",
                ));
            }
            m
        }
    };
    let (near, far) = clip_and_shutter(ld, node, &mut props)?;
    // The image-plane shift, a fraction of the full film (Mitsuba scales it by film size /
    // crop size in crop coordinates; refray's film is never cropped).
    // (Every float is checked to be finite in f32 when read.)
    let mut offset = [0.0f32; 2];
    for (o, name) in offset
        .iter_mut()
        .zip(["principal_point_offset_x", "principal_point_offset_y"])
    {
        if let Some((v, _)) = props.get::<f64>(name)? {
            *o = v as f32;
        }
    }
    props.finish(&[
        "fov",
        "fov_axis",
        "focal_length",
        "to_world",
        "near_clip",
        "far_clip",
        "focus_distance",
        "shutter_open",
        "shutter_close",
        "principal_point_offset_x",
        "principal_point_offset_y",
    ])?;

    // In local coordinates (`crate::scene::anchor`), rounded to f32 once.
    let camera = Camera::new(
        Affine3A::from_mat4(ld.local_from(to_world).as_mat4()),
        width,
        height,
        x_fov as f32,
        FovAxis::X,
        near as f32,
        far as f32,
    )
    .with_principal_point_offset(offset);
    Ok(SensorOut {
        camera,
        samples_per_axis,
        filter,
        sample_border,
    })
}

/// `orthographic`: parallel rays from the camera-space film rectangle, which `to_world` (scale
/// included) places in the world ([`crate::camera`] has the mapping).
pub(super) fn orthographic<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<SensorOut> {
    let (
        FilmOut {
            width,
            height,
            filter,
            sample_border,
        },
        samples_per_axis,
    ) = film_and_sampler(ld, node)?;
    let mut props = Props::new(ld.file, node);
    let to_world = match props.get::<DMat4>("to_world")? {
        None => DMat4::IDENTITY,
        Some((m, p)) => {
            // Camera rays need a film of some extent and a direction.
            let det = m.determinant();
            if !(det.is_finite() && det != 0.0) {
                return Err(p.err(
                    ld.file,
                    Kind::InvalidValue,
                    "the orthographic camera's to_world is singular: it must map the film \
                     rectangle and the viewing direction to something of nonzero extent",
                ));
            }
            m
        }
    };
    let (near, far) = clip_and_shutter(ld, node, &mut props)?;
    props.finish(&[
        "to_world",
        "near_clip",
        "far_clip",
        "focus_distance",
        "shutter_open",
        "shutter_close",
    ])?;
    let camera = Camera::orthographic(
        Affine3A::from_mat4(to_world.as_mat4()),
        width,
        height,
        near as f32,
        far as f32,
    );
    Ok(SensorOut {
        camera,
        samples_per_axis,
        filter,
        sample_border,
    })
}

/// `hdrfilm`: the image size in pixels and the reconstruction filter.
pub(super) fn hdrfilm<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<FilmOut> {
    let mut props = Props::new(ld.file, node);
    let mut size = [defaults::FILM_WIDTH, defaults::FILM_HEIGHT];
    for (i, name) in ["width", "height"].into_iter().enumerate() {
        if let Some((v, p)) = props.get::<u32>(name)? {
            if v == 0 {
                return Err(p.err(
                    ld.file,
                    Kind::InvalidValue,
                    format!("the film {name} must be at least 1"),
                ));
            }
            if v > limits::MAX_FILM_SIDE {
                return Err(p.err(
                    ld.file,
                    Kind::InvalidValue,
                    format!(
                        "the film {name} {v} exceeds refray's limit of {} pixels",
                        limits::MAX_FILM_SIDE
                    ),
                ));
            }
            size[i] = v;
        }
    }
    // Output formats: accepted (refray always writes float32 RGB) but checked as Mitsuba does.
    let formats: [(&str, &[&str]); 3] = [
        ("file_format", &["openexr", "exr", "rgbe", "pfm"]),
        (
            "pixel_format",
            &["luminance", "luminance_alpha", "rgb", "rgba", "xyz", "xyza"],
        ),
        ("component_format", &["float16", "float32", "uint32"]),
    ];
    for (name, allowed) in formats {
        if let Some((s, p)) = props.get::<&str>(name)?
            && !allowed.contains(&s.to_lowercase().as_str())
        {
            return Err(p.err(
                ld.file,
                Kind::InvalidValue,
                format!(
                    "{name} must be one of {}, got \"{}\"",
                    allowed.join(", "),
                    echo(s)
                ),
            ));
        }
    }
    let sample_border = props.get::<bool>("sample_border")?;
    // Mitsuba 3 accepts and ignores both (`hdrfilm.cpp`): there is no banner, and Kahan
    // compensation was removed (with a warning).
    props.ignore("banner");
    if props.ignore("compensate") {
        ld.notes.push(format!(
            "{}:{}:{}: \"compensate\" is ignored, as in Mitsuba 3",
            node.loc.file.unwrap_or(ld.file),
            node.loc.line,
            node.loc.column
        ));
    }
    props.finish(&[
        "width",
        "height",
        "file_format",
        "pixel_format",
        "component_format",
        "sample_border",
        "banner",
        "compensate",
    ])?;

    let [rfilter] = one_of_each(ld, node, ["rfilter"], "an <rfilter>")?;
    let filter = match rfilter {
        Some(rfilter) => ld.rfilter(rfilter)?,
        None => Filter::new_gaussian(defaults::GAUSSIAN_STDDEV),
    };
    // Mitsuba traces the samples of `border_size` more pixels beyond each edge (0 for a box).
    let sample_border = match sample_border {
        Some((true, _)) => filter.border_size(),
        _ => 0,
    };
    Ok(FilmOut {
        width: size[0],
        height: size[1],
        filter,
        sample_border,
    })
}

/// `box`: the mean over each pixel, which is what refray's N×N cell-centre samples estimate.
pub(super) fn box_filter<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<Filter> {
    Props::new(ld.file, node).finish(&[])?;
    ld.no_children(node)?;
    Ok(Filter::Box)
}

/// `gaussian`: Mitsuba's windowed Gaussian of standard deviation `stddev`, radius 4σ.
pub(super) fn gaussian_filter<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<Filter> {
    let mut props = Props::new(ld.file, node);
    let stddev = filter_size(ld, node, props.get::<f64>("stddev")?, "stddev", 4.0)?
        .unwrap_or(defaults::GAUSSIAN_STDDEV);
    props.finish(&["stddev"])?;
    ld.no_children(node)?;
    Ok(Filter::new_gaussian(stddev))
}

/// `tent`: `max(0, 1 − |x|/radius)`.
pub(super) fn tent_filter<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<Filter> {
    let mut props = Props::new(ld.file, node);
    let radius = filter_size(ld, node, props.get::<f64>("radius")?, "radius", 1.0)?
        .unwrap_or(defaults::TENT_RADIUS);
    props.finish(&["radius"])?;
    ld.no_children(node)?;
    Ok(Filter::new_tent(radius))
}

/// `mitchell` (`B`, `C`, default ⅓ each) and `catmullrom` (no parameters): the
/// Mitchell–Netravali cubics of radius 2.
pub(super) fn cubic_filter<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<Filter> {
    let mut props = Props::new(ld.file, node);
    let filter = if node.plugin == "catmullrom" {
        props.finish(&[])?;
        Filter::new_catmull_rom()
    } else {
        let b =
            mitchell_parameter(ld, props.get::<f64>("B")?)?.unwrap_or(defaults::MITCHELL_B as f32);
        let c =
            mitchell_parameter(ld, props.get::<f64>("C")?)?.unwrap_or(defaults::MITCHELL_C as f32);
        props.finish(&["B", "C"])?;
        Filter::new_mitchell(b, c)
    };
    ld.no_children(node)?;
    Ok(filter)
}

/// `lanczos`: the windowed sinc with `lobes` lobes (default 3), which is also its radius.
pub(super) fn lanczos_filter<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<Filter> {
    let mut props = Props::new(ld.file, node);
    let lobes = match props.get::<i64>("lobes")? {
        None => defaults::LANCZOS_LOBES,
        Some((v, _)) if (1..=MAX_FILTER_RADIUS as i64).contains(&v) => v as u32,
        Some((v, p)) => {
            return Err(p.err(
                ld.file,
                Kind::InvalidValue,
                format!(
                    "the lanczos filter's lobes must be a whole number from 1 to \
                     {MAX_FILTER_RADIUS} (its radius in pixels), got {v}"
                ),
            ));
        }
    };
    props.finish(&["lobes"])?;
    ld.no_children(node)?;
    Ok(Filter::new_lanczos(lobes))
}

/// The largest magnitude of `mitchell`'s B and C: beyond about 1e36 its f32 coefficients and
/// weights overflow; the bound is rounded down to a power of ten.
pub const MAX_MITCHELL_PARAMETER: f64 = 1e30;

/// `mitchell`'s `B` or `C` as the f32 Mitsuba stores, checked to be at most
/// [`MAX_MITCHELL_PARAMETER`] in magnitude.
fn mitchell_parameter<'n>(ld: &Interp<'n>, value: Option<(f64, &'n Prop)>) -> Result<Option<f32>> {
    let Some((v, p)) = value else {
        return Ok(None);
    };
    if v.abs() > MAX_MITCHELL_PARAMETER {
        return Err(p.err(
            ld.file,
            Kind::InvalidValue,
            format!(
                "the mitchell filter's {} must be from -{MAX_MITCHELL_PARAMETER:e} to \
                 {MAX_MITCHELL_PARAMETER:e} (beyond, its weights overflow), got {}",
                p.shown(),
                number(v)
            ),
        ));
    }
    Ok(Some(v as f32))
}

/// A filter's size parameter `name` as the f32 Mitsuba stores, checked: positive and not 0 in
/// f32 (at least f32's smallest subnormal), and a radius (`radius_per_unit` times the value) of
/// at most [`MAX_FILTER_RADIUS`].
fn filter_size<'n>(
    ld: &Interp<'n>,
    node: &'n Node,
    value: Option<(f64, &'n Prop)>,
    name: &str,
    radius_per_unit: f32,
) -> Result<Option<f32>> {
    let Some((v, p)) = value else {
        return Ok(None);
    };
    let v32 = v as f32;
    let largest = MAX_FILTER_RADIUS / radius_per_unit;
    if !(v32.is_finite() && v32 > 0.0) {
        return Err(p.err(
            ld.file,
            Kind::InvalidValue,
            format!(
                "the {} filter's {name} must be from {:e} (the smallest positive f32) to \
                 {largest}, got {}",
                node.plugin,
                f32::from_bits(1),
                number(v)
            ),
        ));
    }
    if v32 * radius_per_unit > MAX_FILTER_RADIUS {
        return Err(p.err(
            ld.file,
            Kind::Unsupported,
            format!(
                "a {} filter with {name} {v} reaches {} pixels; refray supports filter radii up \
                 to {MAX_FILTER_RADIUS} pixels ({name} from {:e} to {largest})",
                node.plugin,
                v32 * radius_per_unit,
                f32::from_bits(1)
            ),
        ));
    }
    Ok(Some(v32))
}

/// Any of Mitsuba's samplers: samples per pixel along each axis. refray places N×N
/// deterministic cell-centre samples whatever the type; each type's own properties are
/// type-checked and ignored.
pub(super) fn sampler<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<u32> {
    let mut props = Props::new(ld.file, node);
    let count = match props.get::<u32>("sample_count")? {
        None => defaults::SAMPLE_COUNT,
        Some((0, p)) => {
            return Err(p.err(
                ld.file,
                Kind::InvalidValue,
                "sample_count must be at least 1",
            ));
        }
        Some((v, p)) if v > limits::MAX_SAMPLES_PER_PIXEL => {
            return Err(p.err(
                ld.file,
                Kind::InvalidValue,
                format!(
                    "sample_count {v}: refray takes at most {} samples per pixel",
                    limits::MAX_SAMPLES_PER_PIXEL
                ),
            ));
        }
        Some((v, _)) => v,
    };
    // Accepted and ignored: refray's samples are deterministic cell centres.
    let _ = props.get::<u32>("seed")?;
    let mut supported = vec!["sample_count", "seed"];
    if matches!(
        node.plugin.as_str(),
        "stratified" | "multijitter" | "orthogonal"
    ) {
        let _ = props.get::<bool>("jitter")?;
        supported.push("jitter");
    }
    if node.plugin == "orthogonal" {
        let _ = props.get::<i64>("strength")?;
        supported.push("strength");
    }
    props.finish(&supported)?;
    ld.no_children(node)?;
    let n = samples_per_axis(count);
    if u64::from(n) * u64::from(n) != u64::from(count) {
        ld.notes.push(format!(
            "{}:{}:{}: sample_count {count} rounded up to {} = {n}×{n}, as Mitsuba's stratified sampler",
            ld.file,
            node.loc.line,
            node.loc.column,
            u64::from(n) * u64::from(n)
        ));
    }
    Ok(n)
}

/// Mitsuba's `parse_fov`: the horizontal field of view, in degrees, for `fov` along `axis`.
pub(super) fn x_fov_degrees(fov: f64, axis: FovAxis, aspect: f64) -> f64 {
    let axis = match axis {
        FovAxis::Smaller => {
            if aspect > 1.0 {
                FovAxis::Y
            } else {
                FovAxis::X
            }
        }
        FovAxis::Larger => {
            if aspect > 1.0 {
                FovAxis::X
            } else {
                FovAxis::Y
            }
        }
        a => a,
    };
    let half = (0.5 * fov).to_radians().tan();
    match axis {
        FovAxis::Y => (2.0 * (half * aspect).atan()).to_degrees(),
        FovAxis::Diagonal => {
            let width = 2.0 * half / (1.0 + 1.0 / (aspect * aspect)).sqrt();
            (2.0 * (0.5 * width).atan()).to_degrees()
        }
        _ => fov,
    }
}

/// The `fov_axis` of a perspective sensor or a projector (Mitsuba's default x).
pub(super) fn fov_axis(ld: &Interp<'_>, props: &mut Props<'_>) -> Result<FovAxis> {
    Ok(match props.get::<&str>("fov_axis")? {
        None => defaults::FOV_AXIS,
        Some((s, p)) => match s.to_lowercase().as_str() {
            "x" => FovAxis::X,
            "y" => FovAxis::Y,
            "diagonal" => FovAxis::Diagonal,
            "smaller" => FovAxis::Smaller,
            "larger" => FovAxis::Larger,
            _ => {
                return Err(p.err(
                    ld.file,
                    Kind::InvalidValue,
                    format!(
                        "unknown fov_axis \"{}\"; it must be one of x, y, diagonal, smaller, \
                         larger",
                        echo(s)
                    ),
                ));
            }
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_per_axis_rounds_up_to_a_square() {
        let cases = [
            (0, 1),
            (1, 1),
            (2, 2),
            (4, 2),
            (5, 3),
            (9, 3),
            (10, 4),
            (16, 4),
            (17, 5),
            (u32::MAX, 65536),
        ];
        for (count, n) in cases {
            assert_eq!(samples_per_axis(count), n, "{count}");
        }
    }

    #[test]
    fn x_fov_conversions_match_mitsuba() {
        assert_eq!(x_fov_degrees(40.0, FovAxis::X, 1.5), 40.0);
        let y = x_fov_degrees(90.0, FovAxis::Y, 2.0);
        assert!((y - 2.0 * 2.0f64.atan().to_degrees()).abs() < 1e-12);
        assert_eq!(x_fov_degrees(90.0, FovAxis::Smaller, 2.0), y);
        assert_eq!(x_fov_degrees(90.0, FovAxis::Larger, 2.0), 90.0);
    }
}
