//! Four triangles side by side (structure of arrays), tested at once in SIMD lanes by the
//! arithmetic of the scalar [`Triangle::intersect`].
//!
//! [`TriPack::candidates`] evaluates, in each lane, the scalar watertight test up to its early
//! `t_max` check by calling the very functions [`Triangle::intersect`] calls
//! ([`crate::shape::watertight_shear`], `watertight_edges`, `watertight_depth`, generic over the
//! number type) on glam's `Vec4`, whose operators are one IEEE operation per lane; Rust never
//! fuses or reorders floating-point operations, so every lane computes the scalar test's values
//! bit for bit. A lane is dropped only where the scalar test certainly rejects
//! ([`crate::shape::watertight_may_hit`]): mixed edge-function signs, a zero determinant, or
//! `t_scaled` on the wrong side of 0 or beyond `t_max·det`. The few candidates left are
//! finished by [`LaneValues::finish`] ([`finish_lane`], the rest of the scalar test on the
//! lane's values: the division, the exact `t_max` check and the cheap bound that certifies the
//! sign of `t`), so a hit's `t` and barycentrics are the scalar test's, bit for bit.
//!
//! Lanes that need the scalar test's rare paths are always candidates and are handed to the
//! scalar test itself: an edge function that is exactly 0 (decided again in f64 there), a sign
//! of `t` the cheap bound cannot certify (the full bound, then f64), and any NaN (every
//! comparison is false, so nothing rejects). Lanes holding anything but a watertight
//! [`Primitive::Triangle`] are filled with NaN and marked to go through the scalar test of
//! their own kind. A triangle lane's scalar test runs on the [`Triangle`] rebuilt from the
//! lane, whose vertices are the original's bit for bit, so a leaf needs no other memory.

use glam::Vec4;

use crate::ray::Ray;
use crate::shape::{
    PrimHit, TriRay, Triangle, t_scaled_error_from_maxima, watertight_depth, watertight_edges,
    watertight_may_hit, watertight_rejects, watertight_shear,
};

/// Up to four triangles: `p[vertex][axis]` holds that coordinate of each lane's triangle.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
pub(super) struct TriPack {
    p: [[Vec4; 3]; 3],
    /// Each lane's primitive id, with [`OTHER_KIND`] set if it is not a triangle lane.
    ids: [u32; 4],
}

const _: () = assert!(size_of::<TriPack>() == 160);

/// Set in [`TriPack::ids`] for a lane whose primitive is not a watertight triangle.
const OTHER_KIND: u32 = 1 << 31;

/// What a lane holds.
pub(super) enum Lane {
    Triangle(Triangle),
    /// Another kind of primitive: the scalar test of the primitive with this id decides.
    Other,
}

impl PartialEq for TriPack {
    /// Bitwise, so that packs holding NaN lanes compare equal to their copies.
    fn eq(&self, o: &Self) -> bool {
        let bits = |p: &Self| p.p.map(|v| v.map(|a| a.to_array().map(f32::to_bits)));
        bits(self) == bits(o) && self.ids == o.ids
    }
}

/// A ray prepared for [`TriPack::candidates`]: its origin and the watertight test's shear,
/// splatted, with the permuted axes.
pub(super) struct PackRay {
    k: [usize; 3],
    o: [Vec4; 3],
    s: [Vec4; 3],
}

impl PackRay {
    #[inline(always)]
    pub(super) fn new(ray: &Ray, pre: &TriRay) -> Self {
        Self {
            k: pre.axes(),
            o: ray.o.to_array().map(Vec4::splat),
            s: pre.shear().map(Vec4::splat),
        }
    }
}

