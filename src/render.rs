//! Turning a scene into pixels: N×N cell-centre samples per pixel, box-filtered, in parallel tiles.
//!
//! Pixel (x, y) is the mean of the radiance of the camera rays through raster positions
//! `(x + (i + ½)/N, y + (j + ½)/N)`, i, j ∈ 0..N, summed in a fixed order in f64 — Mitsuba's box
//! filter with its non-jittered stratified sampler. Each pixel depends on nothing but its own
//! samples, so the image is bit-identical for every thread count and tile order.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use glam::Vec3;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use crate::accel::Intersector;
use crate::budget::{self, WorkEstimate};
use crate::integrator::{Policy, RayCounts, Robust, Whitted};
use crate::limits;
use crate::scene::Scene;

/// Edge length of the square tiles the image is split into for parallel work.
const TILE: u32 = 16;

/// A pixel rectangle `[x, x + width) × [y, y + height)` of the full image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Window {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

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
    let pool = thread_pool(settings.threads, scene.max_depth)?;
    let threads = pool.current_num_threads();
    // A render may cast `max_rays` rays; the integrator stops at the first one past that.
    let whitted = Whitted::new(scene, accel, policy).with_ray_cap(max_rays.saturating_add(1));
    let n = settings.samples_per_axis.max(1);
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

    let tiles_x = window.width.div_ceil(TILE);
    let tiles_y = window.height.div_ceil(TILE);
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
                let x0 = window.x + (tile % tiles_x) * TILE;
                let y0 = window.y + (tile / tiles_x) * TILE;
                let x1 = (x0 + TILE).min(window.x + window.width);
                let y1 = (y0 + TILE).min(window.y + window.height);
                let mut counts = RayCounts::default();
                let mut out = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
                for y in y0..y1 {
                    for x in x0..x1 {
                        if spent.load(Ordering::Relaxed) > max_rays {
                            return (out, counts);
                        }
                        let before = counts.total();
                        out.push(pixel(&whitted, x, y, n, &mut counts));
                        spent.fetch_add(counts.total() - before, Ordering::Relaxed);
                    }
                }
                progress.inc(1);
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
        let x0 = (tile % tiles_x) * TILE;
        let y0 = (tile / tiles_x) * TILE;
        let w = (x0 + TILE).min(window.width) - x0;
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

/// The raster position of camera sample (i, j) of pixel (x, y) with N×N samples:
/// `(x + (i + ½)/N, y + (j + ½)/N)`, computed in f32 as `x + (i + ½)·(1/N)`, the operations of
/// Mitsuba's non-jittered stratified sampler (`validation/mitsuba_whitted.py` traces the same
/// positions; the validation's exact check fails if the two ever differ).
#[must_use]
pub fn cell_centre(x: u32, y: u32, i: u32, j: u32, n: u32) -> (f32, f32) {
    let inv_n = 1.0 / n as f32;
    (
        x as f32 + (i as f32 + 0.5) * inv_n,
        y as f32 + (j as f32 + 0.5) * inv_n,
    )
}

/// The box-filtered mean radiance of pixel (x, y) over N×N cell-centre samples.
fn pixel<P: Policy>(
    whitted: &Whitted<'_, P>,
    x: u32,
    y: u32,
    n: u32,
    counts: &mut RayCounts,
) -> Vec3 {
    let mut sum = glam::DVec3::ZERO;
    for j in 0..n {
        for i in 0..n {
            let (px, py) = cell_centre(x, y, i, j, n);
            let (ray, t_max) = whitted.scene.camera.generate_ray(px, py);
            sum += whitted.camera_radiance(&ray, t_max, counts).as_dvec3();
        }
    }
    (sum / f64::from(n * n)).as_vec3()
}
