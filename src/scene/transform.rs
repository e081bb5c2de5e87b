//! `to_world` transforms: Mitsuba 3's transform operations, in f64.
//!
//! Conventions (Mitsuba 3.9.1, `src/core/parser.cpp`, `include/mitsuba/core/transform.h` and
//! Dr.Jit's `transform.h`):
//! - Operations inside `<transform>` compose in document order, each applied *after* the ones
//!   before it: `M = op_n · … · op_1`, so `<scale/><translate/>` scales first.
//! - `rotate` uses the Rodrigues matrix of the axis *as given*; Mitsuba does not normalise it,
//!   so a non-unit axis also scales (refray does the same and the loader notes it).
//! - `lookat` builds the camera frame `left = normalize(up × dir)`, `up' = dir × left`, with
//!   columns (left, up', dir, origin); a zero `up` is replaced by the first vector of
//!   Duff et al.'s orthonormal basis around `dir`, as Mitsuba's `coordinate_system`.
//! - `matrix` is row-major, 9 values (linear part) or 16.
//! - Normals transform by the inverse transpose of the linear part.
//!
//! Everything here is f64; the loader rounds world geometry to f32 once, at the end.

use glam::{DMat3, DMat4, DVec3, DVec4};

/// The translation by `v`.
#[must_use]
pub fn translate(v: DVec3) -> DMat4 {
    DMat4::from_translation(v)
}

/// The axis-aligned scale by `v`.
#[must_use]
pub fn scale(v: DVec3) -> DMat4 {
    DMat4::from_scale(v)
}

