//! The `perspective` pinhole camera and the `orthographic` camera, with Mitsuba 3's
//! conventions.
//!
//! Camera space: +z is the viewing direction, +y is up, and +x = up × dir points to the image's
//! **left** (Mitsuba's `lookat` builds x = normalize(cross(up, dir))). Raster (px, py) spans
//! [0, W] × [0, H] with row 0 at the top. For the horizontal half-angle tangent `tx`,
//! the camera-space direction is `(−(2u − 1)·tx, (1 − 2v)·tx·H/W, 1)` with
//! `(u, v) = (px/W + o_x, py/H + o_y)`: the raster position as a fraction of the full film,
//! shifted by the principal point offset `o` (Mitsuba's `principal_point_offset_x/y`, 0 by
//! default, a fraction of the full film whatever part of it is rendered: +0.1 in x moves the
//! image content left by a tenth of the film's width, i.e. adds `−0.2·tx` to x/z).
//! Rays start on the near plane (`near_clip`, measured along z) and end at `far_clip`, as
//! Mitsuba's do.
//!
//! The orthographic camera (`orthographic.cpp`, `orthographic_projection`) casts parallel rays
//! along camera `+z` from the camera-space points `(1 − 2px/W, (1 − 2py/H)·H/W, near_clip)`:
//! x spans `[−1, 1]` across the film (image left at `+1`), y the same scale; `to_world` (which
//! may scale, setting the view's extent) maps them to the world, the direction is the
//! normalised `to_world · ẑ`, and a ray ends `far_clip − near_clip` along it.

use glam::{Affine3A, Vec3};

use crate::ray::{Ray, RayLanes, dot};

/// Which image extent `fov` spans (Mitsuba's `fov_axis`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FovAxis {
    X,
    Y,
    Diagonal,
    /// The smaller of the two image extents.
    Smaller,
    /// The larger of the two image extents.
    Larger,
}

/// A camera with its film size.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub world_from_camera: Affine3A,
    pub width: u32,
    pub height: u32,
    pub projection: Projection,
    pub near_clip: f32,
    pub far_clip: f32,
    /// `world_from_camera · 0` and `tan(fov_x / 2)·H/W`, made once by the constructors, which
    /// every perspective ray would otherwise recompute (the fields above are not changed
    /// after construction).
    origin: Vec3,
    tan_half_fov_y: f32,
    /// The perspective camera's principal point offset `(o_x, o_y)` (module doc), `[0, 0]`
    /// unless [`Camera::with_principal_point_offset`] set it.
    principal_point_offset: [f32; 2],
}

/// How camera rays leave the camera (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// A pinhole, with `tan(fov_x / 2)`, the horizontal half-angle tangent.
    Perspective { tan_half_fov_x: f32 },
    /// Parallel rays along camera `+z`.
    Orthographic,
}

impl Camera {
    /// A camera whose field of view `fov_degrees` spans `axis`.
    #[must_use]
    pub fn new(
        world_from_camera: Affine3A,
        width: u32,
        height: u32,
        fov_degrees: f32,
        axis: FovAxis,
        near_clip: f32,
        far_clip: f32,
    ) -> Self {
        let aspect = width as f32 / height as f32;
        let t = (0.5 * fov_degrees.to_radians()).tan();
        let tan_half_fov_x = match axis {
            FovAxis::X => t,
            FovAxis::Y => t * aspect,
            FovAxis::Diagonal => t / (1.0 + 1.0 / (aspect * aspect)).sqrt(),
            FovAxis::Smaller => {
                if aspect > 1.0 {
                    t * aspect
                } else {
                    t
                }
            }
            FovAxis::Larger => {
                if aspect > 1.0 {
                    t
                } else {
                    t * aspect
                }
            }
        };
        Self {
            world_from_camera,
            width,
            height,
            projection: Projection::Perspective { tan_half_fov_x },
            near_clip,
            far_clip,
            origin: world_from_camera.transform_point3(Vec3::ZERO),
            tan_half_fov_y: tan_half_fov_x * height as f32 / width as f32,
            principal_point_offset: [0.0, 0.0],
        }
    }

