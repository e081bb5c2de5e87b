//! Packet traversal: up to `W` rays go down the tree together, one ray per SIMD lane.
//!
//! Rays that start close together in similar directions (the camera samples of one pixel, the
//! shadow rays of neighbouring hits towards one light) visit nearly the same nodes, so a node's
//! boxes and a leaf's triangles are loaded once for the whole packet and tested in all its
//! lanes at once. What a lane decides is the scalar traversal's decision for that ray, by the
//! same f32 operations in the same order, on the lanes of [`crate::simd::Lanes`] (8 or 16 wide,
//! per SIMD level; each operation is one IEEE operation per lane):
//!
//! - the per-ray constants are the scalar ones: `1/d` and its sign bit for the slab test, and
//!   the watertight test's axis permutation and shear made by `TriRay::new`'s comparisons and
//!   divisions in lanes (`tests` checks them lane by lane at every level);
//! - a box is entered by a lane exactly when the scalar `RayBoxes::hits` enters it with the
//!   lane's current nearest `t`, and a pushed entry is dropped for the lanes whose nearest hit
//!   found since lies before it (as the scalar pop does);
//! - a triangle is dropped for a lane only where the scalar watertight test certainly rejects
//!   it (the filter of `super::super::packed`, with the triangle broadcast and the ray's axis
//!   permutation selected per lane, or once for a packet whose rays share it); every
//!   candidate left is finished from its lane's values by `packed::finish`, the scalar code
//!   that finishes a pack's candidates (and by [`Triangle::intersect`] itself where that takes
//!   a rare path), and every other primitive is decided by its scalar test;
//! - the nearest hit keeps the lowest id on an exact tie, by the scalar rule.
//!
//! So each lane reports the scalar traversal's hit, bit for bit, which is brute force's; the
//! packet only changes how often a node is loaded. A lane's traversal goes on through every
//! node some other lane enters, and its decisions there are still exact, so divergent packets
//! cost time, never a different answer.

// Index loops throughout, and no closures in the kernels: a closure is a function of its own,
// compiled without the target features of the level it is called from.
#![allow(clippy::needless_range_loop)]

use super::{Bvh, ChildRef, EXIT_SLACK, LEAF_BIT, Node4, leaf_parts, pack_lanes};
use crate::accel::packed::{Finish, LaneFinish, TriPack, finish, finish_lanes};
use crate::accel::{Hit, HitLanes, PrimitiveTests, replays_robust};
use crate::ray::{RaySlice, next_float_up};
use crate::shape::{
    PrimHit, Primitive, Sphere, TriAxes, TriRay, sphere_hit, tri_ray_lanes, watertight_depth,
    watertight_edges, watertight_may_hit, watertight_shear,
};
use crate::simd::{Lanes, V};

/// A set of lanes: bit `l` for lane `l`.
type Mask = u32;

/// A packet whose directions lie in this many octants or more is traced one ray at a time in a
/// big tree (see `Bvh::scattered_stack`). A render's packets seldom do: its bounces are grouped
/// by octant before they are cut into packets (a packet spans two or three octants only where
/// it joins small groups), camera rays fan out from one point, and a light's shadow rays from
/// neighbouring hits converge on it. 16 (or 8) random directions almost never fall in fewer
/// than four octants.
const SCATTERED_OCTANTS: u32 = 4;

/// Up to `W` rays prepared for the slab test, one per lane of `S`.
struct Packet<const W: usize, S: Lanes<W>> {
    /// The lanes holding a ray that is finite (the others are never active).
    all: Mask,
    o: [S::F; 3],
    d: [S::F; 3],
    inv_d: [S::F; 3],
    /// The lanes whose reciprocal direction has its sign bit set (the box's max is entered).
    neg: [S::M; 3],
}

/// The watertight triangle test's per-ray constants of a [`Packet`]'s lanes, made when the
/// packet first reaches a leaf (most shadow packets never do).
struct TriLanes<const W: usize, S: Lanes<W>> {
    /// For each of the watertight test's axes `kx`, `ky`, `kz`: the lanes where it is x, and
    /// those where it is y (else z).
    k_is_x: [S::M; 3],
    k_is_y: [S::M; 3],
    /// The same as lane bits, `[is x, is y][axis]`.
    k_bits: [[u32; 3]; 2],
    /// The shear `[sx, sy, sz]` of each lane, in lanes and as arrays.
    s: [S::F; 3],
    s_lanes: [[f32; W]; 3],
    /// The axes `[kx, ky, kz]` if every ray's are the same (a coherent packet), with the
    /// origins in that order: then a triangle's vertices need no selection per lane.
    uniform: Option<[usize; 3]>,
    o: [S::F; 3],
    o_k: [S::F; 3],
}

/// How many octants the directions of `rays` lie in (by the sign bit of each coordinate).
#[inline(always)]
fn octants(rays: RaySlice<'_>) -> u32 {
    let mut seen = 0u8;
    for l in 0..rays.len() {
        let mut o = 0;
        for a in 0..3 {
            o |= usize::from(rays.d[a][l].is_sign_negative()) << a;
        }
        seen |= 1 << o;
    }
    seen.count_ones()
}

/// A slice of exactly `W` floats as an array.
#[inline(always)]
fn lane_array<const W: usize>(v: &[f32]) -> &[f32; W] {
    v.try_into().expect("a full packet's W lanes")
}

/// `v` in the first lanes of `W`, zeros after: for a full packet a copy of known size, kept in
/// registers (a copy of a slice's length is a call to `memcpy`).
#[inline(always)]
fn padded<const W: usize>(v: &[f32]) -> [f32; W] {
    match <&[f32; W]>::try_from(v) {
        Ok(full) => *full,
        Err(_) => {
            let mut out = [0.0; W];
            out[..v.len()].copy_from_slice(v);
            out
        }
    }
}

