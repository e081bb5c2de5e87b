//! A scene translated far from the origin (up to 1e7, and to UTM-like coordinates) renders as
//! the untranslated scene does, because the loader anchors it (`src/scene/anchor.rs`):
//! - (a) loading a random small scene translated by `t` gives the untranslated scene's local
//!   geometry, up to the f64 rounding of `x + t − A` (bit for bit where that is exact);
//! - (b) rays through the translated scene hit the same primitives at the same distances, and
//!   rays spawned from the hits do not hit their own surface again;
//! - (c) no ray from inside a closed mesh placed far out escapes it;
//! - the seed room, the glass torus and the small room translated by 1e3, 1e5, 1e7 and
//!   (5e5, 5e6, 0) render within 1e-3 relative of the untranslated image on all but 0.2 % of
//!   pixels, with refray's own `compare`.
//!
//! Each property is also checked to fail with the anchor switched off
//! ([`AnchorPolicy::Off`], f32 world coordinates), so the tests can fail.

mod common;

use std::fmt::Write as _;
use std::path::Path;

use glam::{DVec3, Vec3};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use refray::accel::{self, AccelKind, Intersector};
use refray::compare::{Tolerance, compare};
use refray::ray::{Ray, offset_ray_origin};
use refray::render::{RenderSettings, render};
use refray::scene::anchor::AnchorPolicy;
use refray::scene::xml::{IntegratorPolicy, load_str_anchored};
use refray::scene::{Scene, SceneError};
use refray::shape::Primitive;
use refray::testing::{Aim, ClosedMesh, Placement, probe_rays};

// ---- Translating a scene file ----------------------------------------------------------------

fn vec_of(node: roxmltree::Node<'_, '_>) -> DVec3 {
    if let Some(v) = node.attribute("value") {
        let v: Vec<f64> = v
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().unwrap())
            .collect();
        return DVec3::new(v[0], v[1], v[2]);
    }
    let a = |k| node.attribute(k).map_or(0.0, |s: &str| s.parse().unwrap());
    DVec3::new(a("x"), a("y"), a("z"))
}

fn fmt(v: DVec3) -> String {
    format!("{:?}, {:?}, {:?}", v.x, v.y, v.z)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('"', "&quot;")
}

fn child<'a, 'i>(
    n: roxmltree::Node<'a, 'i>,
    tag: &str,
    name: &str,
) -> Option<roxmltree::Node<'a, 'i>> {
    n.children()
        .find(|c| c.has_tag_name(tag) && c.attribute("name") == Some(name))
}

/// Writes `node` with every position moved by `t`, as the atlas translates scenes: the camera's
/// lookat origin and target, sphere centres (spheres without a `to_world`), point light
/// positions; every other shape (and a point light given by `to_world`) gets `<translate>`
/// appended to its `to_world`.
fn write(node: roxmltree::Node<'_, '_>, t: DVec3, out: &mut String) {
    if !node.is_element() {
        return;
    }
    let tag = node.tag_name().name();
    let parent = node.parent_element();
    let ptype = parent.and_then(|p| p.attribute("type")).unwrap_or("");
    let ptag = parent.map_or("", |p| p.tag_name().name());
    let moved_point = tag == "point"
        && ((ptag == "shape" && ptype == "sphere" && node.attribute("name") == Some("center"))
            || (ptag == "emitter"
                && ptype == "point"
                && node.attribute("name") == Some("position")));
    if moved_point {
        let _ = write!(
            out,
            "<point name=\"{}\" value=\"{}\"/>",
            node.attribute("name").unwrap(),
            fmt(vec_of(node) + t)
        );
        return;
    }
    if tag == "lookat" {
        let p = |k: &str| {
            let v: Vec<f64> = node
                .attribute(k)
                .unwrap()
                .split(',')
                .map(|s| s.trim().parse().unwrap())
                .collect();
            DVec3::new(v[0], v[1], v[2]) + t
        };
        let up = node.attribute("up").unwrap_or("0, 1, 0");
        let _ = write!(
            out,
            "<lookat origin=\"{}\" target=\"{}\" up=\"{up}\"/>",
            fmt(p("origin")),
            fmt(p("target"))
        );
        return;
    }
    let _ = write!(out, "<{tag}");
    for a in node.attributes() {
        let _ = write!(out, " {}=\"{}\"", a.name(), escape(a.value()));
    }
    out.push('>');
    for c in node.children() {
        write(c, t, out);
    }
    let typ = node.attribute("type").unwrap_or("");
    let moves_frame = (tag == "shape"
        && !(typ == "sphere" && child(node, "transform", "to_world").is_none()))
        || (tag == "emitter" && typ == "point" && child(node, "point", "position").is_none())
        || (tag == "emitter" && matches!(typ, "spot" | "projector"));
    if tag == "transform"
        && node.attribute("name") == Some("to_world")
        && ptag != "sensor"
        && (ptag == "shape"
            || (ptag == "emitter" && matches!(ptype, "point" | "spot" | "projector")))
        // A `lookat` in it was moved already.
        && node.children().all(|c| c.tag_name().name() != "lookat")
    {
        let _ = write!(out, "<translate value=\"{}\"/>", fmt(t));
    }
    if moves_frame && child(node, "transform", "to_world").is_none() {
        let _ = write!(
            out,
            "<transform name=\"to_world\"><translate value=\"{}\"/></transform>",
            fmt(t)
        );
    }
    if tag == "shape"
        && typ == "sphere"
        && child(node, "transform", "to_world").is_none()
        && child(node, "point", "center").is_none()
    {
        let _ = write!(out, "<point name=\"center\" value=\"{}\"/>", fmt(t));
    }
    let _ = write!(out, "</{tag}>");
}

