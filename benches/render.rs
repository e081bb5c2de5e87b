//! Renders the seed room (960×640, 16 spp) with each intersector, and the BVH at each SIMD level
//! the CPU has, alternating runs so machine noise hits them alike, and prints the median render
//! time and Mrays/s of each (every level gives the same image; this measures what each costs).
//!
//! `cargo bench --bench render [-- --runs N --threads T --spp S --scene FILE]`
//! (add `--features embree` to include Embree).

use std::path::PathBuf;

use refray::accel::{self, AccelKind};
use refray::render::{RenderSettings, render};
use refray::scene::xml;
use refray::simd;
use refray::testing::median;

fn main() -> anyhow::Result<()> {
    let mut runs = 5usize;
    let mut threads: Option<usize> = None;
    let mut spp = 16u32;
    let mut scene_path =
        PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/seed-room.xml"));
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--runs" => runs = args.next().expect("--runs N").parse()?,
            "--threads" => threads = Some(args.next().expect("--threads T").parse()?),
            "--spp" => spp = args.next().expect("--spp S").parse()?,
            "--scene" => scene_path = args.next().expect("--scene FILE").into(),
            _ => {} // cargo bench passes --bench
        }
    }
    let scene = xml::load_file(&scene_path, &[])?;
    let mut kinds = vec![AccelKind::Brute, AccelKind::Bvh];
    if cfg!(feature = "embree") {
        kinds.push(AccelKind::Embree);
    }
    // (label, intersector index, SIMD level): the BVH once per level, the others at the best.
    let accels: Vec<_> = kinds
        .iter()
        .map(|&k| accel::build(k, &scene.primitives))
        .collect::<Result<_, _>>()?;
    let mut setups = Vec::new();
    for (i, k) in kinds.iter().enumerate() {
        let name = format!("{k:?}").to_lowercase();
        if *k == AccelKind::Bvh {
            for level in simd::Level::available().into_iter().rev() {
                setups.push((format!("{name} ({})", simd::name(level)), i, level));
            }
        } else {
            setups.push((name, i, simd::Level::best()));
        }
    }
    let settings = RenderSettings {
        samples_per_axis: xml::samples_per_axis(spp),
        threads,
        progress: false,
        window: None,
    };
    let mut times = vec![Vec::new(); setups.len()];
    let mut mrays = vec![Vec::new(); setups.len()];
    let mut nthreads = 0;
    for _ in 0..runs {
        for (j, (_, i, level)) in setups.iter().enumerate() {
            simd::force(Some(*level))?;
            let (_, stats) = render(&scene, accels[*i].as_ref(), &settings)?;
            times[j].push(stats.render_seconds);
            mrays[j].push(stats.mrays_per_second);
            nthreads = stats.threads;
        }
    }
    println!(
        "{}: {}×{}, {} spp, {} threads, median of {runs} alternating runs",
        scene_path.file_name().unwrap_or_default().to_string_lossy(),
        scene.camera.width,
        scene.camera.height,
        settings.samples_per_axis.pow(2),
        nthreads
    );
    println!("{:<16} {:>10} {:>10}", "accel", "seconds", "Mrays/s");
    let base = median(&mut times[0].clone());
    for (j, (label, _, _)) in setups.iter().enumerate() {
        let t = median(&mut times[j]);
        println!(
            "{:<16} {:>10.3} {:>10.2}   ({:.2}× brute)",
            label,
            t,
            median(&mut mrays[j]),
            base / t
        );
    }
    Ok(())
}
