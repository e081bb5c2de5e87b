//! The decision margins (`refray::margins`, `docs/design.md` §6): what they measure on
//! geometry whose answer is known, that they mean the same under scaling and translation,
//! that the map leaves the image's bits alone, and the CLI around them.

mod common;

use std::path::Path;
use std::process::Command;

use glam::Vec3;
use refray::accel::{self, AccelKind};
use refray::integrator::{RayCounts, Robust, Whitted};
use refray::margins::{CAP, Margins};
use refray::ray::Ray;
use refray::scene::{Scene, xml};

/// A unit sphere at `(0, 0, −5)·s + t` in front of a 40 × 40 diffuse wall at `z = −10·s`, lit
/// by a point light; everything scaled by `s` and moved by `t`.
fn scene(s: f64, t: [f64; 3]) -> Scene {
    let [tx, ty, tz] = t;
    let xml_text = format!(
        r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="{tx}, {ty}, {tz}" target="{tx}, {ty}, {}" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
    </sensor>
    <shape type="sphere">
        <point name="center" x="{tx}" y="{ty}" z="{}"/>
        <float name="radius" value="{s}"/>
        <bsdf type="diffuse"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="{}"/>
            <translate x="{tx}" y="{ty}" z="{}"/>
        </transform>
        <bsdf type="diffuse"/>
    </shape>
    <emitter type="point">
        <point name="position" x="{tx}" y="{}" z="{tz}"/>
        <rgb name="intensity" value="1, 1, 1"/>
    </emitter>
</scene>"#,
        tz - 1.0,
        tz - 5.0 * s,
        20.0 * s,
        tz - 10.0 * s,
        ty + 3.0 * s,
    );
    xml::load_str(&xml_text, Path::new("."), "margins.xml", &[]).unwrap()
}

/// The margin of the camera-like ray from the sphere's axis point `(0, 0, 0)` (in the scene's
/// units: times `s`, plus `t`) towards the wall point `(x, 0, −10)`.
fn margin_towards(s: f64, t: [f64; 3], x: f64) -> f64 {
    let sc = scene(s, t);
    let bvh = accel::build(AccelKind::Bvh, &sc.primitives).unwrap();
    let whitted = Whitted::new(&sc, bvh.as_ref(), Robust);
    let m = Margins::new(&sc);
    let local =
        |p: [f64; 3]| (glam::DVec3::from(p) * s + glam::DVec3::from(t) - sc.anchor).as_vec3();
    let o = local([0.0, 0.0, 0.0]);
    let target = local([x, 0.0, -10.0]);
    let ray = Ray::new(o, (target - o).normalize());
    m.sample(&whitted, &ray, f32::INFINITY)
}

/// The ray towards `(x, 0, −10)` passes the sphere's centre `(0, 0, −5)` at this distance.
fn passing_distance(x: f64) -> f64 {
    let d = glam::DVec3::new(x, 0.0, -10.0).normalize();
    let c = glam::DVec3::new(0.0, 0.0, -5.0);
    (c - d * c.dot(d)).length()
}

/// The x at which the ray passes the unit sphere's centre at `distance`.
fn aim_passing(distance: f64) -> f64 {
    // distance = 5 sin(θ), x = 10 tan(θ).
    let theta = (distance / 5.0).asin();
    10.0 * theta.tan()
}

#[test]
fn a_ray_passing_a_silhouette_has_the_margin_of_its_distance() {
    let d = scene(1.0, [0.0; 3]);
    let diag = Margins::new(&d).diagonal();
    for gap in [1e-2, 1e-3, 1e-4, 1e-5] {
        for side in [1.0, -1.0] {
            let x = aim_passing(1.0 + side * gap);
            let lateral = (passing_distance(x) - 1.0).abs();
            // A camera ray: its origin and the sphere may each move by ρD.
            let expected = lateral / (2.0 * diag);
            let m = margin_towards(1.0, [0.0; 3], x);
            if expected < CAP {
                assert!(
                    m <= expected * 1.01 && m >= expected * 0.2,
                    "gap {gap} ({}): margin {m:e}, the distance says {expected:e}",
                    if side > 0.0 { "miss" } else { "hit" }
                );
            }
        }
    }
}

#[test]
fn a_ray_far_from_every_boundary_has_the_cap() {
    // Through the middle of the wall, far from the sphere's rim (distance 3 > 1 + 1e-3·2D).
    let m = margin_towards(1.0, [0.0; 3], aim_passing(3.0));
    assert_eq!(m, CAP);
}

