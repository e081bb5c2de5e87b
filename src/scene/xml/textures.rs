//! The `<texture>` family: `bitmap`, `checkerboard` and `mesh_attribute`, and the reading of a BSDF's colour
//! parameters, which may be textures.
//!
//! Mitsuba 3.9.1 conventions followed (`textures/bitmap.cpp`, `textures/checkerboard.cpp`,
//! `core/properties.cpp`; defaults in [`defaults`]):
//! - A **colour parameter** of a BSDF is an `<rgb>` or `<float>` property, a `<texture>` nested
//!   with that `name`, or a `<ref name="..." id="..."/>` to a texture declared elsewhere (at
//!   scene level, say). As a reflectance, an `<rgb>` outside [0, 1] makes Mitsuba refuse the
//!   scene ("Invalid RGB reflectance value"), and so does refray; a `<float>` is taken as given
//!   (refray refuses a negative one).
//! - **bitmap**: `filename` (relative to the scene file's directory), `filter_type` bilinear
//!   (default) or nearest, `wrap_mode` repeat (default), mirror or clamp, `raw` false,
//!   `to_uv`. Images are refused from their header, before decoding
//!   ([`crate::texture::open_image`]): above [`MAX_IMAGE_SIDE`] texels a side, or more texels
//!   than one image or all the scene's images may hold ([`crate::limits::LoadLimits`]).
//! - **checkerboard**: `color0` 0.4, `color1` 0.2 (constants: `<rgb>` or `<float>`), `to_uv`.
//! - **mesh_attribute**: `name` (required; Mitsuba requires it to contain `vertex_` or
//!   `face_`), `scale` 1. Whether the shapes using it carry the attribute is checked with the
//!   shapes ([`super::shapes`]).
//! - `to_uv` is a `<transform>` whose 4×4 matrix is reduced to the affine map of the plane
//!   `(u, v) ↦ M·(u, v, 1)` Mitsuba takes from it (rows and columns 0, 1 and 3).

use std::collections::HashSet;
use std::path::Path;
use std::sync::Arc;

use glam::{Affine2, DMat4, Mat2, Vec2, Vec3};

use super::defaults;
use super::props::{Props, Rgb};
use super::resolver::NoFile;
use super::syntax::{Child, Node, Prop, Value};
use super::{Interp, Result};
use crate::scene::error::SceneErrorKind as Kind;
use crate::scene::error::echo;
use crate::texture::{
    Bitmap, Checkerboard, Filter, MAX_IMAGE_SIDE, MeshAttribute, Storage, Texture, Wrap,
    read_image_stored,
};

/// The nested objects of a BSDF, each to be used once; [`Nested::finish`] refuses the rest.
pub(super) struct Nested<'n> {
    node: &'n Node,
    used: Vec<bool>,
}

impl<'n> Nested<'n> {
    pub(super) fn new(node: &'n Node) -> Self {
        Self {
            node,
            used: vec![false; node.children.len()],
        }
    }

    /// The child named `name` (an inline object or a `<ref>`), marked used.
    pub(super) fn take(&mut self, name: &str) -> Option<&'n Child> {
        let i = self.node.children.iter().position(|c| {
            let n = match c {
                Child::Object(o) => o.name.as_deref(),
                Child::Ref(r) => r.name.as_deref(),
            };
            n == Some(name)
        })?;
        self.used[i] = true;
        Some(&self.node.children[i])
    }

    /// Refuses the first child no one used.
    pub(super) fn finish(self, ld: &Interp<'_>) -> Result<()> {
        let Some(i) = self.used.iter().position(|u| !u) else {
            return Ok(());
        };
        let (loc, desc) = self.node.children[i].loc_desc();
        Err(super::syntax::error(
            ld.file,
            Kind::UnknownProperty,
            loc,
            desc,
            format!(
                "unexpected {desc} inside {}; it takes textures only as named colour parameters",
                self.node.desc
            ),
        ))
    }
}

/// A BSDF's colour parameter `name` (module doc): a constant, or a texture nested or
/// referenced under that name; `default` for all channels if absent. `bounded` applies
/// Mitsuba's reflectance rule that an `<rgb>` lie in [0, 1].
pub(super) fn colour<'n>(
    ld: &mut Interp<'n>,
    props: &mut Props<'n>,
    nested: &mut Nested<'n>,
    name: &str,
    default: f32,
    bounded: bool,
) -> Result<Texture> {
    if let Some(child) = nested.take(name) {
        if props.has(name) {
            return Err(child.err(
                ld.file,
                Kind::InvalidValue,
                format!("\"{name}\" is given twice (as a property and as a texture)"),
            ));
        }
        return ld.texture_child(child, nested.node);
    }
    if props.is_spectrum(name) {
        // Converted as a reflectance (D65-weighted, clipped to [0, 1]), as Mitsuba does.
        return Ok(Texture::Constant(props.nonnegative_rgb(name, default)?));
    }
    match props.get::<Rgb>(name)? {
        None => Ok(Texture::Constant(Vec3::splat(default))),
        Some((Rgb(v), p)) => Ok(Texture::Constant(constant_value(ld, p, name, v, bounded)?)),
    }
}