    /// This camera with its image plane shifted by `offset`, fractions of the full film's width
    /// and height (Mitsuba's `principal_point_offset_x/y`; module doc). Only a perspective
    /// camera has one (Mitsuba's orthographic camera has no such parameter): an orthographic
    /// camera is returned unchanged.
    #[must_use]
    pub fn with_principal_point_offset(mut self, offset: [f32; 2]) -> Self {
        if matches!(self.projection, Projection::Perspective { .. }) {
            self.principal_point_offset = offset;
        }
        self
    }

    /// The principal point offset `(o_x, o_y)`, fractions of the full film (module doc).
    #[must_use]
    pub fn principal_point_offset(&self) -> [f32; 2] {
        self.principal_point_offset
    }

    /// An orthographic camera: `world_from_camera` maps the camera-space film rectangle (x in
    /// [−1, 1]) to the world.
    #[must_use]
    pub fn orthographic(
        world_from_camera: Affine3A,
        width: u32,
        height: u32,
        near_clip: f32,
        far_clip: f32,
    ) -> Self {
        Self {
            world_from_camera,
            width,
            height,
            projection: Projection::Orthographic,
            near_clip,
            far_clip,
            origin: world_from_camera.transform_point3(Vec3::ZERO),
            tan_half_fov_y: 0.0,
            principal_point_offset: [0.0, 0.0],
        }
    }

    /// The primary ray through raster position (`px`, `py`) and its `t_max`.
    #[inline]
    #[must_use]
    pub fn generate_ray(&self, px: f32, py: f32) -> (Ray, f32) {
        let tx = match self.projection {
            Projection::Perspective { tan_half_fov_x } => tan_half_fov_x,
            Projection::Orthographic => return self.parallel_ray(px, py),
        };
        let (o, d, t_max) = self.pinhole(tx).ray(px, py);
        (Ray::new(Vec3::from(o), Vec3::from(d)), t_max)
    }

    /// What a perspective camera with `tan(fov_x / 2) = tx` needs to make its rays.
    #[inline(always)]
    fn pinhole(&self, tx: f32) -> Pinhole {
        let m = self.world_from_camera.matrix3;
        Pinhole {
            film: [self.width as f32, self.height as f32],
            tan: [tx, self.tan_half_fov_y],
            axes: [
                m.x_axis.to_array(),
                m.y_axis.to_array(),
                m.z_axis.to_array(),
            ],
            origin: self.origin.to_array(),
            clip: [self.near_clip, self.far_clip],
            offset: self.principal_point_offset,
        }
    }

    /// [`Camera::generate_ray`] through each raster position `(px[i], py[i])`, appended to `rays`
    /// and `t_max`: a perspective camera's computed 16 rays at a time by the one ray formula
    /// `generate_ray` uses, lane by lane, in branch-free loops that the SIMD dispatch
    /// ([`crate::simd::run`]) compiles into vector code (nothing is fused, so the bits are the
    /// same).
    ///
    /// # Panics
    /// If `px` and `py` differ in length.
    pub fn generate_rays(&self, px: &[f32], py: &[f32], rays: &mut RayLanes, t_max: &mut Vec<f32>) {
        assert_eq!(px.len(), py.len(), "one py per px");
        if let Projection::Perspective { tan_half_fov_x } = self.projection {
            crate::simd::run(PerspectiveRays {
                camera: self,
                tx: tan_half_fov_x,
                px,
                py,
                rays,
                t_max,
            });
        } else {
            for (&x, &y) in px.iter().zip(py) {
                let (ray, t) = self.generate_ray(x, y);
                rays.push(ray);
                t_max.push(t);
            }
        }
    }

