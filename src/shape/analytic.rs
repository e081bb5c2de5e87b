//! Mitsuba's analytic `disk` and `cylinder`: unit shapes in an object frame, placed by an
//! affine `world = A·object + b` held in f64.
//!
//! * **Disk**: the unit disk `x² + y² ≤ 1` of the plane `z = 0`; geometric normal
//!   `normalize(A⁻ᵀ·ẑ)`, the same on both sides; uv `(r, φ/2π)` with `φ = atan2(y, x)` in
//!   [0, 2π).
//! * **Cylinder**: the lateral surface `x² + y² = 1`, `0 ≤ z ≤ 1`, open at both ends (Mitsuba
//!   has no caps), hit from outside and inside; geometric normal `normalize(A⁻ᵀ·(x, y, 0))`,
//!   outward; uv `(φ/2π, z)`.
//!
//! A general affine `A` is supported: a non-uniform scale or shear makes an ellipse or an
//! elliptic cylinder, which Mitsuba 3.9.1 renders too (its tests run in the object frame of the
//! full `to_world`), and `A⁻ᵀ` gives the true normal of the transformed surface, which is what
//! Mitsuba's disk (`to_world⁻ᵀ·ẑ`) and cylinder (`dp_du × dp_dv`, with its flip toggled by a
//! mirroring transform) give as well. `flip_normals` is the shape's ([`crate::scene::Shape`]).
//! Transforms whose condition number exceeds [`ObjectFrame::MAX_CONDITION`] are refused.
//!
//! # Robustness
//! The world ray is taken into the object frame in f64 (`o' = A⁻¹(o − b)`, `d' = A⁻¹d`; an
//! affine map keeps the ray parameter), the test runs there in f64 — the disk's plane
//! `t = −o'_z/d'_z`; the cylinder's 2-D quadratic by the stable form used for spheres (Haines
//! et al.): `a = |d'_xy|²`, `b = −o'_xy·d'_xy`, `l = o'_xy + (b/a)d'_xy`, `Δ = a(1 − |l|²)`,
//! `q = b + sign(b)√Δ`, roots `c/q` and `q/a` with `c = |o'_xy|² − 1`, nearest first, each kept
//! only if `0 ≤ z ≤ 1` — and the chosen root is accepted exactly when its f32 rounding lies in
//! `(0, t_max)`. The root chosen does not depend on `t_max`, so the nearest hit over a list does
//! not depend on the order of the tests (the BVH's agreement with brute force).
//!
//! The hit point is rebuilt in the object frame at the reported `t`, re-projected onto the
//! surface (`z = 0`; `(x, y)/|(x, y)|`), and mapped back, `p₆₄ = A·p' + b`, then rounded to f32.
//! Its error bound is, per axis,
//!
//! ```text
//! δp = γ(2)·|p|  +  γ₆₄(8)·(‖A‖·‖p'‖ + ‖b‖)  +  2(ρ + γ₆₄(4)·κ)·‖p₆₄ − b‖
//! ```
//!
//! (norms ∞-norms, `γ₆₄` the γ of f64): the rounding of `p₆₄` to f32 (at most `ε|p₆₄|`, as for
//! spheres), the f64 evaluation of `A·p' + b` and of the object-frame arithmetic, and the
//! difference between the surface `{A·q + b}` and the surface the test sees through the
//! computed inverse `Â⁻¹`: with `ρ ≥ ‖A·Â⁻¹ − I‖` (measured when the frame is built, plus the
//! rounding of that measurement) and `κ = ‖|A|·|Â⁻¹|‖ ≥ 1`, the world point the test maps to a
//! given object point moves by at most `(ρ + γ₆₄(3)κ)(1 + ρ)·‖x − b‖`; the factor 2 and the
//! extra rounding cover `(1 + ρ)` and the subtraction `x − b`. With `κ ≤ 10⁶` the f64 terms are
//! below 10⁻⁹ of the f32 term except where `|p|` is tiny against the shape's extent, where they
//! are what keeps the bound honest (a bound of `γ(2)|p|` alone would be ~0 at a point near the
//! world origin of a shape centred far away). Spawned rays (`crate::ray::offset_ray_origin`)
//! then start outside the surface the test sees, so a ray leaving it finds a negative (or no)
//! root there; the noise of that root's sign is the object-frame rounding above, ~10⁻¹⁶ against
//! an offset of ~10⁻⁷.
//!
//! Boxes: the disk's from its centre `±√(u² + v²)` per axis (`u = A·x̂`, `v = A·ŷ`), the
//! cylinder's the union of its end circles' boxes, computed in f64 and rounded outwards to f32.

