//! Turning a scene into pixels: N×N cell-centre samples per pixel, weighed by the film's
//! reconstruction filter, in parallel tiles.
//!
//! The camera samples are the rays through raster positions `(x + (i + ½)/N, y + (j + ½)/N)`,
//! i, j ∈ 0..N, of every pixel (x, y) of the film — Mitsuba's non-jittered stratified sampler.
//! With the box filter a pixel is the mean of its own N² samples. With a wider filter
//! ([`crate::filter`]) it is `Σ w·L / Σ w` over the samples of the film's pixels within the
//! filter's reach (Mitsuba's splatting and `develop`, which divides by a negative `Σ w` too and
//! leaves 0 where it is 0); samples outside the film do not exist, unless the film says
//! `sample_border`: then the samples of the filter's border size in pixels beyond each edge
//! exist too ([`Scene::sample_border`]). A filter that weighs none
//! of the samples of a pixel ([`Filter::weighs_its_samples`]) is refused before anything is
//! traced: its image would be black.
//! A tile therefore also traces the samples of a border of `reach` pixels around it, clipped to
//! the film and its sampled border (not to the crop window), and each sample's radiance is
//! computed once per tile.
//! Either way a pixel's sum runs in f64 over a set of samples and in an order (by row, then
//! column, of the sample grid) that depend on the pixel alone, so the image is bit-identical
//! for every thread count, tile size and `--crop` split.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use glam::Vec3;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use crate::accel::Intersector;
use crate::budget::{self, WorkEstimate};
use crate::film::{Window, cell_centre_at, cell_offset};
use crate::filter::Filter;
use crate::integrator::{PathTrees, Policy, RayCounts, Robust, Whitted};
use crate::limits;
use crate::ray::RayLanes;
use crate::scene::Scene;

/// Edge length of the square tiles the image is split into for parallel work (box filter; see
/// [`box_tile_edge`]).
const TILE: u32 = 16;
/// The fewest box-filtered tiles per thread an image is split into while its tiles can shrink.
const TILES_PER_THREAD: u32 = 16;
/// The smallest box-filtered tile edge.
const MIN_TILE: u32 = 4;
/// The tile edge with a filter wider than the box: each tile also traces a border of
/// `reach` pixels' samples, which with 64-pixel tiles costs 13 % for the default gaussian
/// (reach 2: (68/64)²) where 16-pixel tiles would cost 56 %.
const FILTERED_TILE: u32 = 64;

/// How to render, beyond what the scene says.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    /// N: N×N samples per pixel.
    pub samples_per_axis: u32,
    /// Worker threads; `None` uses every core.
    pub threads: Option<usize>,
    /// Show a progress bar on the terminal (hidden when stderr is not a terminal).
    pub progress: bool,
    /// Render only this part of the image (crop window); `None` is the full image.
    pub window: Option<Window>,
}

/// A linear RGB float image, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    /// Row-major RGB, `width × height` entries.
    pub pixels: Vec<Vec3>,
}

impl Image {
    #[must_use]
    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[(y * self.width + x) as usize]
    }
}

/// What a render measured.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct RenderStats {
    pub rays: RayCounts,
    /// Wall time of the pixel loop alone, in seconds.
    pub render_seconds: f64,
    /// Millions of rays (all kinds) per second of `render_seconds`.
    pub mrays_per_second: f64,
    pub threads: usize,
}

/// Renders `scene` through `accel` with refray's own methods.
///
/// # Errors
/// If the thread pool cannot be created.
pub fn render(
    scene: &Scene,
    accel: &dyn Intersector,
    settings: &RenderSettings,
) -> anyhow::Result<(Image, RenderStats)> {
    render_with(scene, accel, settings, Robust)
}

/// Renders `scene` through `accel` with the transport policy `policy`, casting at most
/// [`limits::DEFAULT_MAX_RAYS`] rays.
///
/// # Errors
/// As [`render_budgeted`].
pub fn render_with<P: Policy + Clone>(
    scene: &Scene,
    accel: &dyn Intersector,
    settings: &RenderSettings,
    policy: P,
) -> anyhow::Result<(Image, RenderStats)> {
    let (image, stats, _) =
        render_budgeted(scene, accel, settings, policy, limits::DEFAULT_MAX_RAYS)?;
    Ok((image, stats))
}

