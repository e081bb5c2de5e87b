//! Cross-checks the Embree intersector against refray's own primitive tests, ray by ray.
//!
//! Scenes: the seed room as loaded from `scenes/seed-room.xml`, the millimetre floor of
//! `scenes/mm-floor-grazing.xml`, a generated 324k-triangle torus, generated millimetre scenes
//! (large tilted quads and meshes far from the origin), random proptest scenes (each ≥ 1M
//! rays), and every other scene of `scenes/` (~0.3M rays each). The reference is brute force,
//! or for the larger scenes the native [`Bvh`], which answers bit for bit as brute force does
//! (tests/bvh.rs; spot-checked here).
//!
//! Each scene gets random rays (origin in the scene's box, uniform direction), camera rays
//! (a jittered grid through the scene's own camera, or a pinhole) and, from every hit of those,
//! a secondary ray spawned refray's way (`offset_ray_origin` at `Primitive::surface_point` of
//! Embree's hit, uniform direction) and a shadow ray to a random point (unnormalised
//! direction, `t_max` = 1). Every ray is asked `intersect(ray, ∞)` and `occluded(ray, t_occ)` of
//! both intersectors.
//!
//! **What Embree must never do.** Embree re-tests every triangle candidate with refray's own
//! test and reports refray's `t` and barycentrics (`src/accel/embree.rs`); spheres, disks and
//! cylinders run refray's tests inside Embree. So every hit Embree reports must be, bit for bit, what refray's test
//! gives for that primitive and ray, and Embree's nearest hit can never be nearer than refray's,
//! nor can Embree see an occluder where refray sees none. Any of those is a *violation*, and a
//! single one fails the test: that is the self-hit (a ray re-reporting the surface it was
//! spawned from at an f32 `t` whose exact value is ≤ 0) that Embree's unfiltered test produced
//! on large tilted triangles seen from close by (with the filter disabled, the millimetre scenes
//! below fail with hundreds of them).
//!
//! **What Embree may do.** Embree's test only proposes candidates, so Embree can still *miss*
//! a hit refray sees, or order two hits differently:
//! - *Ties*: both report hits on different primitives whose `t` agree within the larger of the
//!   two primitives' tolerances: the ray passes where the two meet (a shared edge or vertex, or
//!   an intersection curve), Embree ordered them by its own `t`, and either gives the same point.
//! - *Edge* (excused, counted and printed): only refray sees the triangle (or sees it nearer than
//!   Embree's answer), and in f64 (exact to ~1e-15) the ray passes within its `t` tolerance, as a
//!   distance, of the triangle's boundary. Embree's Plücker test rejects edge functions an ulp
//!   from where refray's exact-on-edges test puts them, and its rejection comes first.
//! - *Interval ends*: refray sees an occluder that Embree does not, within the occluder's
//!   tolerance of `t_max` (Embree proposes only candidates whose own `t` is below `t_max`);
//!   counted as "boundary".
//!
//! **Tolerance on t** (for ties and interval ends only: hits on the same primitive are
//! bit-identical). Embree (Plücker test, `rcp` of the denominator) computes a triangle's `t`
//! with a different float formula from refray's; its error is estimated: both start from the
//! vertices relative to the ray origin, rounded with an error of about ε·R, R = max |pᵢ − o|;
//! after that, each computes the exact hit of a plane moved by O(ε·(R + t|d|)) along its
//! normal and tilted about the triangle, which moves the hit along the ray by that amount over
//! |cos θ| = |n·d̂|. So |t_embree − t|·|d| ≤ K·ε·(R + t|d|) / |cos θ| with ε = 2⁻²⁴, K = 16 for
//! Embree's roundings; the tolerance is that plus refray's own conservative bound
//! ([`Triangle::t_error_bound`]), which every hit both report is checked against (the f64 `t`
//! must lie within it). Spheres, disks and cylinders have tolerance 0.
//!
//! **Failure rate.** Apart from violations, at most 1e-6 of the queries of a scene may fail (we
//! aim for, and so far see, zero); every failure is printed with its ray in full precision and
//! as raw bits.
#![cfg(feature = "embree")]

mod common;

use std::path::Path;

use glam::Vec3;
use glam::{DAffine3, DMat3};
use proptest::prelude::*;
use refray::accel::embree::EmbreeScene;
use refray::accel::{Hit, Intersector, brute::Brute, bvh::Bvh};
use refray::ray::{MACHINE_EPSILON, Ray, offset_ray_origin};
use refray::scene::Scene;
use refray::scene::xml::load_file;
use refray::shape::{Aabb, Cylinder, Disk, Primitive, Sphere, TriRay, Triangle};
use refray::testing::{Placement, noisy_icosphere, noisy_torus, quad, transformed};

