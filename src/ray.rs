//! Rays, floating-point error bounds, and spawning secondary rays.
//!
//! refray uses no fixed ray epsilon. Every surface point carries a conservative per-axis bound on
//! its rounding error (`p_error`), and a spawned ray starts just outside that box, on the side of
//! the geometric normal the ray leaves through (pbrt-v4's `OffsetRayOrigin`; Wächter & Binder,
//! *Ray Tracing Gems* ch. 6). Intersection routines then only need to accept `t > 0`.

use glam::Vec3;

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

/// The next representable f32 above `v` (towards +∞); `v` itself for +∞ and NaN.
#[inline]
#[must_use]
pub fn next_float_up(v: f32) -> f32 {
    if v.is_infinite() && v > 0.0 || v.is_nan() {
        return v;
    }
    let v = if v == -0.0 { 0.0 } else { v };
    let bits = v.to_bits();
    let bits = if v >= 0.0 { bits + 1 } else { bits - 1 };
    f32::from_bits(bits)
}

/// The next representable f32 below `v` (towards −∞); `v` itself for −∞ and NaN.
#[inline]
#[must_use]
pub fn next_float_down(v: f32) -> f32 {
    -next_float_up(-v)
}

/// Moves `p` (with per-axis error bound `p_error`) off its surface along the geometric normal `n`,
/// to the side `w` points into, so that a ray from the result cannot re-hit the surface at `p`.
///
/// The offset is the projection of the error box onto `n`, and each coordinate is then rounded one
/// ulp further away from `p`, since the addition itself rounds.
#[inline]
#[must_use]
pub fn offset_ray_origin(p: Vec3, p_error: Vec3, n: Vec3, w: Vec3) -> Vec3 {
    let dist = n.abs().dot(p_error);
    let mut offset = dist * n;
    if w.dot(n) < 0.0 {
        offset = -offset;
    }
    let mut po = p + offset;
    for i in 0..3 {
        if offset[i] > 0.0 {
            po[i] = next_float_up(po[i]);
        } else if offset[i] < 0.0 {
            po[i] = next_float_down(po[i]);
        }
    }
    po
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn next_float_steps_one_ulp() {
        assert_eq!(next_float_up(1.0), 1.0 + f32::EPSILON);
        assert_eq!(next_float_down(1.0), 1.0 - f32::EPSILON / 2.0);
        assert_eq!(next_float_up(0.0), f32::from_bits(1));
        assert_eq!(next_float_up(-0.0), f32::from_bits(1));
        assert_eq!(next_float_down(0.0), -f32::from_bits(1));
        assert_eq!(next_float_up(f32::INFINITY), f32::INFINITY);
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
