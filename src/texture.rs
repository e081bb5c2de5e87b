//! Textures: what a BSDF parameter is worth at a surface point's uv, as Mitsuba 3.9.1's RGB
//! variants evaluate its `<texture>` plugins.
//!
//! The closed set is [`Texture`]: a constant (an `<rgb>` or `<float>` property), `bitmap`
//! ([`Bitmap`]), `checkerboard` ([`Checkerboard`]) and `mesh_attribute` ([`MeshAttribute`]).
//! A texture is evaluated at a [`TexPoint`]: the uv, and on a mesh the triangle and
//! barycentrics `mesh_attribute` reads. Conventions followed, each checked against Mitsuba
//! itself (its `textures/bitmap.cpp`, `textures/checkerboard.cpp`,
//! `textures/mesh_attribute.cpp`, `render/mesh.cpp` and Dr.Jit's `texture.h`):
//! - **uv** is Mitsuba's surface parameterization ([`crate::scene::SurfaceUv`]), mapped by the
//!   texture's `to_uv` (an affine map of the plane, `uv' = M·(u, v, 1)`).
//! - **bitmap**: **v = 0 is the first (top) row of the file**; there is no flip. 8-bit data is
//!   decoded from sRGB **per texel before** the bilinear blend (unless `raw`), 16-bit data is
//!   decoded at load and rounded to half precision as Mitsuba stores it, float data (EXR, HDR)
//!   is linear (a bitmap's `format` changes these roundings: [`Storage`]). Alpha is dropped without premultiplying; one-channel images (grey PNGs, and
//!   OpenEXR files of a `Y` channel, with or without `A`, which Mitsuba reads as its `Y`
//!   format) are broadcast. Values are not clamped; a NaN or infinite texel is refused when
//!   the file is read ([`check_texels`], shared with environment maps).
//! - **Bilinear** lookup: `p = uv·res − ½`, texel `i = ⌊p⌋` and its neighbour blended with
//!   weights `p − i`, so texel centres sit at `(i + ½)/res`; **nearest**: `i = ⌊uv·res⌋`. The
//!   wrap mode is applied to each integer texel index.
//! - **Scalar use** ([`Texture::eval_1`], e.g. a `blendbsdf` weight) is Mitsuba's `eval_1`: the
//!   mean of a constant's channels, the luminance of an RGB bitmap, and — Mitsuba's quirk,
//!   reproduced — a checkerboard *inverted* against its colour evaluation.
//! - **mesh_attribute**: a `vertex_` attribute is interpolated with the hit's barycentrics
//!   (`b0·v0 + b1·v1 + b2·v2`), a `face_` attribute is the triangle's value; either is
//!   multiplied by `scale`. A 1-component attribute is broadcast to the three channels, a
//!   3-component one is used as linear RGB as stored (Mitsuba's RGB variants convert nothing).
//!   `eval_1` needs a 1-component attribute. The loader refuses every case Mitsuba's LLVM
//!   variant silently evaluates to 0 (a missing name, 4 components, a 3-component `eval_1`),
//!   so evaluation can rely on the attribute being there.

use std::path::Path;
use std::sync::Arc;

use glam::{Affine2, Vec2, Vec3};

use crate::limits::{self, LoadLimits};
use crate::scene::error::echo_path;

/// Rec. 709 luminance weights of linear RGB, Mitsuba's `luminance()`.
const LUMINANCE: Vec3 = Vec3::new(0.212_671, 0.715_160, 0.072_169);

/// The image formats [`read_image`] reads (8- and 16-bit ones decoded from sRGB).
const READABLE: &str = "PNG, JPEG, BMP, TGA, PPM/PGM, Radiance HDR and OpenEXR bitmaps";

pub use crate::limits::MAX_IMAGE_SIDE;

/// A BSDF parameter that may vary over the surface.
#[derive(Clone, Debug, PartialEq)]
pub enum Texture {
    /// The same linear RGB value everywhere.
    Constant(Vec3),
    /// An image (`bitmap`).
    Bitmap(Arc<Bitmap>),
    /// Two colours in a checkerboard pattern (`checkerboard`).
    Checkerboard(Box<Checkerboard>),
    /// A named attribute of the mesh that was hit (`mesh_attribute`).
    MeshAttribute(Box<MeshAttribute>),
}

/// Where a texture is evaluated: the surface's uv and, on a mesh, the hit triangle; and, for a
/// BSDF that perturbs the shading frame (`normalmap`), the frame's tangents.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TexPoint<'a> {
    pub uv: Vec2,
    /// The triangle that was hit, when the surface is a mesh (`mesh_attribute` reads it).
    pub mesh: Option<MeshPoint<'a>>,
    /// The unit tangents `(s, t)` of Mitsuba's shading frame at the hit (`s` along the
    /// surface's `dp/du`, `t = n × s`; `crate::scene::Scene::tex_point`), made only when the
    /// BSDF reads them ([`crate::bsdf::Bsdf::uses_frame`]).
    pub tangents: Option<[Vec3; 2]>,
    /// The surface's derivatives and normals at the hit, for a `bumpmap`
    /// ([`crate::bsdf::bump_map_normal`]); made with the tangents.
    pub derivs: Option<SurfaceDerivs>,
}

/// What a `bumpmap` reads of the surface at a hit (Mitsuba's `si.dp_du`, `si.dp_dv`,
/// `si.sh_frame.n`, `si.n`): the derivatives of the point along u and v (world space, not
/// normalised) and the unit shading and geometric normals, both after `flip_normals`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SurfaceDerivs {
    pub dp_du: Vec3,
    pub dp_dv: Vec3,
    pub n: Vec3,
    pub n_geo: Vec3,
}

/// A named per-vertex or per-face attribute of a mesh, laid out per triangle of its shape.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeAttribute {
    /// Mitsuba's name, with its `vertex_` or `face_` prefix.
    pub name: String,
    /// Components per value: 1, 3 or 4.
    pub dim: usize,
    /// `vertex_`: `3 · dim` values per triangle (its corners in order); `face_`: `dim` values
    /// per triangle.
    pub values: Vec<f32>,
}