use common::Rng;

const K_T: f32 = 16.0;
const MAX_FAILURE_RATE: f64 = 1e-6;
/// Primary rays per thread (two threads) of each kind, random and camera; each primary that
/// hits adds a spawned and a shadow ray.
const N_RANDOM: u32 = 200_000;
const N_CAMERA: u32 = 200_000;
/// Every scene is checked with at least this many rays.
const MIN_RAYS: u64 = 1_000_000;

// ---- Random numbers --------------------------------------------------------------------

// ---- Scenes ------------------------------------------------------------------------------

/// The seed room exactly as the renderer sees it: `scenes/seed-room.xml` through the loader.
fn seed_room() -> Scene {
    load_scene("seed-room.xml")
}

fn load_scene(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    load_file(&path, &[]).unwrap_or_else(|e| panic!("load scenes/{name}: {e}"))
}

/// The ray through (u, v) of `scene`'s image (`u`, `v` in [0, 1]).
fn scene_camera(scene: &Scene) -> impl Fn(f32, f32) -> Ray + Sync + '_ {
    let cam = &scene.camera;
    let (w, h) = (cam.width as f32, cam.height as f32);
    move |u, v| cam.generate_ray(u * w, v * h).0
}

fn bounds(prims: &[Primitive]) -> Aabb {
    prims.iter().fold(Aabb::EMPTY, |b, p| b.union(p.bounds()))
}

/// The ray against `tri`'s plane, evaluated in f64: vertices relative to the origin are exact
/// and each product rounds once, so this is exact to ~1e-15 relative.
#[derive(Debug)]
struct Exact {
    t: f64,
    /// Signed distance of the plane hit to each edge line (positive inside), over |d|·t units.
    edge_dist: [f64; 3],
}

fn exact_hit(tri: &Triangle, ray: &Ray) -> Exact {
    let (o, d) = (ray.o.as_dvec3(), ray.d.as_dvec3());
    let [a, b, c] = tri.p.map(|p| p.as_dvec3() - o);
    let e = [d.dot(b.cross(c)), d.dot(c.cross(a)), d.dot(a.cross(b))];
    let n = (b - a).cross(c - a);
    let det = e[0] + e[1] + e[2];
    let bary = e.map(|x| x / det);
    // Altitude from vertex i onto the opposite edge: 2·area / |edge|.
    let edges = [c - b, a - c, b - a];
    let altitude = |i: usize| n.length() / edges[i].length();
    Exact {
        t: n.dot(a) / n.dot(d),
        edge_dist: [0, 1, 2].map(|i| bary[i] * altitude(i)),
    }
}

// ---- Comparison ------------------------------------------------------------------------------

fn fmt_ray(ray: &Ray) -> String {
    let bits = |v: Vec3| {
        format!(
            "[{:#010x} {:#010x} {:#010x}]",
            v.x.to_bits(),
            v.y.to_bits(),
            v.z.to_bits()
        )
    };
    format!(
        "o = {:?} {} d = {:?} {}",
        ray.o.to_array(),
        bits(ray.o),
        ray.d.to_array(),
        bits(ray.d)
    )
}

/// The tolerance on `t` of a hit on `prim` at `t` (module doc).
fn t_tolerance(prim: &Primitive, ray: &Ray, t: f32) -> f32 {
    match prim {
        // Refray's own tests run inside Embree: the same numbers, bit for bit.
        Primitive::Sphere(_) | Primitive::Disk(_) | Primitive::Cylinder(_) => 0.0,
        Primitive::Triangle(tri) => {
            let refray = tri.t_error_bound(ray).map_or(f32::INFINITY, |b| b as f32);
            refray + embree_t_error(tri, ray, t)
        }
    }
}

/// The estimate of Embree's error in `t` (see the module doc).
fn embree_t_error(tri: &Triangle, ray: &Ray, t: f32) -> f32 {
    let d_len = ray.d.length();
    let cos = (tri.geometric_normal().dot(ray.d) / d_len).abs();
    let reach = tri
        .p
        .iter()
        .map(|p| (*p - ray.o).length())
        .fold(0.0, f32::max);
    K_T * MACHINE_EPSILON * (reach + t * d_len) / (cos * d_len)
}

