//! The closed set of geometric primitives — spheres, triangles, and Mitsuba's analytic disks and
//! cylinders — and their robust ray tests.
//!
//! * **Spheres** are intersected in f64 with the numerically stable quadratic of Haines et al.
//!   (*Ray Tracing Gems* ch. 7): the discriminant is computed as `r² − |f − (f·d)d|²`, which does
//!   not cancel for small spheres far from the ray origin, and the two roots come from
//!   `q = −b − sign(b)·√Δ` as `c/q` and `q`. The hit point is re-projected onto the sphere, so its
//!   only error is the final rounding to f32.
//! * **Triangles** use the watertight test of Woop, Benthin & Wald (JCGT 2013): rays cannot slip
//!   through an edge shared by two triangles, and a conservative bound on the rounding error of
//!   `t` (pbrt-v4's, made per vertex) rejects hits that are indistinguishable from `t = 0`;
//!   where f32 cannot tell, the sign of `t` is decided again in f64.
//! * **Disks and cylinders** (`analytic`) are unit shapes in an f64 object frame: the ray is
//!   taken into it in f64, the plane or the stable 2-D quadratic solved there, and the hit point
//!   re-projected and mapped back, with an error bound that also covers the f64 frame.
//!
//! For charting where methods fail, two classic tests are offered as well: the textbook f32
//! quadratic for spheres ([`Sphere::intersect_quadratic`]) and Möller & Trumbore's triangle test
//! ([`Triangle::intersect_moller_trumbore`]). [`Primitive`] is the geometry alone; which test an
//! intersector runs is injected where it is built ([`crate::accel::PrimitiveTests`]). The classic
//! tests change only how `t` (and the barycentrics) are found; surface points are rebuilt the
//! same way.
//!
//! A primitive reports only `t` and barycentrics ([`PrimHit`]); the surface point, its error
//! bound and normals are rebuilt from those by [`Primitive::surface_point`], the same way for
//! every intersector.

mod analytic;

pub use analytic::{Cylinder, Disk, FrameError, ObjectFrame};

use glam::{BVec4A, Vec3, Vec4};
use std::ops::{Add, BitAnd, BitOr, Mul, Not, Sub};

use crate::ray::{MACHINE_EPSILON, Ray, gamma, next_float_down, next_float_up};
use crate::simd::{Lanes, Portable, V, VMask};

/// Widens the triangle test's early `t_max` check: with t = fl(t_scaled · fl(1/det)) and
/// t_max·det rounded twice, `t_scaled > t_max·det·(1 + 6ε)` implies t ≥ t_max, since
/// (1 + 6ε)(1 − ε)⁴ > 1 (ε = 2⁻²⁴; 1 + 6ε is exactly representable).
pub(crate) const EARLY_T_MAX_SLACK: f32 = 1.0 + 3.0 * f32::EPSILON;

/// An axis-aligned bounding box; `Aabb::EMPTY` is the identity of [`Aabb::union`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Self = Self {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    #[inline]
    #[must_use]
    pub fn union(self, o: Self) -> Self {
        Self {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    #[inline]
    #[must_use]
    pub fn grow(self, p: Vec3) -> Self {
        Self {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }

    #[inline]
    #[must_use]
    pub fn centroid(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    /// Surface area; 0 for an empty box.
    #[inline]
    #[must_use]
    pub fn area(&self) -> f32 {
        let e = (self.max - self.min).max(Vec3::ZERO);
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.min.cmpgt(self.max).any()
    }
}

/// A sphere given by its world-space centre and radius (W/o a transform: refray bakes `to_world`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    pub center: Vec3,
    pub radius: f32,
}

/// A triangle with world-space vertices; its geometric normal is `(p1 − p0) × (p2 − p0)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    pub p: [Vec3; 3],
}

/// One primitive of the scene; the index into `Scene::primitives` is its id. Disks and
/// cylinders are boxed: their f64 frames would make every primitive (mostly triangles) five
/// times larger.
#[derive(Clone, Debug, PartialEq)]
pub enum Primitive {
    Sphere(Sphere),
    Triangle(Triangle),
    Disk(Box<Disk>),
    Cylinder(Box<Cylinder>),
}

/// What a primitive test reports: the ray parameter and, for triangles, the barycentric weights
/// `b1`, `b2` of vertices 1 and 2 (the convention of Embree's `u`, `v`); 0 for the other kinds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrimHit {
    pub t: f32,
    pub b1: f32,
    pub b2: f32,
}

/// A point on a surface: position, per-axis rounding-error bound, and the unit geometric normal
/// (outward for spheres and cylinders, right-handed winding for triangles, `A⁻ᵀ·ẑ` for disks;
/// not flipped towards the ray).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    pub p: Vec3,
    pub p_error: Vec3,
    pub n: Vec3,
}

impl Sphere {
    /// The nearest intersection with `t` in `(0, t_max)` ([`sphere_hit`]).
    #[inline]
    #[must_use]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<PrimHit> {
        let (hit, t) = sphere_hit(
            ray.o.as_dvec3().to_array(),
            ray.d.as_dvec3().to_array(),
            self.center.as_dvec3().to_array(),
            f64::from(self.radius),
            f64::from(t_max),
        );
        hit.then_some(PrimHit {
            t,
            b1: 0.0,
            b2: 0.0,
        })
    }

    /// The nearest intersection with `t` in `(0, t_max)` by the textbook quadratic in f32:
    /// `a = d·d`, `b = 2 f·d`, `c = f·f − r²`, `t = (−b ∓ √(b² − 4ac)) / 2a`. Both `b² − 4ac` and
    /// `−b + √Δ` cancel when the sphere is small against its distance, which is what this method
    /// is kept to show.
    #[must_use]
    pub fn intersect_quadratic(&self, ray: &Ray, t_max: f32) -> Option<PrimHit> {
        let f = ray.o - self.center;
        let a = ray.d.dot(ray.d);
        let b = 2.0 * f.dot(ray.d);
        let c = f.dot(f) - self.radius * self.radius;
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            return None;
        }
        let root = disc.sqrt();
        let (t0, t1) = ((-b - root) / (2.0 * a), (-b + root) / (2.0 * a));
        let t = if t0 > 0.0 { t0 } else { t1 };
        (t > 0.0 && t < t_max).then_some(PrimHit {
            t,
            b1: 0.0,
            b2: 0.0,
        })
    }

    /// The hit point re-projected onto the sphere, with the error of rounding it to f32: the
    /// one formula, [`sphere_point`], on the vectors' coordinates.
    #[inline]
    #[must_use]
    pub fn surface_point(&self, ray: &Ray, t: f32) -> SurfacePoint {
        let [p, p_error, n] = sphere_point(
            self.center.to_array(),
            self.radius,
            ray.o.to_array(),
            ray.d.to_array(),
            t,
        );
        SurfacePoint {
            p: Vec3::from(p),
            p_error: Vec3::from(p_error),
            n: Vec3::from(n),
        }
    }

    #[must_use]
    /// A box that contains the exact sphere: `center ± radius` rounded outwards, since the f32
    /// sums can round inwards (by up to half an ulp of the centre, which may exceed the radius).
    pub fn bounds(&self) -> Aabb {
        let r = Vec3::splat(self.radius);
        let (lo, hi) = (self.center - r, self.center + r);
        Aabb {
            min: Vec3::new(
                next_float_down(lo.x),
                next_float_down(lo.y),
                next_float_down(lo.z),
            ),
            max: Vec3::new(
                next_float_up(hi.x),
                next_float_up(hi.y),
                next_float_up(hi.z),
            ),
        }
    }
}