impl<const W: usize, S: Lanes<W>> Packet<W, S> {
    #[inline(always)]
    fn new(rays: RaySlice<'_>) -> Self {
        debug_assert!(!rays.is_empty() && rays.len() <= W);
        // No closures here or below: a closure is a function of its own, compiled without the
        // caller's target features.
        let (o, d) = if rays.len() == W {
            // A full packet: each coordinate is loaded whole.
            let mut o = [S::splat(0.0); 3];
            let mut d = o;
            for a in 0..3 {
                o[a] = S::load(lane_array(rays.o[a]));
                d[a] = S::load(lane_array(rays.d[a]));
            }
            (o, d)
        } else {
            // Unused lanes get the direction +z, which every step below handles like any
            // other.
            let mut oa = [[0.0; W]; 3];
            let mut da = [[0.0; W]; 3];
            da[2] = [1.0; W];
            let (mut o, mut d) = ([S::splat(0.0); 3], [S::splat(0.0); 3]);
            // Lane by lane (which LLVM keeps in registers), not a copy of the slices (a
            // call whose stores the loads would wait for).
            for l in 0..W {
                if l < rays.len() {
                    for a in 0..3 {
                        oa[a][l] = rays.o[a][l];
                        da[a][l] = rays.d[a][l];
                    }
                }
            }
            for a in 0..3 {
                o[a] = S::load(&oa[a]);
                d[a] = S::load(&da[a]);
            }
            (o, d)
        };
        // The lanes whose ray is finite (`Ray::is_finite`): the others take part in nothing
        // and report no hit, as the scalar traversal answers for them.
        let max = S::splat(f32::MAX);
        let mut finite = S::mask(u32::MAX);
        for a in 0..3 {
            finite = S::and(finite, S::le(S::abs(o[a]), max));
            finite = S::and(finite, S::le(S::abs(d[a]), max));
        }
        let one = S::splat(1.0);
        // As `RayBoxes::new`: 1/d and its sign bit.
        let inv_d = [S::div(one, d[0]), S::div(one, d[1]), S::div(one, d[2])];
        let neg = [
            S::mask(S::sign_bits(inv_d[0])),
            S::mask(S::sign_bits(inv_d[1])),
            S::mask(S::sign_bits(inv_d[2])),
        ];
        Self {
            all: ((1 << rays.len()) - 1) & S::bits(finite),
            o,
            d,
            inv_d,
            neg,
        }
    }

    /// The lanes of `active` whose ray enters child `c` of a node with boxes `bounds` at some
    /// t in `[0, t_best]` by the scalar slab test (`RayBoxes::hits`), and each lane's entry
    /// distance.
    #[inline(always)]
    fn enters(&self, node: &Node4, c: usize, t_best: S::F, active: Mask) -> (Mask, S::F) {
        let mut t0 = S::splat(0.0);
        let mut t1 = S::splat(f32::INFINITY);
        for a in 0..3 {
            // `(near − o) · (1/d)` and `(far − o) · (1/d)`: both planes' distances, then the
            // lane's choice between them.
            let (lo, hi) = (node.bounds[0][a].as_ref()[c], node.bounds[1][a].as_ref()[c]);
            let t_lo = S::mul(S::sub(S::splat(lo), self.o[a]), self.inv_d[a]);
            let t_hi = S::mul(S::sub(S::splat(hi), self.o[a]), self.inv_d[a]);
            let t_in = S::select(self.neg[a], t_hi, t_lo);
            let t_out = S::select(self.neg[a], t_lo, t_hi);
            // NaN (the ray lies in a slab plane) leaves t0, t1 unchanged.
            t0 = S::max_or_second(t_in, t0);
            t1 = S::min_or_second(t_out, t1);
        }
        let limit = S::mul(S::min_or_second(t1, t_best), S::splat(EXIT_SLACK));
        (S::bits(S::le(t0, limit)) & active, t0)
    }
}

impl<const W: usize, S: Lanes<W>> TriLanes<W, S> {
    #[inline(always)]
    fn new(p: &Packet<W, S>) -> Self {
        let all = p.all;
        let TriAxes { is_x, is_y, s } = tri_ray_lanes::<W, S>(p.d);
        let k_bits = [
            [S::bits(is_x[0]), S::bits(is_x[1]), S::bits(is_x[2])],
            [S::bits(is_y[0]), S::bits(is_y[1]), S::bits(is_y[2])],
        ];
        // The rays' axes, if they agree (checked on the lanes holding a ray).
        let mut uniform = Some([2; 3]);
        for j in 0..3 {
            let (x, y) = (k_bits[0][j] & all, k_bits[1][j] & all);
            let axis = if x == all {
                0
            } else if y == all {
                1
            } else if x == 0 && y == 0 {
                2
            } else {
                uniform = None;
                break;
            };
            if let Some(k) = &mut uniform {
                k[j] = axis;
            }
        }
        let o = p.o;
        let o_k = match uniform {
            Some(k) => [o[k[0]], o[k[1]], o[k[2]]],
            None => o,
        };
        Self {
            k_is_x: is_x,
            k_is_y: is_y,
            k_bits,
            s,
            s_lanes: [S::store(s[0]), S::store(s[1]), S::store(s[2])],
            uniform,
            o,
            o_k,
        }
    }

    /// The watertight test's per-ray constants of lane `l`: [`TriRay::new`]'s, bit for bit.
    #[inline(always)]
    fn pre(&self, l: usize) -> TriRay {
        let k = match self.uniform {
            Some(k) => k,
            None => {
                // 0 for x, 1 for y, else 2 (a lane's axis is at most one of x and y).
                let mut k = [2; 3];
                for j in 0..3 {
                    let (x, y) = ((self.k_bits[0][j] >> l) & 1, (self.k_bits[1][j] >> l) & 1);
                    k[j] = (2 - 2 * x - y) as usize;
                }
                k
            }
        };
        let s = [self.s_lanes[0][l], self.s_lanes[1][l], self.s_lanes[2][l]];
        TriRay::from_parts(k, s)
    }