    /// The orthographic camera's ray through raster position (`px`, `py`).
    #[inline(never)]
    fn parallel_ray(&self, px: f32, py: f32) -> (Ray, f32) {
        let aspect = self.width as f32 / self.height as f32;
        let x = 1.0 - 2.0 * px / self.width as f32;
        let y = (1.0 - 2.0 * py / self.height as f32) / aspect;
        let o = self
            .world_from_camera
            .transform_point3(Vec3::new(x, y, self.near_clip));
        let d = self
            .world_from_camera
            .transform_vector3(Vec3::Z)
            .normalize();
        (Ray::new(o, d), self.far_clip - self.near_clip)
    }
}

/// A perspective camera's constants, as coordinates: the film size, `tan(fov / 2)` across and
/// up, the columns of `world_from_camera`'s linear part, the pinhole, the clip distances and
/// the principal point offset.
#[derive(Clone, Copy, Debug)]
struct Pinhole {
    film: [f32; 2],
    tan: [f32; 2],
    axes: [[f32; 3]; 3],
    origin: [f32; 3],
    clip: [f32; 2],
    offset: [f32; 2],
}

impl Pinhole {
    /// The ray through raster position (`px`, `py`): its origin, direction and `t_max`. The one
    /// formula, for [`Camera::generate_ray`] and lane by lane for [`Camera::generate_rays`]:
    /// with `(u, v) = (px/W + o_x, py/H + o_y)` (`o` the principal point offset), the
    /// camera-space direction `(−(2u − 1)·tx, (1 − 2v)·ty, 1)` normalised as
    /// `Vec3::normalize` does (`v · (1 / |v|)`, `|v|² = (x² + y²) + z²`), taken to the world as
    /// `Affine3A::transform_vector3` does (`(X·x + Y·y) + Z·z`) and normalised again, starting
    /// at the near plane and ending at the far one (measured along camera z).
    #[inline(always)]
    fn ray(&self, px: f32, py: f32) -> ([f32; 3], [f32; 3], f32) {
        let [w, h] = self.film;
        let [tx, ty] = self.tan;
        let [ox, oy] = self.offset;
        // `2·(px/W + 0)` is `2px/W` bit for bit (doubling is exact), so a zero offset changes
        // no ray.
        let x = -(2.0 * (px / w + ox) - 1.0) * tx;
        let y = (1.0 - 2.0 * (py / h + oy)) * ty;
        let c = normalized([x, y, 1.0]);
        let inv_z = 1.0 / c[2];
        let near_t = self.clip[0] * inv_z;
        let far_t = self.clip[1] * inv_z;
        let ax = &self.axes;
        let mut d = [0.0; 3];
        for a in 0..3 {
            d[a] = (ax[0][a] * c[0] + ax[1][a] * c[1]) + ax[2][a] * c[2];
        }
        let d = normalized(d);
        let mut o = [0.0; 3];
        for a in 0..3 {
            o[a] = self.origin[a] + near_t * d[a];
        }
        (o, d, far_t - near_t)
    }
}

/// `v` normalised as glam's `Vec3::normalize` does: `v · (1 / √(v · v))`.
#[inline(always)]
fn normalized(v: [f32; 3]) -> [f32; 3] {
    let r = 1.0 / dot(v, v).sqrt();
    [v[0] * r, v[1] * r, v[2] * r]
}

/// Camera rays computed side by side by [`Camera::generate_rays`].
const LANES: usize = 16;

/// [`Camera::generate_rays`] for a perspective camera with `tan(fov_x / 2) = tx`.
struct PerspectiveRays<'a> {
    camera: &'a Camera,
    tx: f32,
    px: &'a [f32],
    py: &'a [f32],
    rays: &'a mut RayLanes,
    t_max: &'a mut Vec<f32>,
}