/// `(a₀b₀ + a₁b₁) + a₂b₂`, glam's `DVec3::dot` in its order.
#[inline(always)]
fn dot64(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2]
}

/// The robust sphere test, once for [`Sphere::intersect`] and for the BVH packets' sphere
/// lanes (which call it lane by lane): for the ray from `o` along `d` (not necessarily unit)
/// and the sphere of centre `c` and radius `r`, all in f64, whether it is hit with `t` in
/// `(0, t_max)`, and that `t` in f32 (unspecified where it is not hit).
///
/// The stable quadratic of Haines et al. (module doc): `a = d·d`, `b = −f·d` (half the
/// textbook b, negated) for `f = o − c`; the distance² from the centre to the ray's line as
/// `|f + (b/a)d|²`, without cancellation; `q = b + sign(b)·√Δ` and the roots `c/q`, `q/a`.
/// The nearer root in front of the ray is taken, and rounded to f32 without rounding up to
/// `t_max` or down to 0. No branch (a loop over lanes vectorises), and the answer is one
/// acceptance that a NaN fails: a zero direction (`a = 0`), a ray starting at the centre of a
/// zero-radius sphere (`q = 0`) and anything not finite miss.
#[inline(always)]
#[must_use]
pub fn sphere_hit(o: [f64; 3], d: [f64; 3], c: [f64; 3], r: f64, t_max: f64) -> (bool, f32) {
    let f = [o[0] - c[0], o[1] - c[1], o[2] - c[2]];
    let a = dot64(d, d);
    let b = -dot64(f, d);
    let s = b / a;
    let l = [f[0] + s * d[0], f[1] + s * d[1], f[2] + s * d[2]];
    let disc = a * (r * r - dot64(l, l));
    let cc = dot64(f, f) - r * r;
    let q = b + b.signum() * disc.sqrt();
    let (x, y) = (cc / q, q / a);
    let (t0, t1) = if x <= y { (x, y) } else { (y, x) };
    let t = if t0 > 0.0 { t0 } else { t1 };
    let tf = t as f32;
    let hit = disc >= 0.0 && q != 0.0 && t > 0.0 && t < t_max && tf > 0.0 && f64::from(tf) < t_max;
    (hit, tf)
}

/// The watertight test's per-ray constants of `W` directions at once ([`tri_ray_lanes`]): for
/// each of the axes `kx`, `ky`, `kz`, the lanes where it is x and those where it is y (else
/// z), and the shear and scale `[sx, sy, sz]`.
#[derive(Clone, Copy, Debug)]
pub struct TriAxes<M, F> {
    pub is_x: [M; 3],
    pub is_y: [M; 3],
    pub s: [F; 3],
}

/// The watertight test's per-ray constants, once for every width: [`TriRay::new`] is one lane
/// of it ([`Portable`] arrays of one), and the BVH packets call it on their `W` lanes at the
/// SIMD level they run at, so both make the same bits.
///
/// `kz` is the axis of the largest `|d|` component: x if `|dx| > |dy|` and `|dx| > |dz|`,
/// else y if `|dy| > |dz|`, else z (so z wins ties with either, and y a tie with x). `kx`, `ky`
/// are the next two axes cyclically, swapped where `d[kz] < 0`, which keeps the winding, so
/// the sign of the determinant still tells front from back. The shear is
/// `[d[kx]/d[kz], d[ky]/d[kz], 1/d[kz]]`. Selects on masks, no branches.
#[inline(always)]
#[must_use]
pub fn tri_ray_lanes<const W: usize, S: Lanes<W>>(d: [S::F; 3]) -> TriAxes<S::M, S::F> {
    let ad = [S::abs(d[0]), S::abs(d[1]), S::abs(d[2])];
    let x_gt_y = S::gt(ad[0], ad[1]);
    let z_is_x = S::and(x_gt_y, S::gt(ad[0], ad[2]));
    let z_is_y = S::and_not(S::gt(ad[1], ad[2]), x_gt_y);
    let z_is_z = S::and_not(S::mask(u32::MAX), S::or(z_is_x, z_is_y));
    let dz = S::select(z_is_x, d[0], S::select(z_is_y, d[1], d[2]));
    let swap = S::lt(dz, S::splat(0.0));
    // Unswapped, kz = x gives (kx, ky) = (y, z), kz = y gives (z, x), kz = z gives (x, y).
    let x_is_x = S::select_mask(swap, z_is_y, z_is_z);
    let x_is_y = S::select_mask(swap, z_is_z, z_is_x);
    let y_is_x = S::select_mask(swap, z_is_z, z_is_y);
    let y_is_y = S::select_mask(swap, z_is_x, z_is_z);
    let dx = S::select(x_is_x, d[0], S::select(x_is_y, d[1], d[2]));
    let dy = S::select(y_is_x, d[0], S::select(y_is_y, d[1], d[2]));
    TriAxes {
        is_x: [x_is_x, y_is_x, z_is_x],
        is_y: [x_is_y, y_is_y, z_is_y],
        s: [S::div(dx, dz), S::div(dy, dz), S::div(S::splat(1.0), dz)],
    }
}

/// Per-ray constants of the watertight triangle test: the axis permutation and the shear that
/// make the ray direction +z with unit length.
#[derive(Clone, Copy, Debug)]
pub struct TriRay {
    kx: usize,
    ky: usize,
    kz: usize,
    sx: f32,
    sy: f32,
    sz: f32,
}

impl TriRay {
    #[inline(always)]
    #[must_use]
    pub fn new(d: Vec3) -> Self {
        // One lane of `tri_ray_lanes`, in plain arrays.
        let c = tri_ray_lanes::<1, Portable>([[d.x], [d.y], [d.z]]);
        let mut k = [2; 3];
        for (j, k) in k.iter_mut().enumerate() {
            *k = 2 - 2 * usize::from(c.is_x[j][0]) - usize::from(c.is_y[j][0]);
        }
        Self::from_parts(k, [c.s[0][0], c.s[1][0], c.s[2][0]])
    }

    /// The constants from their parts (for the packets, which make them with
    /// [`tri_ray_lanes`] many lanes at a time).
    #[inline(always)]
    #[must_use]
    pub(crate) fn from_parts(k: [usize; 3], s: [f32; 3]) -> Self {
        Self {
            kx: k[0],
            ky: k[1],
            kz: k[2],
            sx: s[0],
            sy: s[1],
            sz: s[2],
        }
    }