use glam::{DAffine3, DMat3, DVec3, Vec2, Vec3};

use super::{Aabb, PrimHit, SurfacePoint};
use crate::ray::{Ray, gamma, next_float_down, next_float_up};

/// γ(n) of f64 arithmetic (`u = 2⁻⁵³`).
fn gamma64(n: f64) -> f64 {
    let u = f64::EPSILON * 0.5;
    n * u / (1.0 - n * u)
}

/// Why a `to_world` cannot place an analytic shape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameError {
    /// The linear part is singular or not finite (e.g. a zero radius or length).
    Singular,
    /// The linear part is nearly singular: its condition number.
    IllConditioned(f64),
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::Singular => write!(
                f,
                "its to_world (with radius, p0, p1 applied) is singular or not finite"
            ),
            FrameError::IllConditioned(k) => write!(
                f,
                "its to_world (with radius, p0, p1 applied) is too close to singular: condition \
                 number {k:.3e}, refray accepts at most {:.0e} (the hit points' error bounds \
                 would no longer be tight)",
                ObjectFrame::MAX_CONDITION
            ),
        }
    }
}

/// The placement of an analytic shape: `world = A·object + b` in f64, with the computed
/// inverse of `A` and the constants of the error bound (module doc). Built in one place
/// ([`ObjectFrame::new`]) from the composed `to_world`; moving the shape by a translation is
/// moving `b`.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectFrame {
    world_from_object: DAffine3,
    /// The computed `A⁻¹`.
    object_from_world: DMat3,
    /// `2(ρ + γ₆₄(4)κ)`: relative world error of the test's object coordinates.
    inverse_error: f64,
    /// `‖A‖∞`.
    norm: f64,
}

/// The ∞-norm of a 3×3 matrix (largest absolute row sum).
fn norm_inf(m: &DMat3) -> f64 {
    let t = m.transpose(); // rows of m as columns
    [t.x_axis, t.y_axis, t.z_axis]
        .iter()
        .map(|r| r.abs().element_sum())
        .fold(0.0, f64::max)
}

fn abs_mat(m: &DMat3) -> DMat3 {
    DMat3::from_cols(m.x_axis.abs(), m.y_axis.abs(), m.z_axis.abs())
}

impl ObjectFrame {
    /// The largest condition number `‖|A|·|A⁻¹|‖∞` accepted.
    pub const MAX_CONDITION: f64 = 1e6;

    /// The frame of `world_from_object`.
    ///
    /// # Errors
    /// If its linear part is singular, not finite or worse conditioned than
    /// [`Self::MAX_CONDITION`].
    pub fn new(world_from_object: DAffine3) -> Result<Self, FrameError> {
        let a = world_from_object.matrix3;
        let det = a.determinant();
        if !(det.is_finite() && det != 0.0 && world_from_object.translation.is_finite()) {
            return Err(FrameError::Singular);
        }
        let inv = a.inverse();
        if !inv.is_finite() {
            return Err(FrameError::Singular);
        }
        let kappa = norm_inf(&(abs_mat(&a) * abs_mat(&inv)));
        if !kappa.is_finite() {
            return Err(FrameError::Singular);
        }
        if kappa > Self::MAX_CONDITION {
            return Err(FrameError::IllConditioned(kappa));
        }
        // ρ: the measured residual plus the rounding of measuring it (3 roundings per entry).
        let residual = norm_inf(&(a * inv - DMat3::IDENTITY));
        let rho = residual + gamma64(4.0) * kappa;
        Ok(Self {
            world_from_object,
            object_from_world: inv,
            inverse_error: 2.0 * (rho + gamma64(4.0) * kappa),
            norm: norm_inf(&a),
        })
    }

    /// `world = A·object + b`.
    #[must_use]
    pub fn world_from_object(&self) -> &DAffine3 {
        &self.world_from_object
    }

    /// The ray in the object frame, in f64 (the same parameter `t`).
    #[inline]
    fn ray_to_object(&self, ray: &Ray) -> (DVec3, DVec3) {
        let o = self.object_from_world * (ray.o.as_dvec3() - self.world_from_object.translation);
        let d = self.object_from_world * ray.d.as_dvec3();
        (o, d)
    }

