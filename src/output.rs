//! Files a render writes: the float32 linear-RGB EXR (the reference image), an sRGB PNG preview,
//! and a JSON sidecar with settings and statistics.
//!
//! Files are encoded in memory and written as one set through [`crate::atomic`], so a failed
//! or interrupted command leaves the previous set or the new one, never a mix. The sidecar
//! records the SHA-256 of the EXR and PNG it describes ([`Sidecar::exr_sha256`]), so a reader
//! can check that the three belong together, and every file the scene was read from with its
//! SHA-256 ([`Sidecar::inputs`]), the scene file's also apart ([`Sidecar::scene_sha256`]).
//!
//! Reading an EXR ([`read_exr_window`]) checks its header against the file before any pixel is
//! allocated: at most [`MAX_PIXELS`] pixels in the data and display windows, and no more raw
//! pixel bytes than the file could hold under its compression
//! ([`crate::limits::exr_max_expansion`]).

use std::path::{Path, PathBuf};

use anyhow::Context;
use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::atomic;
use crate::budget::WorkEstimate;
use crate::film::Window;
use crate::render::{Image, RenderStats};

/// The JSON sidecar of a render (`OUT.json`), read by the validation scripts and by
/// `refray references`. Its `schema_version` is `conventions.json`'s `render_sidecar`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Sidecar {
    pub schema_version: u32,
    /// The scene file as the command named it. `refray merge` compares tiles' scenes by
    /// [`Sidecar::scene_sha256`], not by this path ([`crate::assemble::BY_CONTENT`]).
    pub scene: String,
    /// SHA-256 (hex) of the scene file as it was read; absent for a scene that is no regular
    /// file (a pipe) and in sidecars written before refray recorded it. `refray merge` checks
    /// that its tiles agree on it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_sha256: Option<String>,
    pub output: String,
    /// SHA-256 (hex) of the EXR and of the PNG this sidecar was written with: a reader that
    /// finds other hashes has files of different renders (schema version 2).
    pub exr_sha256: String,
    pub png_sha256: String,
    pub refray_version: String,
    pub settings: SidecarSettings,
    /// Every file the scene was read from, the scene file first (the loader's list,
    /// [`crate::scene::xml::Loaded::inputs`]); empty in sidecars written before refray recorded
    /// them. `refray merge` compares tiles' inputs by their SHA-256 values, in this order, not
    /// by their paths.
    #[serde(default)]
    pub inputs: Vec<InputFile>,
    /// Primitives in the scene (triangles and spheres).
    pub primitives: usize,
    /// The world point the scene was rendered relative to ([`crate::scene::anchor`]); absent
    /// when it is the origin.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anchor: Option<[f64; 3]>,
    pub notes: Vec<String>,
    /// The scene's integrator replaced by `whitted` (`refray render --whitted`); absent when
    /// the scene's own `whitted` integrator was used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integrator_substitution: Option<crate::scene::xml::IntegratorSubstitution>,
    pub load_seconds: f64,
    pub build_seconds: f64,
    pub stats: RenderStats,
    /// The work estimated before the render started ([`crate::budget`]); absent in sidecars
    /// written before refray estimated it, and in a merged set's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub work_estimate: Option<WorkEstimate>,
    /// The decision-margin map written beside RGB (`render --margins`); absent without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margins: Option<MarginSummary>,
    /// The tiles a `refray merge` assembled this image from, in the order given; absent for a
    /// render's own sidecar.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub merged_from: Vec<String>,
}

/// What a render's margin map holds ([`crate::margins`]): the EXR's channels `margin` (per
/// pixel, the smallest margin of a sample with weight in it) and `low_margin_weight` (the share
/// of the pixel's filter weight from samples with margins below `threshold`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarginSummary {
    /// The unit: margins are relative perturbations of the scene, as fractions of this
    /// diagonal of its bounding box ([`crate::margins`]).
    pub unit: String,
    pub threshold: f64,
    /// Margins at or above this are written as it.
    pub cap: f64,
    /// The scene's bounding-box diagonal (world units) and its largest absolute world
    /// coordinate: a renderer whose errors grow with the coordinates (offsets proportional to
    /// `1 + |p|`) errs by about its relative precision times their ratio, in this unit.
    pub diagonal: f64,
    pub max_abs_coordinate: f64,
    /// Pixels with a sample below the threshold, of all the map's pixels.
    pub flagged_pixels: usize,
    pub pixels: usize,
}

