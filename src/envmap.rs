//! The `envmap` background: a latitude-longitude image of radiance, looked up as Mitsuba 3.9.1's
//! `envmap` plugin (`emitters/envmap.cpp`) looks it up in its RGB variants.
//!
//! Conventions (Mitsuba's):
//! - The lookup direction is `v = env_from_world · d` (the inverse of `to_world`), normalised.
//! - `u = atan2(v_x, −v_z) / 2π` wrapped to `[0, 1)`, `v = acos(v_y) / π`: the image's top row
//!   is local `+y`; `u = 0` looks along `−z`, 0.25 along `+x`, 0.5 along `+z`, 0.75 along `−x`.
//! - Bilinear interpolation. Horizontally texel centres sit at `(i + ½)/W` and the image wraps
//!   around (`x_f = u·W − ½`); vertically the rows are **aligned to the corners**:
//!   `y_f = v·(H − 1)`, so row 0 lies exactly at `θ = 0` and row `H − 1` at `θ = π`.
//! - The result is multiplied by `scale`.
//! - Images are linear RGB: EXR and Radiance HDR as stored; PNG (8 or 16 bits) decoded from
//!   sRGB with the exact sRGB curve; an EXR of a `Y` channel (with or without `A`) is grey, as
//!   in Mitsuba. The format is recognised by the file's content, and the file is read as a
//!   bitmap texture is: checked from its header ([`texture::open_image`]), an EXR decoded by
//!   the bitmap reader. Alpha is dropped, grey is broadcast. A NaN or infinite texel is
//!   refused naming it, by the check bitmaps share ([`texture::check_texels`]). Mitsuba pads
//!   images smaller than 2 × 3 with black; such images are refused here.

use std::path::Path;

use glam::{Mat3, Vec3};

use crate::texture::{self, ImageKind, TexelBudget};

/// Mitsuba pads an environment image to at least this many columns and rows.
pub const MIN_SIZE: (usize, usize) = (2, 3);

/// A latitude-longitude radiance image with its orientation.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvMap {
    pub width: usize,
    pub height: usize,
    /// Linear RGB radiance, row-major from the top row, already multiplied by `scale`.
    pub texels: Vec<Vec3>,
    /// The linear part of the inverse of `to_world`.
    pub env_from_world: Mat3,
}

impl EnvMap {
    /// An environment from linear RGB texels (row-major, top row first), each multiplied by
    /// `scale`; `None` if the image is smaller than [`MIN_SIZE`] or `texels` has the wrong length.
    #[must_use]
    pub fn new(
        width: usize,
        height: usize,
        texels: Vec<Vec3>,
        scale: f32,
        env_from_world: Mat3,
    ) -> Option<EnvMap> {
        if width < MIN_SIZE.0 || height < MIN_SIZE.1 || texels.len() != width * height {
            return None;
        }
        // Mitsuba multiplies the interpolated value by scale; scaling the texels first is the
        // same up to one rounding.
        let texels = texels.into_iter().map(|t| t * scale).collect();
        Some(EnvMap {
            width,
            height,
            texels,
            env_from_world,
        })
    }

    fn texel(&self, x: usize, y: usize) -> Vec3 {
        self.texels[y * self.width + x]
    }

    /// The radiance seen along world direction `d` (any non-zero length).
    #[must_use]
    pub fn radiance(&self, d: Vec3) -> Vec3 {
        let v = (self.env_from_world * d).normalize();
        let u = v.x.atan2(-v.z) * std::f32::consts::FRAC_1_PI * 0.5;
        let u = u - u.floor();
        let t = v.y.clamp(-1.0, 1.0).acos() * std::f32::consts::FRAC_1_PI;
        let (w, h) = (self.width as f32, self.height as f32);

        // Columns: periodic, centres at (i + ½)/W.
        let xf = u * w - 0.5;
        let x0f = xf.floor();
        let wx = xf - x0f;
        let wrap = |i: i64| i.rem_euclid(self.width as i64) as usize;
        let (x0, x1) = (wrap(x0f as i64), wrap(x0f as i64 + 1));

        // Rows: aligned to the corners, clamped.
        let yf = t.clamp(0.0, 1.0) * (h - 1.0);
        let y0f = yf.floor();
        let wy = yf - y0f;
        let y0 = (y0f as usize).min(self.height - 1);
        let y1 = (y0 + 1).min(self.height - 1);

        let top = self.texel(x0, y0) * (1.0 - wx) + self.texel(x1, y0) * wx;
        let bottom = self.texel(x0, y1) * (1.0 - wx) + self.texel(x1, y1) * wx;
        top * (1.0 - wy) + bottom * wy
    }
}