#[derive(Debug, Default)]
struct Report {
    rays: u64,
    /// Primary rays by kind, and the spawned and shadow rays from their hits (all in `rays`).
    random: u64,
    camera: u64,
    secondary: u64,
    queries: u64,
    hits: u64,
    ties: u64,
    boundary: u64,
    /// Triangles Embree missed at an edge (see the module doc).
    excused: u64,
    failures: Vec<String>,
    /// Failures that break what the triangle filter guarantees (an Embree hit or occlusion
    /// refray's test rejects, a hit nearer than refray's nearest): none are allowed.
    violations: u64,
}

impl Report {
    fn fail(&mut self, what: &str, ray: &Ray, detail: String) {
        let line = format!("{what}: {} ({detail})", fmt_ray(ray));
        eprintln!("{line}");
        self.failures.push(line);
    }

    /// A failure that no rate excuses (see [`Report::violations`]).
    fn violate(&mut self, what: &str, ray: &Ray, detail: String) {
        self.violations += 1;
        self.fail(what, ray, detail);
    }

    fn merge(&mut self, o: Report) {
        self.rays += o.rays;
        self.random += o.random;
        self.camera += o.camera;
        self.secondary += o.secondary;
        self.queries += o.queries;
        self.hits += o.hits;
        self.ties += o.ties;
        self.boundary += o.boundary;
        self.excused += o.excused;
        self.failures.extend(o.failures);
        self.violations += o.violations;
    }

    fn print(&self, name: &str) {
        println!(
            "{name}: {} rays ({} random, {} camera, {} secondary), {} queries, {} hits, {} ties, \
             {} at interval ends, {} excused (Embree missed a triangle at its edge), {} failures \
             ({} of them violations)",
            self.rays,
            self.random,
            self.camera,
            self.secondary,
            self.queries,
            self.hits,
            self.ties,
            self.boundary,
            self.excused,
            self.failures.len(),
            self.violations
        );
    }

    fn within_failure_rate(&self) -> bool {
        self.violations == 0
            && self.failures.len() as f64 <= (self.queries as f64 * MAX_FAILURE_RATE).floor()
    }

    /// Prints the summary; asserts at least [`MIN_RAYS`] rays and the failure rate.
    fn assert_ok(&self, name: &str) {
        self.print(name);
        assert!(self.rays >= MIN_RAYS, "{name}: only {} rays", self.rays);
        assert!(
            self.within_failure_rate(),
            "{name}: {} failures ({} violations) in {} queries (allowed: no violations, a rate \
             of {MAX_FAILURE_RATE:e} of other failures); each is printed above",
            self.failures.len(),
            self.violations,
            self.queries,
        );
    }
}

struct Checker<'a> {
    prims: &'a [Primitive],
    reference: &'a dyn Intersector,
    embree: &'a EmbreeScene,
}

