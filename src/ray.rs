//! Rays, floating-point error bounds, and spawning secondary rays.
//!
//! refray uses no fixed ray epsilon. Every surface point carries a conservative per-axis bound on
//! its rounding error (`p_error`), and a spawned ray starts just outside that box, on the side of
//! the geometric normal the ray leaves through (pbrt-v4's `OffsetRayOrigin`; Wächter & Binder,
//! *Ray Tracing Gems* ch. 6). Intersection routines then only need to accept `t > 0`.

use glam::{DVec3, Vec3};

/// Duff et al.'s orthonormal basis (s, t) around the unit vector `n` ("Building an Orthonormal
/// Basis, Revisited", JCGT 2017), with the sign conventions of Mitsuba's `coordinate_system`.
#[must_use]
pub fn coordinate_system(n: DVec3) -> (DVec3, DVec3) {
    let sign = 1.0f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        DVec3::new(n.x * n.x * a * sign + 1.0, b * sign, -n.x * sign),
        DVec3::new(b, n.y * n.y * a + sign, -n.y),
    )
}

/// A ray `o + t·d` for `t` in `(0, t_max)`; `d` is normalized except for shadow rays to a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
}

impl Ray {
    #[inline]
    #[must_use]
    pub fn new(o: Vec3, d: Vec3) -> Self {
        Self { o, d }
    }

    #[inline]
    #[must_use]
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + t * self.d
    }

    /// Whether every coordinate of the origin and of the direction is finite. A ray that is
    /// not (a NaN or an infinity anywhere) hits nothing and is blocked by nothing: every
    /// intersector, at every SIMD level, answers so without testing a primitive
    /// ([`crate::accel`]).
    #[inline(always)]
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.o.is_finite() && self.d.is_finite()
    }
}

/// Rays stored coordinate by coordinate: the origins' x, y and z, then the directions', each
/// in one array. The many-ray queries ([`crate::accel::Intersector::intersect_many`]) read
/// rays this way, so that a packet's lanes are loaded whole instead of gathered one float at a
/// time from rays stored one after another.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RayLanes {
    /// The origins' coordinates: `o[a][i]` is coordinate `a` of ray `i`.
    pub o: [Vec<f32>; 3],
    /// The directions' coordinates, as `o`.
    pub d: [Vec<f32>; 3],
}

impl RayLanes {
    /// The number of rays.
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.slice().len()
    }

    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.slice().is_empty()
    }

    /// Removes every ray, keeping the allocations.
    pub fn clear(&mut self) {
        self.truncate(0);
    }

    /// Keeps the first `len` rays.
    pub fn truncate(&mut self, len: usize) {
        for v in self.o.iter_mut().chain(&mut self.d) {
            v.truncate(len);
        }
    }

    /// Makes the list `len` rays long, new rays with zero origin and direction.
    pub fn resize(&mut self, len: usize) {
        for v in self.o.iter_mut().chain(&mut self.d) {
            v.resize(len, 0.0);
        }
    }

    #[inline(always)]
    pub fn push(&mut self, ray: Ray) {
        for a in 0..3 {
            self.o[a].push(ray.o[a]);
            self.d[a].push(ray.d[a]);
        }
    }

    /// Ray `i`.
    #[inline(always)]
    #[must_use]
    pub fn get(&self, i: usize) -> Ray {
        self.slice().get(i)
    }

    /// All the rays, borrowed.
    #[inline(always)]
    #[must_use]
    pub fn slice(&self) -> RaySlice<'_> {
        RaySlice {
            o: [&self.o[0], &self.o[1], &self.o[2]],
            d: [&self.d[0], &self.d[1], &self.d[2]],
        }
    }
}

impl FromIterator<Ray> for RayLanes {
    fn from_iter<I: IntoIterator<Item = Ray>>(iter: I) -> Self {
        let mut rays = Self::default();
        for ray in iter {
            rays.push(ray);
        }
        rays
    }
}

/// Borrowed rays coordinate by coordinate, as [`RayLanes`] holds them (all six arrays of
/// one length).
#[derive(Clone, Copy, Debug)]
pub struct RaySlice<'a> {
    pub o: [&'a [f32]; 3],
    pub d: [&'a [f32]; 3],
}

impl<'a> RaySlice<'a> {
    /// The number of rays.
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.o[0].len()
    }

    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Ray `i`.
    #[inline(always)]
    #[must_use]
    pub fn get(&self, i: usize) -> Ray {
        Ray::new(
            Vec3::new(self.o[0][i], self.o[1][i], self.o[2][i]),
            Vec3::new(self.d[0][i], self.d[1][i], self.d[2][i]),
        )
    }

    /// Rays `range`.
    #[inline(always)]
    #[must_use]
    pub fn range(&self, range: std::ops::Range<usize>) -> RaySlice<'a> {
        let (o, d) = (self.o, self.d);
        RaySlice {
            o: [
                &o[0][range.clone()],
                &o[1][range.clone()],
                &o[2][range.clone()],
            ],
            d: [&d[0][range.clone()], &d[1][range.clone()], &d[2][range]],
        }
    }

    /// The rays in consecutive runs of `n` (the last one shorter if need be), as
    /// `slice::chunks`.
    #[inline]
    pub fn chunks(self, n: usize) -> RayChunks<'a> {
        assert!(n > 0, "runs of at least one ray");
        RayChunks { rest: self, n }
    }

    /// The rays in order.
    pub fn iter(self) -> impl Iterator<Item = Ray> + 'a {
        (0..self.len()).map(move |i| self.get(i))
    }
}