/// Mitsuba's rotation by `angle_degrees` (counter-clockwise looking down `axis`); `axis` is used
/// as given, without normalisation.
#[must_use]
pub fn rotate(axis: DVec3, angle_degrees: f64) -> DMat4 {
    let (s, c) = angle_degrees.to_radians().sin_cos();
    let cm = 1.0 - c;
    let DVec3 { x, y, z } = axis;
    let rows = [
        [x * x * cm + c, x * y * cm - z * s, x * z * cm + y * s, 0.0],
        [x * y * cm + z * s, y * y * cm + c, y * z * cm - x * s, 0.0],
        [x * z * cm - y * s, y * z * cm + x * s, z * z * cm + c, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    from_rows4(rows)
}

pub use crate::ray::coordinate_system;

/// The camera-to-world matrix of Mitsuba's `lookat`; `None` when it is undefined (target at the
/// origin, or `up` parallel to the viewing direction).
#[must_use]
pub fn look_at(origin: DVec3, target: DVec3, up: DVec3) -> Option<DMat4> {
    let dir = (target - origin).normalize();
    let up = if up == DVec3::ZERO {
        coordinate_system(dir).0
    } else {
        up
    };
    let left = up.cross(dir).normalize();
    let new_up = dir.cross(left);
    let m = DMat4::from_cols(
        left.extend(0.0),
        new_up.extend(0.0),
        dir.extend(0.0),
        origin.extend(1.0),
    );
    m.is_finite().then_some(m)
}

/// A matrix from its rows.
#[must_use]
pub fn from_rows4(rows: [[f64; 4]; 4]) -> DMat4 {
    DMat4::from_cols_array_2d(&rows).transpose()
}

/// The linear (upper-left 3×3) part.
#[must_use]
pub fn linear(m: &DMat4) -> DMat3 {
    DMat3::from_mat4(*m)
}

/// Whether the last row is (0, 0, 0, 1), i.e. the matrix is affine.
#[must_use]
pub fn is_affine(m: &DMat4) -> bool {
    m.row(3) == DVec4::new(0.0, 0.0, 0.0, 1.0)
}

/// Whether the linear part is singular, judged scale-free: |det| against the product of the
/// column lengths (1 for orthogonal columns, 0 for dependent ones).
#[must_use]
pub fn is_singular(m: &DMat4) -> bool {
    let l = linear(m);
    let det = l.determinant();
    let scale = l.x_axis.length() * l.y_axis.length() * l.z_axis.length();
    !det.is_finite() || !scale.is_finite() || scale == 0.0 || det.abs() <= 1e-12 * scale
}

/// Mitsuba's `Transform::has_scale`: whether some entry of `L·Lᵀ` differs from the identity's
/// by more than 1e-3 (cameras refuse such transforms).
#[must_use]
pub fn has_scale(m: &DMat4) -> bool {
    let l = linear(m);
    let llt = l * l.transpose();
    (0..3).any(|i| (0..3).any(|j| (llt.col(j)[i] - if i == j { 1.0 } else { 0.0 }).abs() > 1e-3))
}

/// The uniform scale factor of a similarity transform (rotation · uniform scale, possibly
/// mirrored), or `None` if the linear part has shear or non-uniform scale beyond a relative 1e-6.
#[must_use]
pub fn uniform_scale(m: &DMat4) -> Option<f64> {
    let l = linear(m);
    let ltl = l.transpose() * l;
    let s2 = (ltl.x_axis.x + ltl.y_axis.y + ltl.z_axis.z) / 3.0;
    if !(s2 > 0.0 && s2.is_finite()) {
        return None;
    }
    let off = (0..3)
        .flat_map(|i| (0..3).map(move |j| (i, j)))
        .map(|(i, j)| {
            let target = if i == j { s2 } else { 0.0 };
            (ltl.col(j)[i] - target).abs()
        });
    off.fold(0.0f64, f64::max)
        .le(&(1e-6 * s2))
        .then(|| s2.sqrt())
}

/// The matrix that maps normals: the inverse transpose of the linear part.
#[must_use]
pub fn normal_matrix(m: &DMat4) -> DMat3 {
    linear(m).inverse().transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotate_z_by_90_maps_x_to_y() {
        let p = rotate(DVec3::Z, 90.0).transform_point3(DVec3::X);
        assert!((p - DVec3::Y).length() < 1e-15, "{p}");
    }

    #[test]
    fn coordinate_system_is_orthonormal() {
        for n in [
            DVec3::Z,
            -DVec3::Z,
            DVec3::new(0.3, -0.4, 0.5).normalize(),
            DVec3::X,
        ] {
            let (s, t) = coordinate_system(n);
            assert!((s.length() - 1.0).abs() < 1e-12 && (t.length() - 1.0).abs() < 1e-12);
            assert!(s.dot(t).abs() < 1e-12 && s.dot(n).abs() < 1e-12 && t.dot(n).abs() < 1e-12);
            assert!((s.cross(t) - n).length() < 1e-12, "right-handed for {n}");
        }
    }

    #[test]
    fn look_at_columns_are_left_up_dir_origin() {
        let m = look_at(
            DVec3::new(1.0, 2.0, 3.0),
            DVec3::new(1.0, 2.0, 2.0),
            DVec3::Y,
        )
        .unwrap();
        assert_eq!(m.x_axis.truncate(), -DVec3::X);
        assert_eq!(m.y_axis.truncate(), DVec3::Y);
        assert_eq!(m.z_axis.truncate(), -DVec3::Z);
        assert_eq!(m.w_axis.truncate(), DVec3::new(1.0, 2.0, 3.0));
        assert!(look_at(DVec3::ZERO, DVec3::Y, DVec3::Y).is_none());
    }

    #[test]
    fn similarity_and_singularity() {
        let m = rotate(DVec3::new(1.0, 1.0, 0.0).normalize(), 33.0) * scale(DVec3::splat(-2.0));
        assert!((uniform_scale(&m).unwrap() - 2.0).abs() < 1e-12);
        assert!(uniform_scale(&scale(DVec3::new(1.0, 1.0, 2.0))).is_none());
        assert!(is_singular(&scale(DVec3::new(1.0, 0.0, 1.0))));
        assert!(!is_singular(&scale(DVec3::splat(1e-30))));
        assert!(has_scale(&scale(DVec3::splat(2.0))) && !has_scale(&rotate(DVec3::X, 10.0)));
    }
}
