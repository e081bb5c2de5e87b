//! How the native BVH and Embree scale with the mesh: build time, bytes held per triangle and
//! closest-hit Mrays/s on 1 and 2 threads, for bumpy tori of 10k to 10M triangles.
//!
//! `cargo run --release --features embree --example scaling_bench [-- --quick] [--runs N]
//! [--csv FILE]` prints a Markdown table (medians of `N` runs, default 3) and, with `--csv`,
//! writes every figure for `scripts/plot_scaling.py`, which draws `docs/scaling.png`.
//! `--quick` stops at 1M triangles.
//!
//! Each run builds one intersector, measures it and drops it before the next is built, so the
//! two never share memory, and alternates BVH and Embree so a slow spell on a shared machine
//! hits both alike; the BVH/Embree speed ratio is taken within each run before its median is
//! reported. Bytes are what the built structure holds (`Intersector::memory_bytes`): for the
//! BVH its nodes, triangle packs and primitive copy; for Embree what its device allocated
//! (counted by Embree's memory monitor: BVH, vertex and index buffers) plus refray's filter
//! tables. The input primitive list (`size_of::<Primitive>()` per triangle) is not counted for
//! either. Without the `embree` feature only the BVH is measured.

use std::time::Instant;

use glam::Vec3;
use refray::accel::{AccelKind, build};
use refray::testing::{bench_rays, load_average, median, noisy_torus, trace_rate};

/// Rays per tracing pass: the same rays for every intersector of one mesh.
const RAYS: usize = 1 << 20;

/// One intersector's figures over the runs.
#[derive(Default)]
struct Figures {
    build_s: Vec<f64>,
    bytes: usize,
    mrays: [Vec<f64>; 2],
}

fn main() -> anyhow::Result<()> {
    let mut quick = false;
    let mut runs = 3usize;
    let mut csv: Option<String> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--quick" => quick = true,
            "--runs" => runs = args.next().unwrap_or_default().parse()?,
            "--csv" => csv = args.next(),
            other => anyhow::bail!("unknown argument {other:?} (--quick, --runs N, --csv FILE)"),
        }
    }
    let targets: &[usize] = if quick {
        &[10_000, 100_000, 1_000_000]
    } else {
        &[
            10_000, 30_000, 100_000, 300_000, 1_000_000, 3_000_000, 10_000_000,
        ]
    };
    let kinds: Vec<(AccelKind, &str)> = if cfg!(feature = "embree") {
        vec![
            (AccelKind::Bvh, "native BVH"),
            (AccelKind::Embree, "Embree"),
        ]
    } else {
        vec![(AccelKind::Bvh, "native BVH")]
    };
    println!(
        "runs: {runs}; {RAYS} rays per pass (half camera, half random), closest hit; medians; \
         BVH/Embree: median of the per-run ratios\n"
    );
    let mut table = vec![
        "| triangles | intersector | build (s) | bytes/triangle | Mrays/s 1 t | Mrays/s 2 t | BVH/Embree 1 t | BVH/Embree 2 t |".to_string(),
        "|---:|---|---:|---:|---:|---:|---:|---:|".to_string(),
    ];
    let mut rows =
        vec!["triangles,intersector,build_s,bytes_per_triangle,mrays_1t,mrays_2t".to_string()];
    for &target in targets {
        // A torus of n × n quads has 2n² triangles.
        let n = ((target as f64 / 2.0).sqrt().round() as u32).max(2);
        let prims = noisy_torus(n, n);
        let tris = prims.len();
        let rays = bench_rays(&prims, Vec3::new(0.0, 12.0, 28.0), Vec3::ZERO, RAYS);
        eprintln!("{tris} triangles: load average before {}", load_average());
        let mut figures: Vec<Figures> = kinds.iter().map(|_| Figures::default()).collect();
        for _ in 0..runs {
            for (k, (kind, _)) in kinds.iter().enumerate() {
                let start = Instant::now();
                let accel = build(*kind, &prims)?;
                figures[k].build_s.push(start.elapsed().as_secs_f64());
                figures[k].bytes = accel.memory_bytes();
                for (t, threads) in [1, 2].into_iter().enumerate() {
                    figures[k].mrays[t].push(trace_rate(accel.as_ref(), &rays, threads));
                }
            }
        }
        eprintln!("{tris} triangles: load average after {}", load_average());
        let ratio = |t: usize| -> String {
            if figures.len() < 2 {
                return String::new();
            }
            let mut r: Vec<f64> = figures[0].mrays[t]
                .iter()
                .zip(&figures[1].mrays[t])
                .map(|(b, e)| b / e)
                .collect();
            format!("{:.2}", median(&mut r))
        };
        for (k, (_, label)) in kinds.iter().enumerate() {
            let f = &figures[k];
            let build_s = median(&mut f.build_s.clone());
            let per_tri = f.bytes as f64 / tris as f64;
            let m1 = median(&mut f.mrays[0].clone());
            let m2 = median(&mut f.mrays[1].clone());
            let (r1, r2) = if k == 0 {
                (ratio(0), ratio(1))
            } else {
                Default::default()
            };
            table.push(format!(
                "| {tris} | {label} | {build_s:.3} | {per_tri:.0} | {m1:.2} | {m2:.2} | {r1} | {r2} |"
            ));
            rows.push(format!(
                "{tris},{label},{build_s:.4},{per_tri:.1},{m1:.3},{m2:.3}"
            ));
        }
    }
    for line in &table {
        println!("{line}");
    }
    if let Some(path) = csv {
        std::fs::write(&path, rows.join("\n") + "\n")?;
        eprintln!("wrote {path}");
    }
    Ok(())
}