impl TriPack {
    /// Packs `lanes`, (id, triangle) pairs with ids below 2³¹ (at most four); a lane without a
    /// triangle (another primitive, or a triangle its tests do not let into a pack) or a
    /// missing lane is NaN. Missing lanes repeat the first id.
    pub(super) fn new<'a>(lanes: impl IntoIterator<Item = (u32, Option<&'a Triangle>)>) -> Self {
        let mut p = [[Vec4::NAN; 3]; 3];
        let mut ids = [u32::MAX; 4];
        for (lane, (id, prim)) in lanes.into_iter().enumerate() {
            assert!(
                lane < 4 && id < OTHER_KIND,
                "a pack holds four primitives, ids < 2^31"
            );
            ids[lane] = id;
            if let Some(Triangle { p: v }) = prim {
                for (vertex, pv) in v.iter().enumerate() {
                    for axis in 0..3 {
                        p[vertex][axis][lane] = pv[axis];
                    }
                }
            } else {
                ids[lane] |= OTHER_KIND;
            }
        }
        let first = ids[0];
        Self {
            p,
            ids: ids.map(|id| if id == u32::MAX { first } else { id }),
        }
    }

    /// Whether no lane holds a triangle (then [`TriPack::candidates`] has nothing to filter). Packs
    /// are filled triangles first, so this is whether lane 0 holds another primitive.
    #[inline(always)]
    pub(super) fn all_other(&self) -> bool {
        self.ids[0] & OTHER_KIND != 0
    }

    /// The primitive id of `lane`.
    #[inline(always)]
    pub(super) fn id(&self, lane: usize) -> u32 {
        self.ids[lane] & !OTHER_KIND
    }

    /// Whether `lane` holds a triangle (else another primitive).
    #[inline(always)]
    pub(super) fn is_triangle(&self, lane: usize) -> bool {
        self.ids[lane] & OTHER_KIND == 0
    }

    /// Coordinate `axis` of vertex `vertex` of the triangle in `lane`.
    #[inline(always)]
    pub(super) fn coord(&self, vertex: usize, axis: usize, lane: usize) -> f32 {
        self.p[vertex][axis].as_ref()[lane]
    }

    /// The triangle in `lane` (a triangle lane), the original bit for bit.
    #[inline(always)]
    pub(super) fn triangle(&self, lane: usize) -> Triangle {
        let mut p = [glam::Vec3::ZERO; 3];
        for (k, v) in p.iter_mut().enumerate() {
            *v = glam::Vec3::new(
                self.coord(k, 0, lane),
                self.coord(k, 1, lane),
                self.coord(k, 2, lane),
            );
        }
        Triangle { p }
    }

    /// What `lane` holds: a triangle (the original, bit for bit) or another primitive.
    #[inline(always)]
    pub(super) fn lane(&self, lane: usize) -> Lane {
        if self.ids[lane] & OTHER_KIND != 0 {
            return Lane::Other;
        }
        let v =
            |k: usize| glam::Vec3::new(self.p[k][0][lane], self.p[k][1][lane], self.p[k][2][lane]);
        Lane::Triangle(Triangle {
            p: [v(0), v(1), v(2)],
        })
    }

    /// The lanes (bit `k` for lane `k`) whose scalar test with this `t_max` might report a hit;
    /// every other lane's certainly reports none. The scalar test is monotone in `t_max`, so a
    /// lane dropped here is also rejected for any smaller `t_max`.
    #[inline(always)]
    pub(super) fn candidates(&self, r: &PackRay, t_max: f32) -> u32 {
        self.eval(r).candidates(t_max)
    }

    /// Each lane's values of the scalar test, to finish candidates with
    /// [`LaneValues::finish`]. Out of line: only packs with candidates need them, and the
    /// filter then keeps nothing but its mask.
    #[inline(never)]
    pub(super) fn values(&self, r: &PackRay) -> LaneValues {
        self.eval(r)
    }

    /// Each lane's values of the scalar test, in line (for callers that filter with
    /// [`LaneValues::candidates`] and finish from the same values).
    #[inline(always)]
    pub(super) fn eval(&self, r: &PackRay) -> LaneValues {
        let [kx, ky, kz] = r.k;
        let [sx, sy, sz] = r.s;
        // Vertex coordinates relative to the origin, as `(p − o).to_array()[k]` in the scalar.
        let rel = |v: usize| {
            let p = &self.p[v];
            (p[kx] - r.o[kx], p[ky] - r.o[ky], p[kz] - r.o[kz])
        };
        let (a, b, c) = (rel(0), rel(1), rel(2));
        let rel = [[a.0, a.1, a.2], [b.0, b.1, b.2], [c.0, c.1, c.2]];
        let (x, y) = watertight_shear(rel, sx, sy);
        let e = watertight_edges(x, y);
        let p_z = [a.2, b.2, c.2];
        let (det, z, t_scaled) = watertight_depth(e, p_z, sz);
        LaneValues {
            x,
            y,
            z,
            p_z,
            e,
            det,
            t_scaled,
        }
    }
}

