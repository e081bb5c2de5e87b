//! The BVH against the brute-force reference on random scenes over log-uniform scales, with
//! spheres, triangles, disks and cylinders.
//!
//! Every ray must give the identical `Option<Hit>` (hit/miss, primitive id, and `t` and
//! barycentrics bit for bit): both apply the same tie rule (the lowest id wins an exact tie in
//! `t`), so no tolerance is needed. `occluded` must agree with `intersect(...).is_some()`.

mod common;

use glam::Vec3;
use glam::{DAffine3, DMat3};
use proptest::prelude::*;
use refray::accel::Intersector;
use refray::accel::PrimitiveTests;
use refray::accel::brute::Brute;
use refray::accel::bvh::Bvh;
use refray::methods::{PrimitiveMethods, SphereMethod, TriangleMethod};
use refray::ray::{Ray, RayLanes, offset_ray_origin};
use refray::shape::{Cylinder, Disk, Primitive, Sphere, TriRay, Triangle};

/// A log-uniform scale 1e-4 … 1e6, in f32.
fn log_uniform_scale() -> impl Strategy<Value = f32> {
    common::log_uniform(1e-4, 1e6).prop_map(|v| v as f32)
}

fn unit_cube() -> impl Strategy<Value = Vec3> {
    proptest::array::uniform3(-1.0f32..1.0).prop_map(Vec3::from)
}

fn direction() -> impl Strategy<Value = Vec3> {
    unit_cube().prop_filter_map("zero direction", |v| v.try_normalize())
}

/// A primitive of size `scale · 10^[-3, 0]` somewhere in the cube of half-size `scale`
/// around `centre`.
fn primitive(centre: Vec3, scale: f32) -> impl Strategy<Value = Primitive> {
    (
        any::<bool>(),
        unit_cube(),
        -3.0f32..0.0,
        unit_cube(),
        unit_cube(),
        unit_cube(),
    )
        .prop_map(move |(sphere, c, size_exp, a, b, d)| {
            let c = centre + c * scale;
            let size = scale * 10f32.powf(size_exp);
            if sphere {
                Primitive::Sphere(Sphere {
                    center: c,
                    radius: size,
                })
            } else {
                Primitive::Triangle(Triangle {
                    p: [c + a * size, c + b * size, c + d * size],
                })
            }
        })
}

/// A disk or cylinder of size `scale · 10^[-3, 0]` in the cube of half-size `scale` around
/// `centre`: random axes (non-uniform scales and shears), or orthogonal ones.
fn analytic(centre: Vec3, scale: f32) -> impl Strategy<Value = Option<Primitive>> {
    (
        any::<bool>(),
        any::<bool>(),
        unit_cube(),
        -3.0f32..0.0,
        [direction(), direction(), direction()],
        proptest::array::uniform3(0.1f64..1.0),
    )
        .prop_map(move |(disk, orthogonal, c, size_exp, axes, len)| {
            let size = f64::from(scale * 10f32.powf(size_exp));
            let [x, y, z] = axes.map(Vec3::as_dvec3);
            let (x, y, z) = if orthogonal {
                let y = x.cross(z).try_normalize()?;
                (x, y, x.cross(y))
            } else {
                (x, y, z)
            };
            let m = DAffine3 {
                matrix3: DMat3::from_cols(x * len[0], y * len[1], z * len[2]) * size,
                translation: (centre + c * scale).as_dvec3(),
            };
            if disk {
                Disk::new(m).ok().map(|d| Primitive::Disk(Box::new(d)))
            } else {
                Cylinder::new(m)
                    .ok()
                    .map(|c| Primitive::Cylinder(Box::new(c)))
            }
        })
}

/// A scene: random spheres and triangles, plus exact duplicates (ties in `t`), a closed
/// tetrahedron (shared edges) and disks and cylinders (one duplicated), all at one log-uniform
/// scale and offset.
fn scene() -> impl Strategy<Value = (Vec<Primitive>, Vec3, f32)> {
    (log_uniform_scale(), unit_cube(), log_uniform_scale())
        .prop_flat_map(|(scale, offset_dir, offset)| {
            let centre = offset_dir * offset;
            (
                proptest::collection::vec(primitive(centre, scale), 1..60),
                proptest::collection::vec(any::<proptest::sample::Index>(), 0..6),
                Just(centre),
                Just(scale),
                proptest::collection::vec(analytic(centre, scale), 0..8),
            )
        })
        .prop_map(|(mut prims, dups, centre, scale, analytic)| {
            for d in dups {
                let p = prims[d.index(prims.len())].clone();
                prims.push(p);
            }
            let analytic: Vec<Primitive> = analytic.into_iter().flatten().collect();
            prims.extend(analytic.first().cloned());
            prims.extend(analytic);
            let v = [
                Vec3::new(1.0, 1.0, 1.0),
                Vec3::new(1.0, -1.0, -1.0),
                Vec3::new(-1.0, 1.0, -1.0),
                Vec3::new(-1.0, -1.0, 1.0),
            ]
            .map(|v| centre + 0.5 * scale * v);
            for [a, b, c] in [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]] {
                prims.push(Primitive::Triangle(Triangle {
                    p: [v[a], v[b], v[c]],
                }));
            }
            (prims, centre, scale)
        })
}

