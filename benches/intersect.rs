//! Intersector throughput: Mrays/s of brute force and the BVH on a hand-built seed room
//! (17 primitives) and on generated tori of ~100k and ~1M triangles, with camera and random
//! rays, on 1 and 2 threads; and BVH build times. Every figure is the median of several runs.
//!
//! `cargo bench --bench intersect [-- --runs N --threads 1,2 --small]`
//! (`--small` skips the 1M-triangle mesh).

use std::time::Instant;

use glam::Vec3;
use rayon::prelude::*;
use refray::accel::Intersector;
use refray::accel::brute::Brute;
use refray::accel::bvh::Bvh;
use refray::ray::Ray;
use refray::shape::{Primitive, Sphere, Triangle};
use refray::testing::median;

/// xorshift64*: a fixed, dependency-free stream of uniform numbers in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40) as f32 / (1u64 << 24) as f32
    }
    fn dir(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.next(), self.next(), self.next()) * 2.0 - 1.0;
            let l = v.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return v / l.sqrt();
            }
        }
    }
}

fn quad(prims: &mut Vec<Primitive>, a: Vec3, b: Vec3, c: Vec3, d: Vec3) {
    prims.push(Primitive::Triangle(Triangle { p: [a, b, c] }));
    prims.push(Primitive::Triangle(Triangle { p: [a, c, d] }));
}

/// The seed room: five walls (x ∈ [−15, 15], y ∈ [−10, 10], z ∈ [−30, 0]) as 10 triangles,
/// three radius-2 spheres and a tetrahedron: 17 primitives.
fn seed_room() -> Vec<Primitive> {
    let mut p = Vec::new();
    let v = |x, y, z| Vec3::new(x, y, z);
    quad(
        &mut p,
        v(-15., -10., 0.),
        v(-15., -10., -30.),
        v(-15., 10., -30.),
        v(-15., 10., 0.),
    ); // left
    quad(
        &mut p,
        v(15., -10., 0.),
        v(15., 10., 0.),
        v(15., 10., -30.),
        v(15., -10., -30.),
    ); // right
    quad(
        &mut p,
        v(-15., -10., 0.),
        v(15., -10., 0.),
        v(15., -10., -30.),
        v(-15., -10., -30.),
    ); // floor
    quad(
        &mut p,
        v(-15., 10., 0.),
        v(-15., 10., -30.),
        v(15., 10., -30.),
        v(15., 10., 0.),
    ); // ceiling
    quad(
        &mut p,
        v(-15., -10., -30.),
        v(15., -10., -30.),
        v(15., 10., -30.),
        v(-15., 10., -30.),
    ); // back
    for c in [v(0., -8., -15.), v(-8., -8., -20.), v(8., -8., -20.)] {
        p.push(Primitive::Sphere(Sphere {
            center: c,
            radius: 2.0,
        }));
    }
    let t = [
        v(2., 0., -25.),
        v(7., -10., -25.),
        v(2., -10., -20.),
        v(-3., -10., -25.),
    ];
    for [a, b, c] in [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]] {
        p.push(Primitive::Triangle(Triangle {
            p: [t[a], t[b], t[c]],
        }));
    }
    p
}

/// A noisy torus (R = 1, r = 0.35) of 2·n² triangles.
fn torus(n: usize) -> Vec<Primitive> {
    let tau = std::f32::consts::TAU;
    let p = |i: usize, j: usize| {
        let (u, v) = (
            (i % n) as f32 / n as f32 * tau,
            (j % n) as f32 / n as f32 * tau,
        );
        let r = 0.35 * (1.0 + 0.03 * (17.0 * u).sin() * (11.0 * v).cos());
        Vec3::new(
            (1.0 + r * v.cos()) * u.cos(),
            r * v.sin(),
            (1.0 + r * v.cos()) * u.sin(),
        )
    };
    let mut prims = Vec::with_capacity(2 * n * n);
    for i in 0..n {
        for j in 0..n {
            quad(
                &mut prims,
                p(i, j),
                p(i, j + 1),
                p(i + 1, j + 1),
                p(i + 1, j),
            );
        }
    }
    prims
}

/// Pinhole camera rays through a `w`×`h` grid, vertical field of view `fov_y` degrees.
fn camera_rays(o: Vec3, target: Vec3, fov_y: f32, w: usize, h: usize) -> Vec<Ray> {
    let dir = (target - o).normalize();
    let right = dir.cross(Vec3::Y).normalize();
    let up = right.cross(dir);
    let th = (fov_y.to_radians() / 2.0).tan();
    let tw = th * w as f32 / h as f32;
    let mut rays = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let sx = (2.0 * (x as f32 + 0.5) / w as f32 - 1.0) * tw;
            let sy = (1.0 - 2.0 * (y as f32 + 0.5) / h as f32) * th;
            rays.push(Ray::new(o, (dir + sx * right + sy * up).normalize()));
        }
    }
    rays
}

/// Rays from uniform points of the box `[lo, hi]` in uniform directions.
fn random_rays(lo: Vec3, hi: Vec3, n: usize, seed: u64) -> Vec<Ray> {
    let mut rng = Rng(seed);
    (0..n)
        .map(|_| {
            let o = lo + (hi - lo) * Vec3::new(rng.next(), rng.next(), rng.next());
            Ray::new(o, rng.dir())
        })
        .collect()
}