    /// The axes `[kx, ky, kz]`: `kz` is the direction's largest component.
    #[inline]
    #[must_use]
    pub fn axes(&self) -> [usize; 3] {
        [self.kx, self.ky, self.kz]
    }

    /// The shear and scale `[sx, sy, sz]`.
    #[inline]
    #[must_use]
    pub fn shear(&self) -> [f32; 3] {
        [self.sx, self.sy, self.sz]
    }
}

/// What the watertight test's values need of a number type: `+`, `−` and `×`, each one IEEE
/// operation (on one `f32`, on `f64` for the exact edge functions, on the four lanes of a BVH
/// pack's `Vec4`, on a packet's lanes as [`crate::simd::V`]), so that every type computes the
/// scalar test's bits.
pub trait Ring: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> {}
impl<T: Copy + Add<Output = T> + Sub<Output = T> + Mul<Output = T>> Ring for T {}

/// A [`Ring`] with the ordered comparisons (false where either side is NaN, as Rust's `<`)
/// into a mask type with `&`, `|` and `!`: what the BVH's lane filter of the watertight test
/// needs ([`watertight_may_hit`]).
pub trait Compare: Ring {
    type Mask: Copy
        + BitAnd<Output = Self::Mask>
        + BitOr<Output = Self::Mask>
        + Not<Output = Self::Mask>;
    fn splat(x: f32) -> Self;
    fn lt(self, o: Self) -> Self::Mask;
    fn le(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    fn eq(self, o: Self) -> Self::Mask;
}

impl Compare for f32 {
    type Mask = bool;
    #[inline(always)]
    fn splat(x: f32) -> Self {
        x
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self >= o
    }
    #[inline(always)]
    fn eq(self, o: Self) -> bool {
        self == o
    }
}

impl Compare for Vec4 {
    type Mask = BVec4A;
    #[inline(always)]
    fn splat(x: f32) -> Self {
        Vec4::splat(x)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> BVec4A {
        self.cmplt(o)
    }
    #[inline(always)]
    fn le(self, o: Self) -> BVec4A {
        self.cmple(o)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> BVec4A {
        self.cmpgt(o)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> BVec4A {
        self.cmpge(o)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> BVec4A {
        self.cmpeq(o)
    }
}

impl<const W: usize, S: Lanes<W>> Compare for V<W, S> {
    type Mask = VMask<W, S>;
    #[inline(always)]
    fn splat(x: f32) -> Self {
        V(S::splat(x))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> VMask<W, S> {
        VMask(S::lt(self.0, o.0))
    }
    #[inline(always)]
    fn le(self, o: Self) -> VMask<W, S> {
        VMask(S::le(self.0, o.0))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> VMask<W, S> {
        VMask(S::gt(self.0, o.0))
    }
    #[inline(always)]
    fn ge(self, o: Self) -> VMask<W, S> {
        VMask(S::ge(self.0, o.0))
    }
    #[inline(always)]
    fn eq(self, o: Self) -> VMask<W, S> {
        VMask(S::eq(self.0, o.0))
    }
}

/// The watertight test's sheared vertices: `rel[v]` is vertex `v` minus the ray's origin in
/// the ray's axes `(kx, ky, kz)`, and `x[v] = rel[v][0] − sx·rel[v][2]`,
/// `y[v] = rel[v][1] − sy·rel[v][2]`. Once for [`Triangle::intersect`], a BVH pack's four
/// triangles and a packet's lanes.
#[inline(always)]
#[must_use]
pub fn watertight_shear<F: Ring>(rel: [[F; 3]; 3], sx: F, sy: F) -> ([F; 3], [F; 3]) {
    let x = [
        rel[0][0] - sx * rel[0][2],
        rel[1][0] - sx * rel[1][2],
        rel[2][0] - sx * rel[2][2],
    ];
    let y = [
        rel[0][1] - sy * rel[0][2],
        rel[1][1] - sy * rel[1][2],
        rel[2][1] - sy * rel[2][2],
    ];
    (x, y)
}

/// The edge functions (scaled barycentrics) `[u, v, w]` of the sheared vertices `x`, `y`:
/// `u = cx·by − cy·bx`, `v = ax·cy − ay·cx`, `w = bx·ay − by·ax`.
#[inline(always)]
#[must_use]
pub fn watertight_edges<F: Ring>(x: [F; 3], y: [F; 3]) -> [F; 3] {
    let ([ax, bx, cx], [ay, by, cy]) = (x, y);
    [cx * by - cy * bx, ax * cy - ay * cx, bx * ay - by * ax]
}

/// From the edge functions `e` and the unsheared depths `p_z`: `det = (u + v) + w`, the
/// scaled depths `z = sz·p_z` and `t_scaled = (u·z₀ + v·z₁) + w·z₂`.
#[inline(always)]
#[must_use]
pub fn watertight_depth<F: Ring>(e: [F; 3], p_z: [F; 3], sz: F) -> (F, [F; 3], F) {
    let [u, v, w] = e;
    let det = u + v + w;
    let z = [sz * p_z[0], sz * p_z[1], sz * p_z[2]];
    let t_scaled = u * z[0] + v * z[1] + w * z[2];
    (det, z, t_scaled)
}

/// The watertight test's rejections before its division that every form of it shares, lane by
/// lane: edge functions of mixed signs, a zero `det`, or `t_scaled` behind the origin or beyond
/// `t_max·det` widened by [`EARLY_T_MAX_SLACK`]. That early out never rejects a hit the exact
/// `t >= t_max` test after the division would keep: which hits are accepted depends on the
/// computed `t` alone, not on the order primitives are tested in, and every intersector finds
/// the same nearest hit as brute force, bit for bit. Every comparison is false on a NaN, so a
/// NaN rejects nothing here; [`watertight_rejects`] adds that.
#[inline(always)]
#[must_use]
pub fn watertight_cut<F: Compare>(e: [F; 3], det: F, t_scaled: F, t_max: F) -> F::Mask {
    let [u, v, w] = e;
    let zero = F::splat(0.0);
    let mixed = (u.lt(zero) | v.lt(zero) | w.lt(zero)) & (u.gt(zero) | v.gt(zero) | w.gt(zero));
    let t_max_det = t_max * (det * F::splat(EARLY_T_MAX_SLACK));
    let beyond_neg = det.lt(zero) & (t_scaled.ge(zero) | t_scaled.lt(t_max_det));
    let beyond_pos = det.gt(zero) & (t_scaled.le(zero) | t_scaled.gt(t_max_det));
    mixed | det.eq(zero) | beyond_neg | beyond_pos
}

/// The lanes where the watertight test with `t_max` may report a hit, from its values: all
/// but those [`watertight_cut`] rejects, and always a lane with an edge function exactly 0 or
/// a NaN, which the test's rare paths decide. The BVH's filter: a pack's four triangles
/// against one ray, a triangle against a packet's rays.
#[inline(always)]
#[must_use]
pub fn watertight_may_hit<F: Compare>(e: [F; 3], det: F, t_scaled: F, t_max: F) -> F::Mask {
    let [u, v, w] = e;
    let zero = F::splat(0.0);
    let on_edge = u.eq(zero) | v.eq(zero) | w.eq(zero);
    !watertight_cut(e, det, t_scaled, t_max) | on_edge
}

/// Whether the watertight test with `t_max` rejects before its division, on one ray's and one
/// triangle's values: [`watertight_cut`], and also an edge function that is NaN or a `det`
/// that is NaN or infinite, so that where f32 overflowed (coordinates beyond ~1e19) a finite
/// ray never gets a hit whose values are not finite. No branch: [`Triangle::intersect`]
/// returns on it, and the packets' finish calls it lane by lane.
#[inline(always)]
#[must_use]
pub fn watertight_rejects(e: [f32; 3], det: f32, t_scaled: f32, t_max: f32) -> bool {
    let [u, v, w] = e;
    let nan = u.is_nan() | v.is_nan() | w.is_nan();
    watertight_cut(e, det, t_scaled, t_max) | nan | !det.is_finite()
}

impl Triangle {
    /// The watertight intersection with `t` in `(0, t_max)`; `pre` must come from `ray.d`.
    #[inline(always)]
    #[must_use]
    pub fn intersect(&self, ray: &Ray, pre: &TriRay, t_max: f32) -> Option<PrimHit> {
        let (kx, ky, kz) = (pre.kx, pre.ky, pre.kz);
        // Arrays, so that the per-ray axes index memory rather than branch per coordinate.
        let a = (self.p[0] - ray.o).to_array();
        let b = (self.p[1] - ray.o).to_array();
        let c = (self.p[2] - ray.o).to_array();
        let rel = [
            [a[kx], a[ky], a[kz]],
            [b[kx], b[ky], b[kz]],
            [c[kx], c[ky], c[kz]],
        ];
        let (x, y) = watertight_shear(rel, pre.sx, pre.sy);
        let mut e = watertight_edges(x, y);
        if e[0] == 0.0 || e[1] == 0.0 || e[2] == 0.0 {
            // On an edge in f32: decide in f64, where the products are exact.
            let e64 = watertight_edges(x.map(f64::from), y.map(f64::from));
            e = e64.map(|e| e as f32);
        }
        let p_z = [a[kz], b[kz], c[kz]];
        let (det, z, t_scaled) = watertight_depth(e, p_z, pre.sz);
        if watertight_rejects(e, det, t_scaled, t_max) {
            return None;
        }
        let [_, v, w] = e;
        let inv_det = 1.0 / det;
        let t = t_scaled * inv_det;
        if t >= t_max {
            return None;
        }
        // Reject t whose sign the rounding above leaves in doubt; where f32 cannot tell (a large
        // triangle seen from close by), decide in f64, whose bound is ~1e9 times smaller. The
        // cheap bound certifies the common case without changing any decision.
        let t_scaled_abs = f64::from(t_scaled).abs();
        let certain = t_scaled_abs > t_scaled_error_cheap(x, y, z, p_z, e);
        let t = if certain
            || t_scaled_abs
                > t_scaled_error(
                    x.map(f64::from),
                    y.map(f64::from),
                    z.map(f64::from),
                    p_z.map(f64::from),
                    e.map(f64::from),
                    f64::from(MACHINE_EPSILON),
                ) {
            t
        } else {
            self.t_f64(ray, pre).filter(|&t| t < t_max)?
        };
        Some(PrimHit {
            t,
            b1: v * inv_det,
            b2: w * inv_det,
        })
    }

    /// Möller & Trumbore's test ("Fast, minimum storage ray/triangle intersection", 1997) in
    /// f32, with `t` in `(0, t_max)`. Each triangle's edge tests are rounded on their own, so
    /// a ray through an edge shared by two triangles can miss both. Parallel rays are rejected
    /// only at `det = 0`: the paper's `|det| < 1e-6` would cull every triangle smaller than
    /// about 1e-3 outright, whatever the ray.
    #[must_use]
    pub fn intersect_moller_trumbore(&self, ray: &Ray, t_max: f32) -> Option<PrimHit> {
        let e1 = self.p[1] - self.p[0];
        let e2 = self.p[2] - self.p[0];
        let pv = ray.d.cross(e2);
        let det = e1.dot(pv);
        if det == 0.0 {
            return None;
        }
        let inv_det = 1.0 / det;
        let tv = ray.o - self.p[0];
        let u = tv.dot(pv) * inv_det;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let qv = tv.cross(e1);
        let v = ray.d.dot(qv) * inv_det;
        if v < 0.0 || u + v > 1.0 {
            return None;
        }
        let t = e2.dot(qv) * inv_det;
        (t > 0.0 && t < t_max).then_some(PrimHit { t, b1: u, b2: v })
    }

    /// The ray parameter of the plane hit, recomputed in f64 with the same axes, if it is
    /// provably positive; else `None`.
    #[cold]
    fn t_f64(&self, ray: &Ray, pre: &TriRay) -> Option<f32> {
        let (kx, ky, kz) = (pre.kx, pre.ky, pre.kz);
        let dir = ray.d.as_dvec3();
        let (sx, sy, sz) = (dir[kx] / dir[kz], dir[ky] / dir[kz], 1.0 / dir[kz]);
        let p = self.p.map(|p| p.as_dvec3() - ray.o.as_dvec3());
        let x = p.map(|p| p[kx] - sx * p[kz]);
        let y = p.map(|p| p[ky] - sy * p[kz]);
        let z = p.map(|p| sz * p[kz]);
        let e = [
            x[2] * y[1] - y[2] * x[1],
            x[0] * y[2] - y[0] * x[2],
            x[1] * y[0] - y[1] * x[0],
        ];
        let det = e[0] + e[1] + e[2];
        let t_scaled = e[0] * z[0] + e[1] * z[1] + e[2] * z[2];
        let error = t_scaled_error(x, y, z, p.map(|p| p[kz]), e, f64::EPSILON * 0.5);
        let t = (t_scaled / det) as f32;
        (det != 0.0 && t_scaled * det.signum() > error && t > 0.0).then_some(t)
    }

    /// The point at barycentrics (`b1`, `b2`), with its error bound ([`triangle_point`]).
    #[inline]
    #[must_use]
    pub fn surface_point(&self, b1: f32, b2: f32) -> SurfacePoint {
        let (p, p_error) = self.point(b1, b2);
        SurfacePoint {
            p,
            p_error,
            n: self.geometric_normal(),
        }
    }

    /// The position and error bound of [`Triangle::surface_point`], without the normal: the one
    /// formula, [`triangle_point`], on the corners' coordinates.
    #[inline]
    #[must_use]
    pub fn point(&self, b1: f32, b2: f32) -> (Vec3, Vec3) {
        let (p, p_error) = triangle_point(self.p.map(|c| c.to_array()), b1, b2);
        (Vec3::from(p), Vec3::from(p_error))
    }

    /// The unit normal `normalize((p1 − p0) × (p2 − p0))`, as Mitsuba's face normals.
    #[inline]
    #[must_use]
    pub fn geometric_normal(&self) -> Vec3 {
        (self.p[1] - self.p[0])
            .cross(self.p[2] - self.p[0])
            .normalize()
    }

    #[must_use]
    pub fn bounds(&self) -> Aabb {
        Aabb::EMPTY.grow(self.p[0]).grow(self.p[1]).grow(self.p[2])
    }
}

/// [`Sphere::surface_point`] on coordinates: the point, its error bound and the unit normal
/// where the ray `o + t d` meets the sphere of `center` and `radius`. The one formula, for one
/// hit at a time and for the lane kernels, which call it lane by lane; no branch (the pole is a
/// select).
///
/// The point relative to the centre, `(o − c) + t d`, is made in f64 and scaled to the radius
/// (`r / |p|`; the pole `(0, 0, r)` if it is the centre itself), so its only sizeable error is
/// the final rounding to f32: the bound `γ(2)|p|` leaves a margin for the f64 work. The normal
/// is `p / r` rounded to f32 and normalised as `Vec3::normalize` does (`v · (1 / |v|)`, with
/// `|v|² = (x² + y²) + z²`, as glam's `dot`).
#[inline(always)]
#[must_use]
pub fn sphere_point(
    center: [f32; 3],
    radius: f32,
    o: [f32; 3],
    d: [f32; 3],
    t: f32,
) -> [[f32; 3]; 3] {
    let t = f64::from(t);
    let mut c = [0.0f64; 3];
    let mut q = [0.0f64; 3];
    for a in 0..3 {
        c[a] = f64::from(center[a]);
        q[a] = (f64::from(o[a]) - c[a]) + t * f64::from(d[a]);
    }
    let len = ((q[0] * q[0] + q[1] * q[1]) + q[2] * q[2]).sqrt();
    let r = f64::from(radius);
    let scale = r / len;
    let pole = [0.0, 0.0, r];
    let (mut p, mut p_error, mut nd) = ([0.0f32; 3], [0.0f32; 3], [0.0f32; 3]);
    for a in 0..3 {
        q[a] = if len > 0.0 { q[a] * scale } else { pole[a] };
        p[a] = (c[a] + q[a]) as f32;
        p_error[a] = gamma(2) * p[a].abs();
        nd[a] = (q[a] / r) as f32;
    }
    let inv = 1.0 / ((nd[0] * nd[0] + nd[1] * nd[1]) + nd[2] * nd[2]).sqrt();
    let mut n = [0.0f32; 3];
    for a in 0..3 {
        n[a] = nd[a] * inv;
    }
    [p, p_error, n]
}

/// [`Triangle::point`] on coordinates: the point at barycentrics (`b1`, `b2`) of the triangle
/// with `corners`, and its error bound. The one formula, for one hit at a time and for the lane
/// kernels, which call it lane by lane.
///
/// Interpolated in f64 with weights that sum to one (`b0 = 1 − b1 − b2`,
/// `p = (b0 p0 + b1 p1) + b2 p2`), so the point lies in the triangle's plane up to the f64
/// rounding, and its only sizeable error is the final rounding to f32: half an ulp per
/// coordinate, where an f32 interpolation would be off by γ(7)·Σ|bᵢpᵢ| (several ulps), which
/// far from the origin pushes spawned rays by a visible fraction of small objects.
/// |fl32(p64) − p64| ≤ ε|p64| ≤ γ(1)|p|, and the f64 sum (b0 included) is within 6u·Σ|bᵢpᵢ|
/// (u = 2⁻⁵³) of the exact affine combination; the bound γ(2)|p| + 8u·Σ|bᵢpᵢ| leaves a margin.
#[inline(always)]
#[must_use]
pub fn triangle_point(corners: [[f32; 3]; 3], b1: f32, b2: f32) -> ([f32; 3], [f32; 3]) {
    let (b1, b2) = (f64::from(b1), f64::from(b2));
    let b0 = 1.0 - b1 - b2;
    let (mut p, mut p_error) = ([0.0f32; 3], [0.0f32; 3]);
    for a in 0..3 {
        let q0 = b0 * f64::from(corners[0][a]);
        let q1 = b1 * f64::from(corners[1][a]);
        let q2 = b2 * f64::from(corners[2][a]);
        p[a] = (q0 + q1 + q2) as f32;
        let sum = q0.abs() + q1.abs() + q2.abs();
        p_error[a] = gamma(2) * p[a].abs() + (8.0 * f64::EPSILON * 0.5 * sum) as f32;
    }
    (p, p_error)
}

/// A bound on the rounding error of `t_scaled = Σ eᵢ·zᵢ` in [`Triangle::intersect`] and
/// [`Triangle::t_f64`], from the sheared vertices `(x, y, z)`, their unsheared depths
/// `p_z = (pᵢ − o)[kz]` and the edge functions `e`, for rounding unit `unit`. Evaluated in f64,
/// so that the bound itself does not round noticeably.
///
/// pbrt-v4 bounds every term with the largest coordinate over all three vertices. For a long
/// triangle seen near one end that bound exceeds clearly positive t (by 1e10 for a 1e6-long
/// sliver hit at t = 4e-3, and rays escaped closed meshes), so here each edge function's error
/// comes from the two vertices it is made of, and each product's from its own factors.
fn t_scaled_error(
    x: [f64; 3],
    y: [f64; 3],
    z: [f64; 3],
    p_z: [f64; 3],
    e: [f64; 3],
    unit: f64,
) -> f64 {
    let g = |n: f64| n * unit / (1.0 - n * unit);
    let (de, dz) = sheared_errors(x, y, z, p_z, unit);
    let (z, e) = (z.map(f64::abs), e.map(f64::abs));
    (0..3)
        .map(|i| g(3.0) * e[i] * z[i] + de[i] * z[i] + (e[i] + de[i]) * dz[i])
        .sum::<f64>()
        * (1.0 + g(4.0))
}

/// Bounds on the rounding errors of the edge functions `eᵢ` and of the depths `zᵢ` of
/// [`Triangle::intersect`], from the sheared vertices and unsheared depths (see
/// [`t_scaled_error`]).
fn sheared_errors(
    x: [f64; 3],
    y: [f64; 3],
    z: [f64; 3],
    p_z: [f64; 3],
    unit: f64,
) -> ([f64; 3], [f64; 3]) {
    let g = |n: f64| n * unit / (1.0 - n * unit);
    let abs = |v: [f64; 3]| v.map(f64::abs);
    let (x, y, z, p_z) = (abs(x), abs(y), abs(z), abs(p_z));
    // x = (p − o)[kx] − sx·(p − o)[kz] with |sx| ≤ 1: five roundings; z = sz·(p − o)[kz]: three.
    let dx: [f64; 3] = std::array::from_fn(|i| g(5.0) * (x[i] + p_z[i]));
    let dy: [f64; 3] = std::array::from_fn(|i| g(5.0) * (y[i] + p_z[i]));
    let dz = z.map(|zi| g(3.0) * zi);
    // The edge function of vertices j, k is x_k·y_j − y_k·x_j: two products and a difference.
    let de = |j: usize, k: usize| {
        g(2.0) * (x[k] * y[j] + y[k] * x[j])
            + (1.0 + g(2.0))
                * (dx[k] * y[j]
                    + x[k] * dy[j]
                    + dx[k] * dy[j]
                    + dy[k] * x[j]
                    + y[k] * dx[j]
                    + dy[k] * dx[j])
    };
    ([de(1, 2), de(2, 0), de(0, 1)], dz)
}

impl Triangle {
    /// A conservative bound on `|t − t_exact|` for the `t` that [`Triangle::intersect`] reports
    /// on `ray` (`t_exact` the exact ray parameter of the plane of the f32 vertices), for tests
    /// and diagnostics: the error of `t_scaled` and of `det = Σ eᵢ` carried through the
    /// division, evaluated in f64. `None` if the ray is parallel to the plane.
    #[must_use]
    pub fn t_error_bound(&self, ray: &Ray) -> Option<f64> {
        let pre = TriRay::new(ray.d);
        let (kx, ky, kz) = (pre.kx, pre.ky, pre.kz);
        let a = self.p.map(|p| (p - ray.o).to_array().map(f64::from));
        let (sx, sy, sz) = (f64::from(pre.sx), f64::from(pre.sy), f64::from(pre.sz));
        let x = a.map(|a| a[kx] - sx * a[kz]);
        let y = a.map(|a| a[ky] - sy * a[kz]);
        let z = a.map(|a| sz * a[kz]);
        let p_z = a.map(|a| a[kz]);
        let e = [
            x[2] * y[1] - y[2] * x[1],
            x[0] * y[2] - y[0] * x[2],
            x[1] * y[0] - y[1] * x[0],
        ];
        let unit = f64::from(MACHINE_EPSILON);
        let g = |n: f64| n * unit / (1.0 - n * unit);
        let det: f64 = e.iter().sum();
        let (de, _) = sheared_errors(x, y, z, p_z, unit);
        let det_error = de.iter().sum::<f64>() + g(2.0) * e.iter().map(|v| v.abs()).sum::<f64>();
        let t_scaled: f64 = (0..3).map(|i| e[i] * z[i]).sum();
        let ts_error = t_scaled_error(x, y, z, p_z, e, unit);
        let low = det.abs() - det_error;
        if low <= 0.0 {
            return None;
        }
        // t = fl(t_scaled · fl(1/det)): |t − t̂| ≤ (δts + |t̂|·δdet) / (|det| − δdet) + γ(2)·|t|.
        let t = t_scaled / det;
        Some((ts_error + t.abs() * det_error) / low + g(3.0) * t.abs())
    }
}

/// 1 + 2⁻⁴⁰: covers the f64 rounding of [`t_scaled_error`] and [`t_scaled_error_cheap`].
const CHEAP_BOUND_SLACK: f64 = 1.0 + 1.0 / (1u64 << 40) as f64;

/// An upper bound on what [`t_scaled_error`] computes for f32 inputs (rounding unit
/// [`MACHINE_EPSILON`]), from the largest magnitudes alone: each term of that bound grows with
/// the magnitudes, so replacing every `|xᵢ|`, `|yᵢ|`, `|zᵢ|`, `|p_zᵢ|` by its maximum over the
/// vertices (and Σ|eᵢ| kept) can only increase it. The maxima are exact in f32; the rest is
/// evaluated in f64 like [`t_scaled_error`], and [`CHEAP_BOUND_SLACK`] covers the rounding
/// of both evaluations (about 2⁻⁴⁸ each). So `|t_scaled| >` this implies `|t_scaled| >`
/// [`t_scaled_error`]: the same decision, at a fraction of the cost. Infinite or NaN inputs make
/// the comparison false, which falls back to the full bound.
#[inline(always)]
pub(crate) fn t_scaled_error_cheap(
    x: [f32; 3],
    y: [f32; 3],
    z: [f32; 3],
    p_z: [f32; 3],
    e: [f32; 3],
) -> f64 {
    let max = |v: [f32; 3]| v[0].abs().max(v[1].abs()).max(v[2].abs());
    t_scaled_error_from_maxima([max(x), max(y), max(z), max(p_z)], e)
}

/// [`t_scaled_error_cheap`] from the largest magnitudes `[max |xᵢ|, max |yᵢ|, max |zᵢ|,
/// max |p_zᵢ|]` (however they were found: the maximum of exact magnitudes is exact).
#[inline(always)]
pub(crate) fn t_scaled_error_from_maxima(maxima: [f32; 4], e: [f32; 3]) -> f64 {
    let [x, y, z, p] = maxima.map(f64::from);
    let s = f64::from(e[0].abs()) + f64::from(e[1].abs()) + f64::from(e[2].abs());
    let unit = f64::from(MACHINE_EPSILON);
    let g = |n: f64| n * unit / (1.0 - n * unit);
    let (dx, dy, dz) = (g(5.0) * (x + p), g(5.0) * (y + p), g(3.0) * z);
    let de = g(2.0) * (2.0 * x * y) + (1.0 + g(2.0)) * (2.0 * (dx * y + x * dy + dx * dy));
    let sum = g(3.0) * z * s + 3.0 * de * z + dz * (s + 3.0 * de);
    sum * (1.0 + g(4.0)) * CHEAP_BOUND_SLACK
}

impl Primitive {
    /// The nearest hit with `t` in `(0, t_max)`; `pre` must be `TriRay::new(ray.d)`.
    #[inline(always)]
    #[must_use]
    pub fn intersect(&self, ray: &Ray, pre: &TriRay, t_max: f32) -> Option<PrimHit> {
        match self {
            Primitive::Sphere(s) => s.intersect(ray, t_max),
            Primitive::Triangle(tri) => tri.intersect(ray, pre, t_max),
            Primitive::Disk(d) => d.intersect(ray, t_max),
            Primitive::Cylinder(c) => c.intersect(ray, t_max),
        }
    }

    /// The nearest hit of a primitive that is not a triangle (which needs no [`TriRay`]);
    /// `None` for triangles.
    #[inline]
    #[must_use]
    pub fn intersect_analytic(&self, ray: &Ray, t_max: f32) -> Option<PrimHit> {
        match self {
            Primitive::Sphere(s) => s.intersect(ray, t_max),
            Primitive::Triangle(_) => None,
            Primitive::Disk(d) => d.intersect(ray, t_max),
            Primitive::Cylinder(c) => c.intersect(ray, t_max),
        }
    }

    /// Rebuilds the surface point of a hit reported for this primitive (by any intersector).
    #[inline]
    #[must_use]
    pub fn surface_point(&self, ray: &Ray, hit: &PrimHit) -> SurfacePoint {
        match self {
            Primitive::Sphere(s) => s.surface_point(ray, hit.t),
            Primitive::Triangle(tri) => tri.surface_point(hit.b1, hit.b2),
            Primitive::Disk(d) => d.surface_point(ray, hit.t),
            Primitive::Cylinder(c) => c.surface_point(ray, hit.t),
        }
    }

    #[must_use]
    pub fn bounds(&self) -> Aabb {
        match self {
            Primitive::Sphere(s) => s.bounds(),
            Primitive::Triangle(t) => t.bounds(),
            Primitive::Disk(d) => d.bounds(),
            Primitive::Cylinder(c) => c.bounds(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_hit_from_outside_and_inside() {
        let s = Sphere {
            center: Vec3::new(0.0, 0.0, -5.0),
            radius: 1.0,
        };
        let ray = Ray::new(Vec3::ZERO, -Vec3::Z);
        let h = s.intersect(&ray, f32::INFINITY).unwrap();
        assert_eq!(h.t, 4.0);
        let inside = Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::X);
        assert_eq!(s.intersect(&inside, f32::INFINITY).unwrap().t, 1.0);
        assert!(s.intersect(&ray, 4.0).is_none(), "t_max is exclusive");
    }

    #[test]
    fn short_grazing_shadow_ray_hits() {
        // A 2e-4-sized triangle hit at 3° by an unnormalised ray of length 1.7e-4 (a shadow ray
        // in a small scene): the hit is well inside, at t ≈ 1.00785 (f64). pbrt-v4's bound on
        // the error of t, which mixes the scaled z (units of t) with x and y (lengths), rejects it.
        let f = f32::from_bits;
        let tri = Triangle {
            p: [
                Vec3::new(-0.005306193, 0.0073687234, 0.013216347),
                Vec3::new(-0.005343154, 0.00719061, 0.013516847),
                Vec3::new(-0.005102484, 0.0073230867, 0.013507208),
            ],
        };
        let o = Vec3::new(f(0xbba3d7c3), f(0x3bf32212), f(0x3c5c4f97));
        let d = Vec3::new(f(0xb9039ac0), f(0xb8e2a6c0), f(0x38773a00));
        let ray = Ray::new(o, d);
        let h = tri
            .intersect(&ray, &TriRay::new(d), f32::INFINITY)
            .expect("the hit is inside");
        assert!((h.t - 1.007_854_3).abs() < 1e-5, "{}", h.t);
        // The same ray with a unit direction hits at the same place.
        let unit = Ray::new(o, d.normalize());
        let hu = tri
            .intersect(&unit, &TriRay::new(unit.d), f32::INFINITY)
            .unwrap();
        assert!((hu.t / d.length() - h.t).abs() < 1e-4 * h.t);
    }

    #[test]
    fn triangle_hit_and_barycentrics() {
        let tri = Triangle {
            p: [
                Vec3::new(0.0, 0.0, -1.0),
                Vec3::new(1.0, 0.0, -1.0),
                Vec3::new(0.0, 1.0, -1.0),
            ],
        };
        let ray = Ray::new(Vec3::new(0.25, 0.5, 0.0), -Vec3::Z);
        let h = tri
            .intersect(&ray, &TriRay::new(ray.d), f32::INFINITY)
            .unwrap();
        assert_eq!(h.t, 1.0);
        assert!((h.b1 - 0.25).abs() < 1e-6 && (h.b2 - 0.5).abs() < 1e-6);
        assert_eq!(tri.geometric_normal(), Vec3::Z);
        let miss = Ray::new(Vec3::new(0.75, 0.5, 0.0), -Vec3::Z);
        assert!(
            tri.intersect(&miss, &TriRay::new(miss.d), f32::INFINITY)
                .is_none()
        );
    }

    #[test]
    fn long_sliver_hit_near_its_end_is_not_rejected() {
        // The x = 0 face of a 2 × 926594 × 0.063 box, hit from inside at t = 3.86e-3. pbrt's
        // max-coordinate bound on the error of t here is 3e7.
        let (lo, hi) = (
            Vec3::new(0.0, -463296.97, -0.03139609),
            Vec3::new(2.0, 463296.97, 0.03139609),
        );
        let tri = Triangle {
            p: [
                Vec3::new(0.0, lo.y, lo.z),
                Vec3::new(0.0, hi.y, hi.z),
                Vec3::new(0.0, lo.y, hi.z),
            ],
        };
        let ray = Ray::new(
            Vec3::new(0.0006914565, -463296.78, -0.03137438),
            Vec3::new(-0.17909618, 0.983327, 0.03150637),
        );
        let h = tri
            .intersect(&ray, &TriRay::new(ray.d), f32::INFINITY)
            .unwrap();
        assert!((h.t - 3.860811e-3).abs() < 1e-7, "{h:?}");
    }

    #[test]
    fn ambiguous_f32_t_is_decided_in_f64() {
        // f32 gives t = 2.18656 here, with an error bound of 6.2; the exact t is 2.189598.
        let tri = Triangle {
            p: [
                Vec3::new(0.0, -1817.6287, 242.24178),
                Vec3::new(2.0, -1817.6287, 242.24178),
                Vec3::new(2.0, 1817.6287, 242.24178),
            ],
        };
        let ray = Ray::new(
            Vec3::new(1.999999, 839.2063, 241.98108),
            Vec3::new(-0.23054212, -0.9657509, 0.11906133),
        );
        let h = tri
            .intersect(&ray, &TriRay::new(ray.d), f32::INFINITY)
            .unwrap();
        assert!((h.t - 2.189598).abs() < 1e-6, "{h:?}");
    }

    #[test]
    fn classic_tests_agree_with_the_robust_ones_on_easy_rays() {
        let s = Sphere {
            center: Vec3::new(0.3, -0.2, -5.0),
            radius: 1.5,
        };
        let tri = Triangle {
            p: [
                Vec3::new(-1.0, -1.0, -3.0),
                Vec3::new(2.0, -1.0, -3.5),
                Vec3::new(0.0, 2.0, -2.5),
            ],
        };
        let pre_o = Vec3::new(0.1, 0.05, 0.0);
        for (dx, dy) in [(0.0, 0.0), (0.1, 0.05), (-0.08, 0.12), (0.02, -0.1)] {
            let ray = Ray::new(pre_o, Vec3::new(dx, dy, -1.0).normalize());
            let pre = TriRay::new(ray.d);
            let (a, b) = (s.intersect(&ray, 1e4), s.intersect_quadratic(&ray, 1e4));
            let (a, b) = (a.unwrap(), b.unwrap());
            assert!((a.t - b.t).abs() <= 1e-5 * a.t, "{a:?} {b:?}");
            let (a, b) = (
                tri.intersect(&ray, &pre, 1e4).unwrap(),
                tri.intersect_moller_trumbore(&ray, 1e4).unwrap(),
            );
            assert!((a.t - b.t).abs() <= 1e-5 * a.t, "{a:?} {b:?}");
            assert!((a.b1 - b.b1).abs() < 1e-5 && (a.b2 - b.b2).abs() < 1e-5);
        }
        // Misses agree too, and t_max is exclusive for both.
        let away = Ray::new(pre_o, Vec3::Z);
        assert!(s.intersect_quadratic(&away, 1e4).is_none());
        assert!(tri.intersect_moller_trumbore(&away, 1e4).is_none());
        let at = Ray::new(Vec3::ZERO, Vec3::new(0.0, 0.0, -1.0));
        let t = tri.intersect(&at, &TriRay::new(at.d), 1e4).unwrap().t;
        assert!(tri.intersect_moller_trumbore(&at, t * 0.5).is_none());
    }

    #[test]
    fn textbook_quadratic_loses_a_small_sphere_far_away() {
        // A sphere of radius 1e-2 at distance 1e4: b² and 4ac agree in their leading ~12
        // digits, beyond f32's 7, so the textbook discriminant is noise. The robust test hits
        // it through the centre.
        let s = Sphere {
            center: Vec3::new(0.0, 0.0, -1e4),
            radius: 1e-2,
        };
        let ray = Ray::new(Vec3::new(0.003, 0.0, 0.0), Vec3::new(0.0, 0.0, -1.0));
        let robust = s.intersect(&ray, f32::INFINITY).unwrap();
        assert!((robust.t - (1e4 - 0.00954)).abs() < 1e-3, "{robust:?}");
        let textbook = s.intersect_quadratic(&ray, f32::INFINITY);
        assert!(
            textbook.is_none_or(|h| (h.t - robust.t).abs() > 1e-3),
            "{textbook:?}"
        );
    }

    proptest::proptest! {
        #![proptest_config(crate::testing::proptest_config(256))]

        /// The cheap bound on the error of `t_scaled` is never below the full one, over
        /// magnitudes from 1e-30 to 1e30 and mixed signs.
        #[test]
        fn cheap_t_error_bound_is_an_upper_bound(
            m in proptest::array::uniform15(-1.0f32..1.0),
            exp in proptest::array::uniform15(-30.0f32..30.0),
        ) {
            let v: [f32; 15] = std::array::from_fn(|i| m[i] * 10f32.powf(exp[i]));
            let part = |k: usize| [v[3 * k], v[3 * k + 1], v[3 * k + 2]];
            let (x, y, z, p_z, e) = (part(0), part(1), part(2), part(3), part(4));
            let full = t_scaled_error(
                x.map(f64::from),
                y.map(f64::from),
                z.map(f64::from),
                p_z.map(f64::from),
                e.map(f64::from),
                f64::from(MACHINE_EPSILON),
            );
            proptest::prop_assert!(t_scaled_error_cheap(x, y, z, p_z, e) >= full);
        }

        /// The reported t is within `t_error_bound` of the t of the plane of the f32 vertices,
        /// computed in f64 from a point of the plane (exact to ~1e-15 relative), over scales,
        /// offsets from the origin and grazing angles.
        #[test]
        fn triangle_t_within_its_error_bound(
            scale_exp in -4.0f32..6.0,
            offset_exp in -2.0f32..4.0,
            v in proptest::array::uniform9(-1.0f32..1.0),
            o in proptest::array::uniform3(-3.0f32..3.0),
            b in (0.0f32..1.0, 0.0f32..1.0),
        ) {
            let s = 10f32.powf(scale_exp);
            let shift = Vec3::new(0.48, 0.6, 0.64) * s * 10f32.powf(offset_exp);
            let p = [
                Vec3::new(v[0], v[1], v[2]) * s + shift,
                Vec3::new(v[3], v[4], v[5]) * s + shift,
                Vec3::new(v[6], v[7], v[8]) * s + shift,
            ];
            let tri = Triangle { p };
            let (b1, b2) = if b.0 + b.1 > 1.0 { (1.0 - b.0, 1.0 - b.1) } else { b };
            let target = (1.0 - b1 - b2) * p[0] + b1 * p[1] + b2 * p[2];
            let origin = Vec3::from(o) * s + shift;
            let Some(d) = (target - origin).try_normalize() else { return Ok(()) };
            let ray = Ray::new(origin, d);
            let Some(h) = tri.intersect(&ray, &TriRay::new(ray.d), f32::INFINITY) else {
                return Ok(());
            };
            let Some(bound) = tri.t_error_bound(&ray) else { return Ok(()) };
            let [a, b, c] = p.map(|q| q.as_dvec3());
            let n = (b - a).cross(c - a);
            let t64 = n.dot(a - ray.o.as_dvec3()) / n.dot(ray.d.as_dvec3());
            proptest::prop_assert!(
                (f64::from(h.t) - t64).abs() <= bound + 1e-12 * t64.abs(),
                "t = {}, f64 {t64}, bound {bound:e}", h.t
            );
        }

        /// A primitive accepts a hit exactly when its computed t is below t_max, so the nearest
        /// hit over a list does not depend on the order of the tests (brute force vs a BVH).
        #[test]
        fn hit_accepted_exactly_below_t_max(
            scale_exp in -4.0f32..6.0,
            v in proptest::array::uniform9(-1.0f32..1.0),
            o in proptest::array::uniform3(-3.0f32..3.0),
            b in (0.0f32..1.0, 0.0f32..1.0),
            sphere in proptest::bool::ANY,
        ) {
            let s = 10f32.powf(scale_exp);
            let p = [
                Vec3::new(v[0], v[1], v[2]) * s,
                Vec3::new(v[3], v[4], v[5]) * s,
                Vec3::new(v[6], v[7], v[8]) * s,
            ];
            let (b1, b2) = if b.0 + b.1 > 1.0 { (1.0 - b.0, 1.0 - b.1) } else { b };
            let target = (1.0 - b1 - b2) * p[0] + b1 * p[1] + b2 * p[2];
            let origin = Vec3::from(o) * s;
            let Some(d) = (target - origin).try_normalize() else { return Ok(()) };
            let ray = Ray::new(origin, d);
            let prim = if sphere {
                Primitive::Sphere(Sphere { center: p[0], radius: (p[1] - p[0]).length() })
            } else {
                Primitive::Triangle(Triangle { p })
            };
            let pre = TriRay::new(ray.d);
            if let Some(h) = prim.intersect(&ray, &pre, f32::INFINITY) {
                proptest::prop_assert!(prim.intersect(&ray, &pre, h.t).is_none());
                let up = next_float_up(h.t);
                proptest::prop_assert_eq!(prim.intersect(&ray, &pre, up), Some(h));
                proptest::prop_assert_eq!(prim.intersect(&ray, &pre, next_float_up(up)), Some(h));
                proptest::prop_assert!(prim.intersect(&ray, &pre, next_float_down(h.t)).is_none());
            }
        }
    }
}