#[test]
fn margins_are_the_same_under_scaling_and_translation() {
    for x in [
        aim_passing(1.0 + 1e-4),
        aim_passing(1.0 - 3e-5),
        aim_passing(0.5),
    ] {
        let m = margin_towards(1.0, [0.0; 3], x);
        for (s, t) in [
            (1e-3, [0.0, 0.0, 0.0]),
            (1e3, [0.0, 0.0, 0.0]),
            (1.0, [1e4, -2e4, 3e4]),
            (10.0, [5e5, 5e6, 0.0]),
        ] {
            let mt = margin_towards(s, t, x);
            assert!(
                (mt - m).abs() <= 0.02 * m.max(1e-7),
                "x {x}: margin {m:e} at unit scale, {mt:e} at scale {s}, translation {t:?}"
            );
        }
    }
}

#[test]
fn coincident_faces_have_no_margin() {
    // Two rectangles in one plane, one inside the other: which is hit is decided by rounding.
    let text = r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective">
        <transform name="to_world"><lookat origin="0.1, 0.2, 5" target="0.1, 0.2, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film>
    </sensor>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/></transform><bsdf type="diffuse"/></shape>
    <shape type="rectangle"><bsdf type="diffuse"/></shape>
    <emitter type="point"><point name="position" x="0" y="0" z="3"/><rgb name="intensity" value="1, 1, 1"/></emitter>
</scene>"#;
    let sc = xml::load_str(text, Path::new("."), "coincident.xml", &[]).unwrap();
    let bvh = accel::build(AccelKind::Bvh, &sc.primitives).unwrap();
    let whitted = Whitted::new(&sc, bvh.as_ref(), Robust);
    let (ray, t_max) = sc.camera.generate_ray(2.0, 2.0);
    let m = Margins::new(&sc).sample(&whitted, &ray, t_max);
    assert_eq!(m, 0.0, "two surfaces at one depth");
}

/// An observer that counts what it is told.
#[derive(Default)]
struct Tally {
    rays: u64,
    shadows: u64,
    entered: u64,
    depth: i64,
}

impl refray::integrator::Observer for Tally {
    fn ray(&mut self, _: &Ray, _: f32, _: Option<&refray::accel::Hit>) {
        self.rays += 1;
    }
    fn surface(
        &mut self,
        _: &Ray,
        _: &refray::accel::Hit,
        _: &refray::scene::Interaction,
        _: &refray::bsdf::Scatter,
    ) {
    }
    fn shadow(&mut self, _: &Ray, _: f32, _: bool) {
        self.shadows += 1;
    }
    fn enter(&mut self, _: &refray::scene::Interaction, _: &refray::bsdf::SpecularLobe) {
        self.entered += 1;
        self.depth += 1;
    }
    fn leave(&mut self) {
        self.depth -= 1;
    }
}

#[test]
fn watching_a_path_tree_changes_no_value() {
    let sc = refray::scene::xml::load_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/seed-room.xml"),
        &[
            ("width".into(), "40".into()),
            ("height".into(), "30".into()),
        ],
    )
    .unwrap();
    let bvh = accel::build(AccelKind::Bvh, &sc.primitives).unwrap();
    let whitted = Whitted::new(&sc, bvh.as_ref(), Robust);
    let margins = Margins::new(&sc);
    let mut low = 0;
    for y in 0..30 {
        for x in 0..40 {
            let (ray, t_max) = sc.camera.generate_ray(x as f32 + 0.5, y as f32 + 0.5);
            let plain = whitted.camera_radiance(&ray, t_max, &mut RayCounts::default());
            let decisions = margins.decisions(&whitted, &ray, t_max);
            assert!(!decisions.is_empty());
            let m = margins.sample(&whitted, &ray, t_max);
            assert!((0.0..=CAP).contains(&m));
            low += usize::from(m < 1e-5);
            // An observer with state of its own sees the integrator's decisions and changes
            // no value; it sees every ray the integrator counts.
            let mut counts = RayCounts::default();
            let mut tally = Tally::default();
            let watched = whitted.camera_radiance_observed(&ray, t_max, &mut counts, &mut tally);
            assert_eq!(
                plain.to_array().map(f32::to_bits),
                watched.to_array().map(f32::to_bits)
            );
            assert_eq!(tally.rays, counts.camera + counts.specular);
            assert_eq!(tally.shadows, counts.shadow);
            assert_eq!(tally.entered, counts.specular);
            assert_eq!(tally.depth, 0, "every lobe entered is left");
        }
    }
    // Edges, shadow boundaries and the glass sphere are near decisions; most of the room is not.
    assert!(
        low > 0 && low < 30 * 40 / 4,
        "{low} of 1200 samples below 1e-5"
    );
}