/// A point of a mesh triangle, for `mesh_attribute`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshPoint<'a> {
    /// The attributes of the hit shape ([`crate::scene::Shape::attributes`]).
    pub attributes: &'a [ShapeAttribute],
    /// The triangle's index within its shape.
    pub triangle: usize,
    /// The hit's barycentrics of corners 1 and 2 (corner 0 has `1 − b1 − b2`).
    pub b1: f32,
    pub b2: f32,
}

impl From<Vec2> for TexPoint<'_> {
    fn from(uv: Vec2) -> Self {
        TexPoint {
            uv,
            mesh: None,
            tangents: None,
            derivs: None,
        }
    }
}

/// Mitsuba's `mesh_attribute`: the attribute `name` (with its `vertex_` or `face_` prefix) of
/// the hit mesh, times `scale`.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshAttribute {
    pub name: String,
    pub scale: f32,
}

impl MeshAttribute {
    /// The attribute's components at `at` (1 or 3 of them, unscaled), or `None` off a mesh
    /// or on a shape without the attribute (the loader refuses both).
    fn value(&self, at: TexPoint<'_>) -> Option<([f32; 3], usize)> {
        let m = at.mesh?;
        let a = m.attributes.iter().find(|a| a.name == self.name)?;
        let dim = a.dim.min(3);
        let mut out = [0.0; 3];
        if a.name.starts_with("face_") {
            let v = a.values.get(m.triangle * a.dim..)?;
            out[..dim].copy_from_slice(&v[..dim]);
        } else {
            let v = a
                .values
                .get(m.triangle * 3 * a.dim..(m.triangle + 1) * 3 * a.dim)?;
            let b0 = 1.0 - m.b1 - m.b2;
            for (c, o) in out.iter_mut().enumerate().take(dim) {
                *o = b0 * v[c] + m.b1 * v[a.dim + c] + m.b2 * v[2 * a.dim + c];
            }
        }
        Some((out, a.dim))
    }

    fn eval(&self, at: TexPoint<'_>) -> Vec3 {
        match self.value(at) {
            Some(([v, _, _], 1)) => Vec3::splat(v * self.scale),
            Some((v, 3)) => Vec3::from_array(v) * self.scale,
            _ => Vec3::ZERO,
        }
    }

    fn eval_1(&self, at: TexPoint<'_>) -> f32 {
        match self.value(at) {
            Some(([v, _, _], 1)) => v * self.scale,
            _ => 0.0,
        }
    }
}

impl From<Vec3> for Texture {
    fn from(v: Vec3) -> Self {
        Texture::Constant(v)
    }
}

impl Texture {
    /// The linear RGB value at `at` (a [`TexPoint`], or just a uv).
    #[inline]
    #[must_use]
    pub fn eval<'a>(&self, at: impl Into<TexPoint<'a>>) -> Vec3 {
        let at = at.into();
        let uv = at.uv;
        match self {
            Texture::Constant(c) => *c,
            Texture::Bitmap(b) => b.eval(uv),
            Texture::MeshAttribute(m) => m.eval(at),
            Texture::Checkerboard(c) => {
                if c.is_color0(uv) {
                    c.color0
                } else {
                    c.color1
                }
            }
        }
    }

    /// The scalar value at `at`, as Mitsuba's `eval_1` (see the module doc).
    #[must_use]
    pub fn eval_1<'a>(&self, at: impl Into<TexPoint<'a>>) -> f32 {
        let at = at.into();
        let uv = at.uv;
        let mean = |c: Vec3| (c.x + c.y + c.z) / 3.0;
        match self {
            Texture::Constant(c) => mean(*c),
            Texture::MeshAttribute(m) => m.eval_1(at),
            Texture::Bitmap(b) => b.scalar(b.eval(uv)),
            // Mitsuba's checkerboard `eval_1` selects color0 where `eval` selects color1.
            Texture::Checkerboard(c) => mean(if c.is_color0(uv) { c.color1 } else { c.color0 }),
        }
    }

    /// The derivative of [`Texture::eval_1`] along u and v at `at`, as Mitsuba's
    /// `eval_1_grad`: a bitmap's ([`Bitmap::eval_1_grad`]); zero for a constant. Mitsuba has
    /// no gradient for its other textures (the loader refuses them where one is needed), so
    /// they give zero too.
    #[must_use]
    pub fn eval_1_grad<'a>(&self, at: impl Into<TexPoint<'a>>) -> Vec2 {
        match self {
            Texture::Bitmap(b) => b.eval_1_grad(at.into().uv),
            Texture::Constant(_) | Texture::Checkerboard(_) | Texture::MeshAttribute(_) => {
                Vec2::ZERO
            }
        }
    }

    /// Whether the value depends on the surface point (so hits must carry their uv).
    #[must_use]
    pub fn varies(&self) -> bool {
        !matches!(self, Texture::Constant(_))
    }

    /// How far `uv` lies from the nearest place where the value jumps, in uv units (a lower
    /// bound: the distance after `to_uv` over its linear part's Frobenius norm), for the
    /// decision margins (`crate::margins`): a `nearest`-filtered bitmap's texel edges, a
    /// checkerboard's squares. `None` for a value without jumps (constant, bilinear,
    /// a mesh attribute interpolated or per face: the face is the hit's own decision).
    #[must_use]
    pub fn edge_distance(&self, uv: Vec2) -> Option<f64> {
        let (to_uv, p) = match self {
            Texture::Bitmap(b) if b.filter == Filter::Nearest => {
                let res = glam::DVec2::new(f64::from(b.width), f64::from(b.height));
                (b.to_uv, b.to_uv.transform_point2(uv).as_dvec2() * res)
            }
            Texture::Checkerboard(c) => (c.to_uv, c.to_uv.transform_point2(uv).as_dvec2() * 2.0),
            Texture::Constant(_) | Texture::Bitmap(_) | Texture::MeshAttribute(_) => return None,
        };
        // In cells of one texel (or half a square): the distance to the nearest cell edge.
        let edge = |x: f64| (x - x.round()).abs();
        let scale = match self {
            Texture::Bitmap(b) => glam::DVec2::new(f64::from(b.width), f64::from(b.height)),
            _ => glam::DVec2::splat(2.0),
        };
        let in_uv = (edge(p.x) / scale.x).min(edge(p.y) / scale.y);
        let m = to_uv.matrix2;
        let norm = f64::from(m.x_axis.length_squared() + m.y_axis.length_squared()).sqrt();
        (norm > 0.0).then(|| in_uv / norm)
    }

    /// The `mesh_attribute` texture, if the texture is one.
    #[must_use]
    pub fn mesh_attribute(&self) -> Option<&MeshAttribute> {
        match self {
            Texture::MeshAttribute(m) => Some(m),
            _ => None,
        }
    }

    /// The constant value, if the texture is one.
    #[must_use]
    pub fn constant(&self) -> Option<Vec3> {
        match self {
            Texture::Constant(c) => Some(*c),
            _ => None,
        }
    }
}