#[derive(Clone, Copy, Debug)]
enum Origin {
    /// Far outside the scene, aimed at a point inside it.
    Outside,
    /// Inside the scene's cube, in a random direction.
    Inside,
    /// Spawned from the surface point the `Outside` ray hits, in a random direction.
    Surface,
}

fn rays() -> impl Strategy<Value = Vec<(Origin, Vec3, Vec3, Vec3, f32)>> {
    let origin = prop_oneof![
        Just(Origin::Outside),
        Just(Origin::Inside),
        Just(Origin::Surface)
    ];
    // (kind, point a, point b, direction, fraction of the hit distance used as t_max)
    let t_frac = prop_oneof![3 => Just(f32::INFINITY), 1 => Just(1.0f32), 1 => 0.0f32..2.0];
    proptest::collection::vec((origin, unit_cube(), unit_cube(), direction(), t_frac), 64)
}

/// A hit's primitive and the bits of its `t` and barycentrics.
fn bits(h: Option<refray::accel::Hit>) -> Option<(u32, u32, u32, u32)> {
    h.map(|h| {
        (
            h.prim,
            h.hit.t.to_bits(),
            h.hit.b1.to_bits(),
            h.hit.b2.to_bits(),
        )
    })
}

fn check_ray(
    bvh: &dyn Intersector,
    brute: &dyn Intersector,
    ray: &Ray,
    t_max: f32,
) -> Result<(), TestCaseError> {
    let expected = brute.intersect(ray, t_max);
    let got = bvh.intersect(ray, t_max);
    prop_assert_eq!(bits(got), bits(expected), "ray {:?}, t_max {}", ray, t_max);
    prop_assert_eq!(
        bvh.occluded(ray, t_max),
        expected.is_some(),
        "occluded, ray {:?}, t_max {}",
        ray,
        t_max
    );
    prop_assert_eq!(brute.occluded(ray, t_max), expected.is_some());
    Ok(())
}

proptest! {
    #![proptest_config(common::proptest_config(400))]

    #[test]
    fn bvh_agrees_with_brute_force((prims, centre, scale) in scene(), rays in rays()) {
        let bvh = Bvh::new(&prims);
        let brute = Brute::new(&prims);
        let classic = PrimitiveMethods {
            sphere: SphereMethod::Quadratic,
            triangle: TriangleMethod::MollerTrumbore,
        };
        let classic_bvh = Bvh::with_tests(&prims, classic);
        let classic_brute = Brute::with_tests(&prims, classic);
        let mut traced = Vec::new();
        for (kind, a, b, dir, t_frac) in rays {
            let inside = centre + a * scale;
            let target = centre + b * scale;
            let far = centre + a.normalize_or(Vec3::X) * (20.0 * scale);
            let aimed = Ray::new(far, (target - far).normalize());
            let ray = match kind {
                Origin::Outside => aimed,
                Origin::Inside => Ray::new(inside, dir),
                Origin::Surface => {
                    let Some(hit) = brute.intersect(&aimed, f32::INFINITY) else { continue };
                    let sp = prims[hit.prim as usize].surface_point(&aimed, &hit.hit);
                    if !sp.n.is_finite() {
                        continue; // a degenerate triangle has no normal to offset along
                    }
                    Ray::new(offset_ray_origin(sp.p, sp.p_error, sp.n, dir), dir)
                }
            };
            if !(ray.o.is_finite() && ray.d.is_finite()) {
                continue; // the scene collapsed to a point in f32 (size 1e-4 at 1e6)
            }
            // t_max: infinite, exactly the nearest hit's t (exclusive), or a fraction of it.
            let t_max = match brute.intersect(&ray, f32::INFINITY) {
                Some(h) if t_frac.is_finite() => h.hit.t * t_frac,
                _ => f32::INFINITY,
            };
            check_ray(&bvh, &brute, &ray, t_max)?;
            traced.push((ray, t_max));
            // The classic tests, injected into the BVH: their t can lie outside the primitive's
            // box, so the BVH may cull a nearer classic hit than brute force finds, but every
            // hit it reports is the classic test's own answer for that primitive.
            if let Some(h) = classic_bvh.intersect(&ray, t_max) {
                let again = classic.intersect(&prims[h.prim as usize], &ray, &TriRay::new(ray.d), t_max);
                prop_assert_eq!(again.map(|a| a.t.to_bits()), Some(h.hit.t.to_bits()));
                let nearest = classic_brute.intersect(&ray, t_max).map(|b| b.hit.t);
                prop_assert!(nearest.is_some_and(|t| t <= h.hit.t), "{:?} vs {:?}", nearest, h);
            }
        }
        // The same rays traced together (in packets that mix every kind of ray above), and
        // again from one origin with nearby directions (coherent packets).
        check_many(&bvh, &brute, &traced)?;
        let o = centre + 20.0 * scale * Vec3::new(0.3, 0.5, 1.0);
        let coherent: Vec<(Ray, f32)> = traced
            .iter()
            .map(|(r, t)| {
                let aim = (centre + 0.2 * (r.d * scale) - o).normalize();
                (Ray::new(o, aim), *t)
            })
            .collect();
        check_many(&bvh, &brute, &coherent)?;
    }
}