    /// Vertex `v` of `tri` relative to each lane's origin, in the lane's axes `(kx, ky, kz)`:
    /// `(p − o).to_array()[k]` of the scalar test.
    #[inline(always)]
    fn rel(&self, pack: &TriPack, q: usize, v: usize) -> (S::F, S::F, S::F) {
        if let Some(k) = self.uniform {
            // The same values: the axes chosen before the subtraction instead of after.
            return (
                S::sub(S::splat(pack.coord(v, k[0], q)), self.o_k[0]),
                S::sub(S::splat(pack.coord(v, k[1], q)), self.o_k[1]),
                S::sub(S::splat(pack.coord(v, k[2], q)), self.o_k[2]),
            );
        }
        let r = [
            S::sub(S::splat(pack.coord(v, 0, q)), self.o[0]),
            S::sub(S::splat(pack.coord(v, 1, q)), self.o[1]),
            S::sub(S::splat(pack.coord(v, 2, q)), self.o[2]),
        ];
        (self.pick(&r, 0), self.pick(&r, 1), self.pick(&r, 2))
    }

    /// `r[k_j]` per lane.
    #[inline(always)]
    fn pick(&self, r: &[S::F; 3], j: usize) -> S::F {
        S::select(self.k_is_x[j], r[0], S::select(self.k_is_y[j], r[1], r[2]))
    }

    /// The lanes of `active` for which the scalar watertight test of triangle `q` of `pack`
    /// with the lane's `t_max` may report a hit; it certainly reports none for the others (the
    /// rejections of `packed::LaneValues::candidates`, on the same values). With them, if there
    /// are any, the test's values in every lane, to finish the candidates with.
    #[inline(always)]
    fn triangle_candidates(
        &self,
        pack: &TriPack,
        q: usize,
        t_max: S::F,
        active: Mask,
    ) -> (Mask, Option<TriValues<W>>) {
        let zero = S::splat(0.0);
        let (a, b, c) = (
            self.rel(pack, q, 0),
            self.rel(pack, q, 1),
            self.rel(pack, q, 2),
        );
        let [sx, sy, sz] = self.s.map(V::<W, S>);
        let rel = [[a.0, a.1, a.2], [b.0, b.1, b.2], [c.0, c.1, c.2]].map(|r| r.map(V::<W, S>));
        let (x, y) = watertight_shear(rel, sx, sy);
        let e = watertight_edges(x, y);
        let p_z = [rel[0][2], rel[1][2], rel[2][2]];
        let (det, z, t_scaled) = watertight_depth(e, p_z, sz);
        let may_hit = watertight_may_hit(e, det, t_scaled, V(t_max));
        let cand = S::bits(may_hit.0) & active;
        if cand == 0 {
            return (0, None);
        }
        let ([ax, bx, cx], [ay, by, cy], [az, bz, cz]) =
            (x.map(|v| v.0), y.map(|v| v.0), z.map(|v| v.0));
        let [u, v, w] = e.map(|v| v.0);
        let (det, t_scaled) = (det.0, t_scaled.0);
        // The cheap bound's inputs, as `LaneValues::maxima` finds them: the largest magnitudes
        // (exact, and for finite values `maxps` is `f32::max`), and whether all are finite
        // (their sum, in the same order).
        let groups = [[ax, bx, cx], [ay, by, cy], [az, bz, cz], [a.2, b.2, c.2]];
        let mut maxima = [[0.0; W]; 4];
        let mut sum = zero;
        for (g, v) in groups.iter().enumerate() {
            let m = [S::abs(v[0]), S::abs(v[1]), S::abs(v[2])];
            maxima[g] = S::store(S::max_or_second(S::max_or_second(m[0], m[1]), m[2]));
            sum = S::add(sum, S::add(S::add(m[0], m[1]), m[2]));
        }
        let values = TriValues {
            e: [S::store(u), S::store(v), S::store(w)],
            det: S::store(det),
            t_scaled: S::store(t_scaled),
            maxima,
            finite: S::bits(S::le(sum, S::splat(f32::MAX))),
        };
        (cand, Some(values))
    }
}

/// The scalar watertight test's values of one triangle in each lane of a packet: the edge
/// functions, `det`, `t_scaled`, the cheap bound's inputs, and the lanes where they are finite.
struct TriValues<const W: usize> {
    e: [[f32; W]; 3],
    det: [f32; W],
    t_scaled: [f32; W],
    maxima: [[f32; W]; 4],
    finite: Mask,
}

impl<const W: usize> TriValues<W> {
    /// The rest of the scalar test in lane `l` with `t_max` ([`finish`]).
    #[inline(always)]
    fn finish(&self, l: usize, t_max: f32) -> Finish {
        let maxima = if self.finite & (1 << l) != 0 {
            Some([
                self.maxima[0][l],
                self.maxima[1][l],
                self.maxima[2][l],
                self.maxima[3][l],
            ])
        } else {
            None
        };
        let e = [self.e[0][l], self.e[1][l], self.e[2][l]];
        finish(e, self.det[l], self.t_scaled[l], t_max, maxima)
    }
}

impl<const W: usize> TriValues<W> {
    /// [`TriValues::finish`] in every lane at once ([`finish_lanes`]), lane `l` with
    /// `t_max[l]`.
    #[inline(always)]
    fn finish_lanes(&self, t_max: &[f32; W]) -> LaneFinish<W> {
        finish_lanes(
            &self.e,
            &self.det,
            &self.t_scaled,
            t_max,
            &self.maxima,
            self.finite,
        )
    }
}

/// Each lane's nearest hit so far in a closest-hit packet, lane by lane in arrays so that a
/// triangle's hits in many lanes are kept together.
struct Best<const W: usize> {
    /// The primitive hit, or [`Best::NONE`].
    prim: [u32; W],
    /// The hit's `t`, `t_max` while there is none; and one ulp above it (triangles are
    /// filtered with the latter), also `t_max` while there is none.
    t: [f32; W],
    up: [f32; W],
    b1: [f32; W],
    b2: [f32; W],
}