/// A constant colour, checked: never negative, and an `<rgb>` reflectance within [0, 1].
fn constant_value(
    ld: &Interp<'_>,
    p: &Prop,
    name: &str,
    v: glam::DVec3,
    bounded: bool,
) -> Result<Vec3> {
    if v.min_element() < 0.0 {
        return Err(p.err(
            ld.file,
            Kind::InvalidValue,
            format!("\"{name}\" must not be negative"),
        ));
    }
    if bounded && p.tag == "rgb" && v.max_element() > 1.0 {
        return Err(p.err(
            ld.file,
            Kind::InvalidValue,
            format!(
                "\"{name}\" is a reflectance: an <rgb> value must lie in [0, 1] (Mitsuba refuses \
                 {v} too: \"Invalid RGB reflectance value\")"
            ),
        ));
    }
    Ok(v.as_vec3())
}

/// The affine uv map of a texture's `to_uv` (identity if absent).
fn to_uv(props: &mut Props<'_>) -> Result<Affine2> {
    let Some((m, _)) = props.get::<DMat4>("to_uv")? else {
        return Ok(Affine2::IDENTITY);
    };
    let m = m.as_mat4();
    Ok(Affine2::from_mat2_translation(
        Mat2::from_cols(
            m.x_axis.truncate().truncate(),
            m.y_axis.truncate().truncate(),
        ),
        Vec2::new(m.w_axis.x, m.w_axis.y),
    ))
}

/// A bitmap file's texels as read once for all the textures that name it.
#[derive(Clone, Debug)]
pub(super) struct SharedImage {
    width: u32,
    height: u32,
    channels: u32,
    data: Arc<[f32]>,
}

/// `bitmap`: an image file, read once however many textures name it (with the same `raw` and
/// `format`).
pub(super) fn bitmap<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<Texture> {
    let mut props = Props::new(ld.file, node);
    let Some((filename, fprop)) = props.get::<&str>("filename")? else {
        return Err(node.err(
            ld.file,
            Kind::Missing,
            "a bitmap needs <string name=\"filename\" value=\"...\"/>",
        ));
    };
    let filter = match props.get::<&str>("filter_type")? {
        None => defaults::BITMAP_FILTER,
        Some(("bilinear", _)) => Filter::Bilinear,
        Some(("nearest", _)) => Filter::Nearest,
        Some((other, p)) => {
            return Err(p.err(
                ld.file,
                Kind::InvalidValue,
                format!(
                    "unknown filter_type \"{}\"; Mitsuba's are bilinear, nearest",
                    echo(other)
                ),
            ));
        }
    };
    let wrap = match props.get::<&str>("wrap_mode")? {
        None => defaults::BITMAP_WRAP,
        Some(("repeat", _)) => Wrap::Repeat,
        Some(("mirror", _)) => Wrap::Mirror,
        Some(("clamp", _)) => Wrap::Clamp,
        Some((other, p)) => {
            return Err(p.err(
                ld.file,
                Kind::InvalidValue,
                format!(
                    "unknown wrap_mode \"{}\"; Mitsuba's are repeat, mirror, clamp",
                    echo(other)
                ),
            ));
        }
    };
    let raw = props.get_or("raw", defaults::BITMAP_RAW)?;
    let storage = match props.get::<&str>("format")? {
        None => Storage::default(),
        Some(("auto", _)) => Storage::Auto,
        Some(("variant", _)) => Storage::Variant,
        Some(("float16" | "fp16", _)) => Storage::Float16,
        Some(("uint8", _)) => Storage::Uint8,
        Some((other, p)) => {
            return Err(p.err(
                ld.file,
                Kind::InvalidValue,
                format!(
                    "unknown format \"{}\"; Mitsuba's are auto, variant, float16 (or fp16), \
                     uint8",
                    echo(other)
                ),
            ));
        }
    };
    let to_uv = to_uv(&mut props)?;
    props.finish(&[
        "filename",
        "filter_type",
        "wrap_mode",
        "raw",
        "format",
        "to_uv",
    ])?;
    ld.no_children(node)?;
    let path = ld
        .resolver
        .find_file(Path::new(filename))
        .map_err(|e| match e {
            NoFile::Missing(_) => fprop.err(
                ld.file,
                Kind::Io,
                format!(
                    "bitmap file \"{}\" not found (searched {})",
                    echo(filename),
                    ld.resolver.describe()
                ),
            ),
            e => fprop.err(ld.file, Kind::Io, format!("the bitmap file {e}")),
        })?;
    let key = (path, raw, storage);
    let image = match ld.images.get(&key) {
        Some(image) => image.clone(),
        None => {
            ld.tally.files_read += 1;
            let image = read_image_stored(&key.0, raw, storage, &mut ld.texels).map_err(|msg| {
                fprop.err(
                    ld.file,
                    Kind::Io,
                    format!("{msg} (searched {})", ld.resolver.describe()),
                )
            })?;
            let image = SharedImage {
                width: image.width,
                height: image.height,
                channels: image.channels,
                data: image.data.into(),
            };
            ld.images.insert(key, image.clone());
            image
        }
    };
    debug_assert!(u64::from(image.width) * u64::from(image.height) <= ld.limits.texels);
    debug_assert!(image.width <= MAX_IMAGE_SIDE);
    Ok(Texture::Bitmap(Arc::new(Bitmap {
        width: image.width,
        height: image.height,
        channels: image.channels,
        data: image.data,
        filter,
        wrap,
        to_uv,
    })))
}

