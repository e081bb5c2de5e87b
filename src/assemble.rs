//! Assembling crop-window tiles into the full image (`refray merge`), as pbrt's
//! `imgtool assemble`: every tile must belong to the same full image, tiles must not overlap, and
//! together they must cover every pixel exactly once; no pixel may be NaN or infinite (a render
//! writes none). The full image holds at most [`MAX_PIXELS`] pixels, checked before anything is
//! allocated.
//!
//! The tiles must also be parts of one render: [`merged_sidecar`] checks that their sidecars
//! agree on everything but what describes the tile or the run ([`PER_TILE`]: the crop, the
//! output names and hashes, threads, SIMD level, times and ray counts), i.e. the scene file's
//! hash, the settings (samples, depth, filter, `-D` values, methods, intersector), the refray
//! version and what the loader made of the scene, and on the content of every file the scene
//! was read from, and makes the merged set's sidecar. Paths are not compared ([`BY_CONTENT`]):
//! a tile rendered from another working directory, or naming the scene by another relative
//! path, names the same files differently; the files' SHA-256 values are compared instead, and
//! the loader's notes with each file's path replaced by its place in the list of inputs.

use glam::Vec3;
use serde_json::Value;

use crate::film::Window;
use crate::output::{MAX_PIXELS, Sidecar};
use crate::render::Image;
use crate::scene::error::echo;

/// The sidecar fields (JSON paths) that describe one tile or the run that made it, not the
/// render: tiles of one render may differ in them.
pub const PER_TILE: [&str; 13] = [
    "output",
    "exr_sha256",
    "png_sha256",
    "settings.crop",
    "settings.threads",
    "settings.simd",
    "stats",
    "load_seconds",
    "build_seconds",
    "work_estimate",
    "merged_from",
    "margins.flagged_pixels",
    "margins.pixels",
];