/// Mitsuba's `checkerboard`: `color0` where the fractional parts of u′ and v′ are on the same
/// side of ½ (a value of exactly ½ counting as the lower half), `color1` elsewhere.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkerboard {
    pub color0: Vec3,
    pub color1: Vec3,
    pub to_uv: Affine2,
}

impl Checkerboard {
    fn is_color0(&self, uv: Vec2) -> bool {
        let p = self.to_uv.transform_point2(uv);
        let upper = |x: f32| x - x.floor() > 0.5;
        upper(p.x) == upper(p.y)
    }
}

/// How texels are blended (`filter_type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Filter {
    Bilinear,
    Nearest,
}

/// What a texel index outside the image maps to (`wrap_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    /// Tiles the image.
    Repeat,
    /// Tiles the image, every other copy mirrored.
    Mirror,
    /// The nearest edge texel.
    Clamp,
}

impl Wrap {
    /// The texel index in `0..res` that index `i` reads.
    #[inline]
    fn apply(self, i: i64, res: u32) -> usize {
        let res = i64::from(res);
        let j = match self {
            Wrap::Repeat => i.rem_euclid(res),
            Wrap::Mirror => {
                let p = i.rem_euclid(2 * res);
                if p >= res { 2 * res - 1 - p } else { p }
            }
            Wrap::Clamp => i.clamp(0, res - 1),
        };
        j as usize
    }
}

/// An image texture: linear texel values, row 0 the file's first row.
#[derive(Clone, Debug, PartialEq)]
pub struct Bitmap {
    pub width: u32,
    pub height: u32,
    /// 1 (broadcast) or 3.
    pub channels: u32,
    /// Row-major linear values, `channels` per texel, shared by the bitmaps of one file.
    pub data: Arc<[f32]>,
    pub filter: Filter,
    pub wrap: Wrap,
    pub to_uv: Affine2,
}

/// What a bitmap file holds, once read: its texels and where they came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub channels: u32,
    pub data: Vec<f32>,
}

impl Bitmap {
    #[inline]
    fn texel(&self, x: usize, y: usize) -> Vec3 {
        let i = (y * self.width as usize + x) * self.channels as usize;
        if self.channels == 1 {
            Vec3::splat(self.data[i])
        } else {
            Vec3::new(self.data[i], self.data[i + 1], self.data[i + 2])
        }
    }

    /// The value at `uv` (before `to_uv`).
    #[must_use]
    pub fn eval(&self, uv: Vec2) -> Vec3 {
        let uv = self.to_uv.transform_point2(uv);
        match self.filter {
            Filter::Nearest => {
                let (wx, wy) = (self.wrap, self.wrap);
                let res = Vec2::new(self.width as f32, self.height as f32);
                let p = (uv * res).floor();
                self.texel(
                    wx.apply(p.x as i64, self.width),
                    wy.apply(p.y as i64, self.height),
                )
            }
            Filter::Bilinear => {
                let (w0, w1, [[f00, f10], [f01, f11]]) = self.bilinear_taps(uv);
                let row = |a: Vec3, b: Vec3| a * w0.x + b * w1.x;
                row(f00, f10) * w0.y + row(f01, f11) * w1.y
            }
        }
    }

    /// The bilinear blend's weights `(w0, w1)` and its four texels `[[f00, f10], [f01, f11]]`
    /// (`f10` one texel along x) at `uv` (after `to_uv`): texel centres at `(i + ½)/res`, the
    /// wrap mode applied to each integer index.
    #[inline]
    fn bilinear_taps(&self, uv: Vec2) -> (Vec2, Vec2, [[Vec3; 2]; 2]) {
        let res = Vec2::new(self.width as f32, self.height as f32);
        let p = uv * res - 0.5;
        let i = p.floor();
        let w1 = p - i;
        let w0 = Vec2::ONE - w1;
        let (x0, y0) = (i.x as i64, i.y as i64);
        let x = [
            self.wrap.apply(x0, self.width),
            self.wrap.apply(x0 + 1, self.width),
        ];
        let y = [
            self.wrap.apply(y0, self.height),
            self.wrap.apply(y0 + 1, self.height),
        ];
        let t = |xi: usize, yi: usize| self.texel(x[xi], y[yi]);
        (w0, w1, [[t(0, 0), t(1, 0)], [t(0, 1), t(1, 1)]])
    }

    /// The scalar value of a texel: its one channel, or the luminance of its RGB.
    #[inline]
    fn scalar(&self, c: Vec3) -> f32 {
        if self.channels == 1 {
            c.x
        } else {
            c.dot(LUMINANCE)
        }
    }