impl Checker<'_> {
    /// Compares both intersectors on `ray`; returns the Embree hit (or the reference's).
    fn check(&self, ray: &Ray, t_occ: f32, rep: &mut Report) -> Option<Hit> {
        rep.rays += 1;
        rep.queries += 2;
        let r = self.reference.intersect(ray, f32::INFINITY);
        let e = self.embree.intersect(ray, f32::INFINITY);
        let tol = |h: &Hit| t_tolerance(&self.prims[h.prim as usize], ray, h.hit.t);
        // Whatever Embree reports is a hit refray's own test makes, bit for bit.
        if let Some(e) = e {
            let own =
                self.prims[e.prim as usize].intersect(ray, &TriRay::new(ray.d), f32::INFINITY);
            if own != Some(e.hit) {
                // Which rule Embree broke, for the report: re-reporting the surface the ray
                // starts on (in f64 the plane is behind the origin, or closer than Embree's `t`
                // error), a triangle refray's test misses, or refray's hit with other numbers.
                let what = match (own, &self.prims[e.prim as usize]) {
                    (None, Primitive::Triangle(tri))
                        if exact_hit(tri, ray).t <= f64::from(tol(&e)) =>
                    {
                        "self-hit"
                    }
                    (None, _) => "rejected by refray's test",
                    (Some(_), _) => "not refray's numbers",
                };
                rep.violate(
                    what,
                    ray,
                    format!(
                        "Embree reports prim {} at {:?}; refray's test on it: {own:?}; refray's \
                         nearest {r:?}{}",
                        e.prim,
                        e.hit,
                        self.exact(ray, &[Some(e)])
                    ),
                );
                return Some(e);
            }
        }
        // So Embree can only miss what refray sees: the hit refray's nearest when Embree reports
        // none or a farther primitive.
        let missed = match (r, e) {
            (None, None) => None,
            (Some(r), None) => Some(r),
            (None, Some(e)) => {
                rep.violate(
                    "nearest hit",
                    ray,
                    format!("only Embree hits, and refray's test accepts it: {e:?}"),
                );
                None
            }
            (Some(r), Some(e)) => {
                rep.hits += 1;
                if r.prim == e.prim {
                    self.check_t_bound(ray, &r, rep);
                    None
                } else if e.hit.t < r.hit.t {
                    rep.violate(
                        "nearest hit",
                        ray,
                        format!("Embree's {e:?} is nearer than refray's nearest {r:?}"),
                    );
                    None
                } else if e.hit.t - r.hit.t <= tol(&r).max(tol(&e)) {
                    rep.ties += 1;
                    None
                } else {
                    Some(r)
                }
            }
        };
        if let Some(h) = missed {
            let detail = format!(
                "only refray hits prim {} at t = {:?}; refray {r:?}, Embree {e:?}",
                h.prim, h.hit.t
            );
            if self.at_edge(ray, &h) {
                rep.excused += 1;
                eprintln!("edge (not a failure): {} ({detail})", fmt_ray(ray));
                return e.or(r);
            }
            rep.fail(
                "nearest hit",
                ray,
                format!("{detail}{}", self.exact(ray, &[r, e])),
            );
        }
        let (ro, eo) = (
            self.reference.occluded(ray, t_occ),
            self.embree.occluded(ray, t_occ),
        );
        match (ro, eo) {
            (true, false) => match r {
                // Embree proposes only candidates whose own t is below t_max.
                Some(h) if (h.hit.t - t_occ).abs() <= tol(&h) => rep.boundary += 1,
                _ => rep.fail(
                    "occluded",
                    ray,
                    format!("t_max = {t_occ:?}: refray occluded, Embree not; nearest {r:?}"),
                ),
            },
            // Every occluder Embree accepts is one refray's test accepts below t_max.
            (false, true) => rep.violate(
                "occluded",
                ray,
                format!("t_max = {t_occ:?}: Embree occluded, refray not; nearest {r:?}"),
            ),
            _ => {}
        }
        e.or(r)
    }

    /// refray's `t` on a triangle lies within its own error bound of the f64 `t`.
    fn check_t_bound(&self, ray: &Ray, h: &Hit, rep: &mut Report) {
        let Primitive::Triangle(tri) = &self.prims[h.prim as usize] else {
            return;
        };
        let (Some(bound), x) = (tri.t_error_bound(ray), exact_hit(tri, ray)) else {
            return;
        };
        // The f64 evaluation of the exact t is itself within ~1e-15 relative of the truth.
        let slack = 1e-12 * x.t.abs();
        if (f64::from(h.hit.t) - x.t).abs() > bound + slack {
            rep.fail(
                "t bound",
                ray,
                format!(
                    "prim {}: refray t = {:?}, f64 t = {:?}, bound {bound:e}",
                    h.prim, h.hit.t, x.t
                ),
            );
        }
    }

    /// Whether the ray passes within its `t` tolerance (as a distance) of the boundary of the
    /// triangle hit by `h`, where Embree's Plücker test may place the ray outside while refray's
    /// places it inside.
    fn at_edge(&self, ray: &Ray, h: &Hit) -> bool {
        let prim = &self.prims[h.prim as usize];
        let Primitive::Triangle(tri) = prim else {
            return false;
        };
        let x = exact_hit(tri, ray);
        let d_len = f64::from(ray.d.length());
        let tol = f64::from(t_tolerance(prim, ray, h.hit.t));
        let (min_d, max_neg) = x
            .edge_dist
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(m, n), &e| {
                (m.min(e.abs()), n.min(e))
            });
        min_d <= tol * d_len && max_neg >= -tol * d_len
    }

    /// The f64 verdict on the primitives both intersectors named, for failure reports.
    fn exact(&self, ray: &Ray, hits: &[Option<Hit>]) -> String {
        let mut out = String::new();
        for h in hits.iter().flatten() {
            if let Primitive::Triangle(tri) = &self.prims[h.prim as usize] {
                out += &format!("; f64 on prim {}: {:?}", h.prim, exact_hit(tri, ray));
            }
        }
        out
    }

    /// Checks a primary ray and, if it hits, a spawned ray and a shadow ray from its hit point.
    fn check_with_secondaries(&self, ray: &Ray, scene_box: &Aabb, rng: &mut Rng, rep: &mut Report) {
        let t_occ =
            |rng: &mut Rng, h: Option<Hit>| h.map_or(1e4, |h| h.hit.t * rng.range_f32(0.5, 1.5));
        let r_near = self.reference.intersect(ray, f32::INFINITY);
        let Some(hit) = self.check(ray, t_occ(rng, r_near), rep) else {
            return;
        };
        let sp = self.prims[hit.prim as usize].surface_point(ray, &hit.hit);
        let w = rng.unit_vector().as_vec3();
        let spawned = Ray::new(offset_ray_origin(sp.p, sp.p_error, sp.n, w), w);
        let near = self.reference.intersect(&spawned, f32::INFINITY);
        self.check(&spawned, t_occ(rng, near), rep);
        let light = rng.in_box(scene_box);
        let o = offset_ray_origin(sp.p, sp.p_error, sp.n, light - sp.p);
        self.check(&Ray::new(o, light - o), 1.0, rep);
        rep.secondary += 2;
    }

    /// `n_random` random rays and `n_camera` camera rays, with their secondaries; `camera(u, v)`
    /// is the ray through (u, v) of the unit square (image coordinates, row 0 on top), sampled
    /// on a jittered grid.
    fn run(
        &self,
        seed: u64,
        n_random: u32,
        n_camera: u32,
        camera: &(dyn Fn(f32, f32) -> Ray + Sync),
    ) -> Report {
        let mut rng = Rng::new(seed);
        let mut rep = Report::default();
        let b = bounds(self.prims);
        let pad = 0.1 * (b.max - b.min);
        let scene_box = Aabb {
            min: b.min - pad,
            max: b.max + pad,
        };
        for _ in 0..n_random {
            let ray = Ray::new(rng.in_box(&scene_box), rng.unit_vector().as_vec3());
            rep.random += 1;
            self.check_with_secondaries(&ray, &scene_box, &mut rng, &mut rep);
        }
        let side = (n_camera as f32).sqrt().ceil() as u32;
        for k in 0..n_camera {
            let u = ((k % side) as f32 + rng.next_f32()) / side as f32;
            let v = ((k / side) as f32 + rng.next_f32()) / side as f32;
            rep.camera += 1;
            self.check_with_secondaries(&camera(u, v), &scene_box, &mut rng, &mut rep);
        }
        rep
    }
}

