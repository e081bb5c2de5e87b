//! Intersector throughput: Mrays/s (closest hit) for brute force, the native BVH and Embree, on
//! the seed room and on ~100k- and ~1M-triangle meshes, with 1 and 2 threads; medians of runs.
//!
//! `cargo run --release --features embree --example accel_bench [runs] [scene filter]` prints a
//! Markdown table; each cell is Mrays/s of wall time, and in brackets Mrays per CPU-second of the
//! tracing threads, which other load on a shared machine barely changes.
//! Brute force (and anything as slow) traces a shorter prefix of the same rays on big meshes.

use std::time::Instant;

use glam::Vec3;
use refray::accel::{AccelKind, Intersector, build};
use refray::ray::Ray;
use refray::shape::{Aabb, Primitive, Sphere, Triangle};

/// SplitMix64.
struct Rng(u64);

impl Rng {
    fn next_f32(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next_f32()
    }
    fn dir(&mut self) -> Vec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f32::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    }
}

fn quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> [Primitive; 2] {
    [
        Primitive::Triangle(Triangle { p: [a, b, c] }),
        Primitive::Triangle(Triangle { p: [a, c, d] }),
    ]
}

fn seed_room() -> Vec<Primitive> {
    let (x0, x1, y0, y1, z0, z1) = (-15.0, 15.0, -10.0, 10.0, -30.0, 30.0);
    let v = Vec3::new;
    let mut prims = Vec::new();
    prims.extend(quad(
        v(x0, y0, z0),
        v(x0, y0, z1),
        v(x0, y1, z1),
        v(x0, y1, z0),
    ));
    prims.extend(quad(
        v(x1, y0, z0),
        v(x1, y1, z0),
        v(x1, y1, z1),
        v(x1, y0, z1),
    ));
    prims.extend(quad(
        v(x0, y0, z0),
        v(x1, y0, z0),
        v(x1, y0, z1),
        v(x0, y0, z1),
    ));
    prims.extend(quad(
        v(x0, y1, z0),
        v(x0, y1, z1),
        v(x1, y1, z1),
        v(x1, y1, z0),
    ));
    prims.extend(quad(
        v(x0, y0, z0),
        v(x0, y1, z0),
        v(x1, y1, z0),
        v(x1, y0, z0),
    ));
    prims.extend(quad(
        v(x0, y0, z1),
        v(x1, y0, z1),
        v(x1, y1, z1),
        v(x0, y1, z1),
    ));
    for c in [
        v(0.0, -8.0, -15.0),
        v(-8.0, -8.0, -20.0),
        v(8.0, -8.0, -20.0),
    ] {
        prims.push(Primitive::Sphere(Sphere {
            center: c,
            radius: 2.0,
        }));
    }
    let t = [
        v(2.0, 0.0, -25.0),
        v(7.0, -10.0, -25.0),
        v(2.0, -10.0, -20.0),
        v(-3.0, -10.0, -25.0),
    ];
    for [a, b, c] in [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]] {
        prims.push(Primitive::Triangle(Triangle {
            p: [t[a], t[b], t[c]],
        }));
    }
    prims
}

/// A bumpy torus (R = 10, r = 3) of `2·n·m` triangles.
fn noisy_torus(n: u32, m: u32) -> Vec<Primitive> {
    let vertex = |i: u32, j: u32| {
        let (i, j) = (i % n, j % m);
        let r = 3.0 * (1.0 + 0.05 * (Rng(u64::from(i) << 32 | u64::from(j)).next_f32() - 0.5));
        let (u, v) = (
            i as f32 / n as f32 * std::f32::consts::TAU,
            j as f32 / m as f32 * std::f32::consts::TAU,
        );
        Vec3::new(
            (10.0 + r * v.cos()) * u.cos(),
            r * v.sin(),
            (10.0 + r * v.cos()) * u.sin(),
        )
    };
    let mut prims = Vec::with_capacity((2 * n * m) as usize);
    for i in 0..n {
        for j in 0..m {
            prims.extend(quad(
                vertex(i, j),
                vertex(i, j + 1),
                vertex(i + 1, j + 1),
                vertex(i + 1, j),
            ));
        }
    }
    prims
}

