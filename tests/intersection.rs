//! Properties of the robust ray–primitive tests, over log-uniform scales 1e-4 … 1e6.
//!
//! Every reference value is computed in f64 from the very f32 inputs the library sees, so a
//! difference is the library's own rounding (or a bug), never the test's rounding of the scene.
//! Bounds are stated in units of the f32 rounding unit `EPS` = 2⁻²⁴.

mod common;

use std::f64::consts::TAU;

use glam::{DAffine3, DQuat, DVec3, Vec3};
use proptest::prelude::*;
use refray::ray::{Ray, offset_ray_origin};
use refray::shape::{Cylinder, Disk, PrimHit, Primitive, Sphere, SurfacePoint, TriRay, Triangle};
use refray::testing::icosphere;

use common::{Rng, log_uniform, unit_vector};

/// The f32 rounding unit (half an ulp of 1).
const EPS: f64 = f32::EPSILON as f64 * 0.5;
/// The f64 rounding unit.
const EPS64: f64 = f64::EPSILON * 0.5;

// ---------------------------------------------------------------------------------------------
// Strategies and helpers

/// A point at a log-uniform distance 1e-4 … 1e6 from the origin, in a uniform direction.
fn position() -> impl Strategy<Value = DVec3> {
    (unit_vector(), log_uniform(1e-4, 1e6)).prop_map(|(u, s)| u * s)
}

fn d(v: Vec3) -> DVec3 {
    v.as_dvec3()
}

/// A unit vector perpendicular to the unit vector `n`.
fn perpendicular(n: DVec3, phi: f64) -> DVec3 {
    let a = if n.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let t = n.cross(a).normalize();
    let b = n.cross(t);
    t * phi.cos() + b * phi.sin()
}

/// A direction at cosine `cos` to the unit vector `n` (negative: the other side), rounded to f32.
fn direction_at(n: Vec3, cos: f64, phi: f64) -> Vec3 {
    let n = d(n).normalize();
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    (cos * n + sin * perpendicular(n, phi))
        .normalize()
        .as_vec3()
}

/// The nearest hit over a set of primitives (a brute-force loop, independent of `refray::accel`).
fn nearest(prims: &[Primitive], ray: &Ray) -> Option<(usize, PrimHit)> {
    let pre = TriRay::new(ray.d);
    let mut best: Option<(usize, PrimHit)> = None;
    let mut t_max = f32::INFINITY;
    for (i, p) in prims.iter().enumerate() {
        if let Some(h) = p.intersect(ray, &pre, t_max) {
            t_max = h.t;
            best = Some((i, h));
        }
    }
    best
}

// ---------------------------------------------------------------------------------------------
// f64 references

/// The line `o + t·d` against the sphere in f64: `(h2, t_near, t_far)`, where `h2` is
/// `r² − dist²(centre, line)` (negative: the line misses). Computed by projecting the centre onto
/// the line (the closest-approach form), with the near root from Vieta's `t0·t1 = c/a`.
fn sphere_reference(o: DVec3, dir: DVec3, center: DVec3, r: f64) -> (f64, f64, f64) {
    let a = dir.length_squared();
    let f = o - center;
    let t_closest = -f.dot(dir) / a;
    let perp = f + t_closest * dir;
    let h2 = r * r - perp.length_squared();
    let half_chord = (h2.max(0.0) / a).sqrt();
    let t_big = t_closest + t_closest.signum() * half_chord;
    let c = (f.length() - r) * (f.length() + r);
    let t_small = if t_big == 0.0 { 0.0 } else { c / a / t_big };
    let (t0, t1) = if t_small <= t_big {
        (t_small, t_big)
    } else {
        (t_big, t_small)
    };
    (h2, t0, t1)
}

/// Rounding error of `h2` as the library evaluates it in f64 (a few ulps of |f|·r + r²).
fn sphere_h2_error(o: DVec3, center: DVec3, r: f64) -> f64 {
    64.0 * EPS64 * ((o - center).length() * r + r * r)
}

/// The plane of a triangle in f64: unnormalised normal `(p1 − p0) × (p2 − p0)`.
fn triangle_normal(tri: &Triangle) -> DVec3 {
    let [p0, p1, p2] = tri.p.map(d);
    (p1 - p0).cross(p2 - p0)
}

/// The line `o + t·d` against the triangle's plane in f64: `(t, b0, b1, b2)`.
fn triangle_reference(tri: &Triangle, o: DVec3, dir: DVec3) -> (f64, f64, f64, f64) {
    let [p0, p1, p2] = tri.p.map(d);
    let (e1, e2) = (p1 - p0, p2 - p0);
    let n = e1.cross(e2);
    let t = n.dot(p0 - o) / n.dot(dir);
    let x = o + t * dir - p0;
    let n2 = n.length_squared();
    let b1 = x.cross(e2).dot(n) / n2;
    let b2 = e1.cross(x).dot(n) / n2;
    (t, 1.0 - b1 - b2, b1, b2)
}

/// Conditioning of the f32 triangle test for this ray: `(|Δt| bound, |Δb| bound)`.
///
/// The sheared vertex coordinates carry absolute errors of a few `EPS·D`, `D` the largest
/// vertex distance from the origin; divided by the projected area they give the barycentric
/// error; `t` inherits `EPS·D/|cos θ|` (θ between ray and normal) from the vertex depths plus
/// the barycentric error times the edge length.
fn triangle_error(tri: &Triangle, o: DVec3, dir: DVec3) -> (f64, f64) {
    let pts = tri.p.map(d);
    let dist = pts.iter().map(|p| (*p - o).length()).fold(0.0, f64::max);
    let edge = (0..3)
        .map(|i| (pts[(i + 1) % 3] - pts[i]).length())
        .fold(0.0, f64::max);
    let n = triangle_normal(tri);
    let cos = (n.normalize().dot(dir.normalize())).abs();
    let db = 64.0 * EPS * dist * edge / (n.length() * cos);
    let dt = 64.0 * EPS * dist / cos + db * edge;
    (dt, db)
}

// ---------------------------------------------------------------------------------------------
// Hits lie on the surface