/// Renders `scene` through `accel` with the transport policy `policy`, if the work estimated
/// before it starts ([`budget::estimate`]) is at most `max_rays` rays; the render itself stops
/// once it has cast more than `max_rays` (give or take one pixel per thread) and then fails.
///
/// # Errors
/// If the estimate or the render exceeds `max_rays`, or the thread pool cannot be created
/// ([`thread_pool`]).
pub fn render_budgeted<P: Policy + Clone>(
    scene: &Scene,
    accel: &dyn Intersector,
    settings: &RenderSettings,
    policy: P,
    max_rays: u64,
) -> anyhow::Result<(Image, RenderStats, WorkEstimate)> {
    let cam = &scene.camera;
    let window = settings.window.unwrap_or(Window {
        x: 0,
        y: 0,
        width: cam.width,
        height: cam.height,
    });
    let n = settings.samples_per_axis.max(1);
    if !scene.filter.weighs_its_samples(n) {
        anyhow::bail!(
            "refusing to render: the film's {} gives none of the {n}×{n} samples around a \
             pixel any weight (they lie {} pixels and more from its centre), so every pixel \
             would be black; widen the filter or use an odd number of samples per axis",
            scene.filter,
            nearest_sample_offset(n)
        );
    }
    let pool = thread_pool(settings.threads, scene.max_depth)?;
    let threads = pool.current_num_threads();
    // A render may cast `max_rays` rays; the integrator stops at the first one past that.
    let whitted = Whitted::new(scene, accel, policy).with_ray_cap(max_rays.saturating_add(1));
    let estimate = pool.install(|| budget::estimate(&whitted, scene.max_depth, window, n, threads));
    if estimate.projected_rays > max_rays {
        anyhow::bail!(
            "refusing to render: {}, more than the limit of {:.3e} rays; lower max_depth \
             (a dielectric splits every path in two at each bounce), the samples or the image \
             size, or raise the limit with --max-rays N",
            estimate.describe(),
            max_rays as f64
        );
    }

    let filter = scene.filter;
    let tile_edge = match filter {
        Filter::Box => box_tile_edge(window, threads),
        Filter::Gaussian(_) | Filter::Tent(_) | Filter::Cubic(_) | Filter::Lanczos { .. } => {
            FILTERED_TILE
        }
    };
    let tiles_x = window.width.div_ceil(tile_edge);
    let tiles_y = window.height.div_ceil(tile_edge);
    let progress = if settings.progress {
        let pb = ProgressBar::new(u64::from(tiles_x * tiles_y));
        pb.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {wide_bar} {percent:>3}% eta {eta}",
            )
            .expect("static template"),
        );
        pb
    } else {
        ProgressBar::hidden()
    };

    // Rays cast by all tiles so far; a tile stops once they exceed `max_rays`.
    let spent = AtomicU64::new(0);
    let start = Instant::now();
    let tiles: Vec<(Vec<Vec3>, RayCounts)> = pool.install(|| {
        (0..tiles_x * tiles_y)
            .into_par_iter()
            .map(|tile| {
                let x0 = window.x + (tile % tiles_x) * tile_edge;
                let y0 = window.y + (tile / tiles_x) * tile_edge;
                let x1 = (x0 + tile_edge).min(window.x + window.width);
                let y1 = (y0 + tile_edge).min(window.y + window.height);
                let mut counts = RayCounts::default();
                let out = match filter {
                    Filter::Box => {
                        let mut out = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
                        let mut rows = RowBuffers::default();
                        for y in y0..y1 {
                            if spent.load(Ordering::Relaxed) > max_rays {
                                return (out, counts);
                            }
                            let before = counts.total();
                            pixel_row(&whitted, x0..x1, y, n, &mut counts, &mut rows, &mut out);
                            spent.fetch_add(counts.total() - before, Ordering::Relaxed);
                        }
                        out
                    }
                    Filter::Gaussian(_)
                    | Filter::Tent(_)
                    | Filter::Cubic(_)
                    | Filter::Lanczos { .. } => {
                        // The cap is checked per tile here: a filtered tile traces its samples
                        // (and its border's) in one pass.
                        if spent.load(Ordering::Relaxed) > max_rays {
                            return (Vec::new(), counts);
                        }
                        let before = counts.total();
                        let pixels = Rect { x0, x1, y0, y1 };
                        let out = filtered_tile(&whitted, &filter, pixels, n, &mut counts);
                        spent.fetch_add(counts.total() - before, Ordering::Relaxed);
                        out
                    }
                };
                progress.inc(1);
                crate::atomic::stop_point("tile", false);
                (out, counts)
            })
            .collect()
    });
    let render_seconds = start.elapsed().as_secs_f64();
    progress.finish_and_clear();
    let spent = spent.into_inner();
    if spent > max_rays {
        anyhow::bail!(
            "the render stopped after {:.3e} rays, its limit (--max-rays {max_rays}); the \
             estimate before it was {}",
            spent as f64,
            estimate.describe()
        );
    }

    let mut pixels = vec![Vec3::ZERO; (window.width * window.height) as usize];
    let mut rays = RayCounts::default();
    for (tile, (out, counts)) in tiles.iter().enumerate() {
        let tile = tile as u32;
        let x0 = (tile % tiles_x) * tile_edge;
        let y0 = (tile / tiles_x) * tile_edge;
        let w = (x0 + tile_edge).min(window.width) - x0;
        for (k, value) in out.iter().enumerate() {
            let (dx, dy) = (k as u32 % w, k as u32 / w);
            pixels[((y0 + dy) * window.width + x0 + dx) as usize] = *value;
        }
        rays.add(counts);
    }
    let mrays_per_second = rays.total() as f64 / render_seconds.max(1e-9) / 1e6;
    let stats = RenderStats {
        rays,
        render_seconds,
        mrays_per_second,
        threads,
    };
    Ok((
        Image {
            width: window.width,
            height: window.height,
            pixels,
        },
        stats,
        estimate,
    ))
}