/// `checkerboard`: two constant colours in a checkerboard pattern.
pub(super) fn checkerboard<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<Texture> {
    let mut props = Props::new(ld.file, node);
    let colour = |props: &mut Props<'n>, name: &str, default: f32| -> Result<Vec3> {
        match props.get::<Rgb>(name)? {
            None => Ok(Vec3::splat(default)),
            Some((Rgb(v), p)) => constant_value(ld, p, name, v, true),
        }
    };
    let color0 = colour(&mut props, "color0", defaults::CHECKERBOARD_COLOR0)?;
    let color1 = colour(&mut props, "color1", defaults::CHECKERBOARD_COLOR1)?;
    let to_uv = to_uv(&mut props)?;
    props.finish(&["color0", "color1", "to_uv"])?;
    if let Some(c) = node.children.first() {
        return Err(c.err(
            ld.file,
            Kind::Unsupported,
            "refray's checkerboard takes constant colours (<rgb> or <float>), not nested textures",
        ));
    }
    Ok(Texture::Checkerboard(Box::new(Checkerboard {
        color0,
        color1,
        to_uv,
    })))
}

/// The attribute names of every `mesh_attribute` texture in the scene (its `name` string), at
/// any depth: what a mesh file's reader keeps of its attributes.
pub(super) fn mesh_attribute_names(root: &Node) -> HashSet<String> {
    let mut names = HashSet::new();
    let mut stack = vec![root];
    while let Some(node) = stack.pop() {
        if node.tag == "texture" && node.plugin == "mesh_attribute" {
            for p in &node.props {
                if let (true, Value::Str(v)) = (p.name == "name", &p.value) {
                    names.insert(v.clone());
                }
            }
        }
        stack.extend(node.children.iter().filter_map(|c| match c {
            Child::Object(n) => Some(n),
            Child::Ref(_) => None,
        }));
    }
    names
}

/// `mesh_attribute`: a named attribute of the mesh that is hit.
pub(super) fn mesh_attribute<'n>(ld: &mut Interp<'n>, node: &'n Node) -> Result<Texture> {
    let mut props = Props::new(ld.file, node);
    let Some((name, p)) = props.get::<&str>("name")? else {
        return Err(node.err(
            ld.file,
            Kind::Missing,
            "a mesh_attribute needs <string name=\"name\" value=\"vertex_...\"/> (or face_...)",
        ));
    };
    // Mitsuba's test: the name contains one of the prefixes (anywhere).
    if !(name.contains("vertex_") || name.contains("face_")) {
        return Err(p.err(
            ld.file,
            Kind::InvalidValue,
            format!(
                "invalid mesh attribute name \"{}\": it must start with vertex_ or face_ \
                 (e.g. vertex_color)",
                echo(name)
            ),
        ));
    }
    let name = name.to_owned();
    let scale = props.get_or::<f64>("scale", defaults::MESH_ATTRIBUTE_SCALE)?;
    props.finish(&["name", "scale"])?;
    ld.no_children(node)?;
    Ok(Texture::MeshAttribute(Box::new(MeshAttribute {
        name,
        scale: scale as f32,
    })))
}