impl<const W: usize> Best<W> {
    /// No hit yet: above every primitive id.
    const NONE: u32 = u32::MAX;

    #[inline(always)]
    fn new(t_max: &[f32]) -> Self {
        let t = padded::<W>(t_max);
        Self {
            prim: [Self::NONE; W],
            t,
            up: t,
            b1: [0.0; W],
            b2: [0.0; W],
        }
    }

    /// The `t_max` lane `l` tests primitive `id` with: a primitive of lower index than the
    /// best one may replace it at the same t (the scalar traversal's tie rule), the others
    /// only nearer; while there is no hit, `t_max` (which `t` and `up` both hold then).
    #[inline(always)]
    fn lane_t_max(&self, l: usize, id: u32) -> f32 {
        if id < self.prim[l] {
            self.up[l]
        } else {
            self.t[l]
        }
    }

    /// [`Best::lane_t_max`] in every lane.
    #[inline(always)]
    fn t_max(&self, id: u32) -> [f32; W] {
        let mut tm = [0.0; W];
        for l in 0..W {
            tm[l] = self.lane_t_max(l, id);
        }
        tm
    }

    /// A hit of primitive `id` in lane `l`.
    #[inline(always)]
    fn set(&mut self, l: usize, id: u32, h: PrimHit) {
        (self.prim[l], self.t[l], self.b1[l], self.b2[l]) = (id, h.t, h.b1, h.b2);
        self.up[l] = next_float_up(h.t);
    }

    /// Hits of primitive `id` in the lanes `m`, lane `l` at `t[l]` with barycentrics
    /// `(b1[l], b2[l])`.
    #[inline(always)]
    fn set_lanes(&mut self, m: Mask, id: u32, t: &[f32; W], b1: &[f32; W], b2: &[f32; W]) {
        for l in 0..W {
            let on = m >> l & 1 != 0;
            let up = next_float_up(t[l]);
            self.prim[l] = if on { id } else { self.prim[l] };
            self.t[l] = if on { t[l] } else { self.t[l] };
            self.up[l] = if on { up } else { self.up[l] };
            self.b1[l] = if on { b1[l] } else { self.b1[l] };
            self.b2[l] = if on { b2[l] } else { self.b2[l] };
        }
    }

    /// The hits of the first `out.len()` lanes.
    #[inline(always)]
    fn write(&self, out: &mut HitsOut<'_>) {
        match out {
            HitsOut::Options(out) => {
                for (l, o) in out.iter_mut().enumerate() {
                    *o = (self.prim[l] != Self::NONE).then_some(Hit {
                        prim: self.prim[l],
                        hit: PrimHit {
                            t: self.t[l],
                            b1: self.b1[l],
                            b2: self.b2[l],
                        },
                    });
                }
            }
            // `NONE` is `HitLanes::NONE`: the arrays are the answer as they stand.
            HitsOut::Lanes { prim, t, b1, b2 } => match (
                <&mut [u32; W]>::try_from(&mut **prim),
                <&mut [f32; W]>::try_from(&mut **t),
                <&mut [f32; W]>::try_from(&mut **b1),
                <&mut [f32; W]>::try_from(&mut **b2),
            ) {
                (Ok(prim), Ok(t), Ok(b1), Ok(b2)) => {
                    (*prim, *t, *b1, *b2) = (self.prim, self.t, self.b1, self.b2);
                }
                _ => {
                    let n = prim.len();
                    prim.copy_from_slice(&self.prim[..n]);
                    t.copy_from_slice(&self.t[..n]);
                    b1.copy_from_slice(&self.b1[..n]);
                    b2.copy_from_slice(&self.b2[..n]);
                }
            },
        }
    }
}

const _: () = assert!(Best::<1>::NONE == HitLanes::NONE);

/// Where a closest-hit query writes its answers: one `Option<Hit>` per ray, or the
/// coordinates of [`HitLanes`] (the packet's part of each array).
pub(super) enum HitsOut<'a> {
    Options(&'a mut [Option<Hit>]),
    Lanes {
        prim: &'a mut [u32],
        t: &'a mut [f32],
        b1: &'a mut [f32],
        b2: &'a mut [f32],
    },
}

impl HitsOut<'_> {
    /// The answers of rays `range`.
    #[inline(always)]
    fn part(&mut self, range: std::ops::Range<usize>) -> HitsOut<'_> {
        match self {
            HitsOut::Options(out) => HitsOut::Options(&mut out[range]),
            HitsOut::Lanes { prim, t, b1, b2 } => HitsOut::Lanes {
                prim: &mut prim[range.clone()],
                t: &mut t[range.clone()],
                b1: &mut b1[range.clone()],
                b2: &mut b2[range],
            },
        }
    }

    /// Sets ray `l`'s answer.
    #[inline(always)]
    fn set(&mut self, l: usize, hit: Option<Hit>) {
        match self {
            HitsOut::Options(out) => out[l] = hit,
            HitsOut::Lanes { prim, t, b1, b2 } => match hit {
                Some(h) => {
                    (prim[l], t[l], b1[l], b2[l]) = (h.prim, h.hit.t, h.hit.b1, h.hit.b2);
                }
                None => prim[l] = HitLanes::NONE,
            },
        }
    }
}

/// Candidates of one triangle (of a packet of `w` rays) from which on its lanes are finished
/// together ([`TriValues::finish_lanes`]) instead of one at a time: the same answers either
/// way. (A quarter of the lanes: 2 at 8 lanes was as fast as 3, and at 16 lanes 6 was at
/// least as fast as 2 or 3, within the noise of a shared machine.)
const fn lane_finish_min(w: usize) -> u32 {
    (w / 4) as u32
}