/// A 75° pinhole camera with a square image, from `eye` towards `target`.
fn pinhole(eye: Vec3, target: Vec3) -> impl Fn(f32, f32) -> Ray + Sync {
    let fwd = (target - eye).normalize();
    let right = fwd
        .cross(if fwd.y.abs() < 0.9 { Vec3::Y } else { Vec3::X })
        .normalize();
    let up = right.cross(fwd);
    let tan = 37.5f32.to_radians().tan();
    move |u, v| {
        let (x, y) = ((2.0 * u - 1.0) * tan, (1.0 - 2.0 * v) * tan);
        Ray::new(eye, (fwd + x * right + y * up).normalize())
    }
}

/// Runs `f(seed)` on two threads with different seeds and merges the reports.
fn on_two_threads(f: impl Fn(u64) -> Report + Sync) -> Report {
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..2)
            .map(|i| {
                s.spawn({
                    let f = &f;
                    move || f(0x5eed + i)
                })
            })
            .collect();
        let mut rep = Report::default();
        for h in handles {
            rep.merge(h.join().unwrap());
        }
        rep
    })
}

// ---- Tests -----------------------------------------------------------------------------------

#[test]
fn seed_room_matches_brute_force() {
    let scene = seed_room();
    let prims = &scene.primitives;
    let (brute, embree) = (Brute::new(prims), EmbreeScene::new(prims).unwrap());
    let checker = Checker {
        prims,
        reference: &brute,
        embree: &embree,
    };
    // The scene's own camera, over its whole image.
    let camera = scene_camera(&scene);
    let rep = on_two_threads(|seed| checker.run(seed, N_RANDOM, N_CAMERA, &camera));
    rep.assert_ok("seed room");
}

/// Every other scene of `scenes/`, with fewer rays each (about 0.3M): they hold what the seed
/// room and the torus lack, e.g. faces in planes that are exact in floats (`x = 0` in
/// tir-prism), where a spawned ray starts exactly on the plane it leaves.
#[test]
fn every_scene_file_matches_the_bvh() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("read scenes/")
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".xml") && n != "seed-room.xml")
        .collect();
    names.sort();
    assert!(names.len() >= 5, "scenes/ holds only {names:?}");
    let mut failed = Vec::new();
    for name in &names {
        let scene = load_scene(name);
        let prims = &scene.primitives;
        let (bvh, embree) = (Bvh::new(prims), EmbreeScene::new(prims).unwrap());
        let checker = Checker {
            prims,
            reference: &bvh,
            embree: &embree,
        };
        let camera = scene_camera(&scene);
        let rep = on_two_threads(|seed| checker.run(seed, 30_000, 30_000, &camera));
        rep.print(name);
        if !rep.within_failure_rate() {
            failed.push(name);
        }
    }
    assert!(
        failed.is_empty(),
        "too many failures in {failed:?}; each is printed above"
    );
}