fn refray(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_refray"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_map_leaves_the_image_alone_and_is_the_same_on_any_thread_count() {
    let dir = common::scratch_dir("map");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glass-sphere-stripes.xml");
    let scene = scene.to_str().unwrap();
    let out = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let size = ["-D", "width=48", "-D", "height=32", "--spp", "4", "-q"];
    let run = |o: &str, extra: &[&str]| {
        let mut args = vec!["render", scene, "-o", o];
        args.extend_from_slice(&size);
        args.extend_from_slice(extra);
        let r = refray(&args);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    };
    run(&out("plain.exr"), &[]);
    run(&out("map1.exr"), &["--margins", "--threads", "1"]);
    run(
        &out("map2.exr"),
        &["--margins", "--threads", "2", "--margin-threshold", "1e-6"],
    );
    let rgb = |p: &str| refray::output::read_exr(Path::new(p)).unwrap();
    assert_eq!(rgb(&out("plain.exr")), rgb(&out("map1.exr")));
    assert_eq!(rgb(&out("plain.exr")), rgb(&out("map2.exr")));
    let channel = |p: &str, name: &str| {
        refray::output::read_exr_channel(Path::new(p), name)
            .unwrap()
            .unwrap_or_else(|| panic!("{p} has no {name} channel"))
    };
    let (m1, m2) = (
        channel(&out("map1.exr"), "margin"),
        channel(&out("map2.exr"), "margin"),
    );
    assert_eq!(m1.len(), 48 * 32);
    assert_eq!(
        m1.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        m2.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    let low = channel(&out("map2.exr"), "low_margin_weight");
    assert!(low.iter().all(|w| (0.0..=1.0).contains(w)));
    // A pixel has low weight only if its smallest margin is below the threshold.
    for (m, w) in m2.iter().zip(&low) {
        assert!(*w == 0.0 || f64::from(*m) < 1e-6);
    }
    assert!(
        refray::output::read_exr_channel(Path::new(&out("plain.exr")), "margin")
            .unwrap()
            .is_none()
    );
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("map2.json")).unwrap()).unwrap();
    let flagged = m2.iter().filter(|&&m| f64::from(m) < 1e-6).count();
    assert_eq!(side["margins"]["threshold"], 1e-6);
    assert_eq!(side["margins"]["flagged_pixels"], flagged);
    assert!(flagged > 0, "the glass sphere's rim is near a decision");
    assert!(side["margins"]["diagonal"].as_f64().unwrap() > 0.0);
}

#[test]
fn compare_leaves_out_what_the_map_flags_and_says_how_much() {
    let dir = common::scratch_dir("trust");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/seed-room.xml");
    let scene = scene.to_str().unwrap();
    let out = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let size = ["-D", "width=64", "-D", "height=48", "--spp", "4", "-q"];
    let render = |o: &str, extra: &[&str]| {
        let mut args = vec!["render", scene, "-o", o];
        args.extend_from_slice(&size);
        args.extend_from_slice(extra);
        assert!(refray(&args).status.success());
    };
    render(&out("ref.exr"), &["--margins"]);
    render(&out("schlick.exr"), &["--fresnel", "schlick"]);
    let compare = |test: &str, reference: &str, extra: &[&str]| {
        let mut args = vec!["compare", test, reference, "--max-fraction-over", "0"];
        args.extend_from_slice(extra);
        refray(&args)
    };
    // Schlick's error is no decision: the map leaves it exposed.
    let r = compare(
        &out("schlick.exr"),
        &out("ref.exr"),
        &[
            "--trust-margin",
            "1e-5",
            "--tolerance-rel",
            "1e-4",
            "--tolerance-abs",
            "1e-6",
            "--diff",
            &out("diff.png"),
        ],
    );
    let text = String::from_utf8_lossy(&r.stdout);
    assert_eq!(r.status.code(), Some(1), "{text}");
    assert!(text.contains("left out"), "{text}");
    assert!(dir.join("diff.png").exists());
    // The reference compared with itself passes, whatever it leaves out.
    let r = compare(
        &out("ref.exr"),
        &out("ref.exr"),
        &["--trust-margin", "1e-5"],
    );
    assert!(r.status.success());
    // A map of refray's own decisions only: with a classic method it is refused, before any
    // render.
    let r = refray(&[
        "render",
        scene,
        "-o",
        &out("mixed.exr"),
        "-q",
        "--margins",
        "--offset",
        "fixed",
    ]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("classic methods"));
    assert!(!dir.join("mixed.exr").exists());
    // A reference without a map: a clear error.
    let r = compare(
        &out("ref.exr"),
        &out("schlick.exr"),
        &["--trust-margin", "1e-5"],
    );
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2));
    assert!(err.contains("--margins"), "{err}");
}