/// Camera rays (a 75° pinhole grid from `eye` towards `target`) and random rays (origin in the
/// scene's box, uniform direction), interleaved.
fn rays(prims: &[Primitive], eye: Vec3, target: Vec3, n: usize) -> Vec<Ray> {
    let b = prims.iter().fold(Aabb::EMPTY, |b, p| b.union(p.bounds()));
    let mut rng = Rng(1);
    let fwd = (target - eye).normalize();
    let right = fwd.cross(Vec3::Y).normalize();
    let up = right.cross(fwd);
    let side = ((n / 2) as f32).sqrt().ceil() as usize;
    let tan = 37.5f32.to_radians().tan();
    (0..n)
        .map(|k| {
            if k % 2 == 0 {
                let k = k / 2;
                let x = (2.0 * ((k % side) as f32 + 0.5) / side as f32 - 1.0) * tan;
                let y = (1.0 - 2.0 * ((k / side) as f32 + 0.5) / side as f32) * tan;
                Ray::new(eye, (fwd + x * right + y * up).normalize())
            } else {
                let o = Vec3::new(
                    rng.range(b.min.x, b.max.x),
                    rng.range(b.min.y, b.max.y),
                    rng.range(b.min.z, b.max.z),
                );
                Ray::new(o, rng.dir())
            }
        })
        .collect()
}

/// CPU time this thread has run so far, in seconds (Linux `schedstat`; 0 elsewhere).
fn thread_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .map_or(0.0, |ns| ns as f64 * 1e-9)
}

/// Mrays/s of one pass over `rays` on `threads` threads: per second of wall time, and per
/// CPU-second of the tracing threads (which other load on a shared machine barely changes).
fn trace(accel: &dyn Intersector, rays: &[Ray], threads: usize) -> (f64, f64) {
    let start = Instant::now();
    let (hits, cpu): (usize, f64) = std::thread::scope(|s| {
        let chunk = rays.len().div_ceil(threads);
        let handles: Vec<_> = rays
            .chunks(chunk)
            .map(|c| {
                s.spawn(move || {
                    let cpu = thread_cpu_seconds();
                    let hits = c
                        .iter()
                        .filter(|r| accel.intersect(r, f32::INFINITY).is_some())
                        .count();
                    (hits, thread_cpu_seconds() - cpu)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap())
            .fold((0, 0.0), |(h, c), (dh, dc)| (h + dh, c + dc))
    });
    std::hint::black_box(hits);
    let mrays = rays.len() as f64 / 1e6;
    (mrays / start.elapsed().as_secs_f64(), mrays / cpu)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let runs: usize = std::env::args()
        .nth(1)
        .map_or(5, |s| s.parse().expect("runs must be a number"));
    let only = std::env::args().nth(2).unwrap_or_default();
    let scenes = [
        ("seed room (17 prims)", seed_room(), Vec3::ZERO, -Vec3::Z),
        (
            "torus 100k tris",
            noisy_torus(224, 224),
            Vec3::new(0.0, 12.0, 28.0),
            Vec3::ZERO,
        ),
        (
            "torus 1M tris",
            noisy_torus(708, 708),
            Vec3::new(0.0, 12.0, 28.0),
            Vec3::ZERO,
        ),
    ];
    println!(
        "runs per cell: {runs}; Mrays/s, closest hit, camera + random rays (median); \
         in brackets: Mrays per CPU-second of the tracing threads\n"
    );
    println!("| scene | intersector | build (ms) | rays | 1 thread | 2 threads |");
    println!("|---|---|---:|---:|---:|---:|");
    for (name, prims, eye, target) in scenes.iter().filter(|s| s.0.contains(&only)) {
        let all = rays(prims, *eye, *target, 1 << 20);
        for (kind, label) in [
            (AccelKind::Brute, "brute"),
            (AccelKind::Bvh, "native BVH"),
            (AccelKind::Embree, "Embree"),
        ] {
            let start = Instant::now();
            let accel = build(kind, prims).expect("build the intersector");
            let build_ms = start.elapsed().as_secs_f64() * 1e3;
            // Probe the speed on a few rays (more if they are fast: the first ones also warm
            // the caches up), then size the set to about 0.5 s per pass.
            let mut probe = trace(accel.as_ref(), &all[..256], 1).0;
            let mut fewest = 256;
            if probe > 0.01 {
                probe = trace(accel.as_ref(), &all[..16_384], 1).0;
                fewest = 1 << 18;
            }
            let n = ((probe * 1e6 * 0.5) as usize).clamp(fewest, all.len());
            let set = &all[..n];
            let speeds: Vec<(f64, f64)> = [1, 2]
                .iter()
                .map(|&t| {
                    let (wall, cpu): (Vec<f64>, Vec<f64>) =
                        (0..runs).map(|_| trace(accel.as_ref(), set, t)).unzip();
                    (median(wall), median(cpu))
                })
                .collect();
            let num = |v: f64| {
                if v < 0.1 {
                    format!("{v:.5}")
                } else {
                    format!("{v:.2}")
                }
            };
            let fmt = |(wall, cpu): (f64, f64)| format!("{} ({})", num(wall), num(cpu));
            println!(
                "| {name} | {label} | {build_ms:.0} | {n} | {} | {} |",
                fmt(speeds[0]),
                fmt(speeds[1])
            );
        }
    }
}
