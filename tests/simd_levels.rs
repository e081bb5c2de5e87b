//! Every SIMD level of the packet traversal gives the same bits: the packet answers at each
//! level the CPU has equal brute force's per-ray answers, and images rendered at each level are
//! identical (and identical to tracing one ray at a time). Runs in a process of its own, since
//! the level is process-wide; within it the tests take turns ([`level_lock`]), so that the level
//! a test forces is the one its kernels run at, however the test threads are scheduled.

use glam::Vec3;
use refray::accel::brute::Brute;
use refray::accel::bvh::Bvh;
use refray::accel::{self, AccelKind, Hit, HitLanes, Intersector};
use refray::integrator::{RayCounts, Robust, Whitted};
use refray::ray::{Ray, RayLanes};
use refray::render::{RenderSettings, render};
use refray::scene::xml;
use refray::simd::{self, Level};
use refray::testing::{Rng, noisy_torus};

/// The SIMD level is process-wide and the tests of this file run on threads of one process:
/// each holds this lock throughout.
static LEVEL_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn level_lock() -> std::sync::MutexGuard<'static, ()> {
    LEVEL_LOCK
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn bits(h: Option<Hit>) -> Option<(u32, u32, u32, u32)> {
    h.map(|h| {
        (
            h.prim,
            h.hit.t.to_bits(),
            h.hit.b1.to_bits(),
            h.hit.b2.to_bits(),
        )
    })
}

/// Coherent packets (camera-like) and incoherent ones through a closed mesh with spheres.
fn rays(rng: &mut Rng) -> (Vec<Ray>, Vec<f32>) {
    let (mut rays, mut t_max) = (Vec::new(), Vec::new());
    for k in 0..3000 {
        let o = Vec3::new(rng.range_f32(-3.0, 3.0), rng.range_f32(-3.0, 3.0), 3.0);
        let aim = Vec3::new(rng.range_f32(-1.0, 1.0), rng.range_f32(-0.3, 0.3), 0.0);
        for _ in 0..16 {
            let d = if k % 4 == 0 {
                rng.unit_vector().as_vec3()
            } else {
                let j = Vec3::new(rng.range_f32(-0.01, 0.01), rng.range_f32(-0.01, 0.01), 0.0);
                (aim + j - o).normalize()
            };
            rays.push(Ray::new(o, d));
            t_max.push(if k % 3 == 0 {
                rng.range_f32(0.5, 5.0)
            } else {
                f32::INFINITY
            });
        }
    }
    (rays, t_max)
}

#[test]
fn packets_agree_with_brute_force_at_every_level() {
    let _level = level_lock();
    let mut prims = noisy_torus(48, 24);
    for c in [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.2, 0.0)] {
        prims.push(refray::shape::Primitive::Sphere(refray::shape::Sphere {
            center: c,
            radius: 0.3,
        }));
    }
    let bvh = Bvh::new(&prims);
    let brute = Brute::new(&prims);
    let (rays, t_max) = rays(&mut Rng::new(7));
    let expected: Vec<_> = rays
        .iter()
        .zip(&t_max)
        .map(|(r, &t)| brute.intersect(r, t))
        .collect();
    assert!(expected.iter().filter(|h| h.is_some()).count() > rays.len() / 10);
    // The portable build (plain arrays) is a level of its own on every CPU, x86 included.
    assert_eq!(Level::available()[0], Level::Portable);
    for level in Level::available() {
        simd::force(Some(level)).unwrap();
        let mut hits = vec![None; rays.len()];
        let mut blocked = vec![false; rays.len()];
        let lanes: RayLanes = rays.iter().copied().collect();
        bvh.intersect_many(lanes.slice(), &t_max, &mut hits);
        bvh.occluded_many(lanes.slice(), &t_max, &mut blocked);
        // The same answers coordinate by coordinate, from the BVH's packets and from the
        // trait's default (brute force's), into buffers that held other answers.
        // A short last packet too (37 rays).
        for n in [rays.len(), 37] {
            let (mut from_bvh, mut from_brute) = (HitLanes::default(), HitLanes::default());
            for out in [&mut from_bvh, &mut from_brute] {
                out.resize(n + 5);
                out.prim.fill(0);
            }
            let some = lanes.slice().range(0..n);
            bvh.intersect_lanes(some, &t_max[..n], &mut from_bvh);
            brute.intersect_lanes(some, &t_max[..n], &mut from_brute);
            assert_eq!((from_bvh.len(), from_brute.len()), (n, n));
            for (i, e) in expected[..n].iter().enumerate() {
                assert_eq!(bits(from_bvh.get(i)), bits(*e), "{level:?}: lanes, ray {i}");
                assert_eq!(bits(from_brute.get(i)), bits(*e), "brute's lanes, ray {i}");
            }
        }
        for (i, e) in expected.iter().enumerate() {
            assert_eq!(bits(hits[i]), bits(*e), "{level:?}: ray {:?}", rays[i]);
            assert_eq!(
                blocked[i],
                e.is_some(),
                "{level:?}: occluded, ray {:?}",
                rays[i]
            );
        }
    }
    simd::force(None).unwrap();
}