/// The values of the scalar watertight test in each lane of a [`TriPack`], bit for bit: the
/// sheared vertices `x`, `y`, `z`, the depths `p_z`, the edge functions `e`, `det` and
/// `t_scaled`.
pub(super) struct LaneValues {
    x: [Vec4; 3],
    y: [Vec4; 3],
    z: [Vec4; 3],
    p_z: [Vec4; 3],
    e: [Vec4; 3],
    det: Vec4,
    t_scaled: Vec4,
}

/// The answer of [`LaneValues::finish`].
#[derive(Debug, PartialEq)]
pub(super) enum Finish {
    /// The scalar test's hit.
    Hit(PrimHit),
    /// The scalar test reports no hit.
    Miss,
    /// The scalar test takes a path not replayed here (an edge function exactly 0, NaN, or a
    /// sign of `t` that needs the full error bound or f64): run it.
    Scalar,
}

impl LaneValues {
    /// The lanes the scalar test with `t_max` does not certainly reject (see
    /// [`TriPack::candidates`]): its rejections up to the early `t_max` check, on its values,
    /// except where an edge function is 0.
    #[inline(always)]
    pub(super) fn candidates(&self, t_max: f32) -> u32 {
        watertight_may_hit(self.e, self.det, self.t_scaled, Vec4::splat(t_max)).bitmask()
    }

    /// The inputs of the cheap bound for `lane`, `[max |xᵢ|, max |yᵢ|, max |zᵢ|, max |p_zᵢ|]`,
    /// found in all lanes at once; `None` if any of the lane's sheared vertices or depths is
    /// not finite. For finite values SSE's `maxps` is `f32::max` (which the scalar bound uses),
    /// so the maxima are the scalar test's; only NaN is treated otherwise, and such lanes are
    /// left to the scalar test.
    #[inline(always)]
    fn maxima(&self, lane: usize) -> Option<[f32; 4]> {
        let max = |v: &[Vec4; 3]| v[0].abs().max(v[1].abs()).max(v[2].abs());
        let sum = |v: &[Vec4; 3]| v[0].abs() + v[1].abs() + v[2].abs();
        // A NaN or infinite value makes the sum NaN or infinite (as may an overflow, which
        // only sends a lane to the scalar test).
        let all = sum(&self.x) + sum(&self.y) + sum(&self.z) + sum(&self.p_z);
        if !all[lane].is_finite() {
            return None;
        }
        let m = [max(&self.x), max(&self.y), max(&self.z), max(&self.p_z)];
        Some(m.map(|v| v[lane]))
    }

    /// The rest of the scalar test for `lane` with `t_max`, from its values (see [`finish`]).
    #[inline(never)]
    pub(super) fn finish(&self, lane: usize, t_max: f32) -> Finish {
        let at = |v: &[Vec4; 3]| [v[0][lane], v[1][lane], v[2][lane]];
        finish(
            at(&self.e),
            self.det[lane],
            self.t_scaled[lane],
            t_max,
            self.maxima(lane),
        )
    }
}

/// The rest of the scalar watertight test with `t_max`, from one ray's and one triangle's values
/// (the edge functions `e`, `det`, `t_scaled`, and `maxima`, the inputs of the cheap bound as
/// [`LaneValues::maxima`] finds them, `None` if a value is not finite): the same f32 operations
/// in the same order, and the same cheap bound on the error of `t_scaled`. (Candidates reach
/// the bound nearly always, so `maxima` is found before it is known to be needed.)
#[inline(always)]
pub(super) fn finish(
    e: [f32; 3],
    det: f32,
    t_scaled: f32,
    t_max: f32,
    maxima: Option<[f32; 4]>,
) -> Finish {
    let (finite, maxima) = (maxima.is_some(), maxima.unwrap_or_default());
    let (hit, scalar, hit_values) = finish_lane(e, det, t_scaled, t_max, maxima, finite);
    if hit {
        Finish::Hit(hit_values)
    } else if scalar {
        Finish::Scalar
    } else {
        Finish::Miss
    }
}

