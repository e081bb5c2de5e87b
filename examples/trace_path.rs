//! Prints the path tree of one camera sample as the integrator traces it: every hit, its
//! normals, what its BSDF does, every shadow ray and the lobes followed. For investigating
//! disagreements with a reference renderer.
//!
//! `cargo run --release --example trace_path -- SCENE.xml PX PY [NAME=VALUE ...]`
//! (PX, PY: raster position, e.g. 108.5 60.5 for the centre of pixel (108, 60)).
//! Points are printed in world coordinates (the scene's anchor added back, in f64). With
//! `TRACE_PROBE` set, each lobe also lists every primitive its ray would hit, from refray's
//! origin and from one offset as Mitsuba's (1e-4 · (1 + |p|) along the normal).
//!
//! The tree is the integrator's own (`Whitted::camera_radiance_observed` with an observer
//! that prints), so what is printed is what a render computes.

use glam::Vec3;
use refray::accel::{self, AccelKind, Hit};
use refray::bsdf::{Scatter, SpecularLobe};
use refray::integrator::{Observer, RayCounts, Robust, Whitted};
use refray::ray::{Ray, offset_ray_origin};
use refray::scene::{Interaction, Scene, xml};

struct Printer<'a> {
    scene: &'a Scene,
    /// The weight of each lobe on the current path (the camera ray's is 1).
    weights: Vec<Vec3>,
}

impl Printer<'_> {
    fn pad(&self) -> String {
        "  ".repeat(self.weights.len() - 1)
    }
}

impl Observer for Printer<'_> {
    fn ray(&mut self, ray: &Ray, _t_max: f32, hit: Option<&Hit>) {
        if hit.is_none() {
            println!(
                "{}miss -> background {} (weight {})",
                self.pad(),
                self.scene.background.radiance(ray.d),
                self.weights.last().unwrap()
            );
        }
    }

    fn surface(&mut self, ray: &Ray, hit: &Hit, it: &Interaction, scatter: &Scatter) {
        let pad = self.pad();
        let shape = &self.scene.shapes[it.shape as usize];
        println!(
            "{pad}hit prim {} ({}) t {:e} p {:?} n_geo {:?} n_sh {:?} cos_geo {:.5} cos_sh {:.5}",
            hit.prim,
            shape.name,
            hit.hit.t,
            self.scene.to_world(it.p),
            it.n_geo,
            it.n_shading,
            -ray.d.dot(it.n_geo),
            -ray.d.dot(it.n_shading)
        );
        let weight = self.weights.last().unwrap();
        match scatter {
            Scatter::Black => println!("{pad}black"),
            Scatter::Diffuse { .. } => println!("{pad}diffuse (weight {weight})"),
            Scatter::Specular { .. } => {}
            Scatter::Mixed { .. } => {
                println!("{pad}diffuse part lit (weight {weight}), then its lobes");
            }
        }
        let depth = self.weights.len() as u32 - 1;
        if !scatter.lobes().is_empty() && depth >= self.scene.max_depth {
            println!("{pad}max_depth reached");
        }
    }

    fn shadow(&mut self, shadow: &Ray, _t_max: f32, blocked: bool) {
        println!(
            "{}shadow ray towards {:?}: {}",
            self.pad(),
            shadow.d,
            if blocked { "blocked" } else { "free" }
        );
    }

    fn enter(&mut self, it: &Interaction, lobe: &SpecularLobe) {
        let pad = self.pad();
        println!(
            "{pad}lobe wi {:?} weight {} wi.n_geo {:.5} wi.n_sh {:.5}",
            lobe.wi,
            lobe.weight,
            lobe.wi.dot(it.n_geo),
            lobe.wi.dot(it.n_shading)
        );
        if std::env::var_os("TRACE_PROBE").is_some() {
            let o = offset_ray_origin(it.p, it.p_error, it.n_geo, lobe.wi);
            let pre = refray::shape::TriRay::new(lobe.wi);
            for (k, prim) in self.scene.primitives.iter().enumerate() {
                if let Some(h) = prim.intersect(&Ray::new(o, lobe.wi), &pre, f32::INFINITY) {
                    println!("{pad}  candidate {k} t {:e}", h.t);
                }
            }
            // Mitsuba's offset grows with the world position.
            let big = it.p
                + it.n_geo
                    * (1.0 + self.scene.to_world(it.p).abs().max_element() as f32)
                    * 8.9e-5
                    * lobe.wi.dot(it.n_geo).signum();
            for (k, prim) in self.scene.primitives.iter().enumerate() {
                if let Some(h) = prim.intersect(&Ray::new(big, lobe.wi), &pre, f32::INFINITY) {
                    println!("{pad}  with a 1e-4 offset: candidate {k} t {:e}", h.t);
                }
            }
            println!(
                "{pad}  p_error {:?} origin {:?}",
                it.p_error,
                self.scene.to_world(o)
            );
        }
        let w = *self.weights.last().unwrap() * lobe.weight;
        self.weights.push(w);
    }

    fn leave(&mut self) {
        self.weights.pop();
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
    let whitted = Whitted::new(&scene, accel.as_ref(), Robust);
    let (ray, t_max) = scene
        .camera
        .generate_ray(args[1].parse()?, args[2].parse()?);
    println!("camera ray o {:?} d {:?}", ray.o, ray.d);
    let mut printer = Printer {
        scene: &scene,
        weights: vec![Vec3::ONE],
    };
    let l = whitted.camera_radiance_observed(&ray, t_max, &mut RayCounts::default(), &mut printer);
    println!("radiance {l}");
    Ok(())
}