impl crate::simd::Kernel for PerspectiveRays<'_> {
    #[inline(always)]
    fn run<const W: usize, S: crate::simd::Lanes<W>>(self) {
        let pinhole = self.camera.pinhole(self.tx);
        for (px, py) in self.px.chunks(LANES).zip(self.py.chunks(LANES)) {
            let n = px.len();
            // A short chunk repeats its last position in the unused lanes.
            let (mut xs, mut ys) = ([0.0f32; LANES], [0.0f32; LANES]);
            if n == LANES {
                xs.copy_from_slice(px);
                ys.copy_from_slice(py);
            } else {
                for j in 0..LANES {
                    (xs[j], ys[j]) = (px[j.min(n - 1)], py[j.min(n - 1)]);
                }
            }
            let mut ray = [[0.0f32; LANES]; 6];
            let mut t = [0.0f32; LANES];
            for j in 0..LANES {
                // `generate_ray`'s one formula, in this lane.
                let (o, d, t_max) = pinhole.ray(xs[j], ys[j]);
                for a in 0..3 {
                    ray[a][j] = o[a];
                    ray[3 + a][j] = d[a];
                }
                t[j] = t_max;
            }
            if n == LANES {
                // Whole arrays: copies of a known size, made in registers (a slice of
                // another length is a call to `memcpy` each).
                for a in 0..3 {
                    self.rays.o[a].extend_from_slice(&ray[a]);
                    self.rays.d[a].extend_from_slice(&ray[3 + a]);
                }
                self.t_max.extend_from_slice(&t);
            } else {
                for a in 0..3 {
                    self.rays.o[a].extend_from_slice(&ray[a][..n]);
                    self.rays.d[a].extend_from_slice(&ray[3 + a][..n]);
                }
                self.t_max.extend_from_slice(&t[..n]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn looking_down_minus_z() -> Affine3A {
        // lookat origin 0, target −z, up +y: x = cross(up, dir) = −x_world.
        Affine3A::from_cols(
            (-Vec3::X).into(),
            Vec3::Y.into(),
            (-Vec3::Z).into(),
            Vec3::ZERO.into(),
        )
    }

    #[test]
    fn image_right_is_dir_cross_up_and_row_zero_is_top() {
        let cam = Camera::new(looking_down_minus_z(), 200, 100, 90.0, FovAxis::X, 0.0, 1e4);
        let (right, _) = cam.generate_ray(200.0, 50.0);
        assert!(
            (right.d - Vec3::new(1.0, 0.0, -1.0).normalize()).length() < 1e-6,
            "{:?}",
            right.d
        );
        let (top, _) = cam.generate_ray(100.0, 0.0);
        assert!(top.d.y > 0.0 && top.d.x.abs() < 1e-7);
    }

    #[test]
    fn orthographic_rays_are_parallel_and_span_the_scaled_film() {
        // Looking down −z, the film scaled by 2: x in [−2, 2], image right at world +x.
        let m = looking_down_minus_z() * Affine3A::from_scale(Vec3::new(2.0, 2.0, 1.0));
        let cam = Camera::orthographic(m, 200, 100, 0.5, 10.5);
        let (left, t_left) = cam.generate_ray(0.0, 50.0);
        let (top_right, _) = cam.generate_ray(200.0, 0.0);
        assert_eq!(left.d, -Vec3::Z);
        assert_eq!(top_right.d, -Vec3::Z);
        assert_eq!(t_left, 10.0);
        assert!(
            (left.o - Vec3::new(-2.0, 0.0, -0.5)).length() < 1e-6,
            "{:?}",
            left.o
        );
        assert!(
            (top_right.o - Vec3::new(2.0, 1.0, -0.5)).length() < 1e-6,
            "{:?}",
            top_right.o
        );
    }

    /// Mitsuba's `principal_point_offset_x = 0.1` moves camera x/z by `−0.2·tan(fov_x/2)` at
    /// the film's centre (the image content moves left), `_y = 0.1` moves y/z by
    /// `−0.2·tan(fov_x/2)·H/W`; a zero offset leaves every ray's bits alone, in
    /// `generate_ray` and `generate_rays` alike.
    #[test]
    fn principal_point_offset_shifts_the_image_plane() {
        let m = Affine3A::IDENTITY;
        let plain = Camera::new(m, 200, 100, 90.0, FovAxis::X, 0.01, 1e4);
        let slope = |c: &Camera| {
            let (r, _) = c.generate_ray(100.0, 50.0);
            (r.d.x / r.d.z, r.d.y / r.d.z)
        };
        let (x, y) = slope(&plain.clone().with_principal_point_offset([0.1, 0.0]));
        assert!((x + 0.2).abs() < 1e-6 && y.abs() < 1e-6, "{x} {y}");
        let (x, y) = slope(&plain.clone().with_principal_point_offset([0.0, 0.1]));
        assert!(x.abs() < 1e-6 && (y + 0.1).abs() < 1e-6, "{x} {y}");
        let zero = plain.clone().with_principal_point_offset([0.0, 0.0]);
        let shifted = plain.clone().with_principal_point_offset([0.25, -0.125]);
        for (px, py) in [(0.5, 0.5), (13.25, 77.75), (199.5, 99.5)] {
            assert_eq!(zero.generate_ray(px, py), plain.generate_ray(px, py));
            // The shift is the raster position moved by that fraction of the film.
            let (a, _) = shifted.generate_ray(px, py);
            let (b, _) = plain.generate_ray(px + 50.0, py - 12.5);
            assert!((a.d - b.d).length() < 1e-6, "{:?} {:?}", a.d, b.d);
            let (mut rays, mut t) = (RayLanes::default(), Vec::new());
            shifted.generate_rays(&[px], &[py], &mut rays, &mut t);
            assert_eq!((rays.get(0), t[0]), shifted.generate_ray(px, py));
        }
        // An orthographic camera has none.
        let ortho = Camera::orthographic(m, 20, 10, 0.1, 10.0);
        assert_eq!(ortho.clone().with_principal_point_offset([0.5, 0.5]), ortho);
    }

    #[test]
    fn vertical_fov_spans_the_height() {
        let cam = Camera::new(looking_down_minus_z(), 300, 100, 60.0, FovAxis::Y, 0.0, 1e4);
        let (top, _) = cam.generate_ray(150.0, 0.0);
        let angle = top.d.dot(-Vec3::Z).acos().to_degrees();
        assert!((angle - 30.0).abs() < 1e-4, "{angle}");
    }

    /// `generate_rays` appends `generate_ray`'s rays in order, for whole and short chunks of
    /// positions (the unused lanes of a short one dropped), after rays already there, and for
    /// an orthographic camera (one ray at a time).
    #[test]
    fn generate_rays_appends_generate_ray_s_rays_in_order() {
        let pose = looking_down_minus_z() * Affine3A::from_translation(Vec3::new(1.0, 2.0, 3.0));
        let cameras = [
            Camera::new(pose, 64, 48, 50.0, FovAxis::X, 0.01, 1e3),
            Camera::orthographic(pose, 64, 48, 0.5, 10.0),
        ];
        let bits = |r: Ray, t: f32| {
            let [o, d] = [r.o, r.d].map(|v| v.to_array().map(f32::to_bits));
            (o, d, t.to_bits())
        };
        for camera in &cameras {
            for count in [1usize, 15, 16, 17, 40] {
                let px: Vec<f32> = (0..count).map(|k| (k * 7 % 64) as f32 + 0.25).collect();
                let py: Vec<f32> = (0..count).map(|k| (k * 5 % 48) as f32 + 0.75).collect();
                let (mut rays, mut t_max) = (RayLanes::default(), Vec::new());
                camera.generate_rays(&px[..1], &py[..1], &mut rays, &mut t_max);
                camera.generate_rays(&px, &py, &mut rays, &mut t_max);
                assert_eq!((rays.len(), t_max.len()), (count + 1, count + 1));
                for k in 0..count {
                    let (ray, t) = camera.generate_ray(px[k], py[k]);
                    assert_eq!(bits(rays.get(k + 1), t_max[k + 1]), bits(ray, t), "ray {k}");
                }
            }
        }
    }
}