/// The sidecar fields that name files by path, compared by content instead: `scene` (the
/// scene file as the command named it; its content is `scene_sha256`, compared with the
/// other fields) and `inputs` (each file's path and SHA-256, compared by the SHA-256 values in
/// the loader's order). A scene read from a pipe has no SHA-256; its `scene` is compared as
/// written.
pub const BY_CONTENT: [&str; 2] = ["scene", "inputs"];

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
    for t in tiles {
        let bad = |p: &&Vec3| !p.is_finite();
        if let Some(k) = t.image.pixels.iter().position(|p| bad(&p)) {
            let (x, y) = (k as u32 % t.image.width, k as u32 / t.image.width);
            return Err(format!(
                "{}: pixel ({}, {}) of the full image is {} (not finite), and {} pixel(s) of \
                 the tile in all; refray merges no image with non-finite values",
                t.name,
                t.window.x + x,
                t.window.y + y,
                t.image.pixels[k],
                t.image.pixels.iter().filter(bad).count()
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

/// The sidecar of the set merged from `tiles` (each a tile's name and its sidecar, in the
/// order given), once they agree on every field but [`PER_TILE`], and on the content of the
/// files [`BY_CONTENT`] names (compared after the other fields): the first tile's, for the full
/// image (no crop), with the tiles' ray counts and times summed, the most threads a tile used,
/// the SIMD level if all used one, and the tiles' names. The caller fills in the output's name
/// and hashes.
///
/// # Errors
/// If there are no tiles, or two disagree: names both, the first field that differs and its
/// two values (for the inputs, the first file whose content differs).
pub fn merged_sidecar(tiles: &[(String, Sidecar)]) -> Result<Sidecar, String> {
    let ((first_name, first), rest) = tiles.split_first().ok_or("no tiles given")?;
    let identity = |s: &Sidecar| -> Result<Value, String> {
        let mut v = serde_json::to_value(s).map_err(|e| e.to_string())?;
        let by_content = BY_CONTENT
            .into_iter()
            .filter(|&f| f != "scene" || s.scene_sha256.is_some());
        for path in PER_TILE.into_iter().chain(by_content) {
            let (parent, key) = match path.rsplit_once('.') {
                Some((parent, key)) => (v.pointer_mut(&format!("/{parent}")), key),
                None => (Some(&mut v), path),
            };
            if let Some(Value::Object(map)) = parent {
                map.remove(key);
            }
        }
        // The loader's notes name the files they are about by path: compared with each input's
        // path in place of its number in the list, so that tiles rendered from other working
        // directories agree on what the loader made of the same files.
        if let Some(Value::Array(notes)) = v.get_mut("notes") {
            for note in notes {
                if let Value::String(text) = note {
                    *text = unpathed(text, s);
                }
            }
        }
        Ok(v)
    };
    let want = identity(first)?;
    let mut merged = first.clone();
    for (name, s) in rest {
        let got = identity(s)?;
        if let Some((field, a, b)) = first_difference(&got, &want, "") {
            return Err(format!(
                "{name} and {first_name} are not tiles of one render: their {field} differs \
                 ({} against {}); merge the tiles of one `refray render` command, which differ \
                 only in --crop (and -o, --threads, --simd)",
                echo(&a.to_string()),
                echo(&b.to_string())
            ));
        }
        if let Some(why) = inputs_difference(s, first) {
            return Err(format!(
                "{name} and {first_name} are not tiles of one render: their inputs differ \
                 ({why}); merge the tiles of one `refray render` command, which differ only in \
                 --crop (and -o, --threads, --simd)"
            ));
        }
        merged.stats.rays.add(&s.stats.rays);
        merged.stats.render_seconds += s.stats.render_seconds;
        merged.stats.threads = merged.stats.threads.max(s.stats.threads);
        merged.settings.threads = merged.settings.threads.max(s.settings.threads);
        if merged.settings.simd != s.settings.simd {
            merged.settings.simd = None;
        }
        merged.load_seconds += s.load_seconds;
        merged.build_seconds += s.build_seconds;
        // The margin maps' settings agree (compared above); their counts add up.
        if let (Some(m), Some(t)) = (&mut merged.margins, &s.margins) {
            m.flagged_pixels += t.flagged_pixels;
            m.pixels += t.pixels;
        }
    }
    let seconds = merged.stats.render_seconds;
    merged.stats.mrays_per_second = if seconds > 0.0 {
        merged.stats.rays.total() as f64 / seconds / 1e6
    } else {
        0.0
    };
    merged.settings.crop = None;
    merged.work_estimate = None;
    merged.merged_from = tiles.iter().map(|(name, _)| name.clone()).collect();
    Ok(merged)
}

/// `note` with every path of `sidecar`'s inputs replaced by its place in the list, longest
/// paths first (so that a path that contains another is replaced whole).
fn unpathed(note: &str, sidecar: &Sidecar) -> String {
    let mut paths: Vec<(usize, &str)> = sidecar
        .inputs
        .iter()
        .enumerate()
        .map(|(k, i)| (k, i.path.as_str()))
        .filter(|(_, p)| !p.is_empty())
        .collect();
    paths.sort_by_key(|&(k, p)| (std::cmp::Reverse(p.len()), k));
    let mut text = note.to_owned();
    for (k, path) in paths {
        text = text.replace(path, &format!("<input {}>", k + 1));
    }
    text
}

/// How the files `a` was rendered from differ in content from `b`'s: the first whose SHA-256
/// differs, in the loader's order, or the number of files; `None` when they agree (whatever
/// their paths).
fn inputs_difference(a: &Sidecar, b: &Sidecar) -> Option<String> {
    let shown = |i: &crate::output::InputFile| {
        format!(
            "{} with SHA-256 {}",
            echo(&i.path),
            i.sha256.as_deref().map_or("unknown".into(), echo)
        )
    };
    match a
        .inputs
        .iter()
        .zip(&b.inputs)
        .position(|(x, y)| x.sha256 != y.sha256)
    {
        Some(k) => Some(format!(
            "file {} of the scene: {} against {}",
            k + 1,
            shown(&a.inputs[k]),
            shown(&b.inputs[k])
        )),
        None if a.inputs.len() != b.inputs.len() => Some(format!(
            "the scene was read from {} files against {}",
            a.inputs.len(),
            b.inputs.len()
        )),
        None => None,
    }
}

/// A field one sidecar lacks.
static NULL: Value = Value::Null;

/// The first place (a JSON path like `settings.max_depth`) where `a` and `b` differ, with the
/// two values there; fields in document order.
fn first_difference<'v>(
    a: &'v Value,
    b: &'v Value,
    at: &str,
) -> Option<(String, &'v Value, &'v Value)> {
    let field = |k: &str| {
        if at.is_empty() {
            k.to_string()
        } else {
            format!("{at}.{k}")
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, va) in x {
                match y.get(k) {
                    Some(vb) => {
                        if let Some(d) = first_difference(va, vb, &field(k)) {
                            return Some(d);
                        }
                    }
                    None => return Some((field(k), va, &NULL)),
                }
            }
            y.iter()
                .find(|(k, _)| !x.contains_key(*k))
                .map(|(k, vb)| (field(k), &NULL, vb))
        }
        _ if a == b => None,
        _ => Some((
            if at.is_empty() {
                "content".into()
            } else {
                at.to_string()
            },
            a,
            b,
        )),
    }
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

    #[test]
    fn refuses_non_finite_pixels_naming_tile_and_pixel() {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut b = tile("b", 3, 0, 1, 2);
            b.image.pixels[1].z = bad;
            let e = merge(&[tile("a", 0, 0, 3, 2), b]).unwrap_err();
            assert!(e.starts_with("b: pixel (3, 1) of the full image is"), "{e}");
            assert!(e.contains("not finite"), "{e}");
        }
    }
}