/// Every position of `scene` (vertices, sphere centres, lights) moved by at most `rho · D`, the
/// same move for the same position (so meshes stay closed), from a fixed hash.
fn perturbed(scene: &Scene, rho: f64, diagonal: f64) -> Scene {
    let step = |p: Vec3| -> Vec3 {
        let mut h = p.to_array().iter().fold(0x9e37_79b9_7f4a_7c15u64, |h, v| {
            (h ^ u64::from(v.to_bits())).wrapping_mul(0xbf58_476d_1ce4_e5b9)
        });
        let mut unit = || {
            h ^= h >> 31;
            h = h.wrapping_mul(0x94d0_49bb_1331_11eb);
            (h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let d = glam::DVec3::new(unit(), unit(), unit()) / 3f64.sqrt();
        (p.as_dvec3() + d * rho * diagonal).as_vec3()
    };
    let mut s = scene.clone();
    for prim in &mut s.primitives {
        match prim {
            refray::shape::Primitive::Triangle(t) => t.p = t.p.map(step),
            refray::shape::Primitive::Sphere(sp) => sp.center = step(sp.center),
            _ => {}
        }
    }
    s.face_normals = refray::scene::face_normals(&s.primitives);
    for light in &mut s.lights {
        match light {
            refray::light::Light::Point(l) => l.position = step(l.position),
            refray::light::Light::Spot(l) => l.position = step(l.position),
            refray::light::Light::Projector(l) => l.position = step(l.position),
            refray::light::Light::Directional(_) => {}
        }
    }
    s
}

/// The map is validated by the perturbation it is defined by: every pixel that a move of the
/// scene's positions by `ρ·D` (ρ at the level of f32 rounding) makes jump — by more than ten
/// times the exact validation tolerance, which only a decision taken the other way does — has
/// a margin below a small multiple of `ρ`. (A map that missed a decision would leave such a
/// pixel unflagged.) Smaller changes are the continuous conditioning of a value (a light's hot
/// spot seen in a curved mirror, a conductor at grazing), which margins do not measure.
#[test]
fn what_a_perturbation_changes_the_map_flags() {
    let mut total_changed = 0;
    for name in [
        "seed-room",
        "glass-sphere-stripes",
        "tir-prism",
        "small-room",
        "conductors-grazing",
        "thin-panes",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/{name}.xml"));
        let defines = [
            ("width".into(), "192".into()),
            ("height".into(), "128".into()),
        ];
        let sc = xml::load_file(&path, &defines).unwrap();
        let diagonal = Margins::new(&sc).diagonal();
        let bvh = accel::build(AccelKind::Bvh, &sc.primitives).unwrap();
        let whitted = Whitted::new(&sc, bvh.as_ref(), Robust);
        let pool = refray::render::thread_pool(Some(2), sc.max_depth).unwrap();
        let window = refray::film::Window {
            x: 0,
            y: 0,
            width: 192,
            height: 128,
        };
        let map = refray::margins::margin_map(&whitted, window, 2, 1e-5, &pool, false);
        let settings = refray::render::RenderSettings {
            samples_per_axis: 2,
            threads: Some(2),
            progress: false,
            window: None,
        };
        let (a, _) = refray::render::render(&sc, bvh.as_ref(), &settings).unwrap();
        let mut peak: Vec<f32> = a.pixels.iter().map(|p| p.max_element()).collect();
        peak.sort_by(f32::total_cmp);
        let bright = f64::from(peak[peak.len() * 999 / 1000]);
        for rho in [1e-6, 3e-7, 1e-7] {
            let moved = perturbed(&sc, rho, diagonal);
            let bvh2 = accel::build(AccelKind::Bvh, &moved.primitives).unwrap();
            let (b, _) = refray::render::render(&moved, bvh2.as_ref(), &settings).unwrap();
            let (mut changed, mut unflagged) = (0, Vec::new());
            for (k, (pa, pb)) in a.pixels.iter().zip(&b.pixels).enumerate() {
                let over = (0..3).any(|c| {
                    let (x, y) = (f64::from(pa[c]), f64::from(pb[c]));
                    (x - y).abs() > 10.0 * (1e-4 * x.abs().max(y.abs()) + 1e-5 * bright)
                });
                if over {
                    changed += 1;
                    if f64::from(map.min[k]) >= 4.0 * rho {
                        unflagged.push((k % 192, k / 192, map.min[k], *pa, *pb));
                    }
                }
            }
            assert!(
                unflagged.is_empty(),
                "{name}, ρ = {rho:e}: {} of {changed} changed pixels have margins ≥ 4ρ: {:?}",
                unflagged.len(),
                &unflagged[..unflagged.len().min(8)]
            );
            eprintln!("{name}, ρ = {rho:e}: {changed} pixels jumped");
            total_changed += changed;
        }
    }
    assert!(
        total_changed > 0,
        "the perturbations changed nothing: no test"
    );
}

#[test]
fn a_crop_of_the_map_is_the_map_of_the_crop() {
    // A filtered film (its samples reach neighbouring pixels) with a sampled border.
    for name in ["gaussian-film-edges", "sample-border"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/{name}.xml"));
        let defines = [
            ("width".into(), "60".into()),
            ("height".into(), "40".into()),
        ];
        let sc = xml::load_file(&path, &defines).unwrap();
        let bvh = accel::build(AccelKind::Bvh, &sc.primitives).unwrap();
        let whitted = Whitted::new(&sc, bvh.as_ref(), Robust);
        let pool = refray::render::thread_pool(Some(2), sc.max_depth).unwrap();
        let full = refray::film::Window {
            x: 0,
            y: 0,
            width: 60,
            height: 40,
        };
        let crop = refray::film::Window {
            x: 7,
            y: 13,
            width: 41,
            height: 22,
        };
        let a = refray::margins::margin_map(&whitted, full, 2, 1e-5, &pool, false);
        let b = refray::margins::margin_map(&whitted, crop, 2, 1e-5, &pool, false);
        for y in 0..crop.height {
            for x in 0..crop.width {
                let (i, j) = (
                    ((crop.y + y) * 60 + crop.x + x) as usize,
                    (y * crop.width + x) as usize,
                );
                assert_eq!(a.min[i].to_bits(), b.min[j].to_bits(), "{name} ({x}, {y})");
                assert_eq!(a.low_weight[i].to_bits(), b.low_weight[j].to_bits());
            }
        }
    }
}

#[test]
fn merged_tiles_carry_the_map_of_the_whole() {
    let dir = common::scratch_dir("merge-map");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/gaussian-film-edges.xml");
    let scene = scene.to_str().unwrap();
    let out = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let render = |o: &str, extra: &[&str]| {
        let mut args = vec![
            "render",
            scene,
            "-o",
            o,
            "-D",
            "width=40",
            "-D",
            "height=30",
        ];
        args.extend_from_slice(&["--spp", "4", "-q", "--margins"]);
        args.extend_from_slice(extra);
        let r = refray(&args);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    };
    render(&out("whole.exr"), &[]);
    render(&out("top.exr"), &["--crop", "0,0,40,13"]);
    render(&out("bottom.exr"), &["--crop", "0,13,40,17"]);
    let r = refray(&[
        "merge",
        &out("top.exr"),
        &out("bottom.exr"),
        "-o",
        &out("merged.exr"),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for channel in ["margin", "low_margin_weight", "R"] {
        let read = |p: &str| {
            refray::output::read_exr_channel(Path::new(p), channel)
                .unwrap()
                .unwrap()
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(
            read(&out("whole.exr")),
            read(&out("merged.exr")),
            "{channel}"
        );
    }
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("merged.json")).unwrap()).unwrap();
    let whole: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("whole.json")).unwrap()).unwrap();
    assert_eq!(side["margins"], whole["margins"]);
    // A tile with a map and one without are not tiles of one render.
    let r = refray(&[
        "render",
        scene,
        "-o",
        &out("plain.exr"),
        "-D",
        "width=40",
        "-D",
        "height=30",
        "--spp",
        "4",
        "-q",
        "--crop",
        "0,13,40,17",
    ]);
    assert!(r.status.success());
    let r = refray(&[
        "merge",
        &out("top.exr"),
        &out("plain.exr"),
        "-o",
        &out("mixed.exr"),
    ]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("margins"));
}