/// The sloped millimetre floor of `scenes/mm-floor-grazing.xml` (plus its mirror, panel and
/// tetrahedron) with as many rays as the seed room: before the triangle filter Embree
/// re-reported the floor for a few per cent of the rays spawned from it.
#[test]
fn millimetre_floor_scene_matches_the_bvh() {
    let scene = load_scene("mm-floor-grazing.xml");
    let prims = &scene.primitives;
    let (bvh, embree) = (Bvh::new(prims), EmbreeScene::new(prims).unwrap());
    let checker = Checker {
        prims,
        reference: &bvh,
        embree: &embree,
    };
    let camera = scene_camera(&scene);
    let rep = on_two_threads(|seed| checker.run(seed, N_RANDOM, N_CAMERA, &camera));
    rep.assert_ok("mm-floor-grazing");
}

/// Millimetre geometry: large tilted quads (a floor sloping 8° across 40 m, a 20 m ramp, a
/// 6 m leaning panel) around a camera 1.5 m above the floor, and meshes 1 m across (a bumpy
/// icosphere and a torus) standing on it; placed at the origin and again `offset` away.
fn millimetre_scene(offset: Vec3) -> (Vec<Primitive>, Vec3, Vec3) {
    let floor_y = |x: f32, z: f32| -1500.0 + 0.14 * z + 0.05 * x;
    let at = |x: f32, z: f32, h: f32| offset + Vec3::new(x, floor_y(x, z) + h, z);
    let mut prims = Vec::new();
    let half = 20_000.0;
    prims.extend(quad(
        at(-half, -half, 0.0),
        at(half, -half, 0.0),
        at(half, half, 0.0),
        at(-half, half, 0.0),
    ));
    // A ramp rising 30° to the left and a panel leaning back, both reaching into the floor.
    prims.extend(quad(
        at(-6000.0, -12_000.0, -300.0),
        at(-6000.0, 8000.0, -300.0),
        at(-14_000.0, 8000.0, 4300.0),
        at(-14_000.0, -12_000.0, 4300.0),
    ));
    prims.extend(quad(
        at(2500.0, -9000.0, -200.0),
        at(8500.0, -9000.0, -200.0),
        at(8500.0, -11_500.0, 5200.0),
        at(2500.0, -11_500.0, 5200.0),
    ));
    let place = |prims: Vec<Primitive>, scale: f64, centre: Vec3| {
        transformed(
            &prims,
            Placement {
                scale,
                translation: centre.as_dvec3(),
            },
        )
    };
    prims.extend(place(noisy_icosphere(3), 500.0, at(900.0, -4000.0, 480.0)));
    prims.extend(place(
        noisy_torus(48, 24),
        45.0,
        at(-1800.0, -7000.0, 200.0),
    ));
    (prims, at(300.0, 3000.0, 1500.0), at(600.0, -20_000.0, 0.0))
}

#[test]
fn millimetre_tilted_quads_and_meshes_match_the_bvh() {
    for offset in [Vec3::ZERO, Vec3::new(52_000.0, 3100.0, -87_000.0)] {
        let (prims, eye, target) = millimetre_scene(offset);
        let (bvh, embree) = (Bvh::new(&prims), EmbreeScene::new(&prims).unwrap());
        let checker = Checker {
            prims: &prims,
            reference: &bvh,
            embree: &embree,
        };
        let camera = pinhole(eye, target);
        let rep = on_two_threads(|seed| checker.run(seed, N_RANDOM, N_CAMERA, &camera));
        rep.assert_ok(&format!("millimetre quads and meshes at {offset}"));
    }
}

#[test]
fn big_mesh_matches_refray() {
    let prims = noisy_torus(600, 270); // 324 000 triangles
    // The native BVH answers exactly as brute force does (tests/bvh.rs); check a few rays
    // against brute force anyway, since everything below relies on it.
    let (bvh, embree) = (Bvh::new(&prims), EmbreeScene::new(&prims).unwrap());
    let brute = Brute::new(&prims);
    let mut rng = Rng::new(7);
    let b = bounds(&prims);
    for _ in 0..200 {
        let ray = Ray::new(rng.in_box(&b), rng.unit_vector().as_vec3());
        assert_eq!(
            bvh.intersect(&ray, f32::INFINITY),
            brute.intersect(&ray, f32::INFINITY),
            "BVH and brute force differ on {}",
            fmt_ray(&ray)
        );
    }
    let checker = Checker {
        prims: &prims,
        reference: &bvh,
        embree: &embree,
    };
    let camera = pinhole(Vec3::new(0.0, 12.0, 28.0), Vec3::ZERO);
    let rep = on_two_threads(|seed| checker.run(seed, N_RANDOM, N_CAMERA, &camera));
    rep.assert_ok("noisy torus, 324k triangles");
}

