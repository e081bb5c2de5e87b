//! Prints the specular path tree of one camera sample: every hit, its normals and the lobes
//! followed. For investigating disagreements with a reference renderer.
//!
//! `cargo run --release --example trace_path -- SCENE.xml PX PY [NAME=VALUE ...]`
//! (PX, PY: raster position, e.g. 108.5 60.5 for the centre of pixel (108, 60)).
//! Points are printed in world coordinates (the scene's anchor added back, in f64).

use glam::Vec3;
use refray::accel::{self, AccelKind, Intersector};
use refray::bsdf::Scatter;
use refray::fresnel::Exact;
use refray::ray::{Ray, offset_ray_origin};
use refray::scene::{Scene, xml};

fn trace(scene: &Scene, accel: &dyn Intersector, ray: Ray, t_max: f32, depth: u32, weight: Vec3) {
    let pad = "  ".repeat(depth as usize);
    let Some(hit) = accel.intersect(&ray, t_max) else {
        println!(
            "{pad}miss -> background {} (weight {weight})",
            scene.background.radiance(ray.d)
        );
        return;
    };
    let it = scene.interaction(&ray, &hit);
    let shape = &scene.shapes[it.shape as usize];
    println!(
        "{pad}hit prim {} ({}) t {:e} p {:?} n_geo {:?} n_sh {:?} cos_geo {:.5} cos_sh {:.5}",
        hit.prim,
        shape.name,
        hit.hit.t,
        scene.to_world(it.p),
        it.n_geo,
        it.n_shading,
        -ray.d.dot(it.n_geo),
        -ray.d.dot(it.n_shading)
    );
    let lobes: Vec<_> = match scene
        .bsdf(it.shape)
        .scatter(-ray.d, it.n_shading, it.uv, &Exact)
    {
        Scatter::Black => {
            println!("{pad}black");
            Vec::new()
        }
        Scatter::Diffuse { .. } => {
            println!("{pad}diffuse (weight {weight})");
            Vec::new()
        }
        Scatter::Specular { lobes } => lobes.to_vec(),
        Scatter::Mixed { lobes, .. } => {
            println!("{pad}diffuse part lit (weight {weight}), then its lobes");
            lobes.to_vec()
        }
    };
    if lobes.is_empty() {
        return;
    }
    if depth >= scene.max_depth {
        println!("{pad}max_depth reached");
        return;
    }
    for lobe in lobes.into_iter().flatten() {
        println!(
            "{pad}lobe wi {:?} weight {} wi.n_geo {:.5} wi.n_sh {:.5}",
            lobe.wi,
            lobe.weight,
            lobe.wi.dot(it.n_geo),
            lobe.wi.dot(it.n_shading)
        );
        let o = offset_ray_origin(it.p, it.p_error, it.n_geo, lobe.wi);
        if std::env::var_os("TRACE_PROBE").is_some() {
            let pre = refray::shape::TriRay::new(lobe.wi);
            for (k, prim) in scene.primitives.iter().enumerate() {
                if let Some(h) = prim.intersect(&Ray::new(o, lobe.wi), &pre, f32::INFINITY) {
                    println!("{pad}  candidate {k} t {:e}", h.t);
                }
            }
            // Mitsuba's offset grows with the world position.
            let big = it.p
                + it.n_geo
                    * (1.0 + scene.to_world(it.p).abs().max_element() as f32)
                    * 8.9e-5
                    * lobe.wi.dot(it.n_geo).signum();
            for (k, prim) in scene.primitives.iter().enumerate() {
                if let Some(h) = prim.intersect(&Ray::new(big, lobe.wi), &pre, f32::INFINITY) {
                    println!("{pad}  with a 1e-4 offset: candidate {k} t {:e}", h.t);
                }
            }
            println!(
                "{pad}  p_error {:?} origin {:?}",
                it.p_error,
                scene.to_world(o)
            );
        }
        trace(
            scene,
            accel,
            Ray::new(o, lobe.wi),
            f32::INFINITY,
            depth + 1,
            weight * lobe.weight,
        );
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    anyhow::ensure!(
        args.len() >= 3,
        "usage: trace_path SCENE.xml PX PY [NAME=VALUE ...]"
    );
    let defines: Vec<(String, String)> = args[3..]
        .iter()
        .filter_map(|d| {
            d.split_once('=')
                .map(|(k, v)| (k.to_string(), v.to_string()))
        })
        .collect();
    let scene = xml::load_file(args[0].as_ref(), &defines)?;
    let accel = accel::build(AccelKind::Bvh, &scene.primitives)?;
    let (ray, t_max) = scene
        .camera
        .generate_ray(args[1].parse()?, args[2].parse()?);
    println!("camera ray o {:?} d {:?}", ray.o, ray.d);
    trace(&scene, accel.as_ref(), ray, t_max, 0, Vec3::ONE);
    Ok(())
}