    /// The object coordinates of a world point.
    fn point_to_object(&self, p: Vec3) -> DVec3 {
        self.object_from_world * (p.as_dvec3() - self.world_from_object.translation)
    }

    /// The world point of the object-frame point `q` (already on the unit surface), with the
    /// module doc's error bound.
    fn point(&self, q: DVec3) -> (Vec3, Vec3) {
        let b = self.world_from_object.translation;
        let p64 = self.world_from_object.transform_point3(q);
        let p = p64.as_vec3();
        let f64_terms = gamma64(8.0) * (self.norm * q.abs().max_element() + b.abs().max_element())
            + self.inverse_error * (p64 - b).abs().max_element();
        // Round the f64 part up, so that the f32 bound is not below it.
        let f64_terms = next_float_up(f64_terms as f32);
        (p, gamma(2) * p.abs() + Vec3::splat(f64_terms))
    }

    /// The unit world normal `normalize(A⁻ᵀ·n_obj)` of the object normal `n_obj` (with the
    /// computed inverse).
    fn normal(&self, n_obj: DVec3) -> Vec3 {
        (self.object_from_world.transpose() * n_obj)
            .normalize()
            .as_vec3()
            .normalize()
    }

    /// A box containing the ellipse `c + cos φ·u + sin φ·v`: `c ± √(u² + v²)` per axis, in f64,
    /// rounded outwards.
    fn ellipse_box(c: DVec3, u: DVec3, v: DVec3) -> (DVec3, DVec3) {
        let e = (u * u + v * v).map(f64::sqrt);
        // Cover the f64 rounding of c and e (a few ulps) before rounding to f32.
        let slack = (c.abs() + e) * gamma64(8.0);
        (c - e - slack, c + e + slack)
    }
}

/// A box of f64 corners rounded outwards to f32.
fn outward(lo: DVec3, hi: DVec3) -> Aabb {
    let down = |x: f64| {
        let f = x as f32;
        if f64::from(f) > x {
            next_float_down(f)
        } else {
            f
        }
    };
    let up = |x: f64| {
        let f = x as f32;
        if f64::from(f) < x {
            next_float_up(f)
        } else {
            f
        }
    };
    Aabb {
        min: Vec3::new(down(lo.x), down(lo.y), down(lo.z)),
        max: Vec3::new(up(hi.x), up(hi.y), up(hi.z)),
    }
}

/// Accepts root `t` when its f32 rounding lies in `(0, t_max)`.
#[inline]
fn accept(t: f64, t_max: f32) -> Option<PrimHit> {
    let tf = t as f32;
    (tf > 0.0 && tf < t_max).then_some(PrimHit {
        t: tf,
        b1: 0.0,
        b2: 0.0,
    })
}

/// `atan2(y, x) / 2π` wrapped to [0, 1), as Mitsuba's disk and cylinder compute it.
fn turn(y: f64, x: f64) -> f64 {
    let v = y.atan2(x) / std::f64::consts::TAU;
    if v < 0.0 { v + 1.0 } else { v }
}

/// Mitsuba's `disk`: the unit disk of the object plane `z = 0` (module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct Disk {
    pub frame: ObjectFrame,
    /// `normalize(A⁻ᵀ·ẑ)`.
    n: Vec3,
}

impl Disk {
    /// The disk placed by `world_from_object`.
    ///
    /// # Errors
    /// As [`ObjectFrame::new`].
    pub fn new(world_from_object: DAffine3) -> Result<Self, FrameError> {
        let frame = ObjectFrame::new(world_from_object)?;
        let n = frame.normal(DVec3::Z);
        Ok(Self { frame, n })
    }

