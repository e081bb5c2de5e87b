//! Files a render writes: the float32 linear-RGB EXR (the reference image), an sRGB PNG preview,
//! and a JSON sidecar with settings and statistics.
//!
//! Every file is written to a hidden temporary beside its destination and renamed into place, so
//! a failed or interrupted render never leaves a half-written image under the requested name.

use std::path::{Path, PathBuf};

use anyhow::Context;
use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::render::{Image, RenderStats, Window};

/// The JSON sidecar of a render (`OUT.json`), read by the validation scripts and by
/// `refray references`. Its `schema_version` is `conventions.json`'s `render_sidecar`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Sidecar {
    pub schema_version: u32,
    pub scene: String,
    pub output: String,
    pub refray_version: String,
    pub settings: SidecarSettings,
    /// Primitives in the scene (triangles and spheres).
    pub primitives: usize,
    pub notes: Vec<String>,
    /// The scene's integrator replaced by `whitted` (`refray render --whitted`); absent when
    /// the scene's own `whitted` integrator was used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integrator_substitution: Option<crate::scene::xml::IntegratorSubstitution>,
    pub load_seconds: f64,
    pub build_seconds: f64,
    pub stats: RenderStats,
}

/// How a render was made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SidecarSettings {
    /// The full image size; a crop renders part of it.
    pub width: u32,
    pub height: u32,
    pub crop: Option<Window>,
    pub samples_per_axis: u32,
    pub spp: u32,
    pub max_depth: u32,
    /// The intersector's and the method variants' own serialisations: those types belong to
    /// their modules, which change them independently of this file's schema.
    pub accel: serde_json::Value,
    pub threads: usize,
    pub methods: serde_json::Value,
    /// `-D name=value` overrides, as given.
    pub defines: Vec<String>,
}