/// Checks one sphere ray against the f64 reference; returns whether the library hit.
fn check_sphere_ray(s: &Sphere, ray: &Ray) -> Result<bool, TestCaseError> {
    let (o, dir, c, r) = (d(ray.o), d(ray.d), d(s.center), f64::from(s.radius));
    let (h2, t0, t1) = sphere_reference(o, dir, c, r);
    let h2_err = sphere_h2_error(o, c, r);
    let hit = s.intersect(ray, f32::INFINITY);
    let t_ref = if t0 > 0.0 { t0 } else { t1 };
    // Clearly through the sphere and clearly in front: the hit must be found.
    if h2 > h2_err && t_ref > 1e-6 * t1.abs() {
        prop_assert!(
            hit.is_some(),
            "missed: h2/r² = {:e}, t = {t_ref:e}",
            h2 / (r * r)
        );
    }
    if h2 < -h2_err || t1 <= 0.0 {
        prop_assert!(hit.is_none(), "hit a sphere the line misses: {hit:?}");
    }
    let Some(hit) = hit else { return Ok(false) };
    // t: f32 rounding plus, near tangency, the f64 error of the half chord.
    let t = f64::from(hit.t);
    let tol = 1e-6 * t_ref.abs() + 2.0 * (h2_err / dir.length_squared()).sqrt();
    prop_assert!(
        (t - t_ref).abs() <= tol,
        "t = {t:e}, reference {t_ref:e} (tolerance {tol:e})"
    );
    // The surface point lies within its own error box of the exact sphere.
    let sp = s.surface_point(ray, hit.t);
    let off = ((d(sp.p) - c).length() - r).abs();
    let bound = d(sp.p_error).length();
    prop_assert!(
        off <= bound,
        "| |p − c| − r | = {off:e} > ‖p_error‖ = {bound:e} (p = {:?})",
        sp.p
    );
    prop_assert!(sp.p_error.cmpge(Vec3::ZERO).all() && sp.p_error.is_finite());
    prop_assert!((d(sp.n).length() - 1.0).abs() < 1e-6);
    Ok(true)
}