impl MarginSummary {
    #[must_use]
    pub fn of(map: &crate::margins::MarginMap) -> Self {
        Self {
            unit: "relative perturbation of the scene's coordinates (fraction of its bounding-box diagonal) that flips a decision".into(),
            threshold: map.threshold,
            cap: crate::margins::CAP,
            diagonal: map.diagonal,
            max_abs_coordinate: map.max_abs_coordinate,
            flagged_pixels: map.flagged(),
            pixels: map.min.len(),
        }
    }
}

/// The EXR channel of the smallest margin per pixel.
pub const MARGIN_CHANNEL: &str = "margin";
/// The EXR channel of the share of filter weight below the threshold.
pub const LOW_MARGIN_CHANNEL: &str = "low_margin_weight";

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
    /// The film's reconstruction filter with its parameters (`gaussian filter (stddev 0.5)`);
    /// absent in sidecars written before refray recorded it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub filter: Option<String>,
    /// The intersector's and the method variants' own serialisations: those types belong to
    /// their modules, which change them independently of this file's schema.
    pub accel: serde_json::Value,
    pub threads: usize,
    /// The SIMD level of the packet traversal (the image is the same at every level).
    #[serde(default)]
    pub simd: Option<crate::simd::Level>,
    pub methods: serde_json::Value,
    /// `-D name=value` overrides, as given.
    pub defines: Vec<String>,
}

/// The most pixels refray reads or writes in one image (and in one display window): 2²⁸, a
/// 16384 × 16384 image, 3 GiB as linear RGB in memory.
pub const MAX_PIXELS: u64 = 1 << 28;

/// A file a render was made from: its name (as the loader found it) and its SHA-256 (hex).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputFile {
    pub path: String,
    /// Absent for a scene file that is no regular file (a pipe), which cannot be read twice.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sha256: Option<String>,
}

impl InputFile {
    /// The file at `path` with its SHA-256, read in pieces (a mesh may be gigabytes); a file
    /// that is no regular file is not opened again.
    ///
    /// # Errors
    /// If the file cannot be read.
    pub fn hash(path: &Path) -> anyhow::Result<InputFile> {
        let cannot = || format!("cannot read {}", path.display());
        let sha256 = if std::fs::metadata(path).with_context(cannot)?.is_file() {
            Some(file_sha256_hex(path)?)
        } else {
            None
        };
        Ok(InputFile {
            path: path.display().to_string(),
            sha256,
        })
    }
}

/// `digest` as lowercase hex.
fn hex(digest: &[u8]) -> String {
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of the file at `path`, as lowercase hex, read in pieces (nothing is held whole).
///
/// # Errors
/// If the file cannot be read.
pub fn file_sha256_hex(path: &Path) -> anyhow::Result<String> {
    use sha2::Digest;
    let cannot = || format!("cannot read {}", path.display());
    let mut file = std::fs::File::open(path).with_context(cannot)?;
    let mut hasher = sha2::Sha256::new();
    std::io::copy(&mut file, &mut hasher).with_context(cannot)?;
    Ok(hex(&hasher.finalize()))
}

/// SHA-256 of `bytes`, as lowercase hex.
#[must_use]
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    hex(&sha2::Sha256::digest(bytes))
}

/// Writes `image` as a float32 RGB OpenEXR file (atomically, see the module doc).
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
    let bytes = encode_exr_window(image, window, full)
        .with_context(|| format!("cannot encode {}", path.display()))?;
    atomic::write_file(path, &bytes)
}

/// The bytes of [`write_exr_window`]'s file.
///
/// # Errors
/// On encoding failure.
pub fn encode_exr_window(
    image: &Image,
    window: Window,
    full: (u32, u32),
) -> anyhow::Result<Vec<u8>> {
    encode_exr_window_with(image, window, full, None)
}

