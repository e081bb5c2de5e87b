//! Intersector throughput: Mrays/s (closest hit) for brute force, the native BVH (one ray at a
//! time, and in packets of the SIMD level the CPU has, 64 rays per call: the same rays, 64
//! camera rays and 64 random rays by turns, so that the camera rays' packets are coherent and
//! the random rays' are not) and Embree, on
//! the seed room (`scenes/seed-room.xml`) and on ~100k- and ~1M-triangle meshes, with 1 and 2
//! threads; medians of several runs, with the bytes each structure holds per primitive
//! (`Intersector::memory_bytes`).
//!
//! `cargo run --release --features embree --example accel_bench [runs] [scene filter] [camera]`
//! (`camera`: the camera rays alone, 2¹⁹ of them; a filter of `""` takes every scene) prints a
//! Markdown table.
//!
//! The machine this runs on may be shared, so each run times every intersector and thread count
//! back to back (brute, BVH, Embree; 1 thread, then 2), and the ratio BVH/Embree is taken within
//! each run before its median is reported: a slow spell then hits all columns alike. The load
//! average is printed before and after each scene.
//!
//! The BVH and Embree trace the same 2²⁰ rays per pass; brute force traces a prefix of them,
//! sized to about 0.3 s per pass on one thread (on the 100k mesh, a few hundred rays from the
//! top of the camera grid and random rays: its speed hardly depends on the ray). It is skipped
//! on meshes above [`BRUTE_MAX_PRIMS`] primitives (on 1M triangles it manages a few hundred rays
//! per second, too few to time).

use std::path::Path;
use std::time::Instant;

use glam::Vec3;
use refray::accel::{AccelKind, Intersector, build};
use refray::scene::xml::load_file;
use refray::testing::{
    bench_rays, load_average, median, noisy_torus, trace_rate, trace_rate_packets,
};

/// Brute force is not timed on scenes with more primitives than this.
const BRUTE_MAX_PRIMS: usize = 200_000;

fn fmt(v: f64) -> String {
    if v < 0.1 {
        format!("{v:.5}")
    } else {
        format!("{v:.2}")
    }
}

/// One intersector of one scene: its label, build time and ray count, and the speeds of every
/// run on 1 and 2 threads.
struct Column {
    label: &'static str,
    accel: Box<dyn Intersector>,
    /// Traced through `intersect_many` (the BVH's packets) rather than one ray at a time.
    packets: bool,
    build_ms: f64,
    bytes: usize,
    n: usize,
    speeds: [Vec<f64>; 2],
}

