//! The scene anchor: the world point that becomes refray's local origin, so that precision
//! depends on the scene's extent and not on its distance from the world origin.
//!
//! The loader reads and composes every position in f64, finds the f64 bounds of all geometry
//! before anything is rounded to f32, and picks the anchor `A` here ([`choose`]). Every world
//! position is then moved by `−A` in f64 (it is the last transform applied) and rounded to f32
//! once: mesh vertices, sphere centres, rectangle, cube and instance frames, the camera, and
//! the point, spot and projector lights. Directions do not change. refray then renders in these
//! local coordinates: rays, BVH, Embree, offsets and error bounds see nothing but local values,
//! so the hot path is unchanged. A shape plugin joins by building its primitives from the
//! `to_world` it is given ([`crate::scene::xml`] applies `−A` to it).
//!
//! The rule ([`choose`]), with `c` the centre of the bounds and `D` their diagonal:
//! - `A = 0` when every `|c_i| ≤ 4 D`: the scene is near the origin relative to its extent,
//!   f32 world coordinates are at most about 5 × coarser than local ones would be (as coarse
//!   as in any f32 renderer, and as refray's have always been), and the scene keeps the bits
//!   it has always rendered with;
//! - otherwise `A_i = g · round(c_i / g)` with `g` the power of two `≥ D`: within `g/2` of the
//!   centre (local coordinates stay within about `1.5 D` of the local origin), and on a grid,
//!   so that a scene translated by a multiple of `g` gets the anchor moved by exactly that
//!   translation and, where `x + t` is exact in f64, bit-identical local geometry.
//!
//! Where the anchor is nonzero the scene records it ([`crate::scene::Scene::anchor`]); the
//! render's sidecar and its stderr say so. Anything shown in world coordinates adds it back.

use glam::DVec3;

/// Whether the loader anchors the scene ([`choose`]) or keeps f32 world coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AnchorPolicy {
    /// The rule of [`choose`].
    #[default]
    Auto,
    /// `A = 0` always: every position rounded to f32 in world coordinates, as f32 renderers
    /// (and refray before the anchor) hold them. Only for measuring what the anchor changes.
    Off,
}

/// An axis-aligned box in f64, empty until a point is added.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    pub lo: DVec3,
    pub hi: DVec3,
}

impl Default for Bounds {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Bounds {
    /// The box that contains nothing.
    pub const EMPTY: Self = Self {
        lo: DVec3::splat(f64::INFINITY),
        hi: DVec3::splat(f64::NEG_INFINITY),
    };

    /// Grows the box to hold `p` (non-finite points are skipped; the loader refuses them
    /// later with its own message).
    pub fn add(&mut self, p: DVec3) {
        if p.is_finite() {
            self.lo = self.lo.min(p);
            self.hi = self.hi.max(p);
        }
    }

    /// Grows the box to hold `other`.
    pub fn union(&mut self, other: &Self) {
        if !other.is_empty() {
            self.add(other.lo);
            self.add(other.hi);
        }
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        !(self.lo.x <= self.hi.x && self.lo.y <= self.hi.y && self.lo.z <= self.hi.z)
    }

    /// The box of `points`.
    pub fn of(points: impl IntoIterator<Item = DVec3>) -> Self {
        let mut b = Self::EMPTY;
        for p in points {
            b.add(p);
        }
        b
    }

    /// The bounds of this box mapped by the affine `m` (its eight corners mapped).
    #[must_use]
    pub fn transformed(&self, m: &glam::DMat4) -> Self {
        if self.is_empty() {
            return *self;
        }
        Self::of((0..8).map(|i| {
            let pick = |bit: u32, lo: f64, hi: f64| if i & bit == 0 { lo } else { hi };
            m.transform_point3(DVec3::new(
                pick(1, self.lo.x, self.hi.x),
                pick(2, self.lo.y, self.hi.y),
                pick(4, self.lo.z, self.hi.z),
            ))
        }))
    }
}

/// A scene whose centre lies within this many diagonals of the origin (on every axis) is not
/// anchored.
pub const NEAR: f64 = 4.0;

/// The anchor for geometry with these bounds (module doc): zero near the origin, else the
/// centre rounded to a power-of-two grid at least as coarse as the diagonal.
#[must_use]
pub fn choose(bounds: &Bounds) -> DVec3 {
    if bounds.is_empty() {
        return DVec3::ZERO;
    }
    let centre = 0.5 * bounds.lo + 0.5 * bounds.hi;
    let diagonal = (bounds.hi - bounds.lo).length();
    if !(centre.is_finite() && diagonal.is_finite())
        || centre.abs().max_element() <= NEAR * diagonal
    {
        return DVec3::ZERO;
    }
    // A point (zero diagonal) far out: anchor at the point itself, rounded to its own ulp grid.
    let g = if diagonal > 0.0 {
        2f64.powi(diagonal.log2().ceil() as i32)
    } else {
        return centre;
    };
    (centre / g).round() * g
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boxed(lo: [f64; 3], hi: [f64; 3]) -> Bounds {
        Bounds {
            lo: DVec3::from_array(lo),
            hi: DVec3::from_array(hi),
        }
    }

    #[test]
    fn near_the_origin_keeps_world_coordinates() {
        assert_eq!(choose(&Bounds::EMPTY), DVec3::ZERO);
        assert_eq!(choose(&boxed([-1.0; 3], [1.0; 3])), DVec3::ZERO);
        // Not enclosing the origin, but within four diagonals of it (diagonal √6).
        assert_eq!(
            choose(&boxed([8.0, 0.0, 0.0], [10.0, 1.0, 1.0])),
            DVec3::ZERO
        );
        assert_ne!(
            choose(&boxed([10.0, 0.0, 0.0], [12.0, 1.0, 1.0])),
            DVec3::ZERO
        );
    }

    #[test]
    fn far_out_anchors_on_a_grid_that_moves_with_translation() {
        let b = boxed([-2.0, -1.0, -1.5], [2.0, 1.0, 1.5]);
        // Diagonal √29 ≈ 5.39: the grid is 8.
        let t = DVec3::new(8.0 * 12_345.0, -8.0 * 777.0, 8.0 * 1e5);
        let a = choose(&boxed((b.lo + t).to_array(), (b.hi + t).to_array()));
        assert_eq!(a, t);
        // Off the grid: within g/2 of the centre.
        let t = DVec3::new(5e5 + 0.3, 5e6 - 2.9, 0.0);
        let a = choose(&boxed((b.lo + t).to_array(), (b.hi + t).to_array()));
        assert!((a - t).abs().max_element() <= 4.0, "{a} vs {t}");
        assert_eq!(a % 8.0, DVec3::ZERO);
    }

    #[test]
    fn transformed_bounds_hold_the_mapped_corners() {
        let m = crate::scene::transform::rotate(DVec3::Z, 45.0)
            * crate::scene::transform::translate(DVec3::new(10.0, 0.0, 0.0));
        let b = boxed([-1.0; 3], [1.0; 3]).transformed(&m);
        let s = 2f64.sqrt();
        // x' = (x − y)/√2 over [9, 11] × [−1, 1].
        assert!((b.hi.x - 12.0 / s).abs() < 1e-12, "{b:?}");
        assert!((b.lo.x - 8.0 / s).abs() < 1e-12, "{b:?}");
    }
}