/// [`encode_exr_window`], with the margin map's two channels beside RGB when `map` is given
/// (the RGB channels are the same values either way).
///
/// # Errors
/// On encoding failure, or a map of another size than the image.
pub fn encode_exr_window_with(
    image: &Image,
    window: Window,
    full: (u32, u32),
    map: Option<&crate::margins::MarginMap>,
) -> anyhow::Result<Vec<u8>> {
    use exr::prelude::*;
    let w = image.width as usize;
    let size = (w, image.height as usize);
    let mut buffer = std::io::Cursor::new(Vec::new());
    let place = |layer: &mut LayerAttributes, attrs: &mut ImageAttributes| {
        layer.layer_position = Vec2(window.x as i32, window.y as i32);
        attrs.display_window = IntegerBounds::new((0, 0), (full.0 as usize, full.1 as usize));
    };
    // Blocks are compressed in parallel; in increasing order they are also written in a fixed
    // order, so the same image always gives the same bytes (and the sidecar's hash).
    match map {
        None => {
            let channels = SpecificChannels::rgb(|Vec2(x, y): Vec2<usize>| {
                let p = image.pixels[y * w + x];
                (p.x, p.y, p.z)
            });
            let mut exr_image = exr::image::Image::from_channels(size, channels);
            place(
                &mut exr_image.layer_data.attributes,
                &mut exr_image.attributes,
            );
            exr_image.layer_data.encoding.line_order = LineOrder::Increasing;
            exr_image.write().to_buffered(&mut buffer)?;
        }
        Some(map) => {
            anyhow::ensure!(
                map.width == image.width && map.height == image.height,
                "the margin map is {}×{}, the image {}×{}",
                map.width,
                map.height,
                image.width,
                image.height
            );
            let channels = SpecificChannels::build()
                .with_channel("R")
                .with_channel("G")
                .with_channel("B")
                .with_channel(MARGIN_CHANNEL)
                .with_channel(LOW_MARGIN_CHANNEL)
                .with_pixel_fn(|Vec2(x, y): Vec2<usize>| {
                    let k = y * w + x;
                    let p = image.pixels[k];
                    (p.x, p.y, p.z, map.min[k], map.low_weight[k])
                });
            let mut exr_image = exr::image::Image::from_channels(size, channels);
            place(
                &mut exr_image.layer_data.attributes,
                &mut exr_image.attributes,
            );
            exr_image.layer_data.encoding.line_order = LineOrder::Increasing;
            exr_image.write().to_buffered(&mut buffer)?;
        }
    }
    Ok(buffer.into_inner())
}

/// The values of channel `name` of an OpenEXR file's first layer, row-major (`None` if it has
/// no such channel).
///
/// # Errors
/// If the file cannot be read as an OpenEXR image.
pub fn read_exr_channel(path: &Path, name: &str) -> anyhow::Result<Option<Vec<f32>>> {
    use exr::prelude::*;
    check_exr_header(path)?;
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .with_context(|| format!("cannot read {} as an OpenEXR image", path.display()))?;
    let Some(ch) = img
        .layer_data
        .channel_data
        .list
        .iter()
        .find(|c| c.name == *name)
    else {
        return Ok(None);
    };
    Ok(Some(ch.sample_data.values_as_f32().collect()))
}

/// Reads the RGB channels of an OpenEXR file (any sample type) into an [`Image`].
///
/// # Errors
/// If the file cannot be read or has no RGB(A) layer.
pub fn read_exr(path: &Path) -> anyhow::Result<Image> {
    Ok(read_exr_window(path)?.0)
}

/// Checks an EXR's headers against its size before anything is decoded (the module doc).
fn check_exr_header(path: &Path) -> anyhow::Result<()> {
    let file_bytes = std::fs::metadata(path)
        .with_context(|| format!("cannot read {}", path.display()))?
        .len();
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .with_context(|| format!("cannot read {} as an OpenEXR image", path.display()))?;
    for header in &meta.headers {
        let (w, h) = (header.layer_size.x() as u64, header.layer_size.y() as u64);
        let display = header.shared_attributes.display_window.size;
        let (dw, dh) = (display.x() as u64, display.y() as u64);
        for (what, w, h) in [("data", w, h), ("display", dw, dh)] {
            if w.saturating_mul(h) > MAX_PIXELS {
                anyhow::bail!(
                    "{}: its {what} window is {w}×{h} pixels, more than refray reads \
                     ({MAX_PIXELS} pixels)",
                    path.display()
                );
            }
        }
        let raw = (w * h).saturating_mul(header.channels.bytes_per_pixel as u64);
        let room = file_bytes.saturating_mul(crate::limits::exr_max_expansion(header.compression));
        if raw > room {
            anyhow::bail!(
                "{}: the header claims {w}×{h} pixels of {} bytes ({raw} bytes under {:?} \
                 compression), more than its {file_bytes} bytes can hold: the file is truncated \
                 or corrupt",
                path.display(),
                header.channels.bytes_per_pixel,
                header.compression
            );
        }
    }
    Ok(())
}

