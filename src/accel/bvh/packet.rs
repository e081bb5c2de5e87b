//! Packet traversal: up to `W` rays go down the tree together, one ray per SIMD lane.
//!
//! Rays that start close together in similar directions (the camera samples of one pixel, the
//! shadow rays of neighbouring hits towards one light) visit nearly the same nodes, so a node's
//! boxes and a leaf's triangles are loaded once for the whole packet and tested in all its
//! lanes at once. What a lane decides is the scalar traversal's decision for that ray, by the
//! same f32 operations in the same order (lane loops over arrays, which the compiler turns into
//! vector instructions of whatever width the CPU offers; Rust never fuses or reorders them):
//!
//! - a box is entered by a lane exactly when the scalar `RayBoxes::hits` enters it with the
//!   lane's current nearest `t`, and a pushed entry is dropped for the lanes whose nearest hit
//!   found since lies before it (as the scalar pop does);
//! - a triangle is dropped for a lane only where the scalar watertight test certainly rejects
//!   it (the filter of `super::super::packed`, with the triangle broadcast and the ray's axis
//!   permutation selected per lane); every candidate left is decided by the scalar
//!   [`Triangle::intersect`] itself, and every other primitive by its scalar test;
//! - the nearest hit keeps the lowest id on an exact tie, by the scalar rule.
//!
//! So each lane reports the scalar traversal's hit, bit for bit, which is brute force's; the
//! packet only changes how often a node is loaded. A lane's traversal goes on through every
//! node some other lane enters, and its decisions there are still exact, so divergent packets
//! cost time, never a different answer.

use super::{Bvh, ChildRef, EXIT_SLACK, LEAF_BIT, Node4, leaf_parts, pack_lanes};
use crate::accel::packed::Lane;
use crate::accel::{Hit, PrimitiveTests};
use crate::ray::{Ray, next_float_up};
use crate::shape::{EARLY_T_MAX_SLACK, PrimHit, TriRay, Triangle};

/// A set of lanes: bit `l` for lane `l`.
type Mask = u32;

/// Up to `W` rays prepared for the slab and triangle tests, structure of arrays.
struct Packet<const W: usize> {
    /// The lanes holding a ray.
    all: Mask,
    o: [[f32; W]; 3],
    inv_d: [[f32; W]; 3],
    /// All ones where the reciprocal direction's sign bit is set (the box's max is entered),
    /// else 0.
    neg: [[u32; W]; 3],
    /// The watertight test's axes `[kx, ky, kz]` and shear `[sx, sy, sz]` of each lane.
    k: [[u8; W]; 3],
    s: [[f32; W]; 3],
    pre: [TriRay; W],
}

impl<const W: usize> Packet<W> {
    #[inline(always)]
    fn new(rays: &[Ray]) -> Self {
        debug_assert!(!rays.is_empty() && rays.len() <= W);
        let filler = TriRay::new(glam::Vec3::Z);
        let mut p = Self {
            all: (1 << rays.len()) - 1,
            o: [[0.0; W]; 3],
            inv_d: [[0.0; W]; 3],
            neg: [[0; W]; 3],
            k: [[0; W]; 3],
            s: [[0.0; W]; 3],
            pre: [filler; W],
        };
        for (l, ray) in rays.iter().enumerate() {
            // As `RayBoxes::new` and `TriRay::new`.
            let inv = glam::Vec3::ONE / ray.d;
            let pre = TriRay::new(ray.d);
            let (k, s) = (pre.axes(), pre.shear());
            for a in 0..3 {
                p.o[a][l] = ray.o[a];
                p.inv_d[a][l] = inv[a];
                p.neg[a][l] = if inv[a].is_sign_negative() {
                    u32::MAX
                } else {
                    0
                };
                p.k[a][l] = k[a] as u8;
                p.s[a][l] = s[a];
            }
            p.pre[l] = pre;
        }
        p
    }