/// [`finish`]'s decision without a branch, for one lane: whether it is a hit, whether the
/// scalar test must decide, and the hit's `t` and barycentrics (meaningful for a hit).
/// `finite` says whether `maxima` (the cheap bound's inputs) are finite.
///
/// In the scalar test's order: an edge function 0 goes to the scalar test before anything
/// else; then the scalar test's misses ([`watertight_rejects`], then `t ≥ t_max` after the
/// division); then non-finite inputs to the scalar test; then the cheap bound decides between
/// a hit and the scalar test.
#[inline(always)]
fn finish_lane(
    e: [f32; 3],
    det: f32,
    t_scaled: f32,
    t_max: f32,
    maxima: [f32; 4],
    finite: bool,
) -> (bool, bool, PrimHit) {
    let [u, v, w] = e;
    let edge = u == 0.0 || v == 0.0 || w == 0.0;
    let inv_det = 1.0 / det;
    let t = t_scaled * inv_det;
    let miss = watertight_rejects(e, det, t_scaled, t_max) || t >= t_max;
    let bound = t_scaled_error_from_maxima(maxima, e);
    let decided = finite && f64::from(t_scaled).abs() > bound;
    let hit = PrimHit {
        t,
        b1: v * inv_det,
        b2: w * inv_det,
    };
    (!edge && !miss && decided, edge || (!miss && !decided), hit)
}

/// [`finish`] in `W` lanes at once ([`finish_lane`] lane by lane): lane `l`'s answer from `e[_][l]`, `det[l]`,
/// `t_scaled[l]`, `t_max[l]` and `maxima[_][l]` (bit `l` of `finite` set where they are finite,
/// as `finish` gets `Some(maxima)`). The same decisions and the same bits as `finish` in every
/// lane, computed in loops without branches, which vectorise (the cheap bound in f64 lanes).
#[derive(Debug)]
pub(super) struct LaneFinish<const W: usize> {
    /// The lanes whose answer is [`Finish::Hit`], with `t`, `b1` and `b2`.
    pub hit: u32,
    /// The lanes whose answer is [`Finish::Scalar`]; the others' is [`Finish::Miss`].
    pub scalar: u32,
    pub t: [f32; W],
    pub b1: [f32; W],
    pub b2: [f32; W],
}