    /// The hit with `t` in `(0, t_max)`, if any.
    #[inline]
    #[must_use]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<PrimHit> {
        let (o, d) = self.frame.ray_to_object(ray);
        // Parallel to the plane (or in it): no hit, as in Mitsuba, where t is ±∞ or NaN.
        if d.z == 0.0 {
            return None;
        }
        let t = -o.z / d.z;
        if t.is_nan() || t <= 0.0 {
            return None;
        }
        let (x, y) = (o.x + t * d.x, o.y + t * d.y);
        if x * x + y * y > 1.0 {
            return None;
        }
        accept(t, t_max)
    }

    /// The hit point at `t`, projected onto the plane.
    #[must_use]
    pub fn surface_point(&self, ray: &Ray, t: f32) -> SurfacePoint {
        let (o, d) = self.frame.ray_to_object(ray);
        let mut q = o + f64::from(t) * d;
        q.z = 0.0;
        let (p, p_error) = self.frame.point(q);
        SurfacePoint {
            p,
            p_error,
            n: self.n,
        }
    }

    /// Mitsuba's uv `(r, φ/2π)` of a world point on the disk.
    #[must_use]
    pub fn uv(&self, p: Vec3) -> Vec2 {
        let q = self.frame.point_to_object(p);
        Vec2::new(q.x.hypot(q.y) as f32, turn(q.y, q.x) as f32)
    }

    /// Mitsuba's `dp_du` at a world point on the disk: `M·(cos φ, sin φ, 0)` (the radial
    /// direction, `M` the disk's `to_world`), zero at the centre.
    #[must_use]
    pub fn dp_du(&self, p: Vec3) -> Vec3 {
        let q = self.frame.point_to_object(p);
        let r = q.x.hypot(q.y);
        let inv_r = if r == 0.0 { 0.0 } else { 1.0 / r };
        (self.frame.world_from_object.matrix3 * DVec3::new(q.x * inv_r, q.y * inv_r, 0.0)).as_vec3()
    }

    /// Mitsuba's `dp_dv` at a world point on the disk: `2π·r·M·(−sin φ, cos φ, 0)`, zero at
    /// the centre.
    #[must_use]
    pub fn dp_dv(&self, p: Vec3) -> Vec3 {
        let q = self.frame.point_to_object(p);
        let r = q.x.hypot(q.y);
        let inv_r = if r == 0.0 { 0.0 } else { 1.0 / r };
        (self.frame.world_from_object.matrix3
            * DVec3::new(-q.y * inv_r, q.x * inv_r, 0.0)
            * (std::f64::consts::TAU * r))
            .as_vec3()
    }

    #[must_use]
    pub fn bounds(&self) -> Aabb {
        let m = self.frame.world_from_object;
        let (lo, hi) = ObjectFrame::ellipse_box(m.translation, m.matrix3.x_axis, m.matrix3.y_axis);
        outward(lo, hi)
    }
}

/// Mitsuba's `cylinder`: the open unit cylinder `x² + y² = 1`, `0 ≤ z ≤ 1` (module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct Cylinder {
    pub frame: ObjectFrame,
}

impl Cylinder {
    /// The cylinder placed by `world_from_object`.
    ///
    /// # Errors
    /// As [`ObjectFrame::new`].
    pub fn new(world_from_object: DAffine3) -> Result<Self, FrameError> {
        Ok(Self {
            frame: ObjectFrame::new(world_from_object)?,
        })
    }

