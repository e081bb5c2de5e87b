//! Prints the decisions of one camera sample's path tree with their margins (the quantity
//! `render --margins` maps, `docs/design.md` §6): why a pixel of the map is flagged.
//!
//! `cargo run --release --example margins_at -- SCENE.xml PX PY [NAME=VALUE ...]`
//! (PX, PY: raster position, e.g. 108.5 60.5 for the centre of pixel (108, 60)).

use refray::accel::{self, AccelKind};
use refray::integrator::{Robust, Whitted};
use refray::margins::{MIN_WEIGHT, Margins};
use refray::scene::xml;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(
        args.len() >= 4,
        "usage: margins_at SCENE.xml PX PY [NAME=VALUE ...]"
    );
    let defines: Vec<(String, String)> = args[4..]
        .iter()
        .filter_map(|d| d.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let scene = xml::load_file(std::path::Path::new(&args[1]), &defines)?;
    let (px, py): (f32, f32) = (args[2].parse()?, args[3].parse()?);
    let accel = accel::build(AccelKind::Bvh, &scene.primitives)?;
    let whitted = Whitted::new(&scene, accel.as_ref(), Robust);
    let margins = Margins::new(&scene);
    let (ray, t_max) = scene.camera.generate_ray(px, py);
    println!("scene diagonal D = {:e}", margins.diagonal());
    for d in margins.decisions(&whitted, &ray, t_max) {
        let counted = if d.weight >= MIN_WEIGHT {
            ""
        } else {
            "  (not counted: weight below the floor)"
        };
        println!(
            "{}{:<15} margin {:.3e}  weight {:.3e}{counted}",
            "  ".repeat(d.depth),
            d.kind,
            d.margin,
            d.weight
        );
    }
    println!(
        "sample margin {:.3e}",
        margins.sample(&whitted, &ray, t_max)
    );
    Ok(())
}