/// The worker threads of a render: `threads` of them (`None`: one per core), each with a stack
/// deep enough for paths of `max_depth` specular bounces ([`limits::stack_bytes`]), since the
/// integrator recurses once per bounce.
///
/// # Errors
/// If `threads` exceeds [`limits::MAX_THREADS`], `max_depth` exceeds [`limits::MAX_DEPTH`], or
/// the threads cannot be started.
pub fn thread_pool(threads: Option<usize>, max_depth: u32) -> anyhow::Result<rayon::ThreadPool> {
    if let Some(t) = threads
        && t > limits::MAX_THREADS
    {
        anyhow::bail!(
            "--threads {t}: refray runs at most {} threads",
            limits::MAX_THREADS
        );
    }
    if max_depth > limits::MAX_DEPTH {
        anyhow::bail!(
            "max_depth {max_depth} exceeds refray's limit of {}",
            limits::MAX_DEPTH
        );
    }
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .stack_size(limits::stack_bytes(max_depth))
        .build()?)
}

/// The edge of a box-filtered tile of `window` rendered by `threads` threads: [`TILE`], halved
/// (down to [`MIN_TILE`]) while the window would have fewer than [`TILES_PER_THREAD`] tiles
/// per thread. A small image's few tiles differ in cost (a glass object in one, the background
/// in the next), and a thread that takes the last expensive one works on alone: 60×40 pixels
/// in 16-pixel tiles are 12 tiles, and two threads rendered the glass torus there only 1.6×
/// as fast as one. Which pixels a tile holds changes no pixel's value.
fn box_tile_edge(window: Window, threads: usize) -> u32 {
    let want = u64::from(TILES_PER_THREAD) * threads as u64;
    let tiles = |edge: u32| {
        u64::from(window.width.div_ceil(edge)) * u64::from(window.height.div_ceil(edge))
    };
    let mut edge = TILE;
    while edge > MIN_TILE && tiles(edge) < want {
        edge /= 2;
    }
    edge
}

/// Camera samples traced together by [`pixel_row`] (a multiple of the integrator's batch).
const ROW_CHUNK: usize = 256;

/// The buffers [`pixel_row`] reuses from row to row.
#[derive(Default)]
struct RowBuffers {
    /// Cell `c` of a pixel (row `c / N`, column `c % N`): its centre's offsets in x and in y.
    cell_x: Vec<f32>,
    cell_y: Vec<f32>,
    px: Vec<f32>,
    py: Vec<f32>,
    rays: RayLanes,
    t_max: Vec<f32>,
    radiance: Vec<Vec3>,
    sums: Vec<glam::DVec3>,
    trees: PathTrees,
}