    /// Mitsuba's `eval_1_grad` (`bitmap.cpp`): the derivative of the scalar value along u and
    /// v at `uv` (before `to_uv`). Zero with `nearest` filtering; bilinear, the derivative of
    /// the blend of the four texels' scalar values along each texel axis,
    /// `(w0.y(f10 − f00) + w1.y(f11 − f01), w0.x(f01 − f00) + w1.x(f11 − f10))`, taken to uv
    /// through the transpose of `to_uv`'s linear part and then multiplied by the resolution.
    #[must_use]
    pub fn eval_1_grad(&self, uv: Vec2) -> Vec2 {
        if self.filter == Filter::Nearest {
            return Vec2::ZERO;
        }
        let (w0, w1, [[f00, f10], [f01, f11]]) =
            self.bilinear_taps(self.to_uv.transform_point2(uv));
        let [f00, f10, f01, f11] = [f00, f10, f01, f11].map(|c| self.scalar(c));
        let d = Vec2::new(
            w0.y * (f10 - f00) + w1.y * (f11 - f01),
            w0.x * (f01 - f00) + w1.x * (f11 - f10),
        );
        let m = self.to_uv.matrix2;
        Vec2::new(m.x_axis.dot(d), m.y_axis.dot(d))
            * Vec2::new(self.width as f32, self.height as f32)
    }
}

/// The exact sRGB transfer curve, encoded value in [0, 1] to linear.
#[must_use]
pub fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The texels a scene's images may still take: [`LoadLimits::texels`] per image file and
/// [`LoadLimits::scene_texels`] for all of them together. Every texture and environment map is
/// claimed here from its header ([`open_image`]), before it is decoded.
#[derive(Clone, Debug)]
pub struct TexelBudget {
    per_image: u64,
    scene: u64,
    used: u64,
}

impl TexelBudget {
    #[must_use]
    pub fn new(limits: &LoadLimits) -> Self {
        Self {
            per_image: limits.texels,
            scene: limits.scene_texels,
            used: 0,
        }
    }

    /// Texels claimed so far.
    #[must_use]
    pub fn used(&self) -> u64 {
        self.used
    }

    /// Claims `texels` for the image at `path`, `w`×`h` texels (for a multipart EXR, its largest
    /// part's size and the texels of all its parts), or says which limit it passes.
    fn claim(&mut self, path: &Path, (w, h): (u64, u64), texels: u64) -> Result<(), String> {
        let path = echo_path(path);
        if texels == 0 {
            return Err(format!("{path} has no texels ({w}×{h})"));
        }
        let size = if texels == w * h {
            format!("{w}×{h} texels")
        } else {
            format!("{texels} texels in all its parts (the largest {w}×{h})")
        };
        if w > u64::from(MAX_IMAGE_SIDE) || h > u64::from(MAX_IMAGE_SIDE) || texels > self.per_image
        {
            return Err(format!(
                "{path} is {size}; refray reads images of at most {MAX_IMAGE_SIDE} texels a side \
                 and {} texels in all (--max-texels raises that)",
                self.per_image
            ));
        }
        if self.used.saturating_add(texels) > self.scene {
            return Err(format!(
                "{path} is {size}, which would bring the scene's images to {} texels, more than \
                 the limit of {} for all of them (--max-scene-texels raises it)",
                self.used + texels,
                self.scene
            ));
        }
        self.used += texels;
        Ok(())
    }
}

/// How an image file is encoded, found from its content.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageKind {
    Exr,
    /// One of the formats the `image` crate decodes.
    Raster(image::ImageFormat),
}

/// An image file read whole and checked from its header, not yet decoded ([`open_image`]).
#[derive(Clone, Debug)]
pub struct ImageFile {
    pub kind: ImageKind,
    /// The size the header gives (of a multipart EXR, its largest part's).
    pub width: u32,
    pub height: u32,
    /// An EXR whose first part holds luminance only ([`is_luminance`]), decoded as grey.
    luminance: bool,
    bytes: Vec<u8>,
}

/// Reads the image file at `path` and claims its texels from `budget`, refusing before
/// anything is decoded: a file longer than [`limits::max_image_file_bytes`] (a device such as
/// `/dev/zero` after that much), a format refray does not read, a side past
/// [`MAX_IMAGE_SIDE`], more texels than one image or the scene's images may hold, and an EXR
/// any part of whose header claims more pixel data than the file can hold. The one check of
/// both bitmaps and environment maps.
///
/// # Errors
/// A message naming the file and what is wrong (not found, unknown format, too large, …).
pub fn open_image(path: &Path, budget: &mut TexelBudget) -> Result<ImageFile, String> {
    let bytes = limits::read_bounded(path, limits::max_image_file_bytes(budget.per_image))
        .map_err(|e| format!("cannot read {}: {e}", echo_path(path)))?;
    if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        let (w, h, texels, luminance) = exr_size(path, &bytes)?;
        budget.claim(path, (w, h), texels)?;
        return Ok(ImageFile {
            kind: ImageKind::Exr,
            width: w as u32,
            height: h as u32,
            luminance,
            bytes,
        });
    }
    let tga = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("tga"));
    let format = match image::guess_format(&bytes) {
        Ok(f) => f,
        Err(_) if tga => image::ImageFormat::Tga,
        Err(_) => {
            return Err(format!(
                "{}: unknown image format; refray reads {READABLE}",
                echo_path(path)
            ));
        }
    };
    if !matches!(
        format,
        image::ImageFormat::Png
            | image::ImageFormat::Jpeg
            | image::ImageFormat::Hdr
            | image::ImageFormat::Bmp
            | image::ImageFormat::Tga
            | image::ImageFormat::Pnm
    ) {
        return Err(format!(
            "{}: {format:?} images are not supported; refray reads {READABLE}",
            echo_path(path)
        ));
    }
    let (w, h) = if format == image::ImageFormat::Jpeg {
        let header = crate::jpeg::header(&bytes)
            .map_err(|e| format!("{}: cannot read the JPEG file: {e}", echo_path(path)))?;
        (header.width, header.height)
    } else {
        image::ImageReader::with_format(std::io::Cursor::new(&bytes), format)
            .into_dimensions()
            .map_err(|e| format!("{}: cannot read the image header: {e}", echo_path(path)))?
    };
    let (w64, h64) = (u64::from(w), u64::from(h));
    budget.claim(path, (w64, h64), w64 * h64)?;
    Ok(ImageFile {
        kind: ImageKind::Raster(format),
        width: w,
        height: h,
        luminance: false,
        bytes,
    })
}