/// `text` with every position moved by `t`.
fn translated(text: &str, t: DVec3) -> String {
    let doc = roxmltree::Document::parse(text).unwrap();
    let mut out = String::new();
    write(doc.root_element(), t, &mut out);
    out
}

fn load(text: &str, defines: &[(&str, &str)], anchor: AnchorPolicy) -> Result<Scene, SceneError> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let defines: Vec<(String, String)> = defines
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    load_str_anchored(
        text,
        &dir,
        "translated.xml",
        &defines,
        IntegratorPolicy::RequireWhitted,
        anchor,
    )
    .map(|(s, _)| s)
}

// ---- (a) local geometry -----------------------------------------------------------------------

/// A random small scene: rectangles with dyadic matrices, dyadic spheres, a point light and a
/// camera, all within a few units of the origin.
/// Bounds on the boxes the anchor rule sees in a [`small_scene`] (rectangles: `to_world` of
/// `[−1, 1]³`; spheres: centre ± radius): per axis a rectangle's box reaches at most
/// |translation| + Σ|linear row| < 2 + (4.5 + 2 + 2), a sphere's 2 + 1, so its centre lies
/// within `MAX_CENTRE` of the origin and its diagonal is below `MAX_DIAGONAL`.
const MAX_CENTRE: f64 = 10.5;
const MAX_DIAGONAL: f64 = 2.0 * MAX_CENTRE * 1.732_050_808;

fn small_scene() -> impl Strategy<Value = String> {
    let d = |lo: i32, hi: i32| (lo..hi).prop_map(|k| f64::from(k) / 64.0);
    let rect = proptest::collection::vec(d(-128, 128), 12);
    let sphere = (d(-128, 128), d(-128, 128), d(-128, 128), d(8, 64));
    (
        proptest::collection::vec(rect, 1..4),
        proptest::collection::vec(sphere, 0..3),
        proptest::collection::vec(d(-64, 64), 3),
    )
        .prop_map(|(rects, spheres, light)| {
            let mut s = String::from(
                "<scene version=\"3.0.0\"><integrator type=\"whitted\"/>\
                 <sensor type=\"perspective\"><float name=\"fov\" value=\"60\"/>\
                 <transform name=\"to_world\"><lookat origin=\"0.125, 0.25, 6\" \
                 target=\"0, 0, 0\" up=\"0, 1, 0\"/></transform>\
                 <film type=\"hdrfilm\"><integer name=\"width\" value=\"24\"/>\
                 <integer name=\"height\" value=\"16\"/><rfilter type=\"box\"/></film>\
                 </sensor>",
            );
            for r in &rects {
                let mut m = r.clone();
                // Keep the linear part invertible: strengthen the diagonal.
                m[0] += 2.5;
                m[5] += 2.5;
                m[10] += 2.5;
                let rows: Vec<String> = m.iter().map(|v| format!("{v:?}")).collect();
                let _ = write!(
                    s,
                    "<shape type=\"rectangle\"><transform name=\"to_world\"><matrix value=\"{} 0 0 0 1\"/>\
                     </transform></shape>",
                    rows.join(" ")
                );
            }
            for (x, y, z, r) in &spheres {
                let _ = write!(
                    s,
                    "<shape type=\"sphere\"><point name=\"center\" x=\"{x:?}\" y=\"{y:?}\" z=\"{z:?}\"/>\
                     <float name=\"radius\" value=\"{r:?}\"/></shape>"
                );
            }
            let _ = write!(
                s,
                "<emitter type=\"point\"><point name=\"position\" value=\"{:?}, {:?}, {:?}\"/></emitter></scene>",
                light[0], light[1], light[2]
            );
            s
        })
}