/// `intersect_many` and `occluded_many` give brute force's per-ray answers, bit for bit.
fn check_many(
    bvh: &dyn Intersector,
    brute: &dyn Intersector,
    traced: &[(Ray, f32)],
) -> Result<(), TestCaseError> {
    let rays: Vec<Ray> = traced.iter().map(|(r, _)| *r).collect();
    let t_max: Vec<f32> = traced.iter().map(|(_, t)| *t).collect();
    let mut hits = vec![None; rays.len()];
    let mut blocked = vec![false; rays.len()];
    let lanes: RayLanes = rays.iter().copied().collect();
    bvh.intersect_many(lanes.slice(), &t_max, &mut hits);
    bvh.occluded_many(lanes.slice(), &t_max, &mut blocked);
    for (i, (ray, &t)) in rays.iter().zip(&t_max).enumerate() {
        let expected = brute.intersect(ray, t);
        prop_assert_eq!(
            bits(hits[i]),
            bits(expected),
            "packet lane {}, ray {:?}, t_max {}",
            i,
            ray,
            t
        );
        prop_assert_eq!(
            blocked[i],
            expected.is_some(),
            "occluded packet lane {}, ray {:?}",
            i,
            ray
        );
    }
    Ok(())
}

/// Many rays through a closed, finely tessellated mesh (shared edges everywhere).
#[test]
fn bvh_agrees_with_brute_force_on_a_mesh() {
    let n = 40;
    let p = |i: usize, j: usize| {
        let (u, v) = (
            i as f32 / n as f32 * std::f32::consts::TAU,
            j as f32 / n as f32 * std::f32::consts::TAU,
        );
        Vec3::new(
            (1.0 + 0.4 * v.cos()) * u.cos(),
            0.4 * v.sin(),
            (1.0 + 0.4 * v.cos()) * u.sin(),
        )
    };
    let mut prims = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (a, b, c, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
            prims.push(Primitive::Triangle(Triangle { p: [a, b, c] }));
            prims.push(Primitive::Triangle(Triangle { p: [a, c, d] }));
        }
    }
    let bvh = Bvh::new(&prims);
    let brute = Brute::new(&prims);
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
    };
    let mut hits = 0;
    let mut random = Vec::new();
    for _ in 0..20_000 {
        let o = Vec3::new(rnd(), rnd(), rnd()) * 2.0;
        let Some(d) = Vec3::new(rnd(), rnd(), rnd()).try_normalize() else {
            continue;
        };
        let ray = Ray::new(o, d);
        if random.len() < 4_000 {
            random.push((ray, f32::INFINITY));
        }
        let expected = brute.intersect(&ray, f32::INFINITY);
        hits += usize::from(expected.is_some());
        assert_eq!(bvh.intersect(&ray, f32::INFINITY), expected, "ray {ray:?}");
        assert_eq!(
            bvh.occluded(&ray, f32::INFINITY),
            expected.is_some(),
            "ray {ray:?}"
        );
    }
    assert!(hits > 2_000, "the rays should mostly hit the torus: {hits}");
    // The random rays together: their packets span many octants, so in a tree this big they
    // are traced one ray at a time.
    check_many(&bvh, &brute, &random).unwrap();
    // Packets of rays from one origin through a small patch of the mesh: their lanes meet the
    // same shared edges and vertices.
    let mut traced = Vec::new();
    for _ in 0..4_000 {
        let o = Vec3::new(rnd(), rnd(), rnd()) * 2.0 + Vec3::Y * 3.0;
        let target = p(3, 5) + Vec3::new(rnd(), rnd(), rnd()) * 0.05;
        for _ in 0..8 {
            let jitter = Vec3::new(rnd(), rnd(), rnd()) * 0.02;
            let ray = Ray::new(o, (target + jitter - o).normalize());
            traced.push((ray, f32::INFINITY));
            traced.push((ray, (target - o).length()));
        }
    }
    check_many(&bvh, &brute, &traced).unwrap();
}