/// The size of an OpenEXR file's largest part (by texels), its texels in all parts and whether
/// its first part holds luminance only ([`is_luminance`]), every part's header checked first:
/// no side past [`MAX_IMAGE_SIDE`], and no more raw pixel bytes than the file can hold under
/// the part's compression.
fn exr_size(path: &Path, bytes: &[u8]) -> Result<(u64, u64, u64, bool), String> {
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false)
        .map_err(|e| format!("{}: cannot read the OpenEXR header: {e}", echo_path(path)))?;
    if meta.headers.is_empty() {
        return Err(format!(
            "{}: the OpenEXR file has no layer",
            echo_path(path)
        ));
    }
    let mut largest = (0u64, 0u64);
    let mut texels = 0u64;
    for (i, header) in meta.headers.iter().enumerate() {
        let (w, h) = (header.layer_size.x() as u64, header.layer_size.y() as u64);
        let part = w.saturating_mul(h);
        let which = if meta.headers.len() == 1 {
            String::new()
        } else {
            format!(": part {i} of {}", meta.headers.len())
        };
        if w > u64::from(MAX_IMAGE_SIDE) || h > u64::from(MAX_IMAGE_SIDE) {
            return Err(format!(
                "{}{which} is {w}×{h} texels; refray reads images of at most {MAX_IMAGE_SIDE} \
                 texels a side",
                echo_path(path)
            ));
        }
        let raw = part.saturating_mul(header.channels.bytes_per_pixel as u64);
        let room =
            (bytes.len() as u64).saturating_mul(limits::exr_max_expansion(header.compression));
        if raw > room {
            return Err(format!(
                "{}{which}: the header claims {w}×{h} texels of {} bytes ({raw} bytes under \
                 {:?} compression), more than the file's {} bytes can hold: it is truncated or \
                 corrupt",
                echo_path(path),
                header.channels.bytes_per_pixel,
                header.compression,
                bytes.len()
            ));
        }
        if part > largest.0 * largest.1 {
            largest = (w, h);
        }
        texels += part;
    }
    Ok((largest.0, largest.1, texels, is_luminance(&meta.headers[0])))
}

impl ImageFile {
    /// The decoded texels, linear: 8- and 16-bit data decoded from sRGB unless `raw` (16-bit
    /// rounded to half precision afterwards), float data as stored; an EXR's first RGB(A)
    /// layer, or, if its first part holds a `Y` channel (with or without `A`), that channel as
    /// one grey channel. A NaN or infinite texel is refused ([`check_texels`]).
    ///
    /// # Errors
    /// If the data cannot be decoded or holds a value that is not finite.
    pub fn decode(self, path: &Path, raw: bool) -> Result<Image, String> {
        self.decode_stored(path, raw, Storage::Auto)
    }

    /// [`ImageFile::decode`] with the texels kept at the precision `storage` asks for, as a
    /// `bitmap`'s `format` stores them ([`Storage`]).
    ///
    /// # Errors
    /// As [`ImageFile::decode`], and for a `uint8` storage of an image that is not 8-bit.
    pub fn decode_stored(self, path: &Path, raw: bool, storage: Storage) -> Result<Image, String> {
        let exr = matches!(self.kind, ImageKind::Exr);
        let mut img = match self.kind {
            ImageKind::Exr if self.luminance => read_exr_luminance(path, &self.bytes)?,
            ImageKind::Exr => read_exr(path, &self.bytes)?,
            ImageKind::Raster(_) => {
                let decoded = self.decode_raster(path)?;
                let eight_bit = matches!(
                    decoded.color(),
                    image::ColorType::L8
                        | image::ColorType::La8
                        | image::ColorType::Rgb8
                        | image::ColorType::Rgba8
                );
                if storage == Storage::Uint8 && !eight_bit {
                    return Err(uint8_refused(path));
                }
                linearise(decoded, raw, storage)
            }
        };
        match storage {
            Storage::Uint8 if exr => {
                return Err(uint8_refused(path));
            }
            Storage::Float16 => {
                for v in &mut img.data {
                    *v = half::f16::from_f32(*v).to_f32();
                }
            }
            _ => {}
        }
        check_texels(path, img.width, img.channels, img.data.iter().copied())?;
        Ok(img)
    }

    /// A PNG, BMP, TGA, PNM or HDR image as the `image` crate decodes it; a JPEG as Mitsuba
    /// decodes it ([`crate::jpeg`]: libjpeg-turbo's decoder at its defaults), grey or RGB.
    ///
    /// # Errors
    /// If the data cannot be decoded, or the file is an EXR.
    pub fn decode_raster(self, path: &Path) -> Result<image::DynamicImage, String> {
        let ImageKind::Raster(format) = self.kind else {
            return Err(format!(
                "{}: an OpenEXR file is not a raster image",
                echo_path(path)
            ));
        };
        if format == image::ImageFormat::Jpeg {
            let texels = u64::from(self.width) * u64::from(self.height);
            return decode_jpeg(path, &self.bytes, texels);
        }
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_IMAGE_SIDE);
        limits.max_image_height = Some(MAX_IMAGE_SIDE);
        // The header was checked; the decoder may take up to 16 bytes a texel (RGBA f32).
        limits.max_alloc =
            Some((u64::from(self.width) * u64::from(self.height)).saturating_mul(16) + (1 << 20));
        let mut reader = image::ImageReader::with_format(std::io::Cursor::new(&self.bytes), format);
        reader.limits(limits);
        reader
            .decode()
            .map_err(|e| format!("{}: cannot decode the image: {e}", echo_path(path)))
    }
}