/// Scene `scenes/NAME.xml` with `defines`, and its BVH.
fn scene_and_bvh(
    name: &str,
    defines: &[(&str, &str)],
) -> (refray::scene::Scene, Box<dyn Intersector>) {
    let path = match name {
        FLIPPED => {
            // Written where the tests' build puts its files, per process.
            let dir = format!("{}/target", env!("CARGO_MANIFEST_DIR"));
            let path = format!("{dir}/flipped-faces-{}.xml", std::process::id());
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(&path, FLIPPED_XML).unwrap();
            path
        }
        _ => format!("{}/scenes/{name}.xml", env!("CARGO_MANIFEST_DIR")),
    };
    let defines: Vec<(String, String)> = defines
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let scene = xml::load_file(std::path::Path::new(&path), &defines).unwrap();
    if name == FLIPPED {
        std::fs::remove_file(&path).unwrap();
    }
    let bvh = accel::build(AccelKind::Bvh, &scene.primitives).unwrap();
    (scene, bvh)
}

/// The name of a scene of diffuse triangle meshes with flipped normals, seen from both
/// sides (not among `scenes/`: [`FLIPPED_XML`]).
const FLIPPED: &str = "flipped-faces";
const FLIPPED_XML: &str = r#"<scene version="3.0.0">
    <integrator type="whitted"><integer name="max_depth" value="3"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="stratified"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="24"/></film>
    </sensor>
    <bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.6, 0.5, 0.4"/></bsdf>
    <!-- Facing the camera only once flipped, and a room: a cube flipped to face inwards. -->
    <shape type="rectangle">
        <transform name="to_world"><rotate y="1" angle="180"/><translate x="-1.2"/></transform>
        <boolean name="flip_normals" value="true"/><ref id="grey"/>
    </shape>
    <!-- Seen from behind: no light leaves it. -->
    <shape type="rectangle">
        <transform name="to_world"><rotate y="1" angle="160"/><translate x="1.2"/></transform>
        <ref id="grey"/>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale value="8"/></transform>
        <boolean name="flip_normals" value="true"/><ref id="grey"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.6" z="0"/><float name="radius" value="0.4"/>
        <bsdf type="conductor"/>
    </shape>
    <!-- Glass whose normals point inwards: it is entered where a plain sphere is left. -->
    <shape type="sphere">
        <point name="center" x="-0.5" y="-0.5" z="0.5"/><float name="radius" value="0.35"/>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="dielectric"/>
    </shape>
    <emitter type="point"><point name="position" x="0.5" y="1" z="3"/>
        <rgb name="intensity" value="10, 10, 10"/></emitter>
    <!-- In front of the rectangle seen from behind: it must still send the camera nothing. -->
    <emitter type="point"><point name="position" x="1.2" y="0" z="-3"/>
        <rgb name="intensity" value="10, 10, 10"/></emitter>
</scene>
"#;

#[test]
fn images_are_identical_at_every_level() {
    let _level = level_lock();
    for name in [
        "seed-room",
        "glass-torus",
        "mitchell-film-glass",
        "plastic-spheres",
        "delta-lights",
        "light-textures",
        "normalmap",
        "bumpmap",
    ] {
        let (scene, bvh) = scene_and_bvh(name, &[("width", "72"), ("height", "48")]);
        let settings = RenderSettings {
            samples_per_axis: 2,
            threads: Some(2),
            progress: false,
            window: None,
        };
        // One camera ray at a time: no packets at all.
        let whitted = Whitted::new(&scene, bvh.as_ref(), Robust);
        let mut counts = RayCounts::default();
        let single: Vec<Vec3> = (0..16)
            .map(|k| {
                let (ray, t_max) = scene.camera.generate_ray(3.5 + k as f32, 20.25);
                whitted.camera_radiance(&ray, t_max, &mut counts)
            })
            .collect();
        let mut reference = None;
        for level in Level::available() {
            simd::force(Some(level)).unwrap();
            let (image, _) = render(&scene, bvh.as_ref(), &settings).unwrap();
            let px: Vec<u32> = image
                .pixels
                .iter()
                .flat_map(|p| p.to_array())
                .map(f32::to_bits)
                .collect();
            match &reference {
                None => reference = Some(px),
                Some(r) => assert!(
                    r == &px,
                    "{name}: {level:?} differs from {:?}",
                    Level::available()[0]
                ),
            }
            let (rays, t_max): (Vec<Ray>, Vec<f32>) = (0..16)
                .map(|k| scene.camera.generate_ray(3.5 + k as f32, 20.25))
                .unzip();
            // With waves of the default size, and of 3 rays (the rest of each bounce one path
            // at a time).
            for max_wave in [None, Some(3)] {
                let whitted = match max_wave {
                    Some(n) => whitted.clone().with_max_wave(n),
                    None => whitted.clone(),
                };
                let mut out = vec![Vec3::ZERO; 16];
                let lanes: RayLanes = rays.iter().copied().collect();
                whitted.camera_radiance_many(
                    lanes.slice(),
                    &t_max,
                    &mut counts,
                    &mut out,
                    &mut Default::default(),
                );
                for (a, b) in out.iter().zip(&single) {
                    assert_eq!(
                        a.to_array().map(f32::to_bits),
                        b.to_array().map(f32::to_bits),
                        "{name} {level:?}, waves of at most {max_wave:?}"
                    );
                }
            }
        }
        simd::force(None).unwrap();
    }
}