fn main() {
    let runs: usize = std::env::args()
        .nth(1)
        .map_or(5, |s| s.parse().expect("runs must be a number"));
    let only = std::env::args().nth(2).unwrap_or_default();
    // `camera`: trace only the camera rays (the coherent half), 2¹⁹ of them.
    let camera_only = std::env::args().nth(3).is_some_and(|a| a == "camera");
    let room = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/seed-room.xml");
    let room = load_file(&room, &[]).expect("load scenes/seed-room.xml");
    let scenes = [
        (
            "seed room (17 prims)",
            room.primitives,
            Vec3::ZERO,
            -Vec3::Z,
        ),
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
         BVH/Embree: median of the per-run ratios\n"
    );
    let mut table = vec![
        "| scene | intersector | build (ms) | bytes/primitive | rays | 1 thread | 2 threads | BVH/Embree 1 t | BVH/Embree 2 t |".to_string(),
        "|---|---|---:|---:|---:|---:|---:|---:|---:|".to_string(),
    ];
    for (name, prims, eye, target) in scenes.iter().filter(|s| s.0.contains(&only)) {
        eprintln!("{name}: load average before {}", load_average());
        let mixed = bench_rays(prims, *eye, *target, 1 << 20);
        // The camera rays are the even ones (neighbours on the image), the random rays the odd.
        let camera: Vec<_> = mixed.iter().step_by(2).copied().collect();
        let random: Vec<_> = mixed.iter().skip(1).step_by(2).copied().collect();
        let all = if camera_only { camera.clone() } else { mixed };
        // The same rays for the packets, in blocks of 64 camera rays and 64 random rays by
        // turns, so that every thread gets both kinds.
        let grouped: Vec<_> = if camera_only {
            camera
        } else {
            camera
                .chunks(64)
                .zip(random.chunks(64))
                .flat_map(|(c, r)| c.iter().chain(r).copied())
                .collect()
        };
        let mut columns = Vec::new();
        for (kind, label, packets) in [
            (AccelKind::Brute, "brute", false),
            (AccelKind::Bvh, "native BVH", false),
            (AccelKind::Bvh, "native BVH, packets", true),
            (AccelKind::Embree, "Embree", false),
        ] {
            if kind == AccelKind::Brute && prims.len() > BRUTE_MAX_PRIMS {
                table.push(format!(
                    "| {name} | brute | – | – | – | skipped | skipped | | |"
                ));
                continue;
            }
            let start = Instant::now();
            let accel = build(kind, prims).expect("build the intersector");
            let build_ms = start.elapsed().as_secs_f64() * 1e3;
            // The BVH and Embree trace every ray, so their ratio compares the same rays; brute
            // force traces a prefix sized to about 0.3 s per pass on one thread, by a probe on
            // growing prefixes until a pass takes 50 ms.
            let n = if kind == AccelKind::Brute {
                let mut probe = 256;
                let speed = loop {
                    let speed = trace_rate(accel.as_ref(), &all[..probe], 1);
                    if probe as f64 / (speed * 1e6) >= 0.05 || probe == all.len() {
                        break speed;
                    }
                    probe = (probe * 4).min(all.len());
                };
                ((speed * 1e6 * 0.3) as usize).clamp(256, all.len())
            } else {
                all.len()
            };
            let bytes = accel.memory_bytes();
            columns.push(Column {
                label,
                accel,
                packets,
                build_ms,
                bytes,
                n,
                speeds: [Vec::new(), Vec::new()],
            });
        }
        for _ in 0..runs {
            for (t, threads) in [1, 2].into_iter().enumerate() {
                for c in &mut columns {
                    let speed = if c.packets {
                        trace_rate_packets(c.accel.as_ref(), &grouped[..c.n], threads)
                    } else {
                        trace_rate(c.accel.as_ref(), &all[..c.n], threads)
                    };
                    c.speeds[t].push(speed);
                }
            }
        }
        let speeds_of = |label: &str| columns.iter().find(|c| c.label == label).map(|c| &c.speeds);
        let ratio = |label: &str, t: usize| match (speeds_of(label), speeds_of("Embree")) {
            (Some(b), Some(e)) => {
                let mut r: Vec<f64> = b[t].iter().zip(&e[t]).map(|(b, e)| b / e).collect();
                format!("{:.2}", median(&mut r))
            }
            _ => String::new(),
        };
        for c in &columns {
            let ratios = if c.label.starts_with("native BVH") {
                (ratio(c.label, 0), ratio(c.label, 1))
            } else {
                Default::default()
            };
            table.push(format!(
                "| {name} | {} | {:.0} | {:.0} | {} | {} | {} | {} | {} |",
                c.label,
                c.build_ms,
                c.bytes as f64 / prims.len() as f64,
                c.n,
                fmt(median(&mut c.speeds[0].clone())),
                fmt(median(&mut c.speeds[1].clone())),
                ratios.0,
                ratios.1
            ));
        }
        eprintln!("{name}: load average after {}", load_average());
    }
    for line in &table {
        println!("{line}");
    }
    println!(
        "\nbrute force is skipped on meshes above {BRUTE_MAX_PRIMS} primitives: it traces too few \
         rays per second there to be timed"
    );
}