/// Writes a file through `write(tmp)` and renames `tmp` to `path` only if that succeeded.
///
/// # Errors
/// Whatever `write` or the rename reports; the temporary is removed on failure.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&Path) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let name = path
        .file_name()
        .with_context(|| format!("{}: not a file name", path.display()))?;
    let tmp: PathBuf = path.with_file_name(format!(".{}.partial", name.to_string_lossy()));
    let result = write(&tmp).and_then(|()| {
        std::fs::rename(&tmp, path)
            .with_context(|| format!("cannot move the output into {}", path.display()))
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `image` as a float32 RGB OpenEXR file.
///
/// # Errors
/// On I/O or encoding failure.
pub fn write_exr(path: &Path, image: &Image) -> anyhow::Result<()> {
    let whole = Window {
        x: 0,
        y: 0,
        width: image.width,
        height: image.height,
    };
    write_exr_window(path, image, whole, (image.width, image.height))
}

/// Writes `image` as the part `window` of a `full` = (width, height) image: the EXR's data
/// window is `window` and its display window the full image, as pbrt writes crops.
///
/// # Errors
/// On I/O or encoding failure.
pub fn write_exr_window(
    path: &Path,
    image: &Image,
    window: Window,
    full: (u32, u32),
) -> anyhow::Result<()> {
    use exr::prelude::*;
    let w = image.width as usize;
    let channels = SpecificChannels::rgb(|Vec2(x, y): Vec2<usize>| {
        let p = image.pixels[y * w + x];
        (p.x, p.y, p.z)
    });
    let mut exr_image = exr::image::Image::from_channels((w, image.height as usize), channels);
    exr_image.layer_data.attributes.layer_position = Vec2(window.x as i32, window.y as i32);
    exr_image.attributes.display_window =
        IntegerBounds::new((0, 0), (full.0 as usize, full.1 as usize));
    write_atomically(path, |tmp| {
        exr_image
            .write()
            .to_file(tmp)
            .with_context(|| format!("cannot write {}", path.display()))
    })
}

/// Reads the RGB channels of an OpenEXR file (any sample type) into an [`Image`].
///
/// # Errors
/// If the file cannot be read or has no RGB(A) layer.
pub fn read_exr(path: &Path) -> anyhow::Result<Image> {
    Ok(read_exr_window(path)?.0)
}

/// Reads an OpenEXR file with its placement: the data window (relative to the display window's
/// origin) and the display window's size.
///
/// # Errors
/// If the file cannot be read, has no RGB(A) layer, or its data window lies outside the display
/// window.
pub fn read_exr_window(path: &Path) -> anyhow::Result<(Image, Window, (u32, u32))> {
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |resolution, _| Image {
            width: resolution.width() as u32,
            height: resolution.height() as u32,
            pixels: vec![Vec3::ZERO; resolution.width() * resolution.height()],
        },
        |img: &mut Image, pos: exr::math::Vec2<usize>, (r, g, b, _a): (f32, f32, f32, f32)| {
            let w = img.width as usize;
            img.pixels[pos.y() * w + pos.x()] = Vec3::new(r, g, b);
        },
    )
    .with_context(|| format!("cannot read {} as an RGB OpenEXR image", path.display()))?;
    let display = img.attributes.display_window;
    let pos = img.layer_data.attributes.layer_position;
    let data = img.layer_data.channel_data.pixels;
    let (dx, dy) = (
        pos.x() - display.position.x(),
        pos.y() - display.position.y(),
    );
    let full = (display.size.width() as u32, display.size.height() as u32);
    if dx < 0 || dy < 0 || dx as u32 + data.width > full.0 || dy as u32 + data.height > full.1 {
        anyhow::bail!(
            "{}: data window {}×{} at ({dx}, {dy}) lies outside the {}×{} display window",
            path.display(),
            data.width,
            data.height,
            full.0,
            full.1
        );
    }
    let window = Window {
        x: dx as u32,
        y: dy as u32,
        width: data.width,
        height: data.height,
    };
    Ok((data, window, full))
}

/// The sRGB transfer function of a linear value in [0, 1].
#[must_use]
pub fn srgb_encode(v: f32) -> f32 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// Writes an 8-bit sRGB PNG preview: linear values clamped to [0, 1], no tone mapping.
///
/// # Errors
/// On I/O or encoding failure.
pub fn write_png(path: &Path, image: &Image) -> anyhow::Result<()> {
    let to8 = |v: f32| (srgb_encode(v.clamp(0.0, 1.0)) * 255.0 + 0.5) as u8;
    let png = image::RgbImage::from_fn(image.width, image.height, |x, y| {
        let p = image.get(x, y);
        image::Rgb([to8(p.x), to8(p.y), to8(p.z)])
    });
    write_atomically(path, |tmp| {
        png.save_with_format(tmp, image::ImageFormat::Png)
            .with_context(|| format!("cannot write {}", path.display()))
    })
}

/// Writes `value` as pretty-printed JSON.
///
/// # Errors
/// On I/O failure.
pub fn write_json(path: &Path, value: &impl Serialize) -> anyhow::Result<()> {
    write_atomically(path, |tmp| {
        let text = serde_json::to_string_pretty(value)? + "\n";
        std::fs::write(tmp, text).with_context(|| format!("cannot write {}", path.display()))
    })
}

/// Reads a JSON file that carries a `schema_version`, refusing any version but `expected` and
/// any content that does not fit `T`; every error names the file.
///
/// # Errors
/// If the file cannot be read, is not JSON, has another `schema_version` or does not fit `T`.
pub fn read_versioned_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    expected: u32,
) -> anyhow::Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not valid JSON", path.display()))?;
    match value
        .get("schema_version")
        .and_then(serde_json::Value::as_u64)
    {
        Some(v) if v == u64::from(expected) => {}
        Some(v) => anyhow::bail!(
            "{}: schema_version {v}, but this refray reads version {expected}",
            path.display()
        ),
        None => anyhow::bail!(
            "{}: no schema_version (this refray reads version {expected})",
            path.display()
        ),
    }
    serde_json::from_value(value).with_context(|| {
        format!(
            "{}: does not match schema version {expected}",
            path.display()
        )
    })
}