/// [`Sphere::intersect`] in every lane, lane `l` for ray `l` of `rays` with `t_max[l]`: the
/// lanes it reports a hit in (any lanes past the rays are unspecified) and each lane's `t`.
/// [`sphere_hit`] called lane by lane, which LLVM vectorises inside the SIMD dispatch.
#[inline(always)]
fn sphere_lanes<const W: usize>(
    sphere: &Sphere,
    rays: RaySlice<'_>,
    t_max: &[f32; W],
) -> (Mask, [f32; W]) {
    // Unused lanes repeat the last ray.
    let (mut o, mut d) = ([[0.0f64; W]; 3], [[0.0f64; W]; 3]);
    let last = rays.len() - 1;
    for a in 0..3 {
        for l in 0..W {
            o[a][l] = f64::from(rays.o[a][l.min(last)]);
            d[a][l] = f64::from(rays.d[a][l.min(last)]);
        }
    }
    let c = sphere.center.as_dvec3().to_array();
    let r = f64::from(sphere.radius);
    let mut hit = [false; W];
    let mut t_out = [0.0f32; W];
    for l in 0..W {
        let (o, d) = ([o[0][l], o[1][l], o[2][l]], [d[0][l], d[1][l], d[2][l]]);
        (hit[l], t_out[l]) = sphere_hit(o, d, c, r, f64::from(t_max[l]));
    }
    let mut mask = 0;
    for l in 0..W {
        mask |= Mask::from(hit[l]) << l;
    }
    (mask, t_out)
}

/// A pending subtree of a closest-hit traversal: the lanes that entered its box, and where.
type Entry<const W: usize> = (ChildRef, Mask, [f32; W]);

/// Pops the nearest pending subtree of a closest-hit traversal for the lanes whose nearest hit
/// so far (`t_best`) has not culled it, dropping those culled for all their lanes; `None` once
/// the stack is empty.
#[inline(always)]
fn pop_nearest<const W: usize, S: Lanes<W>>(
    stack: &[Entry<W>],
    sp: &mut usize,
    t_best: &[f32; W],
) -> Option<(ChildRef, Mask)> {
    let limit = S::mul(S::load(t_best), S::splat(EXIT_SLACK));
    while *sp > 0 {
        *sp -= 1;
        let (r, m, t_enter) = stack[*sp];
        let keep = S::bits(S::le(S::load(&t_enter), limit));
        if m & keep != 0 {
            return Some((r, m & keep));
        }
    }
    None
}

/// Iterates over the lanes of a mask, lowest first.
#[inline(always)]
fn lanes(mut m: Mask) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (m != 0).then(|| {
            let l = m.trailing_zeros() as usize;
            m &= m - 1;
            l
        })
    })
}

impl<T: PrimitiveTests> Bvh<T> {
    /// The sphere a packet tests in lanes ([`sphere_lanes`]), if primitive `id` (not a
    /// triangle of a pack) is one and the tests allow it.
    #[inline(always)]
    fn lane_sphere(&self, is_triangle: bool, id: u32) -> Option<&Sphere> {
        if is_triangle || !replays_robust::<T>() {
            return None;
        }
        match &self.prims[id as usize] {
            Primitive::Sphere(s) => Some(s),
            _ => None,
        }
    }

    /// The single-ray traversal's stack for the packets of `W` rays that are traced one ray
    /// at a time, or an empty one if none are.
    ///
    /// Rays that go many ways share few nodes: together, each packet would visit the union
    /// of their paths. Where that union can be larger than `W` paths apart (the tree has more
    /// nodes than `W` root-to-leaf paths hold), a packet whose rays span
    /// [`SCATTERED_OCTANTS`] octants or more is traced one ray at a time instead; in a
    /// smaller tree the union stays small.
    fn scattered_stack<E: Copy>(&self, w: usize, zero: E) -> Vec<E> {
        if self.nodes.len() > w * self.depth {
            vec![zero; self.stack_needed]
        } else {
            Vec::new()
        }
    }

    /// [`Bvh::intersect_packet`] over `rays` in packets of `W`.
    #[inline(always)]
    pub(super) fn intersect_packets<const W: usize, S: Lanes<W>>(
        &self,
        root: ChildRef,
        rays: RaySlice<'_>,
        t_max: &[f32],
        mut out: HitsOut<'_>,
    ) {
        // One traversal stack for all the packets: on the call stack for the common depths.
        let (mut small, mut heap);
        let stack: &mut [Entry<W>] = if self.stack_needed <= 16 {
            small = [(0, 0, [0.0; W]); 16];
            &mut small
        } else {
            heap = vec![(0, 0, [0.0; W]); self.stack_needed];
            &mut heap
        };
        let mut single = self.scattered_stack(W, (0, 0.0));
        // By index, not `RaySlice::chunks`, which measured 8 % slower on the seed room here.
        for (start, t_max) in (0..rays.len()).step_by(W).zip(t_max.chunks(W)) {
            let range = start..start + t_max.len();
            let mut out = out.part(range.clone());
            let rays = rays.range(range);
            self.intersect_packet::<W, S>(root, rays, t_max, &mut out, stack, &mut single);
        }
    }

    /// [`Bvh::occluded_packet`] over `rays` in packets of `W`.
    #[inline(always)]
    pub(super) fn occluded_packets<const W: usize, S: Lanes<W>>(
        &self,
        root: ChildRef,
        rays: RaySlice<'_>,
        t_max: &[f32],
        out: &mut [bool],
    ) {
        // One traversal stack for all the packets, as for closest hits.
        let (mut small, mut heap);
        let stack: &mut [(ChildRef, Mask)] = if self.stack_needed <= 64 {
            small = [(0, 0); 64];
            &mut small
        } else {
            heap = vec![(0, 0); self.stack_needed];
            &mut heap
        };
        let mut single = self.scattered_stack(W, 0);
        // By index, not `RaySlice::chunks`, which measured 8 % slower on the seed room here.
        for ((start, t_max), out) in (0..rays.len())
            .step_by(W)
            .zip(t_max.chunks(W))
            .zip(out.chunks_mut(W))
        {
            let rays = rays.range(start..start + t_max.len());
            self.occluded_packet::<W, S>(root, rays, t_max, out, stack, &mut single);
        }
    }