/// Every position of the scene in local coordinates: vertices, sphere centres, disk and
/// cylinder origins, lights, camera.
fn positions(s: &Scene) -> Vec<Vec3> {
    let mut out = Vec::new();
    for p in &s.primitives {
        match p {
            Primitive::Triangle(t) => out.extend(t.p),
            Primitive::Sphere(sp) => out.push(sp.center),
            Primitive::Disk(d) => out.push(d.frame.world_from_object().translation.as_vec3()),
            Primitive::Cylinder(c) => {
                out.push(c.frame.world_from_object().translation.as_vec3());
            }
        }
    }
    for l in &s.lights {
        if let refray::light::Light::Point(p) = l {
            out.push(p.position);
        }
    }
    out.push(s.camera.world_from_camera.translation.into());
    out
}

/// The translation, log-uniform in magnitude up to 1e7, along a random direction; `grid`
/// rounds it to a multiple of 64, where the anchor moves by exactly `t`.
fn translation() -> impl Strategy<Value = (DVec3, bool)> {
    (
        common::log_uniform(1.0, 1e7),
        common::unit_vector(),
        any::<bool>(),
    )
        .prop_map(|(m, d, grid)| {
            let t = d * m;
            if grid {
                ((t / 64.0).round() * 64.0, true)
            } else {
                (t, false)
            }
        })
}