proptest! {
    #![proptest_config(common::proptest_config(10_000))]

    /// Random spheres, ray origins at log-uniform distances from the centre (inside and outside,
    /// small spheres up to 1e10 radii away), unit directions aimed at a point inside the sphere.
    #[test]
    fn sphere_hits_lie_on_the_surface(
        center in position(),
        radius in log_uniform(1e-4, 1e6),
        from_center in position(),
        aim in unit_vector(),
        aim_frac in 0.0f64..0.999,
    ) {
        let s = Sphere { center: center.as_vec3(), radius: radius as f32 };
        let (c, r) = (d(s.center), f64::from(s.radius));
        let o = (c + from_center).as_vec3();
        let target = c + aim * (aim_frac * r);
        let dir = (target - d(o)).normalize().as_vec3();
        prop_assume!(dir.is_finite() && dir != Vec3::ZERO);
        check_sphere_ray(&s, &Ray::new(o, dir))?;
    }

    /// The camera case where the textbook quadratic fails: a ray from the origin aimed exactly
    /// (unnormalised `d` = an f32 point inside the sphere) at a small sphere far away. The line
    /// passes through the sphere's interior, so a hit is required at any ratio of distance to
    /// radius (up to 1e10).
    #[test]
    fn small_far_spheres_are_hit_when_aimed_at(
        center in position(),
        radius in log_uniform(1e-4, 1e6),
        aim in unit_vector(),
        aim_frac in 0.0f64..0.99,
    ) {
        let s = Sphere { center: center.as_vec3(), radius: radius as f32 };
        let (c, r) = (d(s.center), f64::from(s.radius));
        let mut target = (c + aim * (aim_frac * r)).as_vec3();
        if (d(target) - c).length() >= 0.99 * r {
            target = s.center; // the sphere is smaller than the f32 grid here
        }
        prop_assume!(target != Vec3::ZERO);
        let ray = Ray::new(Vec3::ZERO, target);
        prop_assert!(check_sphere_ray(&s, &ray)?, "no hit aiming at {target:?}");
    }

    /// Random triangles (log-uniform size and position) and rays from log-uniform origins aimed
    /// at a random point of the triangle.
    #[test]
    fn triangle_hits_lie_on_the_plane(
        center in position(),
        size in log_uniform(1e-4, 1e6),
        corners in [unit_vector(), unit_vector(), unit_vector()],
        from_center in position(),
        bary in (0.0f64..1.0, 0.0f64..1.0),
    ) {
        let c = center.as_vec3().as_dvec3();
        let tri = Triangle { p: corners.map(|u| (c + u * size).as_vec3()) };
        let n = triangle_normal(&tri);
        prop_assume!(n.length() > 1e-3 * size * size); // not degenerate
        let [p0, p1, p2] = tri.p.map(d);
        let (b1, b2) = if bary.0 + bary.1 > 1.0 { (1.0 - bary.0, 1.0 - bary.1) } else { bary };
        let target = p0 + b1 * (p1 - p0) + b2 * (p2 - p0);
        let o = (c + from_center).as_vec3();
        let dir = (target - d(o)).normalize().as_vec3();
        prop_assume!(dir.is_finite());
        let ray = Ray::new(o, dir);
        let (t_ref, r0, r1, r2) = triangle_reference(&tri, d(o), d(dir));
        let (dt, db) = triangle_error(&tri, d(o), d(dir));
        let hit = tri.intersect(&ray, &TriRay::new(dir), f32::INFINITY);
        let min_b = r0.min(r1).min(r2);
        if min_b > db && t_ref > dt {
            prop_assert!(hit.is_some(), "missed: barycentrics {r0:e} {r1:e} {r2:e}, t {t_ref:e}");
        }
        if min_b < -db || t_ref < -dt {
            prop_assert!(hit.is_none(), "hit outside: {hit:?}, barycentrics {r0:e} {r1:e} {r2:e}");
        }
        if let Some(h) = hit {
            prop_assert!(
                (f64::from(h.t) - t_ref).abs() <= dt,
                "t = {:e}, reference {t_ref:e} (tolerance {dt:e})", h.t
            );
            prop_assert!((f64::from(h.b1) - r1).abs() <= db && (f64::from(h.b2) - r2).abs() <= db);
            let sp = tri.surface_point(h.b1, h.b2);
            let plane = (n.normalize().dot(d(sp.p) - p0)).abs();
            let bound = n.normalize().abs().dot(d(sp.p_error));
            prop_assert!(
                plane <= bound,
                "plane distance {plane:e} > n·p_error = {bound:e} (p = {:?})", sp.p
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Spawned rays do not re-hit their own surface

/// A convex, closed triangle mesh with outward (right-handed) winding.
fn tetrahedron(c: DVec3, size: f64, jitter: [DVec3; 4]) -> Vec<Primitive> {
    let regular = [
        DVec3::new(1.0, 1.0, 1.0),
        DVec3::new(1.0, -1.0, -1.0),
        DVec3::new(-1.0, 1.0, -1.0),
        DVec3::new(-1.0, -1.0, 1.0),
    ];
    let v: Vec<Vec3> = (0..4)
        .map(|i| (c + size * (regular[i] + 0.4 * jitter[i])).as_vec3())
        .collect();
    let centroid = v.iter().map(|p| d(*p)).sum::<DVec3>() / 4.0;
    let faces = [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]];
    faces
        .iter()
        .map(|&[a, b, cc]| {
            let mut tri = Triangle {
                p: [v[a], v[b], v[cc]],
            };
            if triangle_normal(&tri).dot(d(tri.p[0]) - centroid) < 0.0 {
                tri.p.swap(1, 2);
            }
            Primitive::Triangle(tri)
        })
        .collect()
}

/// An axis-aligned box (exactly planar faces) of 12 triangles, wound outwards.
fn aabb_mesh(lo: Vec3, hi: Vec3) -> Vec<Primitive> {
    let corner = |i: usize| {
        Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    let centroid = (d(lo) + d(hi)) * 0.5;
    // Each face as a quad of corner indices (in cyclic order).
    let quads = [
        [0, 2, 6, 4],
        [1, 3, 7, 5],
        [0, 1, 5, 4],
        [2, 3, 7, 6],
        [0, 1, 3, 2],
        [4, 5, 7, 6],
    ];
    let mut prims = Vec::new();
    for q in quads {
        for [a, b, c] in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            let mut tri = Triangle {
                p: [corner(a), corner(b), corner(c)],
            };
            if triangle_normal(&tri).dot(d(tri.p[0]) - centroid) < 0.0 {
                tri.p.swap(1, 2);
            }
            prims.push(Primitive::Triangle(tri));
        }
    }
    prims
}

/// Barycentrics `(b1, b2)` from two uniforms, optionally pushed to within `edge` of an edge.
fn barycentrics(u: f64, v: f64, edge: Option<(usize, f64)>) -> (f32, f32) {
    let (mut b1, mut b2) = if u + v > 1.0 {
        (1.0 - u, 1.0 - v)
    } else {
        (u, v)
    };
    match edge {
        Some((0, e)) => (b1, b2) = (e, b2.min(1.0 - e)),
        Some((1, e)) => (b1, b2) = (b1.min(1.0 - e), e),
        Some((_, e)) => {
            let s = b1 + b2;
            (b1, b2) = if s > 0.0 {
                (b1 * (1.0 - e) / s, b2 * (1.0 - e) / s)
            } else {
                (0.5 * (1.0 - e), 0.5 * (1.0 - e))
            };
        }
        None => {}
    }
    (b1 as f32, b2 as f32)
}

/// The segment `[t_in, t_out]` of the line `o + t·dir` inside the convex mesh (f64 face planes),
/// and the primitive it enters through.
fn convex_segment(prims: &[Primitive], o: DVec3, dir: DVec3) -> (f64, f64, usize) {
    let (mut t_in, mut t_out, mut entry) = (f64::NEG_INFINITY, f64::INFINITY, 0);
    for (i, p) in prims.iter().enumerate() {
        let Primitive::Triangle(tri) = p else {
            unreachable!()
        };
        let n = triangle_normal(tri);
        let (h, slope) = (n.dot(o - d(tri.p[0])), n.dot(dir));
        if slope > 0.0 {
            t_out = t_out.min(-h / slope);
        } else if slope < 0.0 && -h / slope > t_in {
            (t_in, entry) = (-h / slope, i);
        }
    }
    (t_in, t_out, entry)
}

/// Whether the f32 watertight test may report a hit of `tri` that the exact line misses.
///
/// In the test's sheared frame (the ray is the point `(0, 0)`), each edge function
/// `E = x_k·y_j − y_k·x_j` is evaluated from vertices `(x, y)` that carry the rounding of
/// `p − o` and of the shear, `|Δx| ≤ γ(4)(|(p − o)_kx| + |(p − o)_kz|)` (`|s_x| ≤ 1`), and then
/// rounded twice more (`γ(2)`). Returns `None` if the exact line passes through the triangle
/// (every exact `E` has the sign of `Σ E`, or is 0), `Some(true)` if it misses, but only across
/// edges whose exact `|E|` is within that error bound (5ε for γ(4), 3ε for γ(2), so the f64
/// evaluation of the reference is covered too), `Some(false)` if it misses by more.
fn edges_undecidable_in_f32(tri: &Triangle, ray: &Ray) -> Option<bool> {
    let [kx, ky, kz] = TriRay::new(ray.d).axes();
    let dir = d(ray.d);
    let (sx, sy) = (dir[kx] / dir[kz], dir[ky] / dir[kz]);
    let a = tri.p.map(|p| d(p) - d(ray.o));
    let x = a.map(|a| a[kx] - sx * a[kz]);
    let y = a.map(|a| a[ky] - sy * a[kz]);
    let dx = a.map(|a| 5.0 * EPS * (a[kx].abs() + a[kz].abs()));
    let dy = a.map(|a| 5.0 * EPS * (a[ky].abs() + a[kz].abs()));
    let edge = |j: usize, k: usize| {
        let value = x[k] * y[j] - y[k] * x[j];
        let (xk, yj, yk, xj) = (x[k].abs(), y[j].abs(), y[k].abs(), x[j].abs());
        let error = dx[k] * yj
            + xk * dy[j]
            + dx[k] * dy[j]
            + dy[k] * xj
            + yk * dx[j]
            + dy[k] * dx[j]
            + 3.0 * EPS * ((xk + dx[k]) * (yj + dy[j]) + (yk + dy[k]) * (xj + dx[j]));
        (value, error)
    };
    let e = [edge(1, 2), edge(2, 0), edge(0, 1)];
    let det: f64 = e.iter().map(|(v, _)| v).sum();
    let outside: Vec<_> = e.iter().filter(|(v, _)| *v * det < 0.0).collect();
    if outside.is_empty() {
        return None;
    }
    Some(outside.iter().all(|(v, error)| v.abs() <= *error))
}

/// Checks rays spawned at `sp` (on primitive `own` of the closed convex mesh) in direction `w`.
fn check_mesh_spawn(
    prims: &[Primitive],
    own: usize,
    sp: &SurfacePoint,
    w: Vec3,
) -> Result<(), TestCaseError> {
    let Primitive::Triangle(own_tri) = prims[own] else {
        unreachable!()
    };
    let n_true = triangle_normal(&own_tri).normalize();
    // Outgoing or incoming as the library decides it (from the rounded normal); a direction so
    // close to the plane that the exact normal disagrees is neither, and is skipped.
    let outgoing = w.dot(sp.n) >= 0.0;
    if outgoing != (d(w).dot(n_true) >= 0.0) {
        return Ok(());
    }
    let o = offset_ray_origin(sp.p, sp.p_error, sp.n, w);
    let ray = Ray::new(o, w);
    let hit = nearest(prims, &ray);
    if outgoing {
        // In exact arithmetic the ray leaves the closed convex mesh for good. Its own face (or
        // the other half of it) is never hit again; another face only where the f32 test
        // cannot tell an edge's side.
        if let Some((i, h)) = hit {
            let Primitive::Triangle(hit_tri) = prims[i] else {
                unreachable!()
            };
            let coplanar = triangle_normal(&hit_tri).normalize().dot(n_true) > 1.0 - 1e-6;
            prop_assert!(
                i != own && !coplanar,
                "outgoing ray re-hit its own face (prim {i}) at t = {:e}, o = {o:?}",
                h.t
            );
            let undecidable = edges_undecidable_in_f32(&hit_tri, &ray);
            prop_assert!(
                undecidable == Some(true),
                "outgoing ray re-hit the mesh: {hit:?}, o = {o:?} (exact line {})",
                if undecidable.is_none() {
                    "enters that face"
                } else {
                    "misses that face by more than the f32 edge test's rounding"
                }
            );
        }
        return Ok(());
    }
    // The first crossing of the boundary, from the f64 face planes. At an edge or a corner an
    // incoming direction can leave through the neighbouring face at once (`t_out` ≈ 0): then
    // there is nothing to hit but that neighbour.
    let (t_in, t_out, entry) = convex_segment(prims, d(o), d(w));
    let Some((i, h)) = hit else {
        let (dt, _) = triangle_error(&own_tri, d(o), d(w));
        prop_assert!(
            t_out <= t_in.max(0.0) + dt,
            "incoming ray escaped a closed mesh: o = {o:?}, w = {w:?}, inside for t in \
             [{t_in:e}, {t_out:e}]"
        );
        return Ok(());
    };
    let Primitive::Triangle(hit_tri) = prims[i] else {
        unreachable!()
    };
    prop_assert!(i != own, "re-hit its own triangle at t = {:e}", h.t);
    let coplanar = triangle_normal(&hit_tri).normalize().dot(n_true) > 1.0 - 1e-6;
    prop_assert!(
        !coplanar,
        "hit the other half of its own face at t = {:e}",
        h.t
    );
    // Near an acute edge the offset origin can lie just outside the neighbouring face; an entry
    // closer than that face's resolution in t may be reported or skipped (then the exit is hit).
    let (dt, _) = triangle_error(&hit_tri, d(o), d(w));
    let Primitive::Triangle(entry_tri) = prims[entry] else {
        unreachable!()
    };
    let (dt_entry, _) = triangle_error(&entry_tri, d(o), d(w));
    let t = f64::from(h.t);
    let near = |t_ref: f64| (t - t_ref).abs() <= dt;
    if t_in > 0.0 {
        prop_assert!(
            near(t_in) || (t_in <= dt_entry && near(t_out)),
            "t = {t:e}, boundary crossings at {t_in:e} and {t_out:e} (tolerance {dt:e})"
        );
    } else {
        prop_assert!(
            near(t_out),
            "t = {t:e}, exit at {t_out:e} (tolerance {dt:e})"
        );
    }
    Ok(())
}

/// Cosines of spawned directions to the normal: log-uniform down to 1e-9 (grazing), either side.
fn spawn_cosine() -> impl Strategy<Value = f64> {
    (log_uniform(1e-9, 1.0), any::<bool>()).prop_map(|(c, inward)| if inward { -c } else { c })
}

proptest! {
    #![proptest_config(common::proptest_config(10_000))]

    /// A ray leaving a sphere (offset origin, `w·n > 0`) never hits it again; a ray entering
    /// (`w·n < 0`, as refraction does) hits the far side, at the f64 reference distance.
    #[test]
    fn rays_spawned_from_a_sphere(
        center in position(),
        radius in log_uniform(1e-4, 1e6),
        toward in unit_vector(),
        cos in spawn_cosine(),
        phi in 0.0..TAU,
    ) {
        let s = Sphere { center: center.as_vec3(), radius: radius as f32 };
        let (c, r) = (d(s.center), f64::from(s.radius));
        // A surface point from a real hit: a ray from the centre.
        let from_center = Ray::new(s.center, toward.as_vec3());
        let hit = s.intersect(&from_center, f32::INFINITY);
        prop_assert!(hit.is_some(), "a ray from the centre must hit");
        let sp = s.surface_point(&from_center, hit.unwrap().t);
        let w = direction_at(sp.n, cos, phi);
        let o = offset_ray_origin(sp.p, sp.p_error, sp.n, w);
        let ray = Ray::new(o, w);
        let again = s.intersect(&ray, f32::INFINITY);
        if w.dot(sp.n) >= 0.0 {
            prop_assert!(again.is_none(), "outgoing ray re-hit at {again:?}, o = {o:?}, w = {w:?}");
        } else if d(sp.p_error).length() < 1e-3 * r {
            // (Only where the sphere is much larger than the f32 grid, so it has an inside.)
            let (_, t0, t1) = sphere_reference(d(o), d(w), c, r);
            prop_assert!(t0 <= 0.0, "spawned origin is not inside: near root {t0:e}");
            let Some(h) = again else {
                return Err(TestCaseError::fail(format!("incoming ray escaped: o = {o:?}, w = {w:?}")));
            };
            let tol = 1e-6 * t1 + 2.0 * sphere_h2_error(d(o), c, r).sqrt();
            prop_assert!(
                (f64::from(h.t) - t1).abs() <= tol,
                "t = {:e}, far side at {t1:e} (tolerance {tol:e})", h.t
            );
        }
    }

    /// The same for a random tetrahedron, including points within 1e-9 … 1e-2 of an edge; an
    /// outgoing ray may hit a neighbouring face only where the exact line misses it across an
    /// edge the f32 test cannot decide (`edges_undecidable_in_f32`).
    #[test]
    fn rays_spawned_from_a_tetrahedron(
        (toward, distance) in (unit_vector(), log_uniform(1e-4, 1e6)),
        size in log_uniform(1e-4, 1e6),
        jitter in [unit_vector(), unit_vector(), unit_vector(), unit_vector()],
        face in 0usize..4,
        (u, v) in (0.0f64..1.0, 0.0f64..1.0),
        edge in proptest::option::of((0usize..3, log_uniform(1e-9, 1e-2))),
        cos in spawn_cosine(),
        phi in 0.0..TAU,
    ) {
        // At most 1e5 sizes from the origin: further away, the vertices round together.
        let prims = tetrahedron(toward * distance.min(1e5 * size), size, jitter);
        let Primitive::Triangle(tri) = prims[face] else { unreachable!() };
        let (b1, b2) = barycentrics(u, v, edge);
        let sp = tri.surface_point(b1, b2);
        check_mesh_spawn(&prims, face, &sp, direction_at(sp.n, cos, phi))?;
    }

    /// The same for an axis-aligned box of 12 triangles (two coplanar triangles per face), of
    /// aspect ratio up to 100. (Slivers fail: a grazing ray leaving a 1e5 × 0.06 face passes the
    /// neighbouring face's edge 5e-8 away, where the f32 test of that face, whose vertices are
    /// 1e5 away, errs by 1e-2.)
    #[test]
    fn rays_spawned_from_a_box(
        (toward, distance) in (unit_vector(), log_uniform(1e-4, 1e6)),
        size in log_uniform(1e-4, 1e6),
        aspect in [log_uniform(1.0, 100.0), log_uniform(1.0, 100.0), log_uniform(1.0, 100.0)],
        face in 0usize..12,
        (u, v) in (0.0f64..1.0, 0.0f64..1.0),
        edge in proptest::option::of((0usize..3, log_uniform(1e-9, 1e-2))),
        cos in spawn_cosine(),
        phi in 0.0..TAU,
    ) {
        let e = size * DVec3::from_array(aspect);
        let center = toward * distance.min(1e5 * e.min_element());
        let (lo, hi) = ((center - e).as_vec3(), (center + e).as_vec3());
        prop_assume!(lo.cmplt(hi).all());
        let prims = aabb_mesh(lo, hi);
        let Primitive::Triangle(tri) = prims[face] else { unreachable!() };
        let (b1, b2) = barycentrics(u, v, edge);
        let sp = tri.surface_point(b1, b2);
        check_mesh_spawn(&prims, face, &sp, direction_at(sp.n, cos, phi))?;
    }
}

// ---------------------------------------------------------------------------------------------
// Watertightness

/// The distinct edges of an indexed mesh.
fn edges(faces: &[[usize; 3]]) -> Vec<(usize, usize)> {
    let mut e: Vec<(usize, usize)> = faces
        .iter()
        .flat_map(|&[a, b, c]| [(a, b), (b, c), (c, a)])
        .map(|(a, b)| (a.min(b), a.max(b)))
        .collect();
    e.sort_unstable();
    e.dedup();
    e
}

/// A cube [−1, 1]³ with each face split into `k`×`k` quads of two triangles each.
fn split_cube(k: usize) -> (Vec<DVec3>, Vec<[usize; 3]>) {
    let mut verts = Vec::new();
    let mut faces = Vec::new();
    for axis in 0..3 {
        for side in [-1.0, 1.0] {
            let base = verts.len();
            for i in 0..=k {
                for j in 0..=k {
                    let mut p = [0.0; 3];
                    p[axis] = side;
                    p[(axis + 1) % 3] = -1.0 + 2.0 * i as f64 / k as f64;
                    p[(axis + 2) % 3] = -1.0 + 2.0 * j as f64 / k as f64;
                    verts.push(DVec3::from_array(p));
                }
            }
            let id = |i: usize, j: usize| base + i * (k + 1) + j;
            for i in 0..k {
                for j in 0..k {
                    faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                    faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
                }
            }
        }
    }
    // Merge the vertices the faces share along the cube's edges, so edges are shared exactly.
    let mut unique: Vec<DVec3> = Vec::new();
    let remap: Vec<usize> = verts
        .iter()
        .map(|v| {
            unique.iter().position(|u| u == v).unwrap_or_else(|| {
                unique.push(*v);
                unique.len() - 1
            })
        })
        .collect();
    let faces = faces
        .into_iter()
        .map(|f| f.map(|i| remap[i]))
        .collect::<Vec<_>>();
    (unique, faces)
}

/// Shoots `rays_per_mesh` rays from inside a closed mesh placed at a random scale and position,
/// aimed exactly at its vertices and at points of its shared edges; returns the escapes.
fn count_escapes(
    rng: &mut Rng,
    unit_mesh: &(Vec<DVec3>, Vec<[usize; 3]>),
    rays_per_mesh: usize,
) -> usize {
    let (unit_verts, faces) = unit_mesh;
    let scale = rng.log_uniform(1e-4, 1e6);
    // The position is at most 1e5 radii away, so that rounding the vertices to f32 (by up to
    // 6e-3 radii) leaves a closed mesh around its centre; at 1e7 radii they round together.
    let center = if rng.next_f64() < 0.25 {
        DVec3::ZERO
    } else {
        rng.unit_vector() * rng.log_uniform(1e-4, 1e6).min(1e5 * scale)
    };
    let center = center.as_vec3();
    let verts: Vec<Vec3> = unit_verts
        .iter()
        .map(|v| (d(center) + *v * scale).as_vec3())
        .collect();
    let prims: Vec<Primitive> = faces
        .iter()
        .map(|f| {
            Primitive::Triangle(Triangle {
                p: f.map(|i| verts[i]),
            })
        })
        .collect();
    let edges = edges(faces);
    let mut escapes = 0;
    for k in 0..rays_per_mesh {
        // Half the rays from the exact centre, half from random interior points.
        let o = if k % 2 == 0 {
            center
        } else {
            (d(center) + rng.unit_vector() * (0.5 * scale * rng.next_f64())).as_vec3()
        };
        let target = if k % 4 < 2 {
            verts[(rng.next_u64() % verts.len() as u64) as usize]
        } else {
            let (a, b) = edges[(rng.next_u64() % edges.len() as u64) as usize];
            let s = rng.next_f64() as f32;
            verts[a] + s * (verts[b] - verts[a])
        };
        let dir = target - o;
        if dir == Vec3::ZERO {
            continue;
        }
        if nearest(&prims, &Ray::new(o, dir)).is_none() {
            escapes += 1;
        }
    }
    escapes
}

/// Rays from inside a closed icosphere (320 triangles), aimed exactly at shared vertices and
/// along shared edges, at random scales and positions: none may slip through (Woop et al.).
#[test]
fn icosphere_is_watertight_at_vertices_and_edges() {
    let mesh = icosphere(2);
    assert_eq!(mesh.1.len(), 320);
    let mut rng = Rng::new(0x5EED_0001);
    let (meshes, rays) = (100, 1_000);
    let escapes: usize = (0..meshes)
        .map(|_| count_escapes(&mut rng, &mesh, rays))
        .sum();
    assert_eq!(escapes, 0, "{escapes} of {} rays escaped", meshes * rays);
}

/// The same for a cube split into 4×4 quads per face, where vertices and edge points are
/// exactly representable and rays from the centre pass exactly through them.
#[test]
fn split_cube_is_watertight_at_vertices_and_edges() {
    let mesh = split_cube(4);
    assert_eq!(mesh.1.len(), 6 * 4 * 4 * 2);
    let mut rng = Rng::new(0x5EED_0002);
    let (meshes, rays) = (100, 1_000);
    let escapes: usize = (0..meshes)
        .map(|_| count_escapes(&mut rng, &mesh, rays))
        .sum();
    assert_eq!(escapes, 0, "{escapes} of {} rays escaped", meshes * rays);
}

// ---------------------------------------------------------------------------------------------
// The conservative t check

proptest! {
    #![proptest_config(common::proptest_config(10_000))]

    /// Rays starting on (or a few ulps off) a triangle's plane, in any direction: a reported hit
    /// has t > 0, and the triangle really is in front of the origin (the f64 plane distance is
    /// positive, up to the f64 rounding of that distance).
    #[test]
    fn triangle_never_reports_t_at_or_behind_the_origin(
        center in position(),
        size in log_uniform(1e-4, 1e6),
        corners in [unit_vector(), unit_vector(), unit_vector()],
        (u, v) in (0.0f64..1.0, 0.0f64..1.0),
        ulps in -4i32..=4,
        dir in unit_vector(),
    ) {
        let c = center.as_vec3().as_dvec3();
        let tri = Triangle { p: corners.map(|u| (c + u * size).as_vec3()) };
        let n = triangle_normal(&tri);
        prop_assume!(n.length() > 1e-3 * size * size);
        let (b1, b2) = barycentrics(u, v, None);
        let sp = tri.surface_point(b1, b2);
        // Step the origin `ulps` f32 steps along the dominant normal axis.
        let axis = sp.n.abs().max_position();
        let mut o = sp.p;
        for _ in 0..ulps.unsigned_abs() {
            o[axis] = if (ulps > 0) == (sp.n[axis] > 0.0) {
                refray::ray::next_float_up(o[axis])
            } else {
                refray::ray::next_float_down(o[axis])
            };
        }
        let w = dir.as_vec3();
        let ray = Ray::new(o, w);
        if let Some(h) = tri.intersect(&ray, &TriRay::new(w), f32::INFINITY) {
            prop_assert!(h.t > 0.0);
            let p0 = d(tri.p[0]);
            let num = n.dot(p0 - d(o));
            let t_ref = num / n.dot(d(w));
            let err = 16.0 * EPS64 * n.length() * (p0 - d(o)).length() / n.dot(d(w)).abs();
            prop_assert!(
                t_ref > -err,
                "reported t = {:e} but the plane is behind: t_ref = {t_ref:e}", h.t
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Disks and cylinders

/// A random frame for a disk or cylinder: a rotation, per-axis scales of `size · 10^[-1, 0]`
/// (the cylinder's two radial scales equal when `circular`) and a centre at a log-uniform
/// distance from the origin.
fn analytic_frame(circular: bool) -> impl Strategy<Value = DAffine3> {
    (
        unit_vector(),
        0.0..TAU,
        log_uniform(1e-4, 1e5),
        proptest::array::uniform3(0.1f64..1.0),
        position(),
    )
        .prop_map(move |(axis, angle, size, s, c)| {
            let scale = if circular {
                DVec3::new(s[0], s[0], s[2])
            } else {
                DVec3::from(s)
            } * size;
            DAffine3::from_scale_rotation_translation(scale, DQuat::from_axis_angle(axis, angle), c)
        })
}

/// Distance of `p` from the exact surface of a circular cylinder or a disk's plane, in f64.
fn analytic_distance(prim: &Primitive, p: DVec3) -> f64 {
    match prim {
        Primitive::Disk(disk) => {
            let m = disk.frame.world_from_object();
            let n = m.matrix3.x_axis.cross(m.matrix3.y_axis).normalize();
            n.dot(p - m.translation).abs()
        }
        Primitive::Cylinder(c) => {
            let m = c.frame.world_from_object();
            let (a, r) = (m.matrix3.z_axis.normalize(), m.matrix3.x_axis.length());
            let v = p - m.translation;
            ((v - v.dot(a) * a).length() - r).abs()
        }
        _ => unreachable!(),
    }
}

/// The projection of the error box onto the normal: how far `offset_ray_origin` moves.
fn normal_reach(sp: &SurfacePoint) -> f64 {
    d(sp.n.abs()).dot(d(sp.p_error))
}

/// The f64 roots (t, z) of a ray against the unit cylinder of `frame`, in its object frame,
/// nearest first (the distance of the line from the axis without cancellation).
fn cylinder_roots(frame: &DAffine3, ray: &Ray) -> Option<[(f64, f64); 2]> {
    let inv = frame.matrix3.inverse();
    let o = inv * (d(ray.o) - frame.translation);
    let dir = inv * d(ray.d);
    let a = dir.x * dir.x + dir.y * dir.y;
    if a == 0.0 {
        return None;
    }
    let tc = -(o.x * dir.x + o.y * dir.y) / a; // closest approach to the axis
    let (lx, ly) = (o.x + tc * dir.x, o.y + tc * dir.y);
    let h2 = 1.0 - (lx * lx + ly * ly);
    if h2 < 0.0 {
        return None;
    }
    let half = (h2 / a).sqrt();
    let (t0, t1) = (tc - half, tc + half);
    Some([(t0, o.z + t0 * dir.z), (t1, o.z + t1 * dir.z)])
}

/// The exact unit normal of the surface at (near) the world point `p`.
fn analytic_normal(prim: &Primitive, p: DVec3) -> DVec3 {
    let (m, n_obj) = match prim {
        Primitive::Disk(disk) => (*disk.frame.world_from_object(), DVec3::Z),
        Primitive::Cylinder(c) => {
            let m = *c.frame.world_from_object();
            let q = m.matrix3.inverse() * (p - m.translation);
            (m, DVec3::new(q.x, q.y, 0.0))
        }
        _ => unreachable!(),
    };
    (m.matrix3.inverse().transpose() * n_obj).normalize()
}

/// A ray origin at `size · 10^[-2, 3]` from a point, in a uniform direction (f32 directions
/// aimed from farther cannot resolve the shape).
fn nearby() -> impl Strategy<Value = DVec3> {
    (unit_vector(), log_uniform(1e-2, 1e3)).prop_map(|(u, s)| u * s)
}

fn disk_or_cylinder(m: DAffine3, disk: bool) -> Option<Primitive> {
    if disk {
        Disk::new(m).ok().map(|d| Primitive::Disk(Box::new(d)))
    } else {
        Cylinder::new(m)
            .ok()
            .map(|c| Primitive::Cylinder(Box::new(c)))
    }
}

/// A point of the unit surface at parameters (φ, s): the disk at radius s, the cylinder at
/// height s.
fn unit_surface_point(disk: bool, phi: f64, s: f64) -> DVec3 {
    if disk {
        DVec3::new(s * phi.cos(), s * phi.sin(), 0.0)
    } else {
        DVec3::new(phi.cos(), phi.sin(), s)
    }
}

proptest! {
    #![proptest_config(common::proptest_config(10_000))]

    /// Rays from log-uniform distances (inside and outside), aimed at a point of a disk or
    /// circular cylinder away from its rim: the hit is found, and its point lies within the
    /// projection of its error box onto the normal of the exact surface.
    #[test]
    fn disk_and_cylinder_hits_lie_on_the_surface(
        m in analytic_frame(true),
        disk in any::<bool>(),
        from in nearby(),
        phi in 0.0..TAU,
        s in 0.01f64..0.99,
    ) {
        let Some(prim) = disk_or_cylinder(m, disk) else { return Ok(()) };
        let target = m.transform_point3(unit_surface_point(disk, phi, s));
        let o = (target + from * m.matrix3.x_axis.length()).as_vec3();
        let dir = (target - d(o)).normalize().as_vec3();
        prop_assume!(dir.is_finite() && o.is_finite());
        let ray = Ray::new(o, dir);
        let Some(hit) = prim.intersect(&ray, &TriRay::new(dir), f32::INFINITY) else {
            // The aimed point may be hidden behind another part of the cylinder: only a
            // cylinder may miss, and only if the line's first crossing is elsewhere.
            // A line aimed at a point of a disk or of a cylinder wall crosses it there (the
            // nearer crossing of a cylinder's line is taken if it lies within the height):
            // a miss is allowed only where the f32 ray grazes a cylinder the f64 line misses.
            prop_assert!(!disk, "missed the disk: o = {o:?}, d = {dir:?}");
            prop_assert!(
                cylinder_roots(&m, &ray).is_none(),
                "missed the cylinder: o = {o:?}, d = {dir:?}"
            );
            return Ok(());
        };
        let sp = prim.surface_point(&ray, &hit);
        let off = analytic_distance(&prim, d(sp.p));
        // (The f64 distance rounds too, by a few u of the coordinates.)
        let reach = normal_reach(&sp)
            + 8.0 * EPS64 * (d(sp.p).abs().max_element() + m.translation.abs().max_element());
        // Within the error box; and where the box is small against the shape (so the surface is
        // flat across it), within the box's reach along the normal, which is what spawned
        // rays are offset by.
        let size = m.matrix3.x_axis.length().min(m.matrix3.y_axis.length());
        let box_len = d(sp.p_error).length();
        prop_assert!(off <= box_len + reach, "p = {:?} is {off:e} off the surface ({sp:?})", sp.p);
        prop_assert!(
            box_len > 1e-3 * size || off <= reach,
            "p = {:?} is {off:e} off the surface, the error box reaches {reach:e} ({sp:?})", sp.p
        );
        prop_assert!(sp.p_error.is_finite() && (d(sp.n).length() - 1.0).abs() < 1e-6);
        // t: the f32 rounding of a root of the f64 reference.
        let t = f64::from(hit.t);
        let t_ref = match &prim {
            Primitive::Disk(_) => {
                let inv = m.matrix3.inverse();
                let (oo, dd) = (inv * (d(o) - m.translation), inv * d(dir));
                -oo.z / dd.z
            }
            _ => cylinder_roots(&m, &ray)
                .unwrap()
                .into_iter()
                .map(|(t, _)| t)
                .filter(|&t| t > 0.0)
                .min_by(|a, b| (a - t).abs().total_cmp(&(b - t).abs()))
                .unwrap_or(f64::NAN),
        };
        let tol = 1e-6 * t_ref.abs() + 8.0 * reach;
        prop_assert!((t - t_ref).abs() <= tol, "t = {t:e}, reference {t_ref:e}");
    }

    /// Rays spawned from a disk or cylinder hit (any frame: ellipses, elliptic cylinders,
    /// shears) at cosines to the normal down to 1e-9, over scales 1e-4 … 1e5 and offsets: a
    /// disk is never hit again; a ray leaving a cylinder outwards neither; a ray entering it
    /// hits the far wall exactly when the f64 reference's far root lies within its height.
    #[test]
    fn rays_spawned_from_disks_and_cylinders(
        m in analytic_frame(false),
        disk in any::<bool>(),
        from in nearby(),
        phi in 0.0..TAU,
        s in 0.01f64..0.99,
        cos in spawn_cosine(),
        spin in 0.0..TAU,
    ) {
        let Some(prim) = disk_or_cylinder(m, disk) else { return Ok(()) };
        let target = m.transform_point3(unit_surface_point(disk, phi, s));
        let o = (target + from * m.matrix3.x_axis.length()).as_vec3();
        let dir = (target - d(o)).normalize().as_vec3();
        prop_assume!(dir.is_finite() && o.is_finite());
        let aimed = Ray::new(o, dir);
        let Some(hit) = prim.intersect(&aimed, &TriRay::new(dir), f32::INFINITY) else {
            return Ok(());
        };
        let sp = prim.surface_point(&aimed, &hit);
        let w = direction_at(sp.n, cos, spin);
        prop_assume!(w.is_finite() && w != Vec3::ZERO);
        // Leaving or entering as the library decides it (from the rounded normal); a direction
        // so close to the tangent plane that the exact normal disagrees is neither: skipped.
        let n_true = analytic_normal(&prim, d(sp.p));
        if (w.dot(sp.n) >= 0.0) != (d(w).dot(n_true) >= 0.0) {
            return Ok(());
        }
        let o2 = offset_ray_origin(sp.p, sp.p_error, sp.n, w);
        let ray = Ray::new(o2, w);
        let again = prim.intersect(&ray, &TriRay::new(w), f32::INFINITY);
        if disk || w.dot(sp.n) >= 0.0 {
            prop_assert!(again.is_none(), "spawned ray re-hit at {again:?}: o = {o2:?}, w = {w:?}");
            return Ok(());
        }
        // Into the cylinder (only where it is much larger than the f32 grid, so that it has an
        // inside): the far root, if it lies within the height (clearly).
        let size = m.matrix3.x_axis.length().min(m.matrix3.y_axis.length());
        if d(sp.p_error).length() >= 1e-3 * size {
            return Ok(());
        }
        let Some([(t0, _), (t1, z1)]) = cylinder_roots(&m, &ray) else {
            return Err(TestCaseError::fail(format!("an entering ray's line misses: o = {o2:?}")));
        };
        prop_assert!(t0 <= 0.0, "spawned origin is not inside: near root {t0:e}");
        if !(1e-6..=1.0 - 1e-6).contains(&z1) {
            // Out through an open end (or too close to a rim to say): no wall to hit.
            if !(-1e-6..=1.0 + 1e-6).contains(&z1) {
                prop_assert!(again.is_none(), "hit beyond the open end: {again:?}");
            }
            return Ok(());
        }
        let Some(h) = again else {
            return Err(TestCaseError::fail(format!(
                "incoming ray escaped: o = {o2:?}, w = {w:?}, far root t = {t1:e}, z = {z1}"
            )));
        };
        let scale = m.matrix3.x_axis.length().max(m.matrix3.y_axis.length());
        let tol = 1e-6 * t1 + 1e-6 * scale / f64::from(w.length());
        prop_assert!(
            (f64::from(h.t) - t1).abs() <= tol,
            "t = {:e}, far wall at {t1:e} (tolerance {tol:e})", h.t
        );
    }

    /// Rays from inside a cylinder (any frame) hit it exactly when their exit lies within its
    /// height, at the f64 reference's far root.
    #[test]
    fn rays_from_inside_a_cylinder_hit_it(
        m in analytic_frame(false),
        q in (0.0..TAU, 0.0f64..0.98, 0.02f64..0.98),
        w in unit_vector(),
    ) {
        let Some(prim) = disk_or_cylinder(m, false) else { return Ok(()) };
        let (phi, r, z) = q;
        let o = m.transform_point3(DVec3::new(r * phi.cos(), r * phi.sin(), z)).as_vec3();
        let ray = Ray::new(o, w.as_vec3());
        let Some([(t0, _), (t1, z1)]) = cylinder_roots(&m, &ray) else { return Ok(()) };
        // (The f32 origin could round outside a thin cylinder.)
        prop_assume!(t0 < 0.0 && t1 > 0.0);
        let hit = prim.intersect(&ray, &TriRay::new(ray.d), f32::INFINITY);
        if (1e-6..=1.0 - 1e-6).contains(&z1) {
            let Some(h) = hit else {
                return Err(TestCaseError::fail(format!("escaped: o = {o:?}, z = {z1}")));
            };
            let scale = m.matrix3.x_axis.length().max(m.matrix3.y_axis.length());
            prop_assert!((f64::from(h.t) - t1).abs() <= 1e-6 * t1 + 1e-6 * scale);
        } else if !(-1e-6..=1.0 + 1e-6).contains(&z1) {
            prop_assert!(hit.is_none(), "hit through the open end: {hit:?}");
        }
    }
}