    /// Pushes the children of `node` that lanes of `active` enter with their nearest hit at
    /// `t_best` onto `stack` above `base` (`sp` entries so far), far to near by the entry of
    /// each one's first lane in; the number entered, and the last one with its lanes.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn push_entered<const W: usize, S: Lanes<W>>(
        &self,
        p: &Packet<W, S>,
        node: &Node4,
        t_best: S::F,
        active: Mask,
        stack: &mut [Entry<W>],
        sp: &mut usize,
        base: usize,
    ) -> (u32, (ChildRef, Mask)) {
        let mut entered = 0;
        let mut only = (0, 0);
        for c in 0..4 {
            if node.valid & (1 << c) == 0 {
                continue;
            }
            let (m, t0) = p.enters(node, c, t_best, active);
            let t0 = S::store(t0);
            if m == 0 {
                continue;
            }
            entered += 1;
            only = (node.child[c], m);
            self.prefetch_child(node.child[c]);
            let key = t0[m.trailing_zeros() as usize];
            let mut j = *sp;
            while j > base && {
                let (_, pm, pt) = &stack[j - 1];
                pt[pm.trailing_zeros() as usize] < key
            } {
                stack[j] = stack[j - 1];
                j -= 1;
            }
            stack[j] = (node.child[c], m, t0);
            *sp += 1;
        }
        (entered, only)
    }

    /// The nearest hits of up to `W` rays, `out[l]` for `rays[l]` with `t` in
    /// `(0, t_max[l])`: the scalar [`crate::accel::Intersector::intersect`]'s answers.
    #[inline(always)]
    pub(super) fn intersect_packet<const W: usize, S: Lanes<W>>(
        &self,
        root: ChildRef,
        rays: RaySlice<'_>,
        t_max: &[f32],
        out: &mut HitsOut<'_>,
        stack: &mut [Entry<W>],
        single: &mut [(ChildRef, f32)],
    ) {
        if !single.is_empty() && octants(rays) >= SCATTERED_OCTANTS {
            // Traced one ray at a time (see `Bvh::scattered_stack`).
            for l in 0..rays.len() {
                out.set(l, self.intersect_with(root, &rays.get(l), t_max[l], single));
            }
            return;
        }
        let p = Packet::<W, S>::new(rays);
        let tl = TriLanes::<W, S>::new(&p);
        let mut best = Best::<W>::new(t_max);
        if p.all == 0 {
            best.write(out);
            return;
        }
        let (mut cur, mut cur_mask, mut sp) = (root, p.all, 0);
        if self.pair {
            // The top level: both nodes' children entered are pushed, far to near in each;
            // then the pop below takes the nearest.
            let best_t_v = S::load(&best.t);
            for node in &self.nodes[root as usize..][..2] {
                self.push_entered::<W, S>(&p, node, best_t_v, p.all, stack, &mut sp, 0);
            }
            match pop_nearest::<W, S>(stack, &mut sp, &best.t) {
                Some(next) => (cur, cur_mask) = next,
                None => {
                    best.write(out);
                    return;
                }
            }
        }
        loop {
            if cur & LEAF_BIT == 0 {
                let node = &self.nodes[cur as usize];
                let best_t_v = S::load(&best.t);
                let base = sp;
                let (entered, only) =
                    self.push_entered::<W, S>(&p, node, best_t_v, cur_mask, stack, &mut sp, base);
                if entered == 1 {
                    // One child entered: go straight down.
                    sp = base;
                    (cur, cur_mask) = only;
                    continue;
                }
            } else {
                let (first, count) = leaf_parts(cur);
                for j in 0..count.div_ceil(4) {
                    let pack = &self.packs[first + j];
                    for q in lanes(pack_lanes(count, j)) {
                        let id = pack.id(q);
                        if let Some(sphere) = self.lane_sphere(pack.is_triangle(q), id) {
                            let tm = best.t_max(id);
                            let (hit, t) = sphere_lanes::<W>(sphere, rays, &tm);
                            best.set_lanes(cur_mask & hit, id, &t, &[0.0; W], &[0.0; W]);
                            continue;
                        }
                        let (cand, values) = if pack.is_triangle(q) {
                            tl.triangle_candidates(pack, q, S::load(&best.up), cur_mask)
                        } else {
                            (cur_mask, None)
                        };
                        if let Some(values) = &values
                            && cand.count_ones() >= lane_finish_min(W)
                        {
                            let tm = best.t_max(id);
                            let fin = values.finish_lanes(&tm);
                            best.set_lanes(cand & fin.hit, id, &fin.t, &fin.b1, &fin.b2);
                            for l in lanes(cand & fin.scalar) {
                                let tri = pack.triangle(q);
                                if let Some(h) = tri.intersect(&rays.get(l), &tl.pre(l), tm[l]) {
                                    best.set(l, id, h);
                                }
                            }
                            continue;
                        }
                        for l in lanes(cand) {
                            let tm = best.lane_t_max(l, id);
                            let ray = &rays.get(l);
                            let hit: Option<PrimHit> = match &values {
                                Some(values) => match values.finish(l, tm) {
                                    Finish::Hit(h) => Some(h),
                                    Finish::Miss => None,
                                    Finish::Scalar => {
                                        pack.triangle(q).intersect(ray, &tl.pre(l), tm)
                                    }
                                },
                                None => self.tests.intersect(
                                    &self.prims[id as usize],
                                    ray,
                                    &tl.pre(l),
                                    tm,
                                ),
                            };
                            if let Some(h) = hit {
                                best.set(l, id, h);
                            }
                        }
                    }
                }
            }
            // Pop the nearest pending child, for the lanes a nearer hit found since has not
            // culled it for.
            match pop_nearest::<W, S>(stack, &mut sp, &best.t) {
                Some(next) => (cur, cur_mask) = next,
                None => {
                    best.write(out);
                    return;
                }
            }
        }
    }

    /// Whether each of up to `W` rays is blocked with `t` in `(0, t_max[l])`: the
    /// scalar [`crate::accel::Intersector::occluded`]'s answers.
    #[inline(always)]
    pub(super) fn occluded_packet<const W: usize, S: Lanes<W>>(
        &self,
        root: ChildRef,
        rays: RaySlice<'_>,
        t_max: &[f32],
        out: &mut [bool],
        stack: &mut [(ChildRef, Mask)],
        single: &mut [ChildRef],
    ) {
        if !single.is_empty() && octants(rays) >= SCATTERED_OCTANTS {
            // Traced one ray at a time (see `Bvh::scattered_stack`).
            for (l, o) in out.iter_mut().enumerate() {
                *o = self.occluded_with(root, &rays.get(l), t_max[l], single);
            }
            return;
        }
        let p = Packet::<W, S>::new(rays);
        if p.all == 0 {
            out.fill(false);
            return;
        }
        // The triangle test's constants are made at the first leaf (most shadow packets reach
        // none).
        let mut tri_lanes: Option<TriLanes<W, S>> = None;
        let limit = padded::<W>(t_max);
        let limit_v = S::load(&limit);
        let mut blocked: Mask = 0;
        let (mut cur, mut cur_mask, mut sp) = (root, p.all, 0);
        if self.pair {
            // The top level: both nodes' children entered are pushed; then the pop below
            // takes the last.
            for node in &self.nodes[root as usize..][..2] {
                for c in 0..4 {
                    if node.valid & (1 << c) == 0 {
                        continue;
                    }
                    let (m, _) = p.enters(node, c, limit_v, p.all);
                    if m != 0 {
                        stack[sp] = (node.child[c], m);
                        self.prefetch_child(node.child[c]);
                        sp += 1;
                    }
                }
            }
            if sp == 0 {
                match <&mut [bool; W]>::try_from(&mut *out) {
                    Ok(out) => *out = [false; W],
                    Err(_) => out.fill(false),
                }
                return;
            }
            sp -= 1;
            (cur, cur_mask) = stack[sp];
        }
        'traverse: loop {
            if cur & LEAF_BIT == 0 {
                let node = &self.nodes[cur as usize];
                let mut next = None;
                for c in 0..4 {
                    if node.valid & (1 << c) == 0 {
                        continue;
                    }
                    let (m, _) = p.enters(node, c, limit_v, cur_mask);
                    if m == 0 {
                        continue;
                    }
                    // Down into the first child entered; the others are pushed.
                    if next.is_none() {
                        next = Some((node.child[c], m));
                    } else {
                        stack[sp] = (node.child[c], m);
                        self.prefetch_child(node.child[c]);
                        sp += 1;
                    }
                }
                if let Some(n) = next {
                    (cur, cur_mask) = n;
                    continue;
                }
            } else {
                let (first, count) = leaf_parts(cur);
                if tri_lanes.is_none() {
                    tri_lanes = Some(TriLanes::new(&p));
                }
                let tl = tri_lanes.as_ref().expect("made above");
                for j in 0..count.div_ceil(4) {
                    let pack = &self.packs[first + j];
                    for q in lanes(pack_lanes(count, j)) {
                        let open = cur_mask & !blocked;
                        if open == 0 {
                            break;
                        }
                        let id = pack.id(q);
                        if let Some(sphere) = self.lane_sphere(pack.is_triangle(q), id) {
                            let (hit, _) = sphere_lanes::<W>(sphere, rays, &limit);
                            blocked |= open & hit;
                            continue;
                        }
                        let (cand, values) = if pack.is_triangle(q) {
                            tl.triangle_candidates(pack, q, limit_v, open)
                        } else {
                            (open, None)
                        };
                        if let Some(values) = &values
                            && cand.count_ones() >= lane_finish_min(W)
                        {
                            let fin = values.finish_lanes(&limit);
                            blocked |= cand & fin.hit;
                            for l in lanes(cand & fin.scalar) {
                                let tri = pack.triangle(q);
                                if tri.intersect(&rays.get(l), &tl.pre(l), t_max[l]).is_some() {
                                    blocked |= 1 << l;
                                }
                            }
                            continue;
                        }
                        for l in lanes(cand) {
                            let ray = &rays.get(l);
                            let hit = match &values {
                                Some(values) => match values.finish(l, t_max[l]) {
                                    Finish::Hit(_) => true,
                                    Finish::Miss => false,
                                    Finish::Scalar => pack
                                        .triangle(q)
                                        .intersect(ray, &tl.pre(l), t_max[l])
                                        .is_some(),
                                },
                                None => self
                                    .tests
                                    .intersect(&self.prims[id as usize], ray, &tl.pre(l), t_max[l])
                                    .is_some(),
                            };
                            if hit {
                                blocked |= 1 << l;
                            }
                        }
                    }
                }
                if blocked == p.all {
                    break 'traverse;
                }
            }
            loop {
                if sp == 0 {
                    break 'traverse;
                }
                sp -= 1;
                let (r, m) = stack[sp];
                if m & !blocked != 0 {
                    (cur, cur_mask) = (r, m & !blocked);
                    break;
                }
            }
        }
        for (l, o) in out.iter_mut().enumerate() {
            *o = blocked & (1 << l) != 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ray::Ray;
    use crate::simd::{Level, Portable};
    use glam::Vec3;

    /// Directions where `TriRay::new`'s branches are decided by ties, zeros and signs.
    fn directions() -> Vec<Vec3> {
        let mut d = Vec::new();
        for x in [-1.0f32, -0.5, -0.0, 0.0, 0.5, 1.0] {
            for y in [-1.0f32, -0.0, 0.0, 0.5, 1.0] {
                for z in [-1.0f32, -0.5, -0.0, 0.0, 1.0] {
                    d.push(Vec3::new(x, y, z));
                }
            }
        }
        d.push(Vec3::new(f32::INFINITY, 1.0, 0.0));
        d.push(Vec3::new(1e-30, -1e-30, 1e-30));
        d
    }

    fn check<const W: usize, S: Lanes<W>>() {
        let rays: Vec<Ray> = directions()
            .into_iter()
            .map(|d| Ray::new(Vec3::new(0.5, -2.0, 3.0), d))
            .collect();
        let lanes: crate::ray::RayLanes = rays.iter().copied().collect();
        for (start, chunk) in (0..rays.len()).step_by(W).zip(rays.chunks(W)) {
            let p = Packet::<W, S>::new(lanes.slice().range(start..start + chunk.len()));
            let inv_d = [
                S::store(p.inv_d[0]),
                S::store(p.inv_d[1]),
                S::store(p.inv_d[2]),
            ];
            let neg = [S::bits(p.neg[0]), S::bits(p.neg[1]), S::bits(p.neg[2])];
            for (l, ray) in chunk.iter().enumerate() {
                let (want, got) = (TriRay::new(ray.d), TriLanes::new(&p).pre(l));
                assert_eq!(want.axes(), got.axes(), "axes of {:?}", ray.d);
                let bits = |s: [f32; 3]| s.map(f32::to_bits);
                assert_eq!(
                    bits(want.shear()),
                    bits(got.shear()),
                    "shear of {:?}",
                    ray.d
                );
                let inv = Vec3::ONE / ray.d;
                for a in 0..3 {
                    assert_eq!(inv_d[a][l].to_bits(), inv[a].to_bits());
                    assert_eq!(neg[a] & (1 << l) != 0, inv[a].is_sign_negative());
                }
            }
        }
    }

    /// Packets of `W` lanes of `S` against one ray at a time: closest hits (as options and as
    /// lanes) and occlusion, bit for bit, for coherent rays from a camera-like point (kept in
    /// packets), with finite `t_max` (shadow-like), and for special rays (NaN, ±∞, huge, tiny,
    /// zero directions). Run at 16 lanes in plain arrays, this checks on every CPU the packet
    /// code the AVX-512 level instantiates with the same width.
    fn packets_match_single_rays<const W: usize, S: Lanes<W>>() {
        use crate::accel::Intersector;
        let mut prims = crate::testing::noisy_torus(48, 24);
        prims.push(Primitive::Sphere(Sphere {
            center: Vec3::new(0.3, 0.2, 0.1),
            radius: 3.0,
        }));
        let bvh = super::super::Bvh::new(&prims);
        let root = bvh.root.expect("a tree");
        let mut rng = crate::testing::Rng::new(16);
        let eye = Vec3::new(0.4, 30.0, 0.3);
        let mut rays: Vec<(Ray, f32)> = (0..W * 40)
            .map(|i| {
                let (u, v) = ((i % 40) as f32 / 40.0, (i / 40) as f32 / (W as f32));
                let target = Vec3::new(28.0 * u - 14.0, 0.0, 14.0 - 28.0 * v);
                let t_max = if i % 3 == 0 {
                    0.9 + rng.range_f32(0.0, 2.0)
                } else {
                    f32::INFINITY
                };
                (Ray::new(eye, target - eye), t_max)
            })
            .collect();
        rays.extend(crate::testing::special_rays(
            &mut rng,
            Vec3::ZERO,
            1.0,
            W * 20,
        ));
        let lanes: crate::ray::RayLanes = rays.iter().map(|r| r.0).collect();
        let t_max: Vec<f32> = rays.iter().map(|r| r.1).collect();
        let mut hits = vec![None; rays.len()];
        bvh.intersect_packets::<W, S>(root, lanes.slice(), &t_max, HitsOut::Options(&mut hits));
        let mut out = crate::accel::HitLanes::default();
        out.resize(rays.len());
        bvh.intersect_packets::<W, S>(
            root,
            lanes.slice(),
            &t_max,
            HitsOut::Lanes {
                prim: &mut out.prim,
                t: &mut out.t,
                b1: &mut out.b1,
                b2: &mut out.b2,
            },
        );
        let mut blocked = vec![false; rays.len()];
        bvh.occluded_packets::<W, S>(root, lanes.slice(), &t_max, &mut blocked);
        let bits = |h: Option<Hit>| {
            h.map(|h| {
                (
                    h.prim,
                    h.hit.t.to_bits(),
                    h.hit.b1.to_bits(),
                    h.hit.b2.to_bits(),
                )
            })
        };
        let mut hit_count = 0;
        for (i, &(ray, t)) in rays.iter().enumerate() {
            let one = bvh.intersect(&ray, t);
            hit_count += usize::from(one.is_some());
            assert_eq!(bits(hits[i]), bits(one), "ray {i}: {ray:?}, t_max {t}");
            assert_eq!(bits(out.get(i)), bits(one), "ray {i} (lanes): {ray:?}");
            assert_eq!(
                blocked[i],
                bvh.occluded(&ray, t),
                "ray {i} occluded: {ray:?}"
            );
        }
        assert!(hit_count > rays.len() / 4, "{hit_count} of {}", rays.len());
    }

    #[test]
    fn packets_match_single_rays_at_every_width() {
        packets_match_single_rays::<8, Portable>();
        packets_match_single_rays::<16, Portable>();
        #[cfg(target_arch = "x86_64")]
        {
            packets_match_single_rays::<8, crate::simd::Sse2>();
            if Level::Avx2.is_available() {
                packets_match_single_rays::<8, crate::simd::Avx2>();
            }
            if Level::Avx512.is_available() {
                packets_match_single_rays::<16, crate::simd::Avx512>();
            }
        }
    }

    #[test]
    fn lane_constants_are_the_scalar_ones_at_every_level() {
        check::<8, Portable>();
        check::<16, Portable>();
        #[cfg(target_arch = "x86_64")]
        {
            check::<8, crate::simd::Sse2>();
            if Level::Avx2.is_available() {
                check::<8, crate::simd::Avx2>();
            }
            if Level::Avx512.is_available() {
                check::<16, crate::simd::Avx512>();
            }
        }
    }
}