/// Checks (a) for one scene and translation; `Err` says what differs.
fn local_geometry_matches(text: &str, t: DVec3, anchor: AnchorPolicy) -> Result<(), String> {
    let u = load(text, &[], AnchorPolicy::Auto).unwrap();
    let moved = load(&translated(text, t), &[], anchor).unwrap();
    let (pu, pt) = (positions(&u), positions(&moved));
    assert_eq!(pu.len(), pt.len());
    // What the translated scene's local coordinates must be, exactly: x + t − A.
    let r = t + u.anchor - moved.anchor;
    let extent = pu
        .iter()
        .fold(0.0f64, |m, p| m.max(f64::from(p.abs().max_element())));
    for (a, b) in pu.iter().zip(&pt) {
        let want = a.as_dvec3() + r;
        let err = (b.as_dvec3() - want).abs().max_element();
        // Each side rounds once to f32 (half an ulp of its own magnitude); the f64 sums add
        // ~1e-16 of |t|.
        let bound = (f64::from(a.abs().max_element()) + f64::from(b.abs().max_element()))
            * f64::from(f32::EPSILON)
            + 4e-16 * t.abs().max_element();
        if err > bound {
            return Err(format!(
                "t {t}: local {b} is {err:e} from the untranslated {a} + {r} (bound {bound:e})"
            ));
        }
        if r == DVec3::ZERO && a != b {
            return Err(format!(
                "t {t} on the anchor's grid: local {b} is not bit-identical to {a}"
            ));
        }
        // Precision follows the scene's extent, not its distance: local coordinates stay small.
        // The anchor rule keeps the translated shapes' box centre c within 4 D of the local
        // origin (A = 0 when |c_i| ≤ 4 D, else within g/2 < D of A), so a point x + t lies
        // within 4 D + |x| + |c_untranslated| of it, however far t goes.
        if f64::from(b.abs().max_element()) > 4.0 * MAX_DIAGONAL + extent + MAX_CENTRE {
            return Err(format!(
                "t {t}: local coordinate {b} is far from the local origin (extent {extent})"
            ));
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(common::proptest_config(64))]

    #[test]
    fn translated_scenes_load_the_same_local_geometry(text in small_scene(), (t, _) in translation()) {
        if let Err(e) = local_geometry_matches(&text, t, AnchorPolicy::Auto) {
            prop_assert!(false, "{}", e);
        }
    }

    #[test]
    fn translated_rays_hit_the_same_primitives_and_spawn_cleanly(
        text in small_scene(), (t, grid) in translation()
    ) {
        if let Err(e) = rays_match(&text, t, AnchorPolicy::Auto, grid) {
            prop_assert!(false, "{}", e);
        }
    }
}

#[test]
fn on_the_anchor_grid_local_geometry_is_bit_identical() {
    let text = "<scene version=\"3.0.0\"><integrator type=\"whitted\"/>\
        <sensor type=\"perspective\"><transform name=\"to_world\"><lookat origin=\"0.5, 0.25, 6\" \
        target=\"0, 0, 0\" up=\"0, 1, 0\"/></transform></sensor>\
        <shape type=\"rectangle\"><transform name=\"to_world\"><matrix value=\"2 0.25 0 0.5  0 0 1 -1  0 -3 0 0.75  0 0 0 1\"/></transform></shape>\
        <shape type=\"sphere\"><point name=\"center\" x=\"0.375\" y=\"0.5\" z=\"-0.25\"/><float name=\"radius\" value=\"0.5\"/></shape>\
        <emitter type=\"point\"><point name=\"position\" value=\"0, 2, 1\"/></emitter></scene>";
    for t in [
        DVec3::new(1024.0, 0.0, 0.0),
        DVec3::new(5e5, 5e6, 0.0),
        DVec3::new(-64.0 * 150_001.0, 64.0 * 77.0, 1e7),
    ] {
        let u = load(text, &[], AnchorPolicy::Auto).unwrap();
        let moved = load(&translated(text, t), &[], AnchorPolicy::Auto).unwrap();
        assert_eq!(u.anchor, DVec3::ZERO);
        assert_eq!(
            moved.anchor, t,
            "the anchor moves with a translation on its grid"
        );
        assert_eq!(positions(&u), positions(&moved), "t {t}");
    }
}

#[test]
fn without_the_anchor_local_geometry_differs() {
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let text = small_scene().new_tree(&mut runner).unwrap().current();
    for t in [DVec3::new(1e5, 2e4, 0.0), DVec3::new(5e5, 5e6, 0.0)] {
        assert!(local_geometry_matches(&text, t, AnchorPolicy::Auto).is_ok());
        assert!(
            local_geometry_matches(&text, t, AnchorPolicy::Off).is_err(),
            "t {t}: the check passes without the anchor"
        );
    }
}

// ---- (b) intersection and spawning ------------------------------------------------------------

/// Camera rays through a grid of pixels of both scenes: the same primitive, `t` within
/// rounding, and reflected rays spawned at the translated hits do not hit their own surface.
fn rays_match(text: &str, t: DVec3, anchor: AnchorPolicy, exact: bool) -> Result<(), String> {
    let u = load(text, &[], AnchorPolicy::Auto).unwrap();
    let moved = load(&translated(text, t), &[], anchor).unwrap();
    let (bu, bt) = (
        accel::build(AccelKind::Bvh, &u.primitives).unwrap(),
        accel::build(AccelKind::Bvh, &moved.primitives).unwrap(),
    );
    let extent = positions(&u)
        .iter()
        .fold(0.0f32, |m, p| m.max(p.abs().max_element()));
    let (mut hits, mut flips) = (0, 0);
    for j in 0..16 {
        for i in 0..24 {
            let (px, py) = (i as f32 + 0.5, j as f32 + 0.5);
            let (ru, tu_max) = u.camera.generate_ray(px, py);
            let (rt, tt_max) = moved.camera.generate_ray(px, py);
            let (hu, ht) = (bu.intersect(&ru, tu_max), bt.intersect(&rt, tt_max));
            match (hu, ht) {
                (None, None) => {}
                (Some(a), Some(b)) if a.prim == b.prim => {
                    hits += 1;
                    let dt = (a.hit.t - b.hit.t).abs();
                    // Both scenes round the same geometry within an ulp of its extent; moving
                    // a surface by δ along its normal moves a hit by δ/|cos θ| along the ray,
                    // so grazing hits may differ more.
                    let cos = ru.d.dot(u.interaction(&ru, &a).n_geo).abs().max(1e-6);
                    let bound = 64.0 * f32::EPSILON * (extent / cos + a.hit.t);
                    if dt > bound {
                        return Err(format!(
                            "t {t}, pixel ({i}, {j}): prim {} at t {} vs {} (bound {bound:e})",
                            a.prim, a.hit.t, b.hit.t
                        ));
                    }
                    if exact && u.anchor + t == moved.anchor && a != b {
                        return Err(format!(
                            "t {t} on the grid, pixel ({i}, {j}): {a:?} vs {b:?}"
                        ));
                    }
                    spawn_is_clean(&moved, bt.as_ref(), &rt, &b)?;
                }
                _ => flips += 1,
            }
        }
    }
    // Silhouettes may flip: a ray within rounding of an edge.
    if flips > 2 + hits / 50 {
        return Err(format!(
            "t {t}: {flips} rays hit other primitives ({hits} agreed)"
        ));
    }
    Ok(())
}

/// A reflected ray spawned at `hit` (towards the side it was seen from) must not hit the same
/// primitive: triangles are flat, and a sphere is convex seen from outside.
fn spawn_is_clean(
    scene: &Scene,
    acc: &dyn Intersector,
    ray: &Ray,
    hit: &refray::accel::Hit,
) -> Result<(), String> {
    let it = scene.interaction(ray, hit);
    let n = it.n_geo;
    let wi = ray.d - 2.0 * ray.d.dot(n) * n;
    if let Primitive::Sphere(s) = scene.primitives[hit.prim as usize]
        && (ray.o - s.center).length() <= s.radius * 1.001
    {
        return Ok(());
    }
    let o = offset_ray_origin(it.p, it.p_error, n, wi);
    if let Some(again) = acc.intersect(&Ray::new(o, wi), f32::INFINITY)
        && again.prim == hit.prim
    {
        return Err(format!(
            "a ray spawned at {} (world {}) hits its own primitive {} again at t {}",
            it.p,
            scene.to_world(it.p),
            hit.prim,
            again.hit.t
        ));
    }
    Ok(())
}

#[test]
fn without_the_anchor_far_rays_disagree() {
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let text = small_scene().new_tree(&mut runner).unwrap().current();
    let t = DVec3::new(3e6, -2e6, 5e6);
    assert!(rays_match(&text, t, AnchorPolicy::Auto, false).is_ok());
    assert!(
        rays_match(&text, t, AnchorPolicy::Off, false).is_err(),
        "rays agree without the anchor"
    );
}

// ---- (c) watertightness far out ---------------------------------------------------------------

/// The closed noisy torus, written as an OBJ with shared vertices and placed by its `to_world`
/// (scaled to a tube radius of 0.15, then moved by `t`); probe rays from inside it (in the
/// loaded scene's local coordinates) that escape.
fn escapes_far_out(t: DVec3, anchor: AnchorPolicy, count: usize) -> usize {
    let mesh = ClosedMesh::Torus { n: 48, m: 24 };
    let local = mesh.triangles();
    let dir = common::scratch_dir(&format!("torus-{}", t.x as i64));
    let mut ids = std::collections::HashMap::new();
    let (mut verts, mut faces) = (String::new(), String::new());
    for p in &local {
        let Primitive::Triangle(tri) = p else {
            unreachable!()
        };
        let idx: Vec<usize> = tri
            .p
            .iter()
            .map(|v| {
                let key = v.to_array().map(f32::to_bits);
                let next = ids.len() + 1;
                *ids.entry(key).or_insert_with(|| {
                    let _ = writeln!(verts, "v {:?} {:?} {:?}", v.x, v.y, v.z);
                    next
                })
            })
            .collect();
        let _ = writeln!(faces, "f {} {} {}", idx[0], idx[1], idx[2]);
    }
    let obj = dir.join("torus.obj");
    std::fs::write(&obj, verts + &faces).unwrap();
    let text = format!(
        "<scene version=\"3.0.0\"><integrator type=\"whitted\"/><sensor type=\"perspective\"/>\
         <shape type=\"obj\"><string name=\"filename\" value=\"{}\"/>\
         <transform name=\"to_world\"><scale value=\"0.05\"/><translate value=\"{}\"/></transform>\
         </shape></scene>",
        obj.display(),
        fmt(t)
    );
    let scene = load(&text, &[], anchor).unwrap();
    let bvh = accel::build(AccelKind::Bvh, &scene.primitives).unwrap();
    // The interior points, moved as the mesh was: by t, then by −A, in f64.
    let place = Placement {
        scale: 0.05,
        translation: t - scene.anchor,
    };
    let mut escaped = 0;
    for aim in [Aim::Edge, Aim::Vertex] {
        let rays = probe_rays(mesh, &local, &scene.primitives, place, aim, count, 11);
        escaped += rays
            .iter()
            .filter(|r| bvh.intersect(r, f32::INFINITY).is_none())
            .count();
    }
    escaped
}

proptest! {
    #![proptest_config(common::proptest_config(6))]

    #[test]
    fn no_ray_escapes_a_closed_mesh_far_out((t, _) in translation()) {
        prop_assert_eq!(escapes_far_out(t, AnchorPolicy::Auto, 4000), 0, "t {}", t);
    }
}

#[test]
fn without_the_anchor_rays_escape_far_out() {
    let t = DVec3::new(4e6, 3e6, 1e7);
    assert_eq!(escapes_far_out(t, AnchorPolicy::Auto, 4000), 0);
    assert!(escapes_far_out(t, AnchorPolicy::Off, 4000) > 0);
}

// ---- Images -----------------------------------------------------------------------------------

const TRANSLATIONS: [[f64; 3]; 4] = [
    [480.0, 600.0, 640.0], // 1e3 along (0.48, 0.6, 0.64), the atlas's direction
    [48_000.0, 60_000.0, 64_000.0], // 1e5
    [4.8e6, 6e6, 6.4e6],   // 1e7
    [5e5, 5e6, 0.0],       // UTM-like easting, northing
];

/// The fraction of pixels of `scene` translated by `t` off the untranslated render by more
/// than 1e-3 relative, at 96 × 64 and one sample per pixel (both through the BVH).
fn image_error(scene: &str, t: DVec3, anchor: AnchorPolicy) -> f64 {
    image_error_with(scene, t, anchor, AccelKind::Bvh)
}

/// [`image_error`] with the translated scene rendered through `accel`.
fn image_error_with(scene: &str, t: DVec3, anchor: AnchorPolicy, accel_kind: AccelKind) -> f64 {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenes")
            .join(format!("{scene}.xml")),
    )
    .unwrap();
    let defines = [("width", "96"), ("height", "64"), ("spp", "1")];
    let settings = RenderSettings {
        samples_per_axis: 1,
        threads: None,
        progress: false,
        window: None,
    };
    let image = |s: &Scene, kind: AccelKind| {
        let acc = accel::build(kind, &s.primitives).unwrap();
        render(s, acc.as_ref(), &settings).unwrap().0
    };
    let reference = image(
        &load(&text, &defines, AnchorPolicy::Auto).unwrap(),
        AccelKind::Bvh,
    );
    let moved = image(
        &load(&translated(&text, t), &defines, anchor).unwrap(),
        accel_kind,
    );
    let m = compare(
        &moved,
        &reference,
        Tolerance {
            abs: 0.0,
            rel: 1e-3,
        },
    )
    .unwrap();
    m.fraction_over
}