/// See [`LaneFinish`].
#[inline(always)]
pub(super) fn finish_lanes<const W: usize>(
    e: &[[f32; W]; 3],
    det: &[f32; W],
    t_scaled: &[f32; W],
    t_max: &[f32; W],
    maxima: &[[f32; W]; 4],
    finite: u32,
) -> LaneFinish<W> {
    let mut out = LaneFinish {
        hit: 0,
        scalar: 0,
        t: [0.0; W],
        b1: [0.0; W],
        b2: [0.0; W],
    };
    let mut hit = [false; W];
    let mut scalar = [false; W];
    for l in 0..W {
        let e = [e[0][l], e[1][l], e[2][l]];
        let m = [maxima[0][l], maxima[1][l], maxima[2][l], maxima[3][l]];
        let finite = (finite >> l) & 1 != 0;
        let (h, s, values) = finish_lane(e, det[l], t_scaled[l], t_max[l], m, finite);
        (hit[l], scalar[l]) = (h, s);
        out.t[l] = values.t;
        out.b1[l] = values.b1;
        out.b2[l] = values.b2;
    }
    for l in 0..W {
        out.hit |= u32::from(hit[l]) << l;
        out.scalar |= u32::from(scalar[l]) << l;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::{Primitive, Sphere};
    use glam::Vec3;
    use proptest::prelude::*;

    /// Checks every lane of a pack of `prims` against the scalar test: a lane the pack drops
    /// must be rejected by the scalar test, for `t_max` and for smaller `t_max`, and a
    /// candidate's finished answer must be the scalar one, bit for bit.
    /// What a BVH with refray's tests puts into a lane for `p`.
    fn lane_of(p: &Primitive) -> Option<&Triangle> {
        match p {
            Primitive::Triangle(t) => Some(t),
            _ => None,
        }
    }

    fn check(prims: &[Primitive], ray: &Ray, t_max: f32) -> Result<(), TestCaseError> {
        let pre = TriRay::new(ray.d);
        let pack = TriPack::new((0..).zip(prims.iter().map(lane_of)));
        let pr = PackRay::new(ray, &pre);
        let (m, values) = (pack.candidates(&pr, t_max), pack.values(&pr));
        let bits = |h: Option<PrimHit>| h.map(|h| [h.t, h.b1, h.b2].map(f32::to_bits));
        for (lane, prim) in prims.iter().enumerate() {
            // The lane gives back the primitive.
            prop_assert_eq!(pack.id(lane), lane as u32);
            match (pack.lane(lane), prim) {
                (Lane::Triangle(t), Primitive::Triangle(p)) => {
                    let b = |p: [Vec3; 3]| p.map(|v| v.to_array().map(f32::to_bits));
                    prop_assert_eq!(b(t.p), b(p.p));
                }
                (Lane::Other, Primitive::Triangle(_)) | (Lane::Triangle(_), _) => {
                    prop_assert!(false, "lane {} of the wrong kind", lane);
                }
                (Lane::Other, _) => {}
            }
            let smaller = [t_max, crate::ray::next_float_down(t_max), 0.5 * t_max];
            if m & (1 << lane) == 0 {
                for tm in smaller {
                    let hit = prim.intersect(ray, &pre, tm);
                    prop_assert!(
                        hit.is_none(),
                        "lane {lane} dropped: {prim:?} {ray:?} {hit:?}"
                    );
                }
            } else if let Lane::Triangle(_) = pack.lane(lane) {
                for tm in smaller {
                    let scalar = prim.intersect(ray, &pre, tm);
                    match values.finish(lane, tm) {
                        Finish::Hit(h) => prop_assert_eq!(bits(Some(h)), bits(scalar)),
                        Finish::Miss => prop_assert!(scalar.is_none()),
                        Finish::Scalar => {}
                    }
                }
            }
        }
        // Missing lanes are NaN, so always candidates (the caller masks them).
        prop_assert_eq!(m >> prims.len(), (1 << (4 - prims.len())) - 1);
        Ok(())
    }

    fn point() -> impl Strategy<Value = Vec3> {
        proptest::array::uniform3(-1.0f32..1.0).prop_map(Vec3::from)
    }

    /// A triangle at scale 10^e around `c`: random, degenerate (two or three equal vertices,
    /// collinear) or axis-aligned.
    fn triangle(c: Vec3, scale: f32) -> impl Strategy<Value = Primitive> {
        (0u8..6, point(), point(), point(), -3.0f32..0.0).prop_map(move |(kind, a, b, d, e)| {
            let s = scale * 10f32.powf(e);
            let (a, b, d) = (c + a * s, c + b * s, c + d * s);
            let p = match kind {
                0 => [a, a, b],
                1 => [a, a, a],
                2 => [a, b, a + 0.5 * (b - a)],
                3 => [a, Vec3::new(b.x, a.y, b.z), Vec3::new(d.x, a.y, d.z)],
                _ => [a, b, d],
            };
            Primitive::Triangle(Triangle { p })
        })
    }

    proptest! {
        #![proptest_config(crate::testing::proptest_config(20_000))]

        /// Random triangles and rays at scales 1e-4 to 1e6, aimed at a vertex, an edge point,
        /// an interior point or anywhere.
        #[test]
        fn dropped_lanes_are_scalar_misses(
            scale_exp in -4.0f32..6.0,
            offset in point(),
            offset_exp in -4.0f32..6.0,
            tris in proptest::collection::vec(triangle(Vec3::ZERO, 1.0), 1..=4),
            sphere_lane in proptest::option::of(0usize..4),
            aim in (0u8..4, 0usize..4, 0.0f32..1.0, 0.0f32..1.0),
            o in point(),
            dir in point(),
            t_frac in prop_oneof![Just(f32::INFINITY), Just(1.0f32), 0.0f32..2.0],
        ) {
            let s = 10f32.powf(scale_exp);
            let c = offset * 10f32.powf(offset_exp);
            let mut prims: Vec<Primitive> = tris
                .into_iter()
                .map(|p| match p {
                    Primitive::Triangle(t) => Primitive::Triangle(Triangle {
                        p: t.p.map(|v| c + v * s),
                    }),
                    p => p,
                })
                .collect();
            if let Some(l) = sphere_lane.filter(|&l| l < prims.len()) {
                prims[l] = Primitive::Sphere(Sphere { center: c, radius: s });
            }
            let (kind, which, f, g) = aim;
            let Primitive::Triangle(t) = prims[which % prims.len()] else { return Ok(()) };
            let target = match kind {
                0 => t.p[which % 3],
                1 => t.p[0] + f * (t.p[1] - t.p[0]),
                2 => (1.0 - f - g).max(0.0) * t.p[0] + f * t.p[1] + g * t.p[2],
                _ => c + dir * s,
            };
            let origin = c + o * (3.0 * s);
            let d = match (target - origin).try_normalize() {
                Some(d) if kind < 3 => d,
                _ => match dir.try_normalize() { Some(d) => d, None => return Ok(()) },
            };
            let ray = Ray::new(origin, d);
            let pre = TriRay::new(d);
            let t_max = match prims[which % prims.len()].intersect(&ray, &pre, f32::INFINITY) {
                Some(h) if t_frac.is_finite() => h.t * t_frac,
                _ => f32::INFINITY,
            };
            check(&prims, &ray, t_max)?;
        }

        /// Rays along the shared edges and through the shared vertex of a fan of triangles.
        #[test]
        fn rays_through_shared_edges_and_vertices(
            scale_exp in -4.0f32..6.0,
            fan in proptest::array::uniform4(point()),
            centre in point(),
            o in point(),
            f in 0.0f32..1.0,
            edge in 0usize..4,
        ) {
            let s = 10f32.powf(scale_exp);
            let hub = centre * s;
            let rim = fan.map(|v| hub + v * s);
            let prims: Vec<Primitive> = (0..4)
                .map(|i| Primitive::Triangle(Triangle { p: [hub, rim[i], rim[(i + 1) % 4]] }))
                .collect();
            let origin = hub + o * (3.0 * s);
            for target in [hub, hub + f * (rim[edge] - hub), rim[edge]] {
                if let Some(d) = (target - origin).try_normalize() {
                    let ray = Ray::new(origin, d);
                    check(&prims, &ray, f32::INFINITY)?;
                    check(&prims, &ray, (target - origin).length())?;
                }
            }
        }
    }

    #[test]
    fn non_triangles_and_missing_lanes_are_candidates() {
        let sphere = Primitive::Sphere(Sphere {
            center: Vec3::new(0.0, 0.0, 5.0),
            radius: 1.0,
        });
        let tri = Primitive::Triangle(Triangle {
            p: [
                Vec3::new(10.0, 10.0, 1.0),
                Vec3::new(11.0, 10.0, 1.0),
                Vec3::new(10.0, 11.0, 1.0),
            ],
        });
        let ray = Ray::new(Vec3::ZERO, Vec3::Z);
        let pre = TriRay::new(ray.d);
        let pack = TriPack::new([(3, lane_of(&tri)), (7, lane_of(&sphere))]);
        assert!(matches!(pack.lane(0), Lane::Triangle(_)) && matches!(pack.lane(1), Lane::Other));
        assert_eq!(
            [pack.id(0), pack.id(1), pack.id(2), pack.id(3)],
            [3, 7, 3, 3]
        );
        // The sphere and the two missing lanes are candidates; the triangle is missed.
        let pr = PackRay::new(&ray, &pre);
        assert_eq!(pack.candidates(&pr, f32::INFINITY), 0b1110);
        assert!(!pack.all_other());
        // A pack of other primitives only is all NaN lanes.
        let others = TriPack::new([(7, lane_of(&sphere)), (8, lane_of(&sphere))]);
        assert!(others.all_other());
        assert_eq!(others.candidates(&pr, f32::INFINITY), 0b1111);
    }
}

#[cfg(test)]
mod lane_finish_tests {
    use super::*;
    use crate::testing::Rng;

    /// A value from a mix of magnitudes, signs and special cases.
    fn value(rng: &mut Rng) -> f32 {
        let special = [
            0.0,
            -0.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            f32::MIN_POSITIVE,
        ];
        match rng.below(10) {
            0 => special[rng.below(special.len())],
            1..=3 => rng.range_f32(-1.0, 1.0) * 1e-6,
            _ => rng.range_f32(-2.0, 2.0) * 10f32.powf(rng.range_f32(-3.0, 3.0)),
        }
    }

    /// Every lane of `finish_lanes` gives `finish`'s answer, with the hit's bits.
    #[test]
    fn finish_lanes_is_finish_in_every_lane() {
        const W: usize = 16;
        let mut rng = Rng::new(11);
        let (mut hits, mut scalars, mut misses) = (0, 0, 0);
        for _ in 0..4000 {
            let mut e = [[0.0; W]; 3];
            let (mut det, mut ts, mut tm) = ([0.0; W], [0.0; W], [0.0; W]);
            let mut maxima = [[0.0; W]; 4];
            let mut finite = 0u32;
            for l in 0..W {
                // Mostly consistent signs (a hit), sometimes anything.
                let sign = if rng.below(2) == 0 { 1.0 } else { -1.0 };
                for ek in &mut e {
                    ek[l] = if rng.below(4) == 0 {
                        value(&mut rng)
                    } else {
                        sign * rng.range_f32(1e-3, 1.0)
                    };
                }
                det[l] = if rng.below(8) == 0 {
                    value(&mut rng)
                } else {
                    (e[0][l] + e[1][l]) + e[2][l]
                };
                ts[l] = if rng.below(8) == 0 {
                    value(&mut rng)
                } else {
                    det[l] * rng.range_f32(-0.5, 3.0) * 10f32.powf(rng.range_f32(-8.0, 1.0))
                };
                tm[l] = if rng.below(6) == 0 {
                    f32::INFINITY
                } else {
                    rng.range_f32(0.0, 4.0)
                };
                for m in &mut maxima {
                    m[l] = value(&mut rng).abs().max(rng.range_f32(0.0, 10.0));
                }
                if rng.below(10) != 0 {
                    finite |= 1 << l;
                }
            }
            let lanes = finish_lanes(&e, &det, &ts, &tm, &maxima, finite);
            for l in 0..W {
                let m = (finite >> l & 1 != 0)
                    .then(|| [maxima[0][l], maxima[1][l], maxima[2][l], maxima[3][l]]);
                let one = finish([e[0][l], e[1][l], e[2][l]], det[l], ts[l], tm[l], m);
                let (hit, scalar) = (lanes.hit >> l & 1 != 0, lanes.scalar >> l & 1 != 0);
                match one {
                    Finish::Hit(h) => {
                        hits += 1;
                        assert!(hit && !scalar, "lane {l}: {one:?}");
                        let bits = |v: [f32; 3]| v.map(f32::to_bits);
                        assert_eq!(
                            bits([lanes.t[l], lanes.b1[l], lanes.b2[l]]),
                            bits([h.t, h.b1, h.b2])
                        );
                    }
                    Finish::Scalar => {
                        scalars += 1;
                        assert!(scalar && !hit, "lane {l}: {one:?}");
                    }
                    Finish::Miss => {
                        misses += 1;
                        assert!(!scalar && !hit, "lane {l}: {one:?}");
                    }
                }
            }
        }
        // Each answer is exercised.
        assert!(
            hits > 1000 && scalars > 1000 && misses > 1000,
            "{hits} {scalars} {misses}"
        );
    }
}