/// [`RaySlice::chunks`].
#[derive(Clone, Copy, Debug)]
pub struct RayChunks<'a> {
    rest: RaySlice<'a>,
    n: usize,
}

impl<'a> Iterator for RayChunks<'a> {
    type Item = RaySlice<'a>;

    #[inline(always)]
    fn next(&mut self) -> Option<RaySlice<'a>> {
        let len = self.rest.len();
        if len == 0 {
            return None;
        }
        let k = self.n.min(len);
        let run = self.rest.range(0..k);
        self.rest = self.rest.range(k..len);
        Some(run)
    }
}

/// Half the distance from 1.0 to the next f32: the relative error of one rounded operation.
pub const MACHINE_EPSILON: f32 = f32::EPSILON * 0.5;

/// The classic bound γ(n) = nε / (1 − nε) on the relative error of n chained rounded operations.
#[inline]
#[must_use]
pub const fn gamma(n: u32) -> f32 {
    let ne = n as f32 * MACHINE_EPSILON;
    ne / (1.0 - ne)
}

/// The sign bit of an f32.
const SIGN: u32 = 0x8000_0000;

/// The next representable f32 above `v` (towards +∞); `v` itself for +∞ and NaN (its own
/// bits), the least positive float for ±0.
///
/// Written with selects, not branches, so that the lane kernels (`integrator`'s, the BVH
/// packets') call this very function inside their loops and LLVM still vectorises them.
#[inline(always)]
#[must_use]
pub fn next_float_up(v: f32) -> f32 {
    // −0 steps as +0 does; then one bit pattern up for positive values, down for negative.
    let z = if v == 0.0 { 0.0 } else { v };
    let b = z.to_bits();
    let stepped = if z >= 0.0 {
        b.wrapping_add(1)
    } else {
        b.wrapping_sub(1)
    };
    if v.is_nan() || v == f32::INFINITY {
        v
    } else {
        f32::from_bits(stepped)
    }
}

/// The next representable f32 below `v` (towards −∞); `v` itself for −∞ and NaN.
#[inline(always)]
#[must_use]
pub fn next_float_down(v: f32) -> f32 {
    -next_float_up(-v)
}

/// `v` moved one float away from where it was before `offset` was added: [`next_float_up`]
/// where `offset > 0`, [`next_float_down`] where `offset < 0`, else `v` (a zero or NaN
/// offset). Branch-free, as [`next_float_up`].
#[inline(always)]
#[must_use]
pub fn step_away(v: f32, offset: f32) -> f32 {
    let down = offset < 0.0;
    // next_float_down(v) = −next_float_up(−v): flip the sign, step up, flip it back.
    let flip = if down { SIGN } else { 0 };
    let stepped = next_float_up(f32::from_bits(v.to_bits() ^ flip)).to_bits() ^ flip;
    if down || offset > 0.0 {
        f32::from_bits(stepped)
    } else {
        v
    }
}

/// Moves `p` (with per-axis error bound `p_error`) off its surface along the geometric normal `n`,
/// to the side `w` points into, so that a ray from the result cannot re-hit the surface at `p`.
///
/// The offset is the projection of the error box onto `n`, and each coordinate is then rounded one
/// ulp further away from `p`, since the addition itself rounds. This is [`spawn_point`] on the
/// vectors' coordinates.
#[inline(always)]
#[must_use]
pub fn offset_ray_origin(p: Vec3, p_error: Vec3, n: Vec3, w: Vec3) -> Vec3 {
    Vec3::from(spawn_point(
        p.to_array(),
        p_error.to_array(),
        n.to_array(),
        w.to_array(),
    ))
}

/// [`offset_ray_origin`] on coordinates: the one spawn-origin formula, for one ray at a time
/// and for the lane kernels, which call it lane by lane. No branch (the side is a select, the
/// step [`step_away`]), and the dot products are summed as glam's `Vec3::dot` sums them,
/// `(x + y) + z`.
#[inline(always)]
#[must_use]
pub fn spawn_point(p: [f32; 3], p_error: [f32; 3], n: [f32; 3], w: [f32; 3]) -> [f32; 3] {
    let dist = (n[0].abs() * p_error[0] + n[1].abs() * p_error[1]) + n[2].abs() * p_error[2];
    let back = dot(w, n) < 0.0;
    // Index loops, not `map`: a closure left out of line is compiled without the lane
    // kernels' target features.
    let mut out = [0.0; 3];
    for a in 0..3 {
        let off = dist * n[a];
        let off = if back { -off } else { off };
        out[a] = step_away(p[a] + off, off);
    }
    out
}