/// A random scene: spheres, quads split into triangle pairs, loose triangles and `analytic`
/// disks and cylinders (alternating; rotated, non-uniformly scaled, some sheared), at a
/// log-uniform scale and offset.
fn random_scene(
    seed: u64,
    log_scale: f32,
    log_offset: f32,
    n: (usize, usize, usize),
    analytic: usize,
) -> Vec<Primitive> {
    let mut rng = Rng::new(seed);
    let (scale, offset) = (
        10f32.powf(log_scale),
        10f32.powf(log_offset) * rng.unit_vector().as_vec3(),
    );
    let p = |rng: &mut Rng| {
        offset
            + scale
                * Vec3::new(
                    rng.range_f32(-1.0, 1.0),
                    rng.range_f32(-1.0, 1.0),
                    rng.range_f32(-1.0, 1.0),
                )
    };
    let mut prims = Vec::new();
    for _ in 0..n.0 {
        let c = p(&mut rng);
        prims.push(Primitive::Sphere(Sphere {
            center: c,
            radius: scale * rng.range_f32(0.01, 0.5),
        }));
    }
    for _ in 0..n.1 {
        let (a, b, c) = (p(&mut rng), p(&mut rng), p(&mut rng));
        prims.extend(quad(a, b, c, a + (c - b)));
    }
    for _ in 0..n.2 {
        prims.push(Primitive::Triangle(Triangle {
            p: [p(&mut rng), p(&mut rng), p(&mut rng)],
        }));
    }
    for k in 0..analytic {
        let axis = |rng: &mut Rng| rng.unit_vector() * f64::from(scale * rng.range_f32(0.02, 0.6));
        let mut m = DAffine3 {
            matrix3: DMat3::from_cols(axis(&mut rng), axis(&mut rng), axis(&mut rng)),
            translation: p(&mut rng).as_dvec3(),
        };
        if k % 3 == 0 {
            // Orthogonal axes: a circular disk or cylinder, the common case.
            let (x, y, z) = (m.matrix3.x_axis, m.matrix3.y_axis, m.matrix3.z_axis);
            let y = x.cross(z).normalize() * y.length();
            let z = x.cross(y).normalize() * z.length();
            m.matrix3 = DMat3::from_cols(x, y * (x.length() / y.length()), z);
        }
        let prim = if k % 2 == 0 {
            Disk::new(m).map(|d| Primitive::Disk(Box::new(d)))
        } else {
            Cylinder::new(m).map(|c| Primitive::Cylinder(Box::new(c)))
        };
        // Nearly coplanar random axes can be refused as ill-conditioned: skip those.
        prims.extend(prim.ok());
    }
    prims
}

/// Checks one random scene with at least [`MIN_RAYS`] rays.
fn check_random_scene(
    seed: u64,
    log_scale: f32,
    log_offset: f32,
    n: (usize, usize, usize),
    analytic: usize,
) {
    let prims = random_scene(seed, log_scale, log_offset + log_scale, n, analytic);
    if prims.is_empty() {
        return;
    }
    let (brute, embree) = (Brute::new(&prims), EmbreeScene::new(&prims).unwrap());
    let checker = Checker {
        prims: &prims,
        reference: &brute,
        embree: &embree,
    };
    let b = bounds(&prims);
    let eye = b.centroid() + 2.0 * (b.max - b.min).length() * Vec3::new(0.3, 0.5, 0.8).normalize();
    let camera = pinhole(eye, b.centroid());
    // Sparse scenes may have few secondaries: 4 × 250 000 primaries reach MIN_RAYS alone.
    let rep = on_two_threads(|s| checker.run(s ^ seed, 250_000, 250_000, &camera));
    rep.assert_ok(&format!(
        "random scene (seed {seed:#x}, 10^{log_scale} scale, offset 10^{log_offset} scales, \
         {n:?}, {analytic} disks and cylinders)"
    ));
}