/// A JPEG file's texels as [`crate::jpeg::decode`] gives them, as an 8-bit grey or RGB image.
/// `texels` is the size its header gave, already claimed from the scene's budget.
fn decode_jpeg(path: &Path, bytes: &[u8], texels: u64) -> Result<image::DynamicImage, String> {
    let cannot = |e: String| format!("{}: cannot decode the JPEG file: {e}", echo_path(path));
    let d = crate::jpeg::decode(bytes, texels).map_err(cannot)?;
    let short = || cannot("the decoder gave fewer bytes than its size".to_owned());
    Ok(if d.channels == 1 {
        image::DynamicImage::ImageLuma8(
            image::GrayImage::from_raw(d.width, d.height, d.data).ok_or_else(short)?,
        )
    } else {
        image::DynamicImage::ImageRgb8(
            image::RgbImage::from_raw(d.width, d.height, d.data).ok_or_else(short)?,
        )
    })
}

/// Reads an image file — PNG, JPEG, BMP, TGA, PPM/PGM, Radiance HDR or OpenEXR, recognised by
/// its content (TGA, which has no signature, by its extension), as Mitsuba does — into linear
/// values: 8- and 16-bit data decoded from sRGB unless `raw`
/// (16-bit rounded to half precision afterwards), float data as stored; an OpenEXR file of a
/// `Y` channel (with or without `A`) as one grey channel. The file is checked from its header
/// and its texels claimed from `budget` first ([`open_image`]); a NaN or infinite texel is
/// refused ([`check_texels`]).
///
/// # Errors
/// A message saying what is wrong with the file (not found, unknown format, too large, a
/// texel not finite, …).
pub fn read_image_within(
    path: &Path,
    raw: bool,
    budget: &mut TexelBudget,
) -> Result<Image, String> {
    open_image(path, budget)?.decode(path, raw)
}

/// [`read_image_within`] with the texels stored as `storage` says ([`Storage`]).
///
/// # Errors
/// As [`read_image_within`], and for a `uint8` storage of an image that is not 8-bit.
pub fn read_image_stored(
    path: &Path,
    raw: bool,
    storage: Storage,
    budget: &mut TexelBudget,
) -> Result<Image, String> {
    open_image(path, budget)?.decode_stored(path, raw, storage)
}

/// [`read_image_within`] one image under the default limits.
///
/// # Errors
/// As [`read_image_within`].
pub fn read_image(path: &Path, raw: bool) -> Result<Image, String> {
    read_image_within(path, raw, &mut TexelBudget::new(&LoadLimits::default()))
}

/// Refuses an image with a NaN or infinite texel value, naming the file, the texel (x, y, from
/// the top-left) and the channel: the one check of bitmaps and environment maps, made when
/// the file is read. `values` are the texels row-major, `channels` values each (1: grey, 3: RGB).
///
/// # Errors
/// The message for the first non-finite value.
pub fn check_texels(
    path: &Path,
    width: u32,
    channels: u32,
    values: impl IntoIterator<Item = f32>,
) -> Result<(), String> {
    let Some((k, v)) = values.into_iter().enumerate().find(|(_, v)| !v.is_finite()) else {
        return Ok(());
    };
    let (channels, width) = (channels.max(1) as usize, width.max(1) as usize);
    let (texel, channel) = (k / channels, k % channels);
    let name = if channels == 1 {
        "Y"
    } else {
        ["R", "G", "B", "A"].get(channel).copied().unwrap_or("?")
    };
    Err(format!(
        "{}: texel ({}, {}) holds {v} in its {name} channel; refray reads images of finite \
         values only",
        echo_path(path),
        texel % width,
        texel / width
    ))
}

/// How a `bitmap` stores its texels: Mitsuba 3.9.1's `format` (`textures/bitmap.cpp`). The
/// values refray computes with are f32 in every case; what differs is the rounding applied
/// when the file is read:
/// - `Auto` (the default): 8-bit data kept as bytes and decoded from sRGB at each lookup
///   (refray decodes each byte once, the same values), 16-bit data in half precision, float
///   data (EXR, HDR) in f32;
/// - `Variant`: everything in f32, 16-bit data too (not rounded to half);
/// - `Float16`: everything in half precision, 8-bit data decoded from sRGB first;
/// - `Uint8`: 8-bit data as `Auto`; an image of more bits, which Mitsuba quantizes to 8, is
///   refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Storage {
    #[default]
    Auto,
    Variant,
    Float16,
    Uint8,
}

fn uint8_refused(path: &Path) -> String {
    format!(
        "{}: format=\"uint8\" on an image of more than 8 bits a channel: Mitsuba quantizes it \
         to 8 bits, which refray does not; use format auto, variant or float16",
        echo_path(path)
    )
}

/// Linear texel values of a decoded PNG, JPEG, BMP, TGA, PNM or HDR image, 16-bit data
/// rounded to half precision unless `storage` is [`Storage::Variant`].
fn linearise(img: image::DynamicImage, raw: bool, storage: Storage) -> Image {
    use image::ColorType as C;
    let (width, height) = (img.width(), img.height());
    let color = img.color();
    let channels = if color.has_color() { 3 } else { 1 };
    let data = match color {
        C::L8 | C::La8 | C::Rgb8 | C::Rgba8 => {
            let lut: Vec<f32> = (0..=255u8)
                .map(|v| {
                    let c = f64::from(v) / 255.0;
                    (if raw { c } else { srgb_to_linear(c) }) as f32
                })
                .collect();
            let bytes = if channels == 1 {
                img.into_luma8().into_raw()
            } else {
                img.into_rgb8().into_raw()
            };
            bytes.iter().map(|&v| lut[v as usize]).collect()
        }
        C::L16 | C::La16 | C::Rgb16 | C::Rgba16 => {
            let words = if channels == 1 {
                img.into_luma16().into_raw()
            } else {
                img.into_rgb16().into_raw()
            };
            words
                .iter()
                .map(|&v| {
                    let c = f64::from(v) / 65535.0;
                    let linear = if raw { c } else { srgb_to_linear(c) } as f32;
                    // Mitsuba stores 16-bit images as half floats, unless told `variant`.
                    if storage == Storage::Variant {
                        linear
                    } else {
                        half::f16::from_f32(linear).to_f32()
                    }
                })
                .collect()
        }
        _ => {
            if channels == 1 {
                img.to_luma32f().into_raw()
            } else {
                img.to_rgb32f().into_raw()
            }
        }
    };
    Image {
        width,
        height,
        channels,
        data,
    }
}