    /// The lanes of `active` whose ray enters child `c` of `node` at some t in
    /// `[0, t_best]` by the scalar slab test, and each lane's entry distance.
    #[inline(always)]
    fn enters(
        &self,
        bounds: &Bounds,
        c: usize,
        t_best: &[f32; W],
        active: Mask,
    ) -> (Mask, [f32; W]) {
        let mut t0 = [0.0f32; W];
        let mut t1 = [f32::INFINITY; W];
        for a in 0..3 {
            let lo = bounds[0][a][c];
            let hi = bounds[1][a][c];
            for l in 0..W {
                // `(near − o) · (1/d)` and `(far − o) · (1/d)` of the scalar test: both planes'
                // distances, then the lane's choice between them.
                let t_lo = (lo - self.o[a][l]) * self.inv_d[a][l];
                let t_hi = (hi - self.o[a][l]) * self.inv_d[a][l];
                let neg = self.neg[a][l];
                let t_in = f32::from_bits((t_hi.to_bits() & neg) | (t_lo.to_bits() & !neg));
                let t_out = f32::from_bits((t_lo.to_bits() & neg) | (t_hi.to_bits() & !neg));
                // `max_or_second` and `min_or_second`: NaN leaves t0, t1 unchanged.
                t0[l] = if t_in > t0[l] { t_in } else { t0[l] };
                t1[l] = if t_out < t1[l] { t_out } else { t1[l] };
            }
        }
        let mut bits = [0; W];
        for l in 0..W {
            let limit = if t1[l] < t_best[l] { t1[l] } else { t_best[l] } * EXIT_SLACK;
            bits[l] = Mask::from(t0[l] <= limit) << l;
        }
        let m = or_all(bits);
        (m & active, t0)
    }

    /// The lanes of `active` for which the scalar watertight test of `tri` with the lane's
    /// `t_max` may report a hit; it certainly reports none for the others (the rejections of
    /// `packed::LaneValues::candidates`, on the same values).
    #[inline(always)]
    fn triangle_candidates(&self, tri: &Triangle, t_max: &[f32; W], active: Mask) -> Mask {
        let p = tri.p.map(|v| v.to_array());
        let mut bits = [0; W];
        for l in 0..W {
            // `(p − o).to_array()[k]` of the scalar test, the axes chosen per lane.
            let pick = |v: [f32; 3], k: u8| {
                if k == 0 {
                    v[0]
                } else if k == 1 {
                    v[1]
                } else {
                    v[2]
                }
            };
            let rel = |v: usize| {
                let r = [
                    p[v][0] - self.o[0][l],
                    p[v][1] - self.o[1][l],
                    p[v][2] - self.o[2][l],
                ];
                (
                    pick(r, self.k[0][l]),
                    pick(r, self.k[1][l]),
                    pick(r, self.k[2][l]),
                )
            };
            let (a, b, c) = (rel(0), rel(1), rel(2));
            let (sx, sy, sz) = (self.s[0][l], self.s[1][l], self.s[2][l]);
            let ax = a.0 - sx * a.2;
            let ay = a.1 - sy * a.2;
            let bx = b.0 - sx * b.2;
            let by = b.1 - sy * b.2;
            let cx = c.0 - sx * c.2;
            let cy = c.1 - sy * c.2;
            let u = cx * by - cy * bx;
            let v = ax * cy - ay * cx;
            let w = bx * ay - by * ax;
            let det = u + v + w;
            let az = sz * a.2;
            let bz = sz * b.2;
            let cz = sz * c.2;
            let t_scaled = u * az + v * bz + w * cz;
            let on_edge = u == 0.0 || v == 0.0 || w == 0.0;
            let mixed = (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0);
            let t_max_det = t_max[l] * (det * EARLY_T_MAX_SLACK);
            let beyond_neg = det < 0.0 && (t_scaled >= 0.0 || t_scaled < t_max_det);
            let beyond_pos = det > 0.0 && (t_scaled <= 0.0 || t_scaled > t_max_det);
            let reject = (mixed || det == 0.0 || beyond_neg || beyond_pos) && !on_edge;
            bits[l] = Mask::from(!reject) << l;
        }
        or_all(bits) & active
    }
}

