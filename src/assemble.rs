//! Assembling crop-window tiles into the full image (`refray merge`), as pbrt's
//! `imgtool assemble`: every tile must belong to the same full image, tiles must not overlap, and
//! together they must cover every pixel exactly once. The full image holds at most
//! [`MAX_PIXELS`] pixels, checked before anything is allocated.

use glam::Vec3;

use crate::film::Window;
use crate::output::MAX_PIXELS;
use crate::render::Image;

/// One tile: its pixels, where it sits, and the size of the image it belongs to.
#[derive(Clone, Debug)]
pub struct Tile {
    pub name: String,
    pub image: Image,
    pub window: Window,
    pub full: (u32, u32),
}

/// Puts `tiles` together.
///
/// # Errors
/// If there are no tiles, the tiles disagree on the full size, two tiles overlap (the first
/// shared pixel is named), or some pixel is covered by none (the count and the first is named).
pub fn merge(tiles: &[Tile]) -> Result<Image, String> {
    let first = tiles.first().ok_or("no tiles given")?;
    let (w, h) = first.full;
    let count = u64::from(w) * u64::from(h);
    if count > MAX_PIXELS {
        return Err(format!(
            "{} belongs to a {w}×{h} image, more than refray assembles ({MAX_PIXELS} pixels)",
            first.name
        ));
    }
    for t in tiles {
        if t.full != first.full {
            return Err(format!(
                "{} belongs to a {}×{} image, but {} to a {}×{} one",
                t.name, t.full.0, t.full.1, first.name, w, h
            ));
        }
        let win = t.window;
        let inside = u64::from(win.x) + u64::from(win.width) <= u64::from(w)
            && u64::from(win.y) + u64::from(win.height) <= u64::from(h);
        if !inside || (t.image.width, t.image.height) != (win.width, win.height) {
            return Err(format!(
                "{}: its {}×{} pixels at ({}, {}) do not fit its {w}×{h} image",
                t.name, t.image.width, t.image.height, win.x, win.y
            ));
        }
    }
    let mut owner: Vec<Option<usize>> = vec![None; count as usize];
    let mut pixels = vec![Vec3::ZERO; count as usize];
    let w = w as usize;
    for (k, t) in tiles.iter().enumerate() {
        let win = t.window;
        for y in 0..win.height {
            for x in 0..win.width {
                let i = (win.y + y) as usize * w + (win.x + x) as usize;
                if let Some(other) = owner[i] {
                    return Err(format!(
                        "{} and {} overlap at pixel ({}, {})",
                        tiles[other].name,
                        t.name,
                        win.x + x,
                        win.y + y
                    ));
                }
                owner[i] = Some(k);
                pixels[i] = t.image.get(x, y);
            }
        }
    }
    let missing = owner.iter().filter(|o| o.is_none()).count();
    if let Some(i) = owner.iter().position(Option::is_none) {
        return Err(format!(
            "the tiles leave {missing} pixel(s) uncovered, the first at ({}, {})",
            i % w,
            i / w
        ));
    }
    Ok(Image {
        width: first.full.0,
        height: h,
        pixels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tile(name: &str, x: u32, y: u32, w: u32, h: u32) -> Tile {
        let pixels = (0..w * h)
            .map(|i| Vec3::splat((x + i % w + 10 * (y + i / w)) as f32))
            .collect();
        Tile {
            name: name.into(),
            image: Image {
                width: w,
                height: h,
                pixels,
            },
            window: Window {
                x,
                y,
                width: w,
                height: h,
            },
            full: (4, 2),
        }
    }

    #[test]
    fn merges_and_checks_coverage() {
        let full = merge(&[tile("a", 0, 0, 3, 2), tile("b", 3, 0, 1, 2)]).unwrap();
        assert_eq!(full.get(3, 1), Vec3::splat(13.0));
        assert_eq!(
            merge(&[tile("a", 0, 0, 3, 2), tile("b", 2, 0, 2, 2)]).unwrap_err(),
            "a and b overlap at pixel (2, 0)"
        );
        assert_eq!(
            merge(&[tile("a", 0, 0, 3, 2)]).unwrap_err(),
            "the tiles leave 2 pixel(s) uncovered, the first at (3, 0)"
        );
    }
}
