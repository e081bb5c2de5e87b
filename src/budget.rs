//! How much work a render will be, estimated before it starts, so that a scene whose dielectric
//! splitting asks for 2⁶⁴ rays is refused with the figures instead of running for ever.
//!
//! The estimate traces a sparse, evenly spread subset of the render's camera samples with the
//! real integrator, counting rays, within a fixed budget of its own ([`ESTIMATE_RAYS`]):
//! - if the subset fits, the render's rays are its mean per sample times the number of samples
//!   (exact for the subset, an estimate for the rest);
//! - if it does not, the subset is traced at depths 1, 2, 4, … below `max_depth` while it fits,
//!   and the rays cast at the deepest level (the difference between depths d and d − 1) are
//!   extrapolated as a geometric series to `max_depth`: a constant level count (mirrors) grows
//!   linearly, a doubling one (glass splitting in two) exponentially.
//!
//! The time is projected from the rate the estimate itself measured on one thread, divided by
//! the render's threads. The ray counts are deterministic; the time is not.

use std::time::Instant;

use crate::film::{Window, cell_centre};
use crate::integrator::{PathTrees, Policy, RayCounts, Whitted};
use crate::ray::RayLanes;

/// Camera samples the estimate traces at most (spread evenly over the render's samples).
pub const ESTIMATE_SAMPLES: u64 = 4096;

/// Camera samples the estimate traces together (as a render traces a row's).
const ESTIMATE_CHUNK: usize = 64;

/// Rays the estimate may cast in one trace of its samples: 2²² ≈ 4 M, a fraction of a second.
pub const ESTIMATE_RAYS: u64 = 1 << 22;

/// What the estimate found; recorded in the render's JSON sidecar.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WorkEstimate {
    /// Camera samples the render will trace (pixels × samples per pixel).
    pub samples: u64,
    /// Camera samples the estimate traced.
    pub samples_traced: u64,
    /// Rays the estimate cast, all traces together.
    pub rays_traced: u64,
    /// The rays the render is projected to cast (saturating at `u64::MAX`).
    pub projected_rays: u64,
    /// Whether the subset did not fit the estimate's budget at `max_depth`, so that
    /// `projected_rays` is extrapolated from shallower depths.
    pub extrapolated: bool,
    /// `projected_rays` at the estimate's own rate on the render's threads, in seconds.
    pub projected_seconds: f64,
}

impl WorkEstimate {
    /// The estimate in words, for messages: rays, how they were found (with the rays the
    /// estimate itself traced), and the projected time.
    #[must_use]
    pub fn describe(&self) -> String {
        format!(
            "about {:.3e} rays, {} from {} of its {} camera samples ({} rays traced); \
             projected time {}",
            self.projected_rays as f64,
            if self.extrapolated {
                "extrapolated to max_depth"
            } else {
                "estimated"
            },
            self.samples_traced,
            self.samples,
            self.rays_traced,
            human_seconds(self.projected_seconds)
        )
    }
}

/// `s` seconds as a person reads them (`"3.2 s"`, `"4.1 hours"`, `"2.3e12 years"`).
fn human_seconds(s: f64) -> String {
    const MINUTE: f64 = 60.0;
    const HOUR: f64 = 3600.0;
    const DAY: f64 = 86_400.0;
    const YEAR: f64 = 365.25 * DAY;
    match s {
        s if s < MINUTE => format!("{s:.1} s"),
        s if s < HOUR => format!("{:.1} minutes", s / MINUTE),
        s if s < DAY => format!("{:.1} hours", s / HOUR),
        s if s < YEAR => format!("{:.1} days", s / DAY),
        s => format!("{:.2e} years", s / YEAR),
    }
}