#[test]
fn translated_scenes_render_as_at_the_origin() {
    for scene in ["seed-room", "glass-torus", "small-room", "disk-cylinder"] {
        for t in TRANSLATIONS {
            let t = DVec3::from_array(t);
            let f = image_error(scene, t, AnchorPolicy::Auto);
            assert!(
                f <= 0.002,
                "{scene} translated by {t}: {:.2} % of pixels off by more than 1e-3",
                100.0 * f
            );
        }
    }
}

#[test]
fn without_the_anchor_translated_scenes_break() {
    let f = image_error(
        "small-room",
        DVec3::from_array(TRANSLATIONS[3]),
        AnchorPolicy::Off,
    );
    assert!(f > 0.1, "only {:.2} % of pixels off", 100.0 * f);
}

/// Embree is given local coordinates too: far out it renders as the BVH does at the origin.
#[cfg(feature = "embree")]
#[test]
fn embree_renders_translated_scenes_as_at_the_origin() {
    for scene in ["glass-torus", "small-room"] {
        let t = DVec3::from_array(TRANSLATIONS[3]);
        let f = image_error_with(scene, t, AnchorPolicy::Auto, AccelKind::Embree);
        assert!(
            f <= 0.002,
            "{scene} at {t} through Embree: {:.2} %",
            100.0 * f
        );
        let f = image_error_with(scene, t, AnchorPolicy::Off, AccelKind::Embree);
        assert!(
            f > 0.1,
            "{scene} at {t} through Embree without the anchor: {:.2} %",
            100.0 * f
        );
    }
}
