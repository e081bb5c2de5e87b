//! Counts rays that escape closed meshes: every ray starts strictly inside a closed triangle mesh
//! (a bumpy torus, a bumpy icosphere), so in exact arithmetic each one hits it; a ray that hits
//! nothing slipped through the surface. Compares refray's watertight triangle test, Möller–Trumbore
//! and (built with `--features embree`) Embree's own triangle test, on the same rays, with the
//! meshes scaled and translated. Half the rays go in uniformly random directions, a quarter at
//! mesh vertices and a quarter at points on shared edges, where leaks happen.
//!
//! `cargo run --release [--features embree] --example watertight -- [--rays N] [--seed S]`
//! (`N` rays per mesh and placement, default 10 000 000). Prints CSV to stdout with columns
//! mesh, triangles, scale, translation, aim, rays, then escapes for watertight,
//! moller_trumbore and embree (empty without Embree). Deterministic for any thread count.

use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;
use refray::accel::{self, AccelKind, Intersector};
use refray::methods::{PrimitiveMethods, TriangleMethod};
use refray::testing::{Aim, ClosedMesh, Placement, probe_rays, transformed};

/// Rays per parallel work item; each item has its own seed, so results do not depend on
/// scheduling.
const CHUNK: usize = 1 << 15;

fn main() -> anyhow::Result<()> {
    let mut rays: usize = 10_000_000;
    let mut seed: u64 = 1;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| {
            args.next()
                .ok_or_else(|| anyhow::anyhow!("{name} needs a value"))
        };
        match a.as_str() {
            "--rays" => rays = value("--rays")?.parse()?,
            "--seed" => seed = value("--seed")?.parse()?,
            _ => anyhow::bail!("unknown argument {a:?}; expected --rays N or --seed S"),
        }
    }
    let meshes = [
        ("torus", ClosedMesh::Torus { n: 96, m: 48 }),
        ("icosphere", ClosedMesh::Icosphere { subdivisions: 5 }),
    ];
    // The oblique direction of the rendered translation sweep (a unit vector in f64).
    let dir = DVec3::new(0.48, 0.6, 0.64);
    let placements = [(1e-3, 0.0), (1.0, 0.0), (1e3, 0.0), (1.0, 1e4), (1.0, 1e5)];
    let aims = [
        ("uniform", Aim::Uniform, rays / 2),
        ("vertex", Aim::Vertex, rays / 4),
        ("edge", Aim::Edge, rays - rays / 2 - rays / 4),
    ];
    println!("mesh,triangles,scale,translation,aim,rays,watertight,moller_trumbore,embree");
    let start = Instant::now();
    for (mesh_index, (name, mesh)) in meshes.iter().enumerate() {
        let local = mesh.triangles();
        for (place_index, &(scale, distance)) in placements.iter().enumerate() {
            let place = Placement {
                scale,
                translation: dir * distance,
            };
            let world = transformed(&local, place);
            let mt = PrimitiveMethods {
                triangle: TriangleMethod::MollerTrumbore,
                ..PrimitiveMethods::default()
            };
            let mut tests: Vec<Box<dyn Intersector>> = vec![
                accel::build(AccelKind::Bvh, &world)?,
                accel::build_native(AccelKind::Bvh, &world, mt)?,
            ];
            if cfg!(feature = "embree") {
                tests.push(accel::build(AccelKind::Embree, &world)?);
            }
            for (aim_index, &(aim_name, aim, count)) in aims.iter().enumerate() {
                let chunks = count.div_ceil(CHUNK);
                let escapes = (0..chunks)
                    .into_par_iter()
                    .map(|c| {
                        let n = CHUNK.min(count - c * CHUNK);
                        let chunk_seed = seed
                            ^ ((mesh_index as u64) << 56)
                            ^ ((place_index as u64) << 48)
                            ^ ((aim_index as u64) << 40)
                            ^ c as u64;
                        let probes = probe_rays(*mesh, &local, &world, place, aim, n, chunk_seed);
                        tests
                            .iter()
                            .map(|t| {
                                probes
                                    .iter()
                                    .filter(|r| t.intersect(r, f32::INFINITY).is_none())
                                    .count()
                            })
                            .collect::<Vec<_>>()
                    })
                    .reduce(
                        || vec![0; tests.len()],
                        |a, b| a.iter().zip(&b).map(|(x, y)| x + y).collect(),
                    );
                let embree = escapes.get(2).map_or(String::new(), usize::to_string);
                println!(
                    "{name},{},{scale:e},{distance:e},{aim_name},{count},{},{},{embree}",
                    local.len(),
                    escapes[0],
                    escapes[1]
                );
            }
        }
    }
    eprintln!(
        "watertight: {} rays per mesh and placement in {:.1} s",
        rays,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