    /// The nearest hit with `t` in `(0, t_max)`, from outside or inside.
    #[inline]
    #[must_use]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<PrimHit> {
        let (o, d) = self.frame.ray_to_object(ray);
        let a = d.x * d.x + d.y * d.y;
        if a == 0.0 {
            return None; // along the axis: it misses the lateral surface or runs inside it
        }
        let b = -(o.x * d.x + o.y * d.y);
        // Distance² from the axis to the ray's line, without cancellation (as for spheres).
        let (lx, ly) = (o.x + (b / a) * d.x, o.y + (b / a) * d.y);
        let disc = a * (1.0 - (lx * lx + ly * ly));
        if disc.is_nan() || disc < 0.0 {
            return None;
        }
        let c = o.x * o.x + o.y * o.y - 1.0;
        let q = b + b.signum() * disc.sqrt();
        if q == 0.0 {
            return None; // tangent at the origin itself
        }
        let (x, y) = (c / q, q / a);
        let (t0, t1) = if x <= y { (x, y) } else { (y, x) };
        // The nearest root in front of the ray within the cylinder's height; whether it is
        // below t_max is decided only after it is chosen.
        for t in [t0, t1] {
            if t > 0.0 && (t as f32) > 0.0 {
                let z = o.z + t * d.z;
                if (0.0..=1.0).contains(&z) {
                    return accept(t, t_max);
                }
            }
        }
        None
    }

    /// The hit point at `t`, projected radially onto the surface.
    #[must_use]
    pub fn surface_point(&self, ray: &Ray, t: f32) -> SurfacePoint {
        let (o, d) = self.frame.ray_to_object(ray);
        let mut q = o + f64::from(t) * d;
        let r = q.x.hypot(q.y);
        if r > 0.0 {
            (q.x, q.y) = (q.x / r, q.y / r);
        } else {
            (q.x, q.y) = (1.0, 0.0);
        }
        let (p, p_error) = self.frame.point(q);
        SurfacePoint {
            p,
            p_error,
            n: self.frame.normal(DVec3::new(q.x, q.y, 0.0)),
        }
    }

    /// Mitsuba's uv `(φ/2π, z)` of a world point on the cylinder.
    #[must_use]
    pub fn uv(&self, p: Vec3) -> Vec2 {
        let q = self.frame.point_to_object(p);
        Vec2::new(turn(q.y, q.x) as f32, q.z as f32)
    }

    /// Mitsuba's `dp_du` at a world point on the cylinder: `2π·M·(−y, x, 0)` of its object
    /// point, `M` the cylinder's `to_world`.
    #[must_use]
    pub fn dp_du(&self, p: Vec3) -> Vec3 {
        let q = self.frame.point_to_object(p);
        (self.frame.world_from_object.matrix3 * DVec3::new(-q.y, q.x, 0.0) * std::f64::consts::TAU)
            .as_vec3()
    }

    /// Mitsuba's `dp_dv` on the cylinder: `M·(0, 0, 1)`, its axis.
    #[must_use]
    pub fn dp_dv(&self, _p: Vec3) -> Vec3 {
        self.frame.world_from_object.matrix3.z_axis.as_vec3()
    }

    #[must_use]
    pub fn bounds(&self) -> Aabb {
        let m = self.frame.world_from_object;
        let (u, v) = (m.matrix3.x_axis, m.matrix3.y_axis);
        let (lo0, hi0) = ObjectFrame::ellipse_box(m.translation, u, v);
        let (lo1, hi1) = ObjectFrame::ellipse_box(m.transform_point3(DVec3::Z), u, v);
        outward(lo0.min(lo1), hi0.max(hi1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(scale: DVec3, axis_angle: (DVec3, f64), shift: DVec3) -> DAffine3 {
        DAffine3::from_scale_rotation_translation(
            scale,
            glam::DQuat::from_axis_angle(axis_angle.0.normalize(), axis_angle.1),
            shift,
        )
    }

    #[test]
    fn disk_hit_uv_and_normal() {
        let disk = Disk::new(DAffine3::from_translation(DVec3::new(0.0, 0.0, -2.0))).unwrap();
        let ray = Ray::new(Vec3::new(0.5, 0.0, 0.0), -Vec3::Z);
        let h = disk.intersect(&ray, f32::INFINITY).unwrap();
        assert_eq!(h.t, 2.0);
        let sp = disk.surface_point(&ray, h.t);
        assert_eq!(sp.p, Vec3::new(0.5, 0.0, -2.0));
        assert_eq!(sp.n, Vec3::Z);
        assert_eq!(disk.uv(Vec3::new(0.0, -0.5, -2.0)), Vec2::new(0.5, 0.75));
        assert!(disk.intersect(&ray, 2.0).is_none(), "t_max is exclusive");
        let outside = Ray::new(Vec3::new(1.01, 0.0, 0.0), -Vec3::Z);
        assert!(disk.intersect(&outside, f32::INFINITY).is_none());
        let parallel = Ray::new(Vec3::new(0.0, 0.0, -2.0), Vec3::X);
        assert!(disk.intersect(&parallel, f32::INFINITY).is_none());
    }

    #[test]
    fn elliptic_disk_normal_is_the_inverse_transpose() {
        // A sheared, non-uniformly scaled disk: the normal is that of the transformed plane.
        let mut m = DAffine3::from_scale(DVec3::new(3.0, 0.5, 2.0));
        m.matrix3.z_axis = DVec3::new(1.0, 1.0, 2.0); // shear: z maps off-axis
        m.matrix3.y_axis = DVec3::new(0.0, 0.5, 0.7);
        let disk = Disk::new(m).unwrap();
        let plane_n = m.matrix3.x_axis.cross(m.matrix3.y_axis).normalize();
        let n = disk.surface_point(&Ray::new(Vec3::Z, -Vec3::Z), 1.0).n;
        assert!((n.as_dvec3() - plane_n).length() < 1e-6, "{n} vs {plane_n}");
    }

    #[test]
    fn cylinder_hit_from_outside_and_inside_without_caps() {
        let cyl = Cylinder::new(DAffine3::from_scale(DVec3::new(2.0, 2.0, 4.0))).unwrap();
        let out = Ray::new(Vec3::new(-5.0, 0.0, 1.0), Vec3::X);
        let h = cyl.intersect(&out, f32::INFINITY).unwrap();
        assert_eq!(h.t, 3.0);
        let sp = cyl.surface_point(&out, h.t);
        assert_eq!(sp.p, Vec3::new(-2.0, 0.0, 1.0));
        assert_eq!(sp.n, -Vec3::X, "outward");
        let inside = Ray::new(Vec3::new(0.0, 0.0, 1.0), Vec3::Y);
        assert_eq!(cyl.intersect(&inside, f32::INFINITY).unwrap().t, 2.0);
        // Along the axis through the open ends: no caps.
        let axial = Ray::new(Vec3::new(0.5, 0.0, -1.0), Vec3::Z);
        assert!(cyl.intersect(&axial, f32::INFINITY).is_none());
        // Enters through the open top, hits the inside wall.
        let down = Ray::new(
            Vec3::new(0.0, 0.0, 6.0),
            Vec3::new(1.0, 0.0, -1.0).normalize(),
        );
        let h = cyl.intersect(&down, f32::INFINITY).unwrap();
        let sp = cyl.surface_point(&down, h.t);
        assert!(
            (sp.p - Vec3::new(2.0, 0.0, 4.0)).length() < 1e-5,
            "{}",
            sp.p
        );
        // Above the top: misses.
        let high = Ray::new(Vec3::new(-5.0, 0.0, 4.5), Vec3::X);
        assert!(cyl.intersect(&high, f32::INFINITY).is_none());
        assert_eq!(cyl.uv(Vec3::new(0.0, 2.0, 2.0)), Vec2::new(0.25, 0.5));
    }

    #[test]
    fn mirroring_frame_keeps_the_normal_outward() {
        let m = DAffine3::from_scale(DVec3::new(-1.0, 1.0, 1.0));
        let cyl = Cylinder::new(m).unwrap();
        let ray = Ray::new(Vec3::new(3.0, 0.0, 0.5), -Vec3::X);
        let h = cyl.intersect(&ray, f32::INFINITY).unwrap();
        assert_eq!(cyl.surface_point(&ray, h.t).n, Vec3::X);
    }

    #[test]
    fn singular_and_ill_conditioned_frames_are_refused() {
        let flat = DAffine3::from_scale(DVec3::new(1.0, 1.0, 0.0));
        assert_eq!(Disk::new(flat), Err(FrameError::Singular));
        // A thin but diagonal frame is well conditioned (each axis scales on its own)...
        let thin = DAffine3::from_scale(DVec3::new(1.0, 1.0, 1e-7));
        assert!(Cylinder::new(thin).is_ok());
        // ...nearly dependent axes are not.
        let mut sheared = DAffine3::IDENTITY;
        sheared.matrix3.y_axis = DVec3::new(1.0, 1e-7, 0.0);
        assert!(matches!(
            Cylinder::new(sheared),
            Err(FrameError::IllConditioned(_))
        ));
    }

    /// Points within 1e-7 … 1e-4 of the world origin on a disk and a cylinder 10⁴ across
    /// centred far from it: there `γ(2)|p|` alone is ~1e-14, below the f64 rounding of the
    /// frame (~1e-12), and spawned rays leaving at grazing angles must still not re-hit.
    #[test]
    fn points_near_the_origin_of_a_far_shape_keep_their_rays_off_it() {
        let b = DVec3::new(5e3, -3e3, 2e3);
        let u = b.normalize() * 1e4;
        let v = b.cross(DVec3::new(0.3, 0.1, 1.0)).normalize() * 1e4;
        let w = u.cross(v).normalize() * 7e3;
        // The disk's plane contains the origin; the cylinder's wall passes through it.
        let disk = Disk::new(DAffine3 {
            matrix3: DMat3::from_cols(u, v, w),
            translation: b,
        })
        .unwrap();
        let r = b.length();
        let cyl = Cylinder::new(DAffine3 {
            matrix3: DMat3::from_cols(b.normalize() * r, v.normalize() * r, w.normalize() * 1e4),
            translation: b - w.normalize() * 5e3,
        })
        .unwrap();
        use super::super::Primitive;
        let prims = [
            Primitive::Disk(Box::new(disk)),
            Primitive::Cylinder(Box::new(cyl)),
        ];
        let mut rng = crate::testing::Rng::new(7);
        let mut spawned = 0;
        for prim in &prims {
            for _ in 0..20_000 {
                let target = rng.unit_vector() * rng.log_uniform(1e-7, 1e-4);
                let o = (target + rng.unit_vector() * 10.0).as_vec3();
                let ray = Ray::new(o, (target - o.as_dvec3()).normalize().as_vec3());
                let pre = super::super::TriRay::new(ray.d);
                let Some(h) = prim.intersect(&ray, &pre, f32::INFINITY) else {
                    continue;
                };
                let sp = prim.surface_point(&ray, &h);
                if sp.p.length() > 1.0 {
                    continue; // the far side of the cylinder
                }
                for cos in [1e-6f64, 1e-4, 1e-2] {
                    let t = rng.unit_vector().cross(sp.n.as_dvec3()).normalize();
                    let dir = (sp.n.as_dvec3() * cos + t * (1.0 - cos * cos).sqrt()).as_vec3();
                    let o2 = crate::ray::offset_ray_origin(sp.p, sp.p_error, sp.n, dir);
                    let again = Ray::new(o2, dir);
                    let pre = super::super::TriRay::new(dir);
                    assert_eq!(prim.intersect(&again, &pre, f32::INFINITY), None, "{sp:?}");
                    spawned += 1;
                }
            }
        }
        assert!(spawned > 10_000, "{spawned}");
    }

    #[test]
    fn bounds_contain_the_rims() {
        let m = frame(
            DVec3::new(1.5, 0.3, 2.0),
            (DVec3::new(1.0, 2.0, 0.5), 0.7),
            DVec3::new(1e3, -20.0, 3.0),
        );
        let (disk, cyl) = (Disk::new(m).unwrap(), Cylinder::new(m).unwrap());
        let (bd, bc) = (disk.bounds(), cyl.bounds());
        for i in 0..1000 {
            let phi = f64::from(i) * std::f64::consts::TAU / 1000.0;
            for z in [0.0, 1.0] {
                let p = m
                    .transform_point3(DVec3::new(phi.cos(), phi.sin(), z))
                    .as_vec3();
                assert!(bc.min.cmple(p).all() && p.cmple(bc.max).all(), "{p}");
                if z == 0.0 {
                    assert!(bd.min.cmple(p).all() && p.cmple(bd.max).all(), "{p}");
                }
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(crate::testing::proptest_config(256))]

        /// A disk or cylinder accepts a hit exactly when its computed t is below t_max (the
        /// root chosen does not depend on t_max), so the nearest hit over a list does not
        /// depend on the order of the tests.
        #[test]
        fn hit_accepted_exactly_below_t_max(
            cols in proptest::array::uniform9(-1.0f64..1.0),
            shift in proptest::array::uniform3(-2.0f64..2.0),
            o in proptest::array::uniform3(-3.0f32..3.0),
            d in proptest::array::uniform3(-1.0f32..1.0),
            disk in proptest::bool::ANY,
        ) {
            let m = DAffine3 {
                matrix3: DMat3::from_cols_array(&cols),
                translation: DVec3::from(shift),
            };
            let prim = if disk {
                Disk::new(m).map(|d| super::super::Primitive::Disk(Box::new(d)))
            } else {
                Cylinder::new(m).map(|c| super::super::Primitive::Cylinder(Box::new(c)))
            };
            let (Ok(prim), Some(d)) = (prim, Vec3::from(d).try_normalize()) else {
                return Ok(());
            };
            let ray = Ray::new(Vec3::from(o), d);
            if let Some(h) = prim.intersect_analytic(&ray, f32::INFINITY) {
                proptest::prop_assert!(prim.intersect_analytic(&ray, h.t).is_none());
                let up = next_float_up(h.t);
                proptest::prop_assert_eq!(prim.intersect_analytic(&ray, up), Some(h));
                proptest::prop_assert_eq!(prim.intersect_analytic(&ray, 2.0 * up), Some(h));
                proptest::prop_assert!(prim.intersect_analytic(&ray, next_float_down(h.t)).is_none());
            }
        }
    }
}