proptest! {
    #![proptest_config(common::proptest_config(200))]

    /// Rays with NaN (of either sign), infinite, zero, huge (overflowing when squared) or tiny
    /// components, one at a time and in packets (at the SIMD level of the run; scripts/test.sh
    /// runs this at every level): a ray that is not finite never hits and is never blocked, in
    /// brute force and the BVH alike, with refray's tests and with the classic ones; a finite
    /// one gets brute force's answer bit for bit, with a `t` in `(0, t_max)`.
    #[test]
    fn special_rays_have_one_answer((prims, centre, scale) in scene(), seed in any::<u64>()) {
        let mut rng = refray::testing::Rng::new(seed);
        let rays = refray::testing::special_rays(&mut rng, centre, scale, 96);
        let bvh = Bvh::new(&prims);
        let brute = Brute::new(&prims);
        for accel in [&brute as &dyn Intersector, &bvh] {
            refray::testing::check_special_rays(&rays, accel, &brute)
                .map_err(TestCaseError::fail)?;
        }
        let classic = PrimitiveMethods {
            sphere: SphereMethod::Quadratic,
            triangle: TriangleMethod::MollerTrumbore,
        };
        let classic_bvh = Bvh::with_tests(&prims, classic);
        let classic_brute = Brute::with_tests(&prims, classic);
        let lanes: RayLanes = rays.iter().map(|r| r.0).collect();
        let t_max: Vec<f32> = rays.iter().map(|r| r.1).collect();
        let mut hits = vec![None; rays.len()];
        classic_bvh.intersect_many(lanes.slice(), &t_max, &mut hits);
        for (i, (ray, t)) in rays.iter().enumerate() {
            for accel in [&classic_brute as &dyn Intersector, &classic_bvh] {
                let h = accel.intersect(ray, *t);
                if ray.is_finite() {
                    prop_assert!(h.is_none_or(|h| h.hit.t > 0.0 && h.hit.t < *t), "{ray:?}: {h:?}");
                } else {
                    prop_assert!(h.is_none() && !accel.occluded(ray, *t), "{ray:?}: {h:?}");
                }
            }
            prop_assert_eq!(bits(hits[i]), bits(classic_bvh.intersect(ray, *t)));
        }
    }
}

/// A known gap in the BVH's agreement with brute force (docs/design.md §3, "Agreement with
/// brute force"): two coincident faces, a large floor triangle (prim 0) and a small triangle
/// lying in the same plane (the bottom of a tetrahedron standing on it), hit by a ray that
/// starts 0.01 above them. Both triangle tests compute `t` some 11–13 ulps below the plane's
/// true distance (the watertight `t` error grows with the vertices' distance from the origin
/// over `t`), the floor's lower by 2 ulps; the BVH finds the small triangle first and then
/// culls the floor's box, whose computed entry (the true distance, to an ulp) exceeds the best
/// `t` by more than the box test's rounding factor. Brute force returns the floor. Fixing it
/// needs a culling bound that covers every primitive's own `t` error, not only the box's.
#[test]
#[ignore = "known gap: the BVH can cull a box holding a coincident face whose t is below the best by more than the box's rounding"]
fn coincident_faces_give_the_brute_force_hit() {
    // The normal-map validation scene with its tetrahedron standing exactly on the floor.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let text = std::fs::read_to_string(dir.join("normalmap.xml"))
        .unwrap()
        .replace(r#"y="10.04" z="23.75""#, r#"y="10" z="23.75""#);
    let scene = refray::scene::xml::load_str(&text, &dir, "normalmap.xml", &[]).unwrap();
    let (bvh, brute) = (Bvh::new(&scene.primitives), Brute::new(&scene.primitives));
    let ray = |o: [u32; 3], d: [u32; 3]| {
        Ray::new(
            Vec3::from_array(o.map(f32::from_bits)),
            Vec3::from_array(d.map(f32::from_bits)),
        )
    };
    for r in [
        ray(
            [0x3f5c_1bec, 0x3c2a_dc8f, 0x3f90_062d],
            [0xbec6_1864, 0xbf25_24fc, 0x3f28_ae06],
        ),
        ray(
            [0x3f3a_9450, 0x3b24_83e4, 0x3f97_5a2f],
            [0x3e1b_d120, 0xbea7_aac0, 0xbf6e_ba13],
        ),
    ] {
        assert_eq!(
            bits(bvh.intersect(&r, f32::INFINITY)),
            bits(brute.intersect(&r, f32::INFINITY)),
            "{r:?}"
        );
    }
}