/// The lane kernels (point-light terms, dielectric lobes) against the same methods shaded one
/// hit at a time: `Variants` with refray's default methods never uses the kernels. The waves
/// give the same values and cast the same rays, also when the ray cap is reached in the middle
/// of a wave (where a wave makes its dielectric lobes one hit at a time).
#[test]
fn lane_kernels_match_shading_one_hit_at_a_time() {
    let _level = level_lock();
    // The default level (`REFRAY_SIMD`'s, or the best), whatever a failed test left forced.
    simd::force(None).unwrap();
    use refray::integrator::PathTrees;
    use refray::methods::{Methods, Variants};
    for name in [
        "glass-torus",
        "seed-room",
        "delta-lights",
        "plastic-spheres",
        "normalmap",
        FLIPPED,
    ] {
        let (scene, bvh) = scene_and_bvh(name, &[]);
        let (w, h) = (scene.camera.width as f32, scene.camera.height as f32);
        // The middle of the image; and a small window, in the flipped-faces scene all on one
        // triangle of the rectangle seen from behind (whole blocks of hits on it).
        let (rays, t_max): (Vec<Ray>, Vec<f32>) = [(0.3, 0.3, 0.4), (0.74, 0.35, 0.03)]
            .into_iter()
            .flat_map(|(x0, y0, span)| (0..256).map(move |k| (x0, y0, span, k)))
            .map(|(x0, y0, span, k)| {
                let (x, y) = ((k % 16) as f32 + 0.5, (k / 16) as f32 + 0.5);
                scene
                    .camera
                    .generate_ray(w * (x0 + span * x / 16.0), h * (y0 + span * y / 16.0))
            })
            .unzip();
        let rays: RayLanes = rays.into_iter().collect();
        let rays = rays.slice();
        let run = |cap: u64, lanes: bool| {
            let mut counts = RayCounts::default();
            let mut out = vec![Vec3::ZERO; rays.len()];
            let mut trees = PathTrees::default();
            if lanes {
                Whitted::new(&scene, bvh.as_ref(), Robust)
                    .with_ray_cap(cap)
                    .camera_radiance_many(rays, &t_max, &mut counts, &mut out, &mut trees);
            } else {
                let policy = Variants::new(Methods::default(), &scene);
                Whitted::new(&scene, bvh.as_ref(), policy)
                    .with_ray_cap(cap)
                    .camera_radiance_many(rays, &t_max, &mut counts, &mut out, &mut trees);
            }
            let bits: Vec<[u32; 3]> = out.iter().map(|v| v.to_array().map(f32::to_bits)).collect();
            (counts, bits)
        };
        let (full, _) = run(u64::MAX, true);
        for cap in [u64::MAX, full.total() / 2, full.total() / 7] {
            let (lanes, one) = (run(cap, true), run(cap, false));
            assert_eq!(lanes.0, one.0, "{name}, cap {cap}: ray counts");
            assert!(lanes.1 == one.1, "{name}, cap {cap}: values differ");
        }
    }
}

/// Rays that are not finite (NaN of either sign, ±∞) miss at every level, in packets of every
/// kind and one at a time, and special finite ones (zero, huge, tiny components) get brute
/// force's answers bit for bit.
#[test]
fn special_rays_have_one_answer_at_every_level() {
    let _level = level_lock();
    let mut prims = noisy_torus(24, 12);
    prims.push(refray::shape::Primitive::Sphere(refray::shape::Sphere {
        center: Vec3::new(0.2, 0.1, 0.0),
        radius: 0.4,
    }));
    let bvh = Bvh::new(&prims);
    let brute = Brute::new(&prims);
    let mut rng = Rng::new(23);
    // Packets of only non-finite rays, of a mix, and of only finite special ones.
    let mut rays = refray::testing::special_rays(&mut rng, Vec3::ZERO, 1.0, 4000);
    type Rays = Vec<(Ray, f32)>;
    let (finite, other): (Rays, Rays) = rays.iter().partition(|r| r.0.is_finite());
    assert!(
        finite.len() > 400 && other.len() > 400,
        "{} {}",
        finite.len(),
        other.len()
    );
    rays.extend(other.iter().copied().take(64));
    rays.extend(finite.iter().copied().take(64));
    for level in Level::available() {
        simd::force(Some(level)).unwrap();
        refray::testing::check_special_rays(&rays, &bvh, &brute)
            .unwrap_or_else(|e| panic!("{level:?}: {e}"));
    }
    simd::force(None).unwrap();
}