/// Estimates the rays of rendering `window` with N×N samples per pixel through `whitted` (whose
/// `max_depth` is the scene's), on `threads` threads. Runs on the calling thread, whose stack
/// must hold `max_depth` bounces (call it inside the render's pool).
#[must_use]
pub fn estimate<P: Policy + Clone>(
    whitted: &Whitted<'_, P>,
    max_depth: u32,
    window: Window,
    n: u32,
    threads: usize,
) -> WorkEstimate {
    let per_pixel = u64::from(n) * u64::from(n);
    let samples = u64::from(window.width) * u64::from(window.height) * per_pixel;
    let traced = samples.min(ESTIMATE_SAMPLES);
    // Sample k of `traced` is the centre of the k-th of `traced` equal runs of the render's
    // samples, numbered pixel by pixel (rows of the window) and cell by cell within a pixel.
    let sample = |k: u64| -> (u32, u32, u32, u32) {
        let index =
            ((2 * u128::from(k) + 1) * u128::from(samples) / (2 * u128::from(traced))) as u64;
        let (pixel, cell) = (index / per_pixel, index % per_pixel);
        let w = u64::from(window.width);
        (
            window.x + (pixel % w) as u32,
            window.y + (pixel / w) as u32,
            (cell % u64::from(n)) as u32,
            (cell / u64::from(n)) as u32,
        )
    };
    let start = Instant::now();
    let mut rays_traced = 0;
    // The rays of the subset at `depth`, or `None` if it needs more than the budget.
    let mut trace = |depth: u32| -> Option<u64> {
        let capped = whitted
            .clone()
            .with_max_depth(depth)
            .with_ray_cap(ESTIMATE_RAYS);
        let mut counts = RayCounts::default();
        // Traced together as a render traces them, a chunk at a time, the budget checked
        // after each chunk (the ray cap stops a chunk's paths splitting past it).
        let (mut rays, mut t_maxes, mut out) = (RayLanes::default(), Vec::new(), Vec::new());
        let mut trees = PathTrees::default();
        for first in (0..traced).step_by(ESTIMATE_CHUNK) {
            rays.clear();
            t_maxes.clear();
            for k in first..traced.min(first + ESTIMATE_CHUNK as u64) {
                let (x, y, i, j) = sample(k);
                let (px, py) = cell_centre(x, y, i, j, n);
                let (ray, t_max) = capped.scene.camera.generate_ray(px, py);
                rays.push(ray);
                t_maxes.push(t_max);
            }
            out.resize(rays.len(), glam::Vec3::ZERO);
            capped.camera_radiance_many(rays.slice(), &t_maxes, &mut counts, &mut out, &mut trees);
            if counts.total() >= ESTIMATE_RAYS {
                rays_traced += counts.total();
                return None;
            }
        }
        rays_traced += counts.total();
        Some(counts.total())
    };
    let scale = |rays: f64| rays * samples as f64 / traced as f64;

    let (projected, extrapolated) = match trace(max_depth) {
        Some(rays) => (scale(rays as f64), false),
        None => {
            // (depth, rays at that depth, rays cast at its deepest level)
            let mut levels: Vec<(u32, u64, u64)> = Vec::new();
            let mut depth = 1;
            while depth < max_depth {
                let (Some(shallower), Some(rays)) = (trace(depth - 1), trace(depth)) else {
                    break;
                };
                levels.push((depth, rays, rays - shallower));
                depth *= 2;
            }
            (scale(extrapolate(&levels, max_depth)), true)
        }
    };
    let seconds = start.elapsed().as_secs_f64().max(1e-9);
    let rate = rays_traced as f64 / seconds;
    WorkEstimate {
        samples,
        samples_traced: traced,
        rays_traced,
        projected_rays: if projected >= u64::MAX as f64 {
            u64::MAX
        } else {
            projected as u64
        },
        extrapolated,
        projected_seconds: projected / (rate * threads.max(1) as f64),
    }
}

/// The rays of the subset at `max_depth`, from `(depth, rays, rays at the deepest level)` at
/// increasing depths below it: the deepest level's count continued as a geometric series whose
/// ratio per level is the growth between the last two measured levels (1 if unknown, which is
/// then a lower bound). With nothing measured, the budget itself is the lower bound.
fn extrapolate(levels: &[(u32, u64, u64)], max_depth: u32) -> f64 {
    let Some(&(d2, rays, level2)) = levels.last() else {
        return ESTIMATE_RAYS as f64;
    };
    let ratio = match levels.len().checked_sub(2).map(|i| levels[i]) {
        Some((d1, _, level1)) if level1 > 0 && level2 > 0 => {
            (level2 as f64 / level1 as f64).powf(1.0 / f64::from(d2 - d1))
        }
        _ => 1.0,
    };
    let remaining = f64::from(max_depth - d2);
    let series = if (ratio - 1.0).abs() < 1e-12 {
        remaining
    } else {
        // Σ_{k=1..m} r^k
        ratio * (ratio.powf(remaining) - 1.0) / (ratio - 1.0)
    };
    (rays as f64 + level2 as f64 * series).max(ESTIMATE_RAYS as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_level_count_grows_linearly() {
        // 10⁵ rays per level, measured up to depth 4, continued to 1000.
        let levels = [
            (1, 200_000, 100_000),
            (2, 300_000, 100_000),
            (4, 500_000, 100_000),
        ];
        assert_eq!(extrapolate(&levels, 1000).round(), 100_100_000.0);
    }

    #[test]
    fn the_extrapolation_never_falls_below_the_budget_that_was_exceeded() {
        assert_eq!(extrapolate(&[], 64), ESTIMATE_RAYS as f64);
        assert_eq!(extrapolate(&[(1, 10, 5)], 3), ESTIMATE_RAYS as f64);
    }

    #[test]
    fn a_doubling_level_count_grows_exponentially() {
        let levels = [(2, 7, 4), (4, 31, 16)];
        // levels 5..=30 add 16·(2 + 4 + … + 2²⁶) = 16·(2²⁷ − 2)
        let rays = extrapolate(&levels, 30);
        let expected = 31.0 + 16.0 * f64::from((1u32 << 27) - 2);
        assert!(
            (rays - expected).abs() < 1e-9 * expected,
            "{rays} vs {expected}"
        );
        assert!(extrapolate(&levels, 64) > 1e19);
    }
}
