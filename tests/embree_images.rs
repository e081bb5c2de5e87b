//! Image-level check of the Embree intersector: every scene in `scenes/` rendered at 96×64 and
//! 4 spp (2×2) through Embree and through the native BVH, compared pixel by pixel.
//!
//! **Tolerance.** Sphere hits are bit-identical (Embree calls refray's own sphere test), and a
//! triangle hit's `t` differs by at most the cross-check's tolerance (tests/embree_crosscheck.rs):
//! the hit point moves along the ray by δ ≤ K·ε·(R + t|d|)/|cos θ|, K = 16, ε = 2⁻²⁴, R the
//! distance to the farthest vertex; barycentrics move by the same relative amount, so
//! interpolated normals tilt by O(K·ε). Refray rebuilds the hit point from Embree's `(t, b1, b2)`,
//! so a pixel changes only through that small shift of its paths' hit points. At a diffuse point
//! under a point light at distance ℓ the radiance ∝ cos/ℓ² changes by about 3δ/ℓ relative; in
//! these scenes (R + t|d|)/ℓ ≲ 10, mirrors are seen down to |cos θ| ≈ 1/30 (conductors-grazing),
//! and a specular chain adds each bounce's shift. So the relative difference of a pixel stays
//! below 3·10·30·K·ε ≈ 1000·K·ε; the tolerance is [`REL_TOL`] = 1024·K·ε ≈ 9.8e-4 per channel,
//! plus [`ABS_TOL`] for pixels that are black in the BVH render. (The largest seen is about
//! 1.5e-4, at the grazing mirror; most scenes stay near 1e-6.)
//!
//! Since Embree re-tests its triangle candidates with refray's test and reports refray's
//! `(t, b1, b2)` (`src/accel/embree.rs`), a hit on the same triangle is now bit-identical, and
//! most pixels are; the tolerance covers the rays where the two still pick different triangles
//! within their `t` errors (ties at shared edges).
//!
//! **Outliers.** A pixel outside that tolerance is an outlier: one of its sample paths met an
//! edge that the two intersectors see on different sides (a silhouette hit/miss flip, or a
//! shared edge between different materials), or a path that Embree let re-hit the surface it
//! left (shadow acne: 15 % of the pixels of `scenes/mm-floor-grazing.xml` before the filter).
//! None is allowed. When a scene has outliers it is also rendered by brute force, to say
//! which intersector disagrees with the reference.
#![cfg(feature = "embree")]

use std::path::{Path, PathBuf};

use refray::accel::Intersector;
use refray::accel::brute::Brute;
use refray::accel::bvh::Bvh;
use refray::accel::embree::EmbreeScene;
use refray::compare::{Tolerance, compare};
use refray::ray::MACHINE_EPSILON;
use refray::render::{Image, RenderSettings, render};
use refray::scene::Scene;
use refray::scene::xml::load_file;

/// The cross-check's factor K on the triangle `t` tolerance K·ε·(R + t|d|)/|cos θ|.
const K_T: f64 = 16.0;
/// Per-channel relative tolerance (see the module doc): 1024·K·ε ≈ 9.8e-4.
const REL_TOL: f64 = 1024.0 * K_T * MACHINE_EPSILON as f64;
/// Absolute tolerance, for pixels that are (near) black.
const ABS_TOL: f64 = 1e-7;

fn scene_files() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("read scenes/")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "xml"))
        .collect();
    v.sort();
    v
}

fn render_with(scene: &Scene, accel: &dyn Intersector) -> Image {
    let settings = RenderSettings {
        samples_per_axis: scene.samples_per_axis,
        threads: None,
        progress: false,
        window: None,
    };
    render(scene, accel, &settings).expect("render").0
}