/// Appends to `out` the box-filtered pixels `xs` of row `y`: each the mean radiance of its N×N
/// cell-centre samples, summed in f64 in sample order (row `j`, then column `i`). The samples
/// of neighbouring pixels are traced together ([`Whitted::camera_radiance_many`]), up to
/// [`ROW_CHUNK`] at a time; each pixel's sum is the same as one sample at a time.
fn pixel_row<P: Policy>(
    whitted: &Whitted<'_, P>,
    xs: std::ops::Range<u32>,
    y: u32,
    n: u32,
    counts: &mut RayCounts,
    buf: &mut RowBuffers,
    out: &mut Vec<Vec3>,
) {
    let per_pixel = (n * n) as usize;
    let samples = xs.len() * per_pixel;
    buf.sums.clear();
    buf.sums.resize(xs.len(), glam::DVec3::ZERO);
    // `cell_centre`'s offsets, made once per cell: a position is then one addition.
    buf.cell_x.clear();
    buf.cell_y.clear();
    for j in 0..n {
        for i in 0..n {
            buf.cell_x.push(cell_offset(i, n));
            buf.cell_y.push(cell_offset(j, n));
        }
    }
    let yf = y as f32;
    let mut s0 = 0;
    while s0 < samples {
        let s1 = (s0 + ROW_CHUNK).min(samples);
        buf.rays.clear();
        buf.t_max.clear();
        buf.px.resize(s1 - s0, 0.0);
        buf.py.resize(s1 - s0, 0.0);
        // Sample s is cell s % N² of pixel s / N²: the chunk's samples pixel by pixel.
        let (mut x, mut cell) = (xs.start + (s0 / per_pixel) as u32, s0 % per_pixel);
        let mut k = 0;
        while k < s1 - s0 {
            let m = (per_pixel - cell).min(s1 - s0 - k);
            let xf = x as f32;
            let (px, py) = (&mut buf.px[k..k + m], &mut buf.py[k..k + m]);
            let cells = cell..cell + m;
            for ((px, py), (&dx, &dy)) in px
                .iter_mut()
                .zip(py)
                .zip(buf.cell_x[cells.clone()].iter().zip(&buf.cell_y[cells]))
            {
                (*px, *py) = (xf + dx, yf + dy);
            }
            (k, cell, x) = (k + m, 0, x + 1);
        }
        whitted
            .scene
            .camera
            .generate_rays(&buf.px, &buf.py, &mut buf.rays, &mut buf.t_max);
        buf.radiance.clear();
        buf.radiance.resize(s1 - s0, Vec3::ZERO);
        whitted.camera_radiance_many(
            buf.rays.slice(),
            &buf.t_max,
            counts,
            &mut buf.radiance,
            &mut buf.trees,
        );
        // Each pixel's sum is carried in a register while its samples last.
        let (mut pixel, mut cell) = (s0 / per_pixel, s0 % per_pixel);
        let mut sum = buf.sums[pixel];
        for l in &buf.radiance {
            sum += l.as_dvec3();
            cell += 1;
            if cell == per_pixel {
                buf.sums[pixel] = sum;
                cell = 0;
                pixel += 1;
                sum = buf.sums.get(pixel).copied().unwrap_or_default();
            }
        }
        if cell > 0 {
            buf.sums[pixel] = sum;
        }
        s0 = s1;
    }
    out.extend(
        buf.sums
            .iter()
            .map(|sum| (*sum / f64::from(n * n)).as_vec3()),
    );
}

/// How far from a pixel's centre its nearest sample lies along an axis with N×N samples: 0 for
/// an odd N, `1/2N` for an even one.
fn nearest_sample_offset(n: u32) -> f32 {
    (0..n)
        .map(|i| (0.5 - cell_offset(i, n)).abs())
        .fold(f32::INFINITY, f32::min)
}

/// Pixels `[x0, x1) × [y0, y1)` of the full film.
#[derive(Clone, Copy)]
struct Rect {
    x0: u32,
    x1: u32,
    y0: u32,
    y1: u32,
}