/// Quads at coordinates ~5000 whose spawned rays Embree, without its triangle filter, saw re-hit
/// their own plane at a `t` whose exact value is negative (51 such rays in 2.3M queries).
#[test]
fn random_scene_with_embree_self_intersections() {
    check_random_scene(0x056d_c44e_2d42_60b4, 3.721_748, -2.099_814_4, (3, 5, 0), 0);
}

// Random scenes from the fixed seed (`common::proptest_config`). A failure is persisted in
// `tests/embree_crosscheck.proptest-regressions`, to be committed with the fix, and runs first
// from then on; the failures found before that file existed are the named tests above, with
// their parameters written out.
proptest! {
    #![proptest_config(common::proptest_config(12))]

    #[test]
    fn random_scenes_match_brute_force(
        seed in any::<u64>(),
        log_scale in -4.0f32..4.0,
        log_offset in -3.0f32..3.0,
        n in (0usize..6, 0usize..8, 0usize..8),
        analytic in 0usize..8,
    ) {
        prop_assume!(n != (0, 0, 0) || analytic > 0);
        check_random_scene(seed, log_scale, log_offset, n, analytic);
    }
}

/// Disks and cylinders alone, seen from inside and outside at many scales: every Embree answer
/// must be refray's own.
#[test]
fn random_disks_and_cylinders_match_brute_force() {
    for (i, (log_scale, log_offset)) in [(-3.0, 1.0), (0.0, 0.0), (2.5, 1.5)]
        .into_iter()
        .enumerate()
    {
        check_random_scene(0x5eed_d15c + i as u64, log_scale, log_offset, (1, 1, 0), 10);
    }
}

/// Large triangles seen at grazing angles from ~1500 units off the origin: refray's `t` is 2×
/// further from the f64 `t` than the estimate of Embree's error (within its own bound).
#[test]
fn random_scene_with_grazing_large_triangles() {
    check_random_scene(
        0x459a_6549_16ee_00ca,
        1.689_282_2,
        1.476_416_2,
        (0, 2, 4),
        0,
    );
}

/// Rays that are not finite (NaN of either sign, ±∞ in the origin or the direction) miss and
/// are not blocked with Embree, as with refray's own intersectors, one at a time and through
/// the many-ray queries; finite special rays (zero, huge, tiny components) get no hit whose `t`
/// is outside `(0, t_max)` or NaN, and those with a coordinate beyond Embree's range (1.844e18)
/// miss and are not blocked, without reaching Embree (which asserts on them).
#[test]
fn special_rays_have_refrays_answer_with_embree() {
    let mut prims = refray::testing::noisy_torus(24, 12);
    prims.push(Primitive::Sphere(Sphere {
        center: Vec3::new(0.2, 0.1, 0.0),
        radius: 0.4,
    }));
    let embree = EmbreeScene::new(&prims).unwrap();
    let mut rng = refray::testing::Rng::new(29);
    let rays = refray::testing::special_rays(&mut rng, Vec3::ZERO, 1.0, 4000);
    let t_max: Vec<f32> = rays.iter().map(|r| r.1).collect();
    let lanes: refray::ray::RayLanes = rays.iter().map(|r| r.0).collect();
    let mut hits = vec![None; rays.len()];
    let mut blocked = vec![true; rays.len()];
    embree.intersect_many(lanes.slice(), &t_max, &mut hits);
    embree.occluded_many(lanes.slice(), &t_max, &mut blocked);
    let mut out = refray::accel::HitLanes::default();
    embree.intersect_lanes(lanes.slice(), &t_max, &mut out);
    let (mut finite_hits, mut beyond_range) = (0, 0);
    for (i, &(ray, t)) in rays.iter().enumerate() {
        let one = embree.intersect(&ray, t);
        assert_eq!(one, hits[i], "ray {i}");
        assert_eq!(one, out.get(i), "ray {i}");
        assert_eq!(embree.occluded(&ray, t), blocked[i], "ray {i}");
        let beyond = |v: Vec3| v.abs().max_element() > 1.844e18;
        if ray.is_finite() && (beyond(ray.o) || beyond(ray.d)) {
            beyond_range += 1;
            assert!(one.is_none() && !blocked[i], "{ray:?}: {one:?}");
        } else if ray.is_finite() {
            finite_hits += usize::from(one.is_some());
            assert!(
                one.is_none_or(|h| h.hit.t > 0.0 && h.hit.t < t),
                "{ray:?}: {one:?}"
            );
        } else {
            assert!(one.is_none() && !blocked[i], "{ray:?}: {one:?}");
        }
    }
    assert!(finite_hits > 100, "{finite_hits}");
    assert!(beyond_range > 100, "{beyond_range}");
}