/// The dot product of `a` and `b` summed as glam's `Vec3::dot` sums it, `(x + y) + z`: for the
/// formulas written on coordinates, which one ray at a time and the lane kernels share.
#[inline(always)]
#[must_use]
pub fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_lanes_keep_every_ray_bit_for_bit() {
        let rays: Vec<Ray> = (0..37)
            .map(|i| {
                let f = i as f32;
                Ray::new(
                    Vec3::new(f, -0.0, f32::MIN_POSITIVE * f),
                    Vec3::new(-f, 1e30, f32::from_bits(i)),
                )
            })
            .collect();
        let mut lanes: RayLanes = rays.iter().copied().collect();
        let bits = |r: Ray| [r.o.to_array(), r.d.to_array()].map(|v| v.map(f32::to_bits));
        assert_eq!(lanes.len(), rays.len());
        for (i, &r) in rays.iter().enumerate() {
            assert_eq!(bits(lanes.get(i)), bits(r), "ray {i}");
        }
        let part = lanes.slice().range(16..32);
        assert_eq!(part.len(), 16);
        for (k, r) in part.iter().enumerate() {
            assert_eq!(bits(r), bits(rays[16 + k]), "ray {} of the range", 16 + k);
        }
        let runs: Vec<usize> = lanes.slice().chunks(16).map(|c| c.len()).collect();
        assert_eq!(runs, [16, 16, 5]);
        for (k, r) in lanes
            .slice()
            .chunks(16)
            .flat_map(RaySlice::iter)
            .enumerate()
        {
            assert_eq!(bits(r), bits(rays[k]), "ray {k} of the runs");
        }
        lanes.resize(40);
        assert_eq!(bits(lanes.get(39)), bits(Ray::new(Vec3::ZERO, Vec3::ZERO)));
        lanes.truncate(2);
        assert_eq!(lanes.len(), 2);
        lanes.clear();
        assert!(lanes.is_empty() && lanes.slice().is_empty());
    }

    #[test]
    fn next_float_steps_one_ulp() {
        assert_eq!(next_float_up(1.0), 1.0 + f32::EPSILON);
        assert_eq!(next_float_down(1.0), 1.0 - f32::EPSILON / 2.0);
        assert_eq!(next_float_up(0.0), f32::from_bits(1));
        assert_eq!(next_float_up(-0.0), f32::from_bits(1));
        assert_eq!(next_float_down(0.0), -f32::from_bits(1));
        assert_eq!(next_float_up(f32::INFINITY), f32::INFINITY);
    }

    /// The obvious branchy definitions, written out, against the branch-free ones on special
    /// and random bit patterns, bit for bit (NaN payloads and signs included).
    #[test]
    fn branch_free_steps_are_the_branchy_definitions() {
        fn up(v: f32) -> f32 {
            if v.is_nan() || v == f32::INFINITY {
                return v;
            }
            let v = if v == 0.0 { 0.0 } else { v };
            let b = v.to_bits();
            f32::from_bits(if v >= 0.0 { b + 1 } else { b - 1 })
        }
        fn away(v: f32, offset: f32) -> f32 {
            if offset > 0.0 {
                up(v)
            } else if offset < 0.0 {
                -up(-v)
            } else {
                v
            }
        }
        let mut bits = 0x1234_5678u32;
        let random = (0..50_000).map(|_| {
            bits = bits.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            f32::from_bits(bits)
        });
        let offsets = [
            1.0,
            -1.0,
            0.0,
            -0.0,
            f32::NAN,
            f32::INFINITY,
            -f32::INFINITY,
        ];
        for v in crate::testing::SPECIAL_F32.into_iter().chain(random) {
            assert_eq!(next_float_up(v).to_bits(), up(v).to_bits(), "up {v:e}");
            assert_eq!(
                next_float_down(v).to_bits(),
                (-up(-v)).to_bits(),
                "down {v:e}"
            );
            for off in offsets {
                assert_eq!(
                    step_away(v, off).to_bits(),
                    away(v, off).to_bits(),
                    "v = {v:e} ({:#x}), offset = {off}",
                    v.to_bits()
                );
            }
        }
    }

    #[test]
    fn gamma_bounds_grow_with_n() {
        assert!(gamma(1) > MACHINE_EPSILON);
        assert!(gamma(5) > 5.0 * MACHINE_EPSILON && gamma(5) < 5.1 * MACHINE_EPSILON);
    }

    #[test]
    fn offset_origin_leaves_to_the_side_of_w() {
        let p = Vec3::new(1.0, 2.0, 3.0);
        let err = Vec3::splat(1e-6);
        let n = Vec3::Z;
        let up = offset_ray_origin(p, err, n, Vec3::new(0.3, 0.0, 1.0));
        let down = offset_ray_origin(p, err, n, Vec3::new(0.3, 0.0, -1.0));
        assert!(up.z > p.z + 1e-6 && down.z < p.z - 1e-6);
        assert_eq!((up.x, up.y), (p.x, p.y));
    }
}