/// The filtered pixels of `tile`, row-major: each `Σ w·L / Σ w` over the samples within the
/// filter's reach (0 if no sample has weight), the samples traced once for the whole tile.
/// The samples are those of the film's pixels and of the scene's `sample_border` pixels beyond
/// each edge of the film (none without Mitsuba's `sample_border`).
fn filtered_tile<P: Policy>(
    whitted: &Whitted<'_, P>,
    filter: &Filter,
    tile: Rect,
    n: u32,
    counts: &mut RayCounts,
) -> Vec<Vec3> {
    let cam = &whitted.scene.camera;
    let reach = i64::from(filter.reach());
    let border = i64::from(whitted.scene.sample_border);
    // The pixels whose samples reach the tile, on the film and its sampled border: `[q0, q1)`
    // along each axis, in signed pixel coordinates (the border lies at negative ones too).
    let source = |p0: u32, p1: u32, size: u32| -> (i64, i64) {
        (
            (i64::from(p0) - reach).max(-border),
            (i64::from(p1) + reach).min(i64::from(size) + border),
        )
    };
    let (sx0, sx1) = source(tile.x0, tile.x1, cam.width);
    let (sy0, sy1) = source(tile.y0, tile.y1, cam.height);
    let n64 = i64::from(n);
    let cols = ((sx1 - sx0) * n64) as usize;
    let rows = ((sy1 - sy0) * n64) as usize;
    // Sample (column c, row r) of the grid is cell (c % N, r % N) of pixel
    // (sx0 + c / N, sy0 + r / N).
    let mut radiance = vec![Vec3::ZERO; cols * rows];
    let (mut rays, mut t_maxes) = (RayLanes::default(), Vec::with_capacity(cols));
    let (mut sxs, mut sys) = (Vec::with_capacity(cols), Vec::with_capacity(cols));
    let mut trees = PathTrees::default();
    for (r, line) in radiance.chunks_mut(cols).enumerate() {
        let r = r as i64;
        rays.clear();
        t_maxes.clear();
        sxs.clear();
        sys.clear();
        for c in 0..cols as i64 {
            let (sx, sy) = cell_centre_at(
                sx0 + c / n64,
                sy0 + r / n64,
                (c % n64) as u32,
                (r % n64) as u32,
                n,
            );
            sxs.push(sx);
            sys.push(sy);
        }
        cam.generate_rays(&sxs, &sys, &mut rays, &mut t_maxes);
        whitted.camera_radiance_many(rays.slice(), &t_maxes, counts, line, &mut trees);
    }
    // Per axis, the weight of each sample column (row) in each pixel column (row) of the tile.
    let axis_weights = |p0: u32, p1: u32, q0: i64, count: usize| -> Vec<f32> {
        let mut w = Vec::with_capacity((p1 - p0) as usize * count);
        for p in p0..p1 {
            for k in 0..count as i64 {
                let (s, _) = cell_centre_at(q0 + k / n64, 0, (k % n64) as u32, 0, n);
                w.push(filter.weight(p, s));
            }
        }
        w
    };
    let wx = axis_weights(tile.x0, tile.x1, sx0, cols);
    let wy = axis_weights(tile.y0, tile.y1, sy0, rows);
    // The sample columns (rows) of the pixels within reach of pixel p: a range of the grid.
    let span = |p: u32, q0: i64, q1: i64| -> std::ops::Range<usize> {
        let lo = (i64::from(p) - reach).max(q0) - q0;
        let hi = (i64::from(p) + reach + 1).min(q1) - q0;
        (lo * n64) as usize..(hi * n64) as usize
    };

    let mut out = Vec::with_capacity(((tile.x1 - tile.x0) * (tile.y1 - tile.y0)) as usize);
    for y in tile.y0..tile.y1 {
        let wy_row = &wy[(y - tile.y0) as usize * rows..][..rows];
        for x in tile.x0..tile.x1 {
            let wx_row = &wx[(x - tile.x0) as usize * cols..][..cols];
            let mut sum = glam::DVec3::ZERO;
            let mut weight_sum = 0.0f64;
            for r in span(y, sy0, sy1) {
                if wy_row[r] == 0.0 {
                    continue;
                }
                let line = &radiance[r * cols..][..cols];
                for c in span(x, sx0, sx1) {
                    if wx_row[c] == 0.0 {
                        continue;
                    }
                    // The product of two f32 weights is exact in f64.
                    let w = f64::from(wy_row[r]) * f64::from(wx_row[c]);
                    sum += line[c].as_dvec3() * w;
                    weight_sum += w;
                }
            }
            // A negative sum (negative lobes) divides too, as Mitsuba's `develop`.
            out.push(if weight_sum != 0.0 {
                (sum / weight_sum).as_vec3()
            } else {
                Vec3::ZERO
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window(width: u32, height: u32) -> Window {
        Window {
            x: 0,
            y: 0,
            width,
            height,
        }
    }

    #[test]
    fn small_images_are_split_into_smaller_tiles() {
        // 960×640 and 320×213 keep 16-pixel tiles (2400 and 280 of them).
        assert_eq!(box_tile_edge(window(960, 640), 2), 16);
        assert_eq!(box_tile_edge(window(320, 213), 2), 16);
        // 160×107 in 16-pixel tiles is 70 tiles: enough for 2 threads, not for 8.
        assert_eq!(box_tile_edge(window(160, 107), 2), 16);
        assert_eq!(box_tile_edge(window(160, 107), 8), 8);
        // 60×40: 12 tiles of 16, 40 of 8.
        assert_eq!(box_tile_edge(window(60, 40), 1), 8);
        assert_eq!(box_tile_edge(window(60, 40), 2), 8);
        assert_eq!(box_tile_edge(window(60, 40), 4), 4);
        // Never below 4 pixels, however small the image or many the threads.
        assert_eq!(box_tile_edge(window(1, 1), 64), MIN_TILE);
        assert_eq!(box_tile_edge(window(5000, 3), 1000), MIN_TILE);
    }
}