/// The largest per-channel |e − b| / (|b| + ABS_TOL / REL_TOL), and where.
fn max_relative_difference(e: &Image, b: &Image) -> (f64, (u32, u32)) {
    let floor = ABS_TOL / REL_TOL;
    let mut worst = (0.0, (0, 0));
    for (i, (pe, pb)) in e.pixels.iter().zip(&b.pixels).enumerate() {
        for c in 0..3 {
            let (ve, vb) = (f64::from(pe[c]), f64::from(pb[c]));
            let rel = (ve - vb).abs() / (vb.abs() + floor);
            if rel > worst.0 {
                worst = (rel, (i as u32 % b.width, i as u32 / b.width));
            }
        }
    }
    worst
}

#[test]
fn every_scene_renders_the_same_through_embree_and_the_bvh() {
    let defines: Vec<(String, String)> = [("width", "96"), ("height", "64"), ("spp", "4")]
        .iter()
        .map(|&(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let tolerance = Tolerance {
        abs: ABS_TOL,
        rel: REL_TOL,
    };
    let files = scene_files();
    assert!(files.len() >= 5, "scenes/ holds only {files:?}");
    println!("tolerance per channel: {ABS_TOL:e} + {REL_TOL:.3e}·|bvh|");
    let mut failed = Vec::new();
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy();
        let scene = load_file(path, &defines).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(
            (scene.camera.width, scene.camera.height),
            (96, 64),
            "{name}"
        );
        assert_eq!(scene.samples_per_axis, 2, "{name}");
        let bvh = Bvh::new(&scene.primitives);
        let embree = EmbreeScene::new(&scene.primitives).expect("build the Embree scene");
        let (b, e) = (render_with(&scene, &bvh), render_with(&scene, &embree));
        let m = compare(&e, &b, tolerance).unwrap_or_else(|err| panic!("{name}: {err}"));
        let (max_rel, at) = max_relative_difference(&e, &b);
        let identical = e
            .pixels
            .iter()
            .zip(&b.pixels)
            .filter(|(x, y)| x == y)
            .count();
        println!(
            "{name}: {} primitives; max relative difference {max_rel:.2e} at {at:?}, max absolute \
             {:.2e}; {} outliers of {} pixels; {identical} pixels bit-identical",
            scene.primitives.len(),
            m.max_abs,
            m.pixels_over,
            e.pixels.len(),
        );
        if m.pixels_over > 0 {
            let brute = render_with(&scene, &Brute::new(&scene.primitives));
            let over = |img: &Image| compare(img, &brute, tolerance).unwrap().pixels_over;
            println!(
                "  against brute force: the BVH render has {} pixels outside the tolerance \
                 (bit-identical: {}), the Embree render {}",
                over(&b),
                b == brute,
                over(&e)
            );
        }
        if m.pixels_over > 0 {
            failed.push(name.into_owned());
        }
    }
    assert!(failed.is_empty(), "outliers in {failed:?}; see above");
}

/// The margin map is refray's own measurement of its decisions: traced through Embree it is the
/// same map, bit for bit, as through the BVH (Embree's candidates are re-tested by refray's
/// test, so every hit is the same).
#[test]
fn the_margin_map_is_the_same_through_embree() {
    for name in ["seed-room", "glass-sphere-stripes", "disk-cylinder"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/{name}.xml"));
        let defines = [
            ("width".into(), "48".into()),
            ("height".into(), "32".into()),
        ];
        let scene = refray::scene::xml::load_file(&path, &defines).unwrap();
        let pool = refray::render::thread_pool(Some(2), scene.max_depth).unwrap();
        let window = refray::film::Window {
            x: 0,
            y: 0,
            width: 48,
            height: 32,
        };
        let map = |kind| {
            let accel = refray::accel::build(kind, &scene.primitives).unwrap();
            let whitted = refray::integrator::Whitted::new(
                &scene,
                accel.as_ref(),
                refray::integrator::Robust,
            );
            let m = refray::margins::margin_map(&whitted, window, 2, 1e-5, &pool, false);
            m.min.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        };
        assert_eq!(
            map(refray::accel::AccelKind::Bvh),
            map(refray::accel::AccelKind::Embree),
            "{name}"
        );
    }
}