/// Reads an OpenEXR file with its placement: the data window (relative to the display window's
/// origin) and the display window's size.
///
/// # Errors
/// If the file cannot be read, claims more pixels than [`MAX_PIXELS`] or than it can hold, has
/// no RGB(A) layer, or its data window lies outside the display window.
pub fn read_exr_window(path: &Path) -> anyhow::Result<(Image, Window, (u32, u32))> {
    check_exr_header(path)?;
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
        i64::from(pos.x()) - i64::from(display.position.x()),
        i64::from(pos.y()) - i64::from(display.position.y()),
    );
    let full = (display.size.width() as u32, display.size.height() as u32);
    if dx < 0
        || dy < 0
        || dx + i64::from(data.width) > i64::from(full.0)
        || dy + i64::from(data.height) > i64::from(full.1)
    {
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

/// The bytes of an 8-bit sRGB PNG preview: linear values clamped to [0, 1], no tone mapping.
///
/// # Errors
/// On encoding failure.
pub fn encode_png(image: &Image) -> anyhow::Result<Vec<u8>> {
    let to8 = |v: f32| (srgb_encode(v.clamp(0.0, 1.0)) * 255.0 + 0.5) as u8;
    let png = image::RgbImage::from_fn(image.width, image.height, |x, y| {
        let p = image.get(x, y);
        image::Rgb([to8(p.x), to8(p.y), to8(p.z)])
    });
    let mut buffer = std::io::Cursor::new(Vec::new());
    png.write_to(&mut buffer, image::ImageFormat::Png)?;
    Ok(buffer.into_inner())
}

/// Writes [`encode_png`]'s preview to `path` (atomically).
///
/// # Errors
/// On I/O or encoding failure.
pub fn write_png(path: &Path, image: &Image) -> anyhow::Result<()> {
    let bytes = encode_png(image).with_context(|| format!("cannot encode {}", path.display()))?;
    atomic::write_file(path, &bytes)
}

/// `value` as pretty-printed JSON with a final newline.
///
/// # Errors
/// If `value` cannot be serialised.
pub fn encode_json(value: &impl Serialize) -> anyhow::Result<Vec<u8>> {
    Ok((serde_json::to_string_pretty(value)? + "\n").into_bytes())
}

/// Writes `value` as pretty-printed JSON (atomically).
///
/// # Errors
/// On I/O failure.
pub fn write_json(path: &Path, value: &impl Serialize) -> anyhow::Result<()> {
    atomic::write_file(path, &encode_json(value)?)
}

/// The files of one render's output set, named from the EXR: `OUT.exr`, `OUT.png`, `OUT.json`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OutputNames {
    pub exr: PathBuf,
    pub png: PathBuf,
    pub json: PathBuf,
}

impl OutputNames {
    /// The set named by `exr`, which must end in `.exr` (what `render -o` and `merge -o` take).
    ///
    /// # Errors
    /// If `exr` does not name an `.exr` file.
    pub fn new(exr: &Path) -> anyhow::Result<OutputNames> {
        let named = exr.file_stem().is_some_and(|s| !s.is_empty() && s != ".");
        if !named || exr.extension().is_none_or(|e| e != "exr") {
            anyhow::bail!(
                "{}: the output must be an .exr file (the .png and .json go beside it)",
                exr.display()
            );
        }
        Ok(OutputNames {
            exr: exr.to_path_buf(),
            png: exr.with_extension("png"),
            json: exr.with_extension("json"),
        })
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The EXR's bytes depend on the image alone: its blocks are compressed in parallel, and
    /// written in increasing order whatever order they finish in.
    #[test]
    fn the_same_image_encodes_to_the_same_bytes() {
        let (width, height) = (640u32, 480u32);
        let pixels = (0..width * height)
            .map(|i| {
                let (x, y) = ((i % width) as f32, (i / width) as f32);
                Vec3::new((0.013 * x).sin(), (0.021 * y).cos(), (x * y).sqrt() * 1e-3)
            })
            .collect();
        let image = Image {
            width,
            height,
            pixels,
        };
        let window = Window {
            x: 0,
            y: 0,
            width,
            height,
        };
        let first = encode_exr_window(&image, window, (width, height)).unwrap();
        for _ in 0..8 {
            assert!(encode_exr_window(&image, window, (width, height)).unwrap() == first);
        }
    }
}