/// The sRGB transfer curve, inverted: encoded value in `[0, 1]` to linear.
#[must_use]
pub fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Reads an image as linear RGB texels (row-major, top row first) with its size: EXR and HDR
/// as stored (an EXR decoded as a bitmap texture's, [`texture::ImageFile::decode`]: a `Y`
/// layer is grey), PNG decoded from sRGB. The file is checked from its header and its texels
/// claimed from `budget` before it is decoded, as a bitmap texture's ([`texture::open_image`]);
/// a NaN or infinite texel is refused, naming it ([`texture::check_texels`]). The error says
/// what went wrong, for the loader to locate.
pub fn read_linear_rgb(
    path: &Path,
    budget: &mut TexelBudget,
) -> Result<(usize, usize, Vec<Vec3>), String> {
    let file = texture::open_image(path, budget)?;
    let (w, h, texels) = match file.kind {
        ImageKind::Exr => {
            // The bitmap reader's texels, checked finite there: RGB, or a Y layer as grey.
            let img = file.decode(path, false)?;
            let texels = if img.channels == 1 {
                img.data.iter().map(|&y| Vec3::splat(y)).collect()
            } else {
                img.data
                    .chunks_exact(3)
                    .map(|c| Vec3::new(c[0], c[1], c[2]))
                    .collect()
            };
            return Ok((img.width as usize, img.height as usize, texels));
        }
        ImageKind::Raster(image::ImageFormat::Hdr) => {
            let img = file.decode_raster(path)?.into_rgb32f();
            let (w, h) = (img.width() as usize, img.height() as usize);
            let texels: Vec<Vec3> = img.pixels().map(|p| Vec3::from(p.0)).collect();
            (w, h, texels)
        }
        ImageKind::Raster(image::ImageFormat::Png) => {
            let img = file.decode_raster(path)?;
            let (w, h) = (img.width() as usize, img.height() as usize);
            // 16-bit precision covers 8-bit files exactly.
            let rgb = img.into_rgb16();
            let max = f64::from(u16::MAX);
            let texels = rgb
                .pixels()
                .map(|p| {
                    let lin = |c: u16| srgb_to_linear(f64::from(c) / max) as f32;
                    Vec3::new(lin(p.0[0]), lin(p.0[1]), lin(p.0[2]))
                })
                .collect();
            (w, h, texels)
        }
        ImageKind::Raster(format) => {
            return Err(format!(
                "{format:?} images are not supported here; refray reads environment maps from \
                 OpenEXR, Radiance HDR and PNG files"
            ));
        }
    };
    texture::check_texels(path, w as u32, 3, texels.iter().flat_map(|t| t.to_array()))?;
    Ok((w, h, texels))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 × 3 image whose texels are their own indices: the lookups below are Mitsuba's
    /// (`u = 0` at −z, `+y` at the top row, texel centres in u, corners in v).
    fn indexed() -> EnvMap {
        let texels = (0..12).map(|i| Vec3::splat(i as f32)).collect();
        EnvMap::new(4, 3, texels, 1.0, Mat3::IDENTITY).unwrap()
    }

    #[test]
    fn top_row_is_up_and_bottom_row_is_down() {
        let e = indexed();
        // Straight up: v = 0, row 0; u = atan2(0, -0)... lands between columns, all row 0
        // values average of two neighbours of row 0 (0..3).
        let up = e.radiance(Vec3::Y).x;
        assert!((0.0..=3.0).contains(&up), "{up}");
        let down = e.radiance(-Vec3::Y).x;
        assert!((8.0..=11.0).contains(&down), "{down}");
    }

    #[test]
    fn horizon_directions_hit_the_middle_row_at_mitsubas_columns() {
        let e = indexed();
        // Looking along −z: u = 0, x_f = −½: halfway between column 3 (wrapped) and column 0
        // of row 1 (texels 7 and 4).
        assert!((e.radiance(-Vec3::Z).x - 5.5).abs() < 1e-5);
        // Along +x: u = ¼, x_f = ½: halfway between columns 0 and 1 (4, 5).
        assert!((e.radiance(Vec3::X).x - 4.5).abs() < 1e-5);
        // Along +z: u = ½, x_f = 1.5: columns 1, 2 (5, 6).
        assert!((e.radiance(Vec3::Z).x - 5.5).abs() < 1e-5);
        // Along −x: u = ¾, x_f = 2.5: columns 2, 3 (6, 7).
        assert!((e.radiance(-Vec3::X).x - 6.5).abs() < 1e-5);
    }

    #[test]
    fn small_images_are_refused() {
        assert!(EnvMap::new(1, 3, vec![Vec3::ZERO; 3], 1.0, Mat3::IDENTITY).is_none());
        assert!(EnvMap::new(2, 2, vec![Vec3::ZERO; 4], 1.0, Mat3::IDENTITY).is_none());
    }

    #[test]
    fn srgb_curve_end_points() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-12);
        assert!((srgb_to_linear(0.5) - 0.214_041_140_5).abs() < 1e-9);
    }
}