/// A node's child boxes, `[min, max][axis][child]`.
type Bounds = [[[f32; 4]; 3]; 2];

#[inline(always)]
fn bounds_of(node: &Node4) -> Bounds {
    node.bounds.map(|b| b.map(|v| v.to_array()))
}

/// The union of per-lane bits.
#[inline(always)]
fn or_all<const W: usize>(bits: [Mask; W]) -> Mask {
    bits.iter().fold(0, |a, b| a | b)
}

/// A pending subtree of a closest-hit traversal: the lanes that entered its box, and where.
type Entry<const W: usize> = (ChildRef, Mask, [f32; W]);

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
    /// [`Bvh::intersect_packet`] over `rays` in packets of `W`.
    #[inline(always)]
    pub(super) fn intersect_packets<const W: usize>(
        &self,
        root: ChildRef,
        rays: &[Ray],
        t_max: &[f32],
        out: &mut [Option<Hit>],
    ) {
        for ((rays, t_max), out) in rays.chunks(W).zip(t_max.chunks(W)).zip(out.chunks_mut(W)) {
            self.intersect_packet::<W>(root, rays, t_max, out);
        }
    }

    /// [`Bvh::occluded_packet`] over `rays` in packets of `W`.
    #[inline(always)]
    pub(super) fn occluded_packets<const W: usize>(
        &self,
        root: ChildRef,
        rays: &[Ray],
        t_max: &[f32],
        out: &mut [bool],
    ) {
        for ((rays, t_max), out) in rays.chunks(W).zip(t_max.chunks(W)).zip(out.chunks_mut(W)) {
            self.occluded_packet::<W>(root, rays, t_max, out);
        }
    }

    /// The nearest hits of up to `W` rays, `out[l]` for `rays[l]` with `t` in
    /// `(0, t_max[l])`: the scalar [`crate::accel::Intersector::intersect`]'s answers.
    #[inline(always)]
    pub(super) fn intersect_packet<const W: usize>(
        &self,
        root: ChildRef,
        rays: &[Ray],
        t_max: &[f32],
        out: &mut [Option<Hit>],
    ) {
        let p = Packet::<W>::new(rays);
        let mut best: [Option<Hit>; W] = [None; W];
        // Each lane's best t so far and one ulp above it (triangles are filtered with the
        // latter); t_max while there is no hit.
        let mut best_t = [0.0f32; W];
        best_t[..rays.len()].copy_from_slice(t_max);
        let mut best_up = best_t;
        let (mut small, mut heap) = ([(0, 0, [0.0; W]); 16], Vec::new());
        let stack: &mut [Entry<W>] = if self.stack_needed <= small.len() {
            &mut small
        } else {
            heap.resize(self.stack_needed, (0, 0, [0.0; W]));
            &mut heap
        };
        let (mut cur, mut cur_mask, mut sp) = (root, p.all, 0);
        loop {
            if cur & LEAF_BIT == 0 {
                let node = &self.nodes[cur as usize];
                let bounds = bounds_of(node);
                let base = sp;
                let mut entered = 0;
                let mut only = (0, 0);
                for c in 0..4 {
                    if node.valid & (1 << c) == 0 {
                        continue;
                    }
                    let (m, t0) = p.enters(&bounds, c, &best_t, cur_mask);
                    if m == 0 {
                        continue;
                    }
                    entered += 1;
                    only = (node.child[c], m);
                    // Pushed far to near by the entry of the packet's first lane in.
                    let key = t0[m.trailing_zeros() as usize];
                    let mut j = sp;
                    while j > base && {
                        let (_, pm, pt) = &stack[j - 1];
                        pt[pm.trailing_zeros() as usize] < key
                    } {
                        stack[j] = stack[j - 1];
                        j -= 1;
                    }
                    stack[j] = (node.child[c], m, t0);
                    sp += 1;
                }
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
                        let (cand, tri) = match pack.lane(q) {
                            Lane::Triangle(tri) => {
                                (p.triangle_candidates(&tri, &best_up, cur_mask), Some(tri))
                            }
                            Lane::Other => (cur_mask, None),
                        };
                        for l in lanes(cand) {
                            let tm = match best[l] {
                                Some(b) if id < b.prim => best_up[l],
                                Some(_) => best_t[l],
                                None => t_max[l],
                            };
                            let ray = &rays[l];
                            let hit: Option<PrimHit> = match &tri {
                                Some(tri) => tri.intersect(ray, &p.pre[l], tm),
                                None => self.tests.intersect(
                                    &self.prims[id as usize],
                                    ray,
                                    &p.pre[l],
                                    tm,
                                ),
                            };
                            if let Some(h) = hit {
                                best[l] = Some(Hit { prim: id, hit: h });
                                best_t[l] = h.t;
                                best_up[l] = next_float_up(h.t);
                            }
                        }
                    }
                }
            }
            // Pop the nearest pending child, for the lanes a nearer hit found since has not
            // culled it for.
            loop {
                if sp == 0 {
                    out.copy_from_slice(&best[..rays.len()]);
                    return;
                }
                sp -= 1;
                let (r, m, t_enter) = stack[sp];
                let mut bits = [0; W];
                for l in 0..W {
                    bits[l] = Mask::from(t_enter[l] <= best_t[l] * EXIT_SLACK) << l;
                }
                let keep = or_all(bits);
                if m & keep != 0 {
                    (cur, cur_mask) = (r, m & keep);
                    break;
                }
            }
        }
    }

    /// Whether each of up to `W` rays is blocked with `t` in `(0, t_max[l])`: the
    /// scalar [`crate::accel::Intersector::occluded`]'s answers.
    #[inline(always)]
    pub(super) fn occluded_packet<const W: usize>(
        &self,
        root: ChildRef,
        rays: &[Ray],
        t_max: &[f32],
        out: &mut [bool],
    ) {
        let p = Packet::<W>::new(rays);
        let mut limit = [0.0f32; W];
        limit[..rays.len()].copy_from_slice(t_max);
        let mut blocked: Mask = 0;
        let (mut small, mut heap) = ([(0, 0); 64], Vec::new());
        let stack: &mut [(ChildRef, Mask)] = if self.stack_needed <= small.len() {
            &mut small
        } else {
            heap.resize(self.stack_needed, (0, 0));
            &mut heap
        };
        let (mut cur, mut cur_mask, mut sp) = (root, p.all, 0);
        'traverse: loop {
            if cur & LEAF_BIT == 0 {
                let node = &self.nodes[cur as usize];
                let bounds = bounds_of(node);
                let mut next = None;
                for c in 0..4 {
                    if node.valid & (1 << c) == 0 {
                        continue;
                    }
                    let (m, _) = p.enters(&bounds, c, &limit, cur_mask);
                    if m == 0 {
                        continue;
                    }
                    // Down into the first child entered; the others are pushed.
                    if next.is_none() {
                        next = Some((node.child[c], m));
                    } else {
                        stack[sp] = (node.child[c], m);
                        sp += 1;
                    }
                }
                if let Some(n) = next {
                    (cur, cur_mask) = n;
                    continue;
                }
            } else {
                let (first, count) = leaf_parts(cur);
                for j in 0..count.div_ceil(4) {
                    let pack = &self.packs[first + j];
                    for q in lanes(pack_lanes(count, j)) {
                        let open = cur_mask & !blocked;
                        if open == 0 {
                            break;
                        }
                        let id = pack.id(q);
                        let (cand, tri) = match pack.lane(q) {
                            Lane::Triangle(tri) => {
                                (p.triangle_candidates(&tri, &limit, open), Some(tri))
                            }
                            Lane::Other => (open, None),
                        };
                        for l in lanes(cand) {
                            let ray = &rays[l];
                            let hit = match &tri {
                                Some(tri) => tri.intersect(ray, &p.pre[l], t_max[l]).is_some(),
                                None => self
                                    .tests
                                    .intersect(&self.prims[id as usize], ray, &p.pre[l], t_max[l])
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
