//! Turning a scene into pixels: N×N cell-centre samples per pixel, box-filtered, in parallel tiles.
//!
//! Pixel (x, y) is the mean of the radiance of the camera rays through raster positions
//! `(x + (i + ½)/N, y + (j + ½)/N)`, i, j ∈ 0..N, summed in a fixed order in f64 — Mitsuba's box
//! filter with its non-jittered stratified sampler. Each pixel depends on nothing but its own
//! samples, so the image is bit-identical for every thread count and tile order.

use std::time::Instant;

use glam::Vec3;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use crate::accel::Intersector;
use crate::integrator::{Policy, RayCounts, Robust, Whitted};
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

/// Renders `scene` through `accel` with the transport policy `policy`.
///
/// # Errors
/// If the thread pool cannot be created.
pub fn render_with<P: Policy>(
    scene: &Scene,
    accel: &dyn Intersector,
    settings: &RenderSettings,
    policy: P,
) -> anyhow::Result<(Image, RenderStats)> {
    let cam = &scene.camera;
    let window = settings.window.unwrap_or(Window {
        x: 0,
        y: 0,
        width: cam.width,
        height: cam.height,
    });
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads.unwrap_or(0))
        .build()?;
    let threads = pool.current_num_threads();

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

    let whitted = Whitted::new(scene, accel, policy);
    let n = settings.samples_per_axis.max(1);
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
                        out.push(pixel(&whitted, x, y, n, &mut counts));
                    }
                }
                progress.inc(1);
                (out, counts)
            })
            .collect()
    });
    let render_seconds = start.elapsed().as_secs_f64();
    progress.finish_and_clear();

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
    ))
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