/// An OpenEXR image's first RGB(A) layer, linear as stored, decoded from the bytes whose
/// header [`exr_size`] checked.
fn read_exr(path: &Path, bytes: &[u8]) -> Result<Image, String> {
    #[allow(clippy::wildcard_imports)]
    use exr::prelude::traits::*;
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |resolution, _| Image {
                width: resolution.width() as u32,
                height: resolution.height() as u32,
                channels: 3,
                data: vec![0.0; resolution.width() * resolution.height() * 3],
            },
            |img: &mut Image, pos: exr::math::Vec2<usize>, (r, g, b, _a): (f32, f32, f32, f32)| {
                let i = (pos.y() * img.width as usize + pos.x()) * 3;
                img.data[i..i + 3].copy_from_slice(&[r, g, b]);
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(|e| {
            format!(
                "{}: cannot read an RGB layer (or a Y layer, as grey) from the OpenEXR file: {e}",
                echo_path(path)
            )
        })?;
    Ok(img.layer_data.channel_data.pixels)
}

/// Whether an OpenEXR part holds luminance only: a `Y` channel, with or without `A` (Mitsuba's
/// `Y` and `YA` pixel formats; its RGB conversion replicates Y into R, G and B).
fn is_luminance(header: &exr::meta::header::Header) -> bool {
    let mut names: Vec<String> = header
        .channels
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    names.sort();
    names == ["Y"] || names == ["A", "Y"]
}

/// An OpenEXR file's first layer with a `Y` channel, as one grey channel (alpha dropped),
/// decoded from the bytes whose header [`exr_size`] checked.
fn read_exr_luminance(path: &Path, bytes: &[u8]) -> Result<Image, String> {
    use exr::prelude::{ReadChannels, ReadLayers, ReadSpecificChannel, Vec2, read};
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .specific_channels()
        .required("Y")
        .collect_pixels(
            |resolution: Vec2<usize>, _| Image {
                width: resolution.width() as u32,
                height: resolution.height() as u32,
                channels: 1,
                data: vec![0.0; resolution.width() * resolution.height()],
            },
            |img: &mut Image, pos: Vec2<usize>, (y,): (f32,)| {
                img.data[pos.y() * img.width as usize + pos.x()] = y;
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(|e| {
            format!(
                "{}: cannot read the Y (luminance) layer of the OpenEXR file: {e}",
                echo_path(path)
            )
        })?;
    Ok(img.layer_data.channel_data.pixels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edge_distances_are_those_of_the_jumps() {
        let nearest = Texture::Bitmap(Arc::new(bitmap(
            4,
            4,
            vec![0.0; 16],
            Filter::Nearest,
            Wrap::Repeat,
        )));
        // Texel edges at multiples of 1/4: (0.3, 0.55) is 0.05 from one along u, 0.05 along v.
        let d = nearest.edge_distance(Vec2::new(0.3, 0.55)).unwrap();
        assert!((d - 0.05 / 2f64.sqrt()).abs() < 1e-6, "{d}");
        assert!(nearest.edge_distance(Vec2::new(0.5, 0.37)).unwrap() < 1e-7);
        let bilinear = Texture::Bitmap(Arc::new(bitmap(
            4,
            4,
            vec![0.0; 16],
            Filter::Bilinear,
            Wrap::Repeat,
        )));
        assert_eq!(bilinear.edge_distance(Vec2::new(0.3, 0.55)), None);
        let checker = Texture::Checkerboard(Box::new(Checkerboard {
            color0: Vec3::ZERO,
            color1: Vec3::ONE,
            to_uv: Affine2::IDENTITY,
        }));
        // Squares change at multiples of 1/2: (0.26, 0.1) is 0.24 from one along u, 0.1 along v.
        let d = checker.edge_distance(Vec2::new(0.26, 0.1)).unwrap();
        assert!((d - 0.1 / 2f64.sqrt()).abs() < 1e-6, "{d}");
        assert_eq!(Texture::Constant(Vec3::ONE).edge_distance(Vec2::ZERO), None);
    }

    fn bitmap(width: u32, height: u32, data: Vec<f32>, filter: Filter, wrap: Wrap) -> Bitmap {
        Bitmap {
            width,
            height,
            channels: 1,
            data: data.into(),
            filter,
            wrap,
            to_uv: Affine2::IDENTITY,
        }
    }

    #[test]
    fn bilinear_texel_centres_and_first_row_at_v0() {
        // 2×2: row 0 (v near 0) = [0, 1], row 1 = [2, 3].
        let b = bitmap(
            2,
            2,
            vec![0.0, 1.0, 2.0, 3.0],
            Filter::Bilinear,
            Wrap::Clamp,
        );
        assert_eq!(b.eval(Vec2::new(0.25, 0.25)).x, 0.0);
        assert_eq!(b.eval(Vec2::new(0.75, 0.75)).x, 3.0);
        assert_eq!(b.eval(Vec2::new(0.5, 0.5)).x, 1.5);
        assert_eq!(b.eval(Vec2::new(0.5, 0.25)).x, 0.5);
    }

    #[test]
    fn wrap_modes_map_indices_as_dr_jit() {
        assert_eq!(Wrap::Repeat.apply(-1, 4), 3);
        assert_eq!(Wrap::Repeat.apply(5, 4), 1);
        assert_eq!(Wrap::Mirror.apply(-1, 4), 0);
        assert_eq!(Wrap::Mirror.apply(4, 4), 3);
        assert_eq!(Wrap::Mirror.apply(9, 4), 1);
        assert_eq!(Wrap::Clamp.apply(-7, 4), 0);
        assert_eq!(Wrap::Clamp.apply(7, 4), 3);
        let b = bitmap(
            4,
            1,
            vec![0.0, 1.0, 2.0, 3.0],
            Filter::Nearest,
            Wrap::Mirror,
        );
        assert_eq!(b.eval(Vec2::new(1.1, 0.5)).x, 3.0);
    }

    #[test]
    fn bilinear_gradient_is_the_derivative_of_the_blend() {
        // RGB texels (luminance) and a to_uv that scales and shifts (a non-square image) or
        // also turns (a square one; Mitsuba multiplies by the resolution after the transpose
        // of to_uv, which is the chain rule only then): the gradient is the derivative of
        // eval_1 along u and v where the blend is linear between texel centres; nearest
        // filtering has none.
        let data =
            |n: usize| -> Vec<f32> { (0..n * 3).map(|i| ((i * 37) % 11) as f32 / 10.0).collect() };
        let check = |mut b: Bitmap, to_uv: Affine2| {
            b.to_uv = to_uv;
            let t = Texture::Bitmap(Arc::new(b.clone()));
            let uv = Vec2::new(0.41, 0.37);
            let g = t.eval_1_grad(uv);
            let h = 1e-3;
            let d = |e: Vec2| {
                f64::from(t.eval_1(uv + e * h) - t.eval_1(uv - e * h)) / (2.0 * f64::from(h))
            };
            let (du, dv) = (d(Vec2::X), d(Vec2::Y));
            assert!(g.length() > 0.5, "{g}");
            assert!(
                (f64::from(g.x) - du).abs() < 2e-3 * du.abs().max(1.0),
                "{g} {du}"
            );
            assert!(
                (f64::from(g.y) - dv).abs() < 2e-3 * dv.abs().max(1.0),
                "{g} {dv}"
            );
            b.filter = Filter::Nearest;
            assert_eq!(Texture::Bitmap(Arc::new(b)).eval_1_grad(uv), Vec2::ZERO);
        };
        let shifted =
            Affine2::from_scale_angle_translation(Vec2::new(1.5, 0.75), 0.0, Vec2::new(0.1, -0.2));
        check(
            bitmap(5, 3, data(15), Filter::Bilinear, Wrap::Repeat),
            shifted,
        );
        let turned =
            Affine2::from_scale_angle_translation(Vec2::new(1.5, 0.75), 0.3, Vec2::new(0.1, -0.2));
        check(
            bitmap(4, 4, data(16), Filter::Bilinear, Wrap::Repeat),
            turned,
        );
        assert_eq!(
            Texture::Constant(Vec3::ONE).eval_1_grad(Vec2::ZERO),
            Vec2::ZERO
        );
    }

    #[test]
    fn checkerboard_eval_1_is_inverted_like_mitsuba() {
        let c = Texture::Checkerboard(Box::new(Checkerboard {
            color0: Vec3::new(0.8, 0.1, 0.0),
            color1: Vec3::splat(0.2),
            to_uv: Affine2::IDENTITY,
        }));
        let lower = Vec2::new(0.1, 0.1);
        assert_eq!(c.eval(lower), Vec3::new(0.8, 0.1, 0.0));
        assert!((c.eval_1(lower) - 0.2).abs() < 1e-7);
        assert_eq!(c.eval(Vec2::new(0.7, 0.1)), Vec3::splat(0.2));
        assert!((c.eval_1(Vec2::new(0.7, 0.1)) - 0.3).abs() < 1e-7);
        // Exactly ½ counts as the lower half.
        assert_eq!(c.eval(Vec2::new(0.5, 0.1)), Vec3::new(0.8, 0.1, 0.0));
    }

    /// A vertex attribute is the barycentric blend of its corners, a face attribute the
    /// triangle's own value, both times `scale`; a 1-component one is broadcast.
    #[test]
    fn mesh_attribute_interpolates_vertices_and_holds_faces() {
        let attributes = [
            ShapeAttribute {
                name: "vertex_color".into(),
                dim: 3,
                // Triangle 0: red, green, blue corners; triangle 1: all grey.
                values: vec![
                    1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, //
                    0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5,
                ],
            },
            ShapeAttribute {
                name: "face_gloss".into(),
                dim: 1,
                values: vec![0.25, 0.75],
            },
        ];
        let at = |triangle: usize, b1: f32, b2: f32| TexPoint {
            uv: Vec2::ZERO,
            mesh: Some(MeshPoint {
                attributes: &attributes,
                triangle,
                b1,
                b2,
            }),
            tangents: None,
            derivs: None,
        };
        let tex = |name: &str, scale: f32| {
            Texture::MeshAttribute(Box::new(MeshAttribute {
                name: name.into(),
                scale,
            }))
        };
        let colour = tex("vertex_color", 2.0);
        let got = colour.eval(at(0, 0.25, 0.5));
        assert!(
            (got - Vec3::new(0.5, 0.5, 1.0)).abs().max_element() < 1e-6,
            "{got}"
        );
        assert_eq!(colour.eval(at(1, 0.3, 0.3)), Vec3::splat(1.0));
        let gloss = tex("face_gloss", 1.0);
        assert_eq!(gloss.eval(at(0, 0.9, 0.05)), Vec3::splat(0.25));
        assert_eq!(gloss.eval(at(1, 0.0, 0.0)), Vec3::splat(0.75));
        assert_eq!(gloss.eval_1(at(1, 0.2, 0.2)), 0.75);
        // Off a mesh (the loader refuses such a scene) it is black, as in Mitsuba's LLVM
        // variant.
        assert_eq!(colour.eval(Vec2::ZERO), Vec3::ZERO);
        assert!(colour.varies());
    }

    #[test]
    fn srgb_curve_matches_mitsubas_decoded_grey() {
        // Mitsuba decodes the 8-bit value 128 to 0.21586.
        assert!((srgb_to_linear(128.0 / 255.0) - 0.215_861).abs() < 1e-6);
    }
}