/// CPU time the pool's threads have run so far, in seconds (Linux `schedstat`), so a rate can
/// also be given per CPU-second, which other load on a shared machine barely changes.
fn pool_cpu_seconds(pool: &rayon::ThreadPool) -> f64 {
    let ns: Vec<u64> = pool.broadcast(|_| {
        std::fs::read_to_string("/proc/thread-self/schedstat")
            .ok()
            .and_then(|s| s.split_whitespace().next()?.parse().ok())
            .unwrap_or(0)
    });
    ns.iter().sum::<u64>() as f64 * 1e-9
}

/// Median Mrays/s of `intersect` over `rays` (wall clock, and per CPU-second of the pool's
/// threads), and the number of hits.
fn throughput(
    accel: &dyn Intersector,
    rays: &[Ray],
    pool: &rayon::ThreadPool,
    runs: usize,
) -> (f64, f64, usize) {
    let mut rates = Vec::new();
    let mut cpu_rates = Vec::new();
    let mut hits = 0;
    for _ in 0..runs {
        let cpu = pool_cpu_seconds(pool);
        let start = Instant::now();
        hits = pool.install(|| {
            rays.par_chunks(1024)
                .map(|c| {
                    c.iter()
                        .filter(|r| accel.intersect(r, f32::INFINITY).is_some())
                        .count()
                })
                .sum()
        });
        rates.push(rays.len() as f64 / start.elapsed().as_secs_f64() / 1e6);
        cpu_rates.push(rays.len() as f64 / (pool_cpu_seconds(pool) - cpu) / 1e6);
    }
    (median(&mut rates), median(&mut cpu_rates), hits)
}

fn main() {
    let mut runs = 5usize;
    let mut threads = vec![1usize, 2];
    let mut small = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--runs" => runs = args.next().expect("--runs N").parse().expect("--runs N"),
            "--threads" => {
                threads = args
                    .next()
                    .expect("--threads 1,2")
                    .split(',')
                    .map(|t| t.parse().expect("thread count"))
                    .collect();
            }
            "--small" => small = true,
            _ => {} // cargo bench passes --bench
        }
    }
    let pools: Vec<_> = threads
        .iter()
        .map(|&t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .expect("thread pool")
        })
        .collect();
    println!(
        "intersect throughput, median of {runs} runs: Mrays/s (wall clock), Mrays per CPU-second, hit fraction"
    );
    println!(
        "{:<34} {:>7} {:>8} {:>9} {:>9} {:>6}",
        "scene / rays", "accel", "threads", "Mrays/s", "per CPU-s", "hits"
    );

    let room = seed_room();
    let room_sets = [
        (
            "seed room (17), camera 960×640",
            camera_rays(Vec3::ZERO, -Vec3::Z, 75.0, 960, 640),
        ),
        (
            "seed room (17), random inside",
            random_rays(
                Vec3::new(-14.0, -9.0, -29.0),
                Vec3::new(14.0, 9.0, -1.0),
                614_400,
                1,
            ),
        ),
    ];
    let brute = Brute::new(&room);
    let bvh = Bvh::new(&room);
    for (name, rays) in &room_sets {
        for (accel_name, accel) in [("brute", &brute as &dyn Intersector), ("bvh", &bvh)] {
            for (t, pool) in threads.iter().zip(&pools) {
                let (rate, cpu_rate, hits) = throughput(accel, rays, pool, runs);
                let hits = hits as f64 / rays.len() as f64;
                println!(
                    "{name:<34} {accel_name:>7} {t:>8} {rate:>9.2} {cpu_rate:>9.2} {hits:>6.2}"
                );
            }
        }
    }

    let sizes: &[usize] = if small { &[224] } else { &[224, 707] };
    for &n in sizes {
        let mesh = torus(n);
        let label = format!("torus {}k tris", mesh.len() / 1000);
        for (t, pool) in threads.iter().zip(&pools) {
            let mut times: Vec<f64> = (0..3)
                .map(|_| {
                    let start = Instant::now();
                    let b = pool.install(|| Bvh::new(&mesh));
                    std::hint::black_box(&b);
                    start.elapsed().as_secs_f64()
                })
                .collect();
            let s = median(&mut times);
            println!(
                "{label:<34} build {t} threads: {:.3} s ({:.1} M tris/s)",
                s,
                mesh.len() as f64 / s / 1e6
            );
        }
        let bvh = Bvh::new(&mesh);
        println!(
            "{label:<34} {} nodes, depth {}",
            bvh.node_count(),
            bvh.depth()
        );
        let sets = [
            (
                format!("{label}, camera 512²"),
                camera_rays(Vec3::new(0.0, 1.8, 2.6), Vec3::ZERO, 50.0, 512, 512),
            ),
            (
                format!("{label}, random"),
                random_rays(
                    Vec3::new(-1.4, -0.4, -1.4),
                    Vec3::new(1.4, 0.4, 1.4),
                    262_144,
                    2,
                ),
            ),
        ];
        for (name, rays) in &sets {
            for (t, pool) in threads.iter().zip(&pools) {
                let (rate, cpu_rate, hits) = throughput(&bvh, rays, pool, runs);
                let hits = hits as f64 / rays.len() as f64;
                println!(
                    "{name:<34} {:>7} {t:>8} {rate:>9.2} {cpu_rate:>9.2} {hits:>6.2}",
                    "bvh"
                );
            }
        }
    }
}
