//! The native bounding volume hierarchy: a binary BVH over the scene's primitives, built with
//! the binned surface area heuristic, then collapsed into a 4-wide tree whose nodes hold their
//! children's boxes side by side, so that one node visit tests four boxes in SIMD lanes; the
//! leaves hold their triangles four to a `TriPack`, also tested in SIMD lanes.
//!
//! This module owns the tree, its build and its traversal. The triangle tests in the packs
//! evaluate the scalar watertight test's own f32 arithmetic lane by lane (see
//! `super::packed`), and every other primitive goes through [`Primitive::intersect`]
//! unchanged, so a hit's `t` and barycentrics are bit-identical to brute force.
//!
//! # Build
//! Binned SAH (Wald, "On fast construction of SAH-based bounding volume hierarchies", 2007):
//! the centroids of a node's primitives are sorted into `BINS` equal bins along each axis of
//! their bounds, and the node is split at the bin boundary of lowest surface area cost, or
//! made a leaf if that is cheaper and it holds at most `MAX_LEAF` primitives, unless that split
//! leaves its two sides in boxes apart along the split axis whose packs cost no more than the
//! leaf's (the node visit aside): the SAH counts rays from outside the scene's box, but in an
//! enclosure every ray starts inside, and a room's floor and ceiling in one leaf would give it
//! the room's box, entered by every ray, where two flat boxes are entered only by the rays that
//! reach them (in the 4-wide tree the extra binary node rarely costs a visit of its own). A set of
//! primitives costs the packs its triangles fill (`⌈n/4⌉`) plus one per other primitive, and a
//! node visit `TRAVERSAL_COST` of that (as Embree counts its leaf blocks). Primitives with
//! coinciding centroids (or a tree deeper than `MAX_SAH_DEPTH`) are split at the object
//! median, ordered by centroid then by id, which bounds the depth and so the traversal stack.
//! Large subtrees are built in parallel with `rayon::join`; each split depends only on the
//! primitives, so the tree is identical for every run and thread count.
//!
//! The binary tree is then collapsed into 4-wide nodes (as Embree's BVH4 does): starting from
//! a binary node's two children, the interior child of largest surface area is replaced by its
//! own two children until there are four, or only leaves are left. The top level is opened
//! the same way up to eight children, held in two nodes side by side (`TOP_WIDTH`): in a room
//! every ray starts inside the box of any node that holds two walls, so four children at the
//! top put a node on every ray's path that eight leave out. Each leaf becomes
//! `⌈count/4⌉` consecutive packs, triangles first, holding the vertices (structure of arrays)
//! and the original ids, which is what [`Hit::prim`] reports; lanes of other primitive kinds
//! refer to a copy of the input list.
//!
//! # Traversal
//! Depth-first with an explicit stack, from the top level: the children of both its nodes
//! that the ray enters are pushed (far to near for the nearest hit), and the traversal goes on
//! from the one taken first. At each node below the ray is tested against the four child
//! boxes at once; for the nearest hit it goes straight down into a lone child entered, else
//! pushes the children it enters far to near by entry distance and goes down into the nearest;
//! a pushed entry is dropped when popped if it starts beyond the nearest hit found since.
//! Shadow rays (`occluded`) take the children in lane order and stop at the first hit. The
//! ray–box test is the slab test with precomputed reciprocal directions, made robust as by Ize
//! ("Robust BVH Ray Traversal", JCGT 2013): each box's exit distance is multiplied by
//! 1 + 2γ(3), so rounding never culls a box the ray really passes through. Slabs the ray lies
//! in exactly (0·∞ = NaN) are ignored rather than culled.
//!
//! In a leaf, each pack drops the lanes the scalar test certainly rejects; the few candidates
//! left are finished out of line from their lane values, or by the scalar test where it takes
//! a rare path (see `super::packed`).
//!
//! # Agreement with brute force
//! A primitive test accepts a hit exactly when its computed `t` is below `t_max` (see
//! [`crate::shape`]), so the nearest hit does not depend on the order of the tests. On an exact
//! tie in `t` brute force keeps the lowest primitive id; the BVH does the same by testing a
//! primitive with a lower id than the current best against `t_max` one ulp above the best `t`
//! (the packs filter with that larger `t_max`), and it culls a box only when its computed entry
//! distance exceeds the best `t` by more than the entry's own rounding (a factor 1 + 2γ(3), as
//! Ize widens the exit), so rounding of the box test alone never drops a lower-id exact tie or
//! a hit a few ulps nearer. (With 4-primitive leaves, culling at the unwidened best `t` did drop
//! such a tie in a flat box; `tests/bvh.proptest-regressions` keeps that case.) What remains is
//! a primitive whose computed `t` lies below its box's true entry by more than that factor, i.e.
//! a `t` error larger than ~1e-7 relative; none is seen in the random scenes of `tests/bvh.rs`,
//! which include exact duplicates and check that `intersect`
//! returns the same `Hit` as [`super::brute::Brute`]. One such case is known: coincident faces
//! (a small triangle lying on a large one) seen from a ray starting close to them, whose `t`
//! errors are ~13 ulps; the BVH may then return the other of the two coincident faces
//! (`tests/bvh.rs`, `coincident_faces_give_the_brute_force_hit`, ignored until the culling
//! bound covers the primitives' own `t` errors).

use super::packed::{Finish, Lane, LaneValues, PackRay, TriPack};
use super::{Hit, HitLanes, Intersector, PrimitiveTests, RobustTests, replays_robust};
use crate::ray::{Ray, RaySlice, gamma, next_float_up};
use crate::shape::{Aabb, PrimHit, Primitive, TriRay};
use glam::{BVec4A, Vec3, Vec4};

/// Number of SAH bins per axis.
const BINS: usize = 16;
/// The most primitives a leaf may hold (larger nodes are always split).
const MAX_LEAF: usize = 4;
/// SAH cost of visiting a node, relative to testing one pack of four triangles (or one other
/// primitive).
const TRAVERSAL_COST: f32 = 1.0;

/// A set of primitives for the SAH, counted as triangles (low 32 bits) and others (high 32
/// bits), so that sums of counts are sums of `u64`s.
type Counts = u64;
const ONE_TRIANGLE: Counts = 1;
const ONE_OTHER: Counts = 1 << 32;

/// The counts of one primitive; triangles count as such only if they go into packs.
fn counts_of(p: &Primitive, pack_triangles: bool) -> Counts {
    if pack_triangles && matches!(p, Primitive::Triangle(_)) {
        ONE_TRIANGLE
    } else {
        ONE_OTHER
    }
}

/// The SAH cost of testing primitives with `counts`: the packs their triangles fill, plus one
/// per other primitive (tested alone by its scalar test).
#[inline]
fn test_cost(counts: Counts) -> f32 {
    (counts & 0xffff_ffff).div_ceil(4) as f32 + (counts >> 32) as f32
}

/// The number of primitives in `counts`.
#[inline]
fn total(counts: Counts) -> u64 {
    (counts & 0xffff_ffff) + (counts >> 32)
}
/// Below this depth nodes are split by SAH; deeper ones at the object median.
const MAX_SAH_DEPTH: usize = 64;
/// A bound on the depth of the binary tree (median splits below [`MAX_SAH_DEPTH`] halve the
/// count, and there are fewer than 2³² primitives).
mod packet;

/// A packet query, compiled for each SIMD level by [`crate::simd::run`].
struct Packets<'a, T> {
    bvh: &'a Bvh<T>,
    root: ChildRef,
    rays: RaySlice<'a>,
    t_max: &'a [f32],
    out: PacketOut<'a>,
}

enum PacketOut<'a> {
    Hits(&'a mut [Option<Hit>]),
    Lanes(&'a mut HitLanes),
    Blocked(&'a mut [bool]),
}

impl<T: PrimitiveTests> Bvh<T> {
    /// The packet queries: in packets at the current SIMD level, or one ray at a time for tests
    /// the packets do not replay (see [`super::replays_robust`]).
    fn many(&self, rays: RaySlice<'_>, t_max: &[f32], out: PacketOut<'_>) {
        match (self.root, out) {
            (None, PacketOut::Hits(out)) => out.fill(None),
            (None, PacketOut::Lanes(out)) => out.prim.fill(HitLanes::NONE),
            (None, PacketOut::Blocked(out)) => out.fill(false),
            (Some(_), PacketOut::Hits(out)) if !replays_robust::<T>() => {
                for ((ray, &t), o) in rays.iter().zip(t_max).zip(out) {
                    *o = self.intersect(&ray, t);
                }
            }
            (Some(_), PacketOut::Lanes(out)) if !replays_robust::<T>() => {
                for (i, (ray, &t)) in rays.iter().zip(t_max).enumerate() {
                    out.set(i, self.intersect(&ray, t));
                }
            }
            (Some(_), PacketOut::Blocked(out)) if !replays_robust::<T>() => {
                for ((ray, &t), o) in rays.iter().zip(t_max).zip(out) {
                    *o = self.occluded(&ray, t);
                }
            }
            (Some(root), out) => crate::simd::run(Packets {
                bvh: self,
                root,
                rays,
                t_max,
                out,
            }),
        }
    }
}

impl<T: PrimitiveTests> crate::simd::Kernel for Packets<'_, T> {
    #[inline(always)]
    fn run<const W: usize, S: crate::simd::Lanes<W>>(self) {
        match self.out {
            PacketOut::Hits(out) => {
                self.bvh.intersect_packets::<W, S>(
                    self.root,
                    self.rays,
                    self.t_max,
                    packet::HitsOut::Options(out),
                );
            }
            PacketOut::Lanes(out) => {
                let out = packet::HitsOut::Lanes {
                    prim: &mut out.prim,
                    t: &mut out.t,
                    b1: &mut out.b1,
                    b2: &mut out.b2,
                };
                self.bvh
                    .intersect_packets::<W, S>(self.root, self.rays, self.t_max, out);
            }
            PacketOut::Blocked(out) => {
                self.bvh
                    .occluded_packets::<W, S>(self.root, self.rays, self.t_max, out);
            }
        }
    }
}

const MAX_DEPTH: usize = MAX_SAH_DEPTH + 40;
/// Subtrees with more primitives than this are built in parallel.
const PARALLEL_MIN_PRIMS: usize = 16 * 1024;
/// Ize's factor on a box's exit distance: covers the rounding of `(b − o) · (1/d)`.
const EXIT_SLACK: f32 = 1.0 + 2.0 * gamma(3);

/// One node of the binary build tree: 32 bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Node {
    /// `[min, max]` of the node's box.
    bounds: [[f32; 3]; 2],
    /// Leaf: index of the first primitive; interior: index of the second child.
    offset: u32,
    /// Leaf: number of primitives (≥ 1); interior: 0.
    count: u16,
    /// Interior: the split axis (0, 1, 2).
    axis: u8,
}

const _: () = assert!(size_of::<Node>() == 32);

impl Node {
    fn leaf(b: Aabb, first: usize, count: usize) -> Self {
        Self {
            bounds: [b.min.into(), b.max.into()],
            offset: first as u32,
            count: count as u16,
            axis: 0,
        }
    }
    fn interior(b: Aabb, axis: usize) -> Self {
        Self {
            bounds: [b.min.into(), b.max.into()],
            offset: 0,
            count: 0,
            axis: axis as u8,
        }
    }
}

/// A reference to a child of a [`Node4`], in one `u32`: an interior node's index, or a leaf's
/// first pack and primitive count, tagged by [`LEAF_BIT`].
type ChildRef = u32;
/// Set in a [`ChildRef`] that is a leaf; bits 28–30 hold the count − 1, bits 0–27 the first
/// [`TriPack`]. The leaf's primitives are the first `count` lanes of its `count.div_ceil(4)`
/// consecutive packs.
const LEAF_BIT: u32 = 1 << 31;
const LEAF_COUNT_SHIFT: u32 = 28;
const LEAF_FIRST_MASK: u32 = (1 << LEAF_COUNT_SHIFT) - 1;
const _: () = assert!(MAX_LEAF <= 8, "a leaf's count − 1 must fit in 3 bits");

fn leaf_ref(first: u32, count: u16) -> ChildRef {
    debug_assert!((1..=MAX_LEAF as u16).contains(&count) && first <= LEAF_FIRST_MASK);
    LEAF_BIT | (u32::from(count) - 1) << LEAF_COUNT_SHIFT | first
}

/// The first pack and the primitive count of a leaf reference.
#[inline(always)]
fn leaf_parts(r: ChildRef) -> (usize, usize) {
    let first = (r & LEAF_FIRST_MASK) as usize;
    let count = ((r >> LEAF_COUNT_SHIFT) & 7) as usize + 1;
    (first, count)
}

/// The lanes of a leaf's pack `j` (of a leaf with `count` primitives) that hold primitives.
#[inline(always)]
fn pack_lanes(count: usize, j: usize) -> u32 {
    (1u32 << (count - 4 * j).min(4)) - 1
}

/// One node of the 4-wide tree: the boxes of up to four children, one per SIMD lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
struct Node4 {
    /// `bounds[0][axis]` holds the children's minima along `axis`, `bounds[1][axis]` their
    /// maxima; unused lanes hold an empty box.
    bounds: [[Vec4; 3]; 2],
    child: [ChildRef; 4],
    /// Bit `k` is set if lane `k` holds a child.
    valid: u32,
}

const _: () = assert!(size_of::<Node4>() == 128);

impl Node4 {
    /// No children yet: every lane holds an empty box.
    const EMPTY: Self = Self {
        bounds: [[Vec4::INFINITY; 3], [Vec4::NEG_INFINITY; 3]],
        child: [0; 4],
        valid: 0,
    };
}

/// The most children of the tree's top level (two nodes side by side). Every ray of a room
/// starts inside the room's box, and so inside the box of any node that holds two of its walls:
/// with four children at the top, two walls share a node, which every ray then visits. Eight
/// hold a room's five walls and the things inside side by side.
const TOP_WIDTH: usize = 8;

/// The native BVH over a fixed list of primitives.
#[derive(Clone, Debug, PartialEq)]
pub struct Bvh<T = RobustTests> {
    nodes: Vec<Node4>,
    /// The root: an interior node, or a leaf if the tree is a single leaf; `None` if empty.
    root: Option<ChildRef>,
    /// Whether the root is a top level of up to [`TOP_WIDTH`] children: the root node and the
    /// node after it, visited as one.
    pair: bool,
    /// The most stack entries a traversal can need: three per level below the root.
    stack_needed: usize,
    /// Leaves of the 4-wide tree.
    leaf_count: usize,
    /// Depth of the 4-wide tree, leaves included.
    depth: usize,
    /// The leaves' primitives, four to a pack, with their ids.
    packs: Vec<TriPack>,
    /// The input primitives, for the lanes that are not triangles.
    prims: Vec<Primitive>,
    /// The primitive tests of the lanes that are not packed triangles.
    tests: T,
}

/// Per-primitive build inputs, indexed by primitive id.
struct BuildInput {
    bounds: Vec<Aabb>,
    centroids: Vec<Vec3>,
    counts: Vec<Counts>,
}

impl Bvh {
    /// The largest number of primitives a BVH can hold.
    pub const MAX_PRIMITIVES: usize = LEAF_FIRST_MASK as usize;

    /// Builds the tree over `prims` with refray's robust tests; `Hit::prim` will be an index
    /// into `prims`.
    ///
    /// # Panics
    /// If there are 2²⁸ or more primitives (a leaf reference holds the index of its first).
    #[must_use]
    pub fn new(prims: &[Primitive]) -> Self {
        Self::with_tests(prims, RobustTests)
    }
}

impl<T: PrimitiveTests> Bvh<T> {
    /// Builds the tree over `prims`, to be tested with `tests`; `Hit::prim` will be an index
    /// into `prims`.
    ///
    /// # Panics
    /// If there are 2²⁸ or more primitives (a leaf reference holds the index of its first).
    #[must_use]
    pub fn with_tests(prims: &[Primitive], tests: T) -> Self {
        assert!(
            prims.len() <= LEAF_FIRST_MASK as usize,
            "a BVH holds fewer than 2^28 primitives"
        );
        let bounds: Vec<Aabb> = prims.iter().map(Primitive::bounds).collect();
        let centroids = bounds.iter().map(Aabb::centroid).collect();
        let counts = prims
            .iter()
            .map(|p| counts_of(p, replays_robust::<T>()))
            .collect();
        let input = BuildInput {
            bounds,
            centroids,
            counts,
        };
        let mut ids: Vec<u32> = (0..prims.len() as u32).collect();
        let binary = if prims.is_empty() {
            Vec::new()
        } else {
            build_subtree(&input, &mut ids, 0, 0)
        };
        let mut wide = Collapse {
            binary: &binary,
            input: prims,
            order: &ids,
            nodes: Vec::with_capacity(binary.len() / 3 + 1),
            leaf_count: 0,
            packs: Vec::with_capacity(prims.len() / 2),
            pack_triangles: replays_robust::<T>(),
        };
        let (root, pair, depth) = if binary.is_empty() {
            (None, false, 0)
        } else if let Some((r, d)) = wide.top(0) {
            (Some(r), true, d)
        } else {
            let (r, d) = wide.child(0);
            (Some(r), false, d)
        };
        debug_assert!(depth <= MAX_DEPTH);
        Self {
            // Three entries per level below the root, one of them taken at once; seven of a
            // top level of eight.
            stack_needed: if pair {
                7 + 3 * depth.saturating_sub(2) + 1
            } else {
                3 * depth.saturating_sub(1) + 1
            },
            pair,
            leaf_count: wide.leaf_count,
            nodes: wide.nodes,
            root,
            depth,
            packs: wide.packs,
            prims: prims.to_vec(),
            tests,
        }
    }

    /// Number of nodes of the 4-wide tree (interior and leaves).
    #[must_use]
    pub fn node_count(&self) -> usize {
        self.nodes.len() + self.leaf_count
    }

    /// The depth of the 4-wide tree (a single leaf has depth 1; an empty tree 0).
    #[must_use]
    pub fn depth(&self) -> usize {
        self.depth
    }
}

/// Collapses the binary tree into 4-wide nodes and packs its leaves.
struct Collapse<'a> {
    binary: &'a [Node],
    /// The input primitives, and their ids in leaf order.
    input: &'a [Primitive],
    order: &'a [u32],
    nodes: Vec<Node4>,
    leaf_count: usize,
    packs: Vec<TriPack>,
    /// Whether triangles go into the packs' SIMD lanes (else every lane is another primitive).
    pack_triangles: bool,
}

impl Collapse<'_> {
    /// Packs the leaf over `order[first..first + count]`; returns its reference.
    fn leaf(&mut self, first: usize, count: usize) -> ChildRef {
        self.leaf_count += 1;
        let pack = self.packs.len();
        // Triangles first, so that they share packs.
        let mut ids = self.order[first..first + count].to_vec();
        let packed = self.pack_triangles;
        ids.sort_by_key(|&i| counts_of(&self.input[i as usize], packed) != ONE_TRIANGLE);
        for chunk in ids.chunks(4) {
            let lanes = chunk.iter().map(|&i| match &self.input[i as usize] {
                Primitive::Triangle(t) if packed => (i, Some(t)),
                _ => (i, None),
            });
            self.packs.push(TriPack::new(lanes));
        }
        leaf_ref(pack as u32, count as u16)
    }

    /// The reference to binary node `i` as a child, and the depth of its subtree.
    fn child(&mut self, i: usize) -> (ChildRef, usize) {
        let n = &self.binary[i];
        if n.count > 0 {
            return (self.leaf(n.offset as usize, usize::from(n.count)), 1);
        }
        let kids = self.open(i, 4);
        let me = self.nodes.len();
        self.nodes.push(Node4::EMPTY);
        let depth = self.fill(me, &kids);
        (me as ChildRef, depth + 1)
    }

    /// The top level over binary node `i`, if interior: up to [`TOP_WIDTH`] children in two nodes
    /// side by side (the root and the node after it), if it has more than four; and the depth
    /// of the tree.
    fn top(&mut self, i: usize) -> Option<(ChildRef, usize)> {
        if self.binary[i].count > 0 {
            return None;
        }
        let kids = self.open(i, TOP_WIDTH);
        if kids.len() <= 4 {
            return None;
        }
        let me = self.nodes.len();
        self.nodes.push(Node4::EMPTY);
        self.nodes.push(Node4::EMPTY);
        let (first, second) = kids.split_at(4);
        let depth = self.fill(me, first).max(self.fill(me + 1, second));
        Some((me as ChildRef, depth + 1))
    }

    /// The children of interior binary node `i` in a node of `width`: its two children, then
    /// the interior child of largest area opened into its own two, until there are `width`
    /// or only leaves are left.
    fn open(&self, i: usize, width: usize) -> Vec<usize> {
        let mut kids = vec![i + 1, self.binary[i].offset as usize];
        while kids.len() < width {
            let area = |k: usize| {
                let b = &self.binary[k];
                Aabb {
                    min: b.bounds[0].into(),
                    max: b.bounds[1].into(),
                }
                .area()
            };
            let Some((pos, _)) = kids
                .iter()
                .enumerate()
                .filter(|&(_, &k)| self.binary[k].count == 0)
                .fold(None, |best: Option<(usize, f32)>, (pos, &k)| {
                    let a = area(k);
                    if best.is_none_or(|(_, ba)| a > ba) {
                        Some((pos, a))
                    } else {
                        best
                    }
                })
            else {
                break;
            };
            let k = kids[pos];
            kids[pos] = k + 1;
            kids.insert(pos + 1, self.binary[k].offset as usize);
        }
        kids
    }

    /// Node `me` over the binary nodes `kids` (at most four), their subtrees collapsed below
    /// it; the largest depth of those subtrees.
    fn fill(&mut self, me: usize, kids: &[usize]) -> usize {
        let mut depth = 0;
        for (lane, &k) in kids.iter().enumerate() {
            let (r, d) = self.child(k);
            depth = depth.max(d);
            let node = &mut self.nodes[me];
            node.child[lane] = r;
            node.valid |= 1 << lane;
            for axis in 0..3 {
                for side in 0..2 {
                    node.bounds[side][axis][lane] = self.binary[k].bounds[side][axis];
                }
            }
        }
        depth
    }
}

/// Builds the subtree over `ids` (whose first element sits at `first` in the final order) into
/// a fresh node vector whose child offsets are relative to its start.
fn build_subtree(input: &BuildInput, ids: &mut [u32], first: usize, depth: usize) -> Vec<Node> {
    let mut nodes = Vec::with_capacity(2 * ids.len().div_ceil(2));
    build_into(input, ids, first, depth, &mut nodes);
    nodes
}

/// Appends the subtree over `ids` to `nodes`, depth-first; child offsets index `nodes`.
fn build_into(
    input: &BuildInput,
    ids: &mut [u32],
    first: usize,
    depth: usize,
    nodes: &mut Vec<Node>,
) {
    let mut bounds = Aabb::EMPTY;
    let mut cbounds = Aabb::EMPTY;
    for &i in ids.iter() {
        bounds = bounds.union(input.bounds[i as usize]);
        cbounds = cbounds.grow(input.centroids[i as usize]);
    }
    let n = ids.len();
    if n == 1 {
        nodes.push(Node::leaf(bounds, first, n));
        return;
    }
    let (axis, mid) = match choose_split(input, ids, &bounds, &cbounds, depth) {
        Split::Leaf => {
            nodes.push(Node::leaf(bounds, first, n));
            return;
        }
        Split::Bin { axis, bin } => {
            let scale = bin_scale(&cbounds, axis);
            let lo = cbounds.min[axis];
            let mid = partition(ids, |i| {
                bin_index(input.centroids[i as usize][axis], lo, scale) <= bin
            });
            (axis, mid)
        }
        Split::Median { axis } => {
            let mid = n / 2;
            let key = |&i: &u32| (input.centroids[i as usize][axis], i);
            ids.select_nth_unstable_by(mid, |a, b| {
                let (ka, kb) = (key(a), key(b));
                ka.0.total_cmp(&kb.0).then(ka.1.cmp(&kb.1))
            });
            (axis, mid)
        }
    };
    debug_assert!(mid > 0 && mid < n);
    let me = nodes.len();
    nodes.push(Node::interior(bounds, axis));
    let (left, right) = ids.split_at_mut(mid);
    if n >= PARALLEL_MIN_PRIMS {
        let (l, r) = rayon::join(
            || build_subtree(input, left, first, depth + 1),
            || build_subtree(input, right, first + mid, depth + 1),
        );
        append_rebased(nodes, &l);
        nodes[me].offset = nodes.len() as u32;
        append_rebased(nodes, &r);
    } else {
        build_into(input, left, first, depth + 1, nodes);
        nodes[me].offset = nodes.len() as u32;
        build_into(input, right, first + mid, depth + 1, nodes);
    }
}

/// Appends a subtree built with offsets relative to its own start.
fn append_rebased(nodes: &mut Vec<Node>, sub: &[Node]) {
    let base = nodes.len() as u32;
    nodes.extend(sub.iter().map(|n| {
        let mut n = *n;
        if n.count == 0 {
            n.offset += base;
        }
        n
    }));
}

enum Split {
    Leaf,
    /// Primitives whose centroid falls in bins `0..=bin` go left.
    Bin {
        axis: usize,
        bin: usize,
    },
    /// The lower half by (centroid, id) goes left.
    Median {
        axis: usize,
    },
}

fn bin_scale(cbounds: &Aabb, axis: usize) -> f32 {
    BINS as f32 / (cbounds.max[axis] - cbounds.min[axis])
}

#[inline]
fn bin_index(c: f32, lo: f32, scale: f32) -> usize {
    // `as` saturates, so rounding past the top lands in the last bin.
    (((c - lo) * scale) as usize).min(BINS - 1)
}

/// `x > 0` (false for NaN, which a degenerate input's extent could be).
fn is_positive(x: f32) -> bool {
    x > 0.0
}

/// The SAH choice for a node with primitives `ids`, box `bounds` and centroid box `cbounds`.
fn choose_split(
    input: &BuildInput,
    ids: &[u32],
    bounds: &Aabb,
    cbounds: &Aabb,
    depth: usize,
) -> Split {
    let n = ids.len();
    let extent = cbounds.max - cbounds.min;
    let widest = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    // The extent can be positive but so small relative to the coordinates that every
    // centroid still lands in one bin; the median split below handles that case too.
    if !is_positive(extent[widest]) || depth >= MAX_SAH_DEPTH {
        return if n <= MAX_LEAF {
            Split::Leaf
        } else {
            Split::Median { axis: widest }
        };
    }
    let mut counts = [[0 as Counts; BINS]; 3];
    let mut all = 0;
    let mut boxes = [[Aabb::EMPTY; BINS]; 3];
    let scale = [
        bin_scale(cbounds, 0),
        bin_scale(cbounds, 1),
        bin_scale(cbounds, 2),
    ];
    for &i in ids {
        let c = input.centroids[i as usize];
        let b = input.bounds[i as usize];
        let w = input.counts[i as usize];
        all += w;
        for a in 0..3 {
            if extent[a] > 0.0 {
                let k = bin_index(c[a], cbounds.min[a], scale[a]);
                counts[a][k] += w;
                boxes[a][k] = boxes[a][k].union(b);
            }
        }
    }
    let mut best: Option<(f32, usize, usize)> = None;
    for a in 0..3 {
        if !is_positive(extent[a]) {
            continue;
        }
        // Sweep from the right: area · count of bins k+1.. for each split after bin k.
        let mut right_cost = [0.0f32; BINS];
        let (mut rb, mut rn) = (Aabb::EMPTY, 0);
        for k in (1..BINS).rev() {
            rb = rb.union(boxes[a][k]);
            rn += counts[a][k];
            right_cost[k - 1] = if rn > 0 {
                rb.area() * test_cost(rn)
            } else {
                0.0
            };
        }
        let (mut lb, mut ln) = (Aabb::EMPTY, 0);
        for k in 0..BINS - 1 {
            lb = lb.union(boxes[a][k]);
            ln += counts[a][k];
            if ln == 0 || total(ln) as usize == n {
                continue;
            }
            let cost = lb.area() * test_cost(ln) + right_cost[k];
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, a, k));
            }
        }
    }
    let Some((cost, axis, bin)) = best else {
        return if n <= MAX_LEAF {
            Split::Leaf
        } else {
            Split::Median { axis: widest }
        };
    };
    let area = bounds.area();
    // Compare cost·area with the leaf's n·area (no division, so a zero-area box is fine).
    let leaf_cost = test_cost(all) * area;
    let split_cost = TRAVERSAL_COST * area + cost;
    if n <= MAX_LEAF
        && split_cost >= leaf_cost
        && !(cost <= leaf_cost && apart(&boxes[axis], bin, axis))
    {
        return Split::Leaf;
    }
    Split::Bin { axis, bin }
}

/// Whether the primitives of bins `0..=bin` and those of the bins above lie in boxes apart
/// along the axis of `boxes` (neither side empty).
fn apart(boxes: &[Aabb; BINS], bin: usize, axis: usize) -> bool {
    let below = boxes[..=bin].iter().fold(Aabb::EMPTY, |b, &o| b.union(o));
    let above = boxes[bin + 1..]
        .iter()
        .fold(Aabb::EMPTY, |b, &o| b.union(o));
    !below.is_empty() && !above.is_empty() && below.max[axis] < above.min[axis]
}

/// Moves the ids for which `left` holds to the front; returns how many there are.
fn partition(ids: &mut [u32], left: impl Fn(u32) -> bool) -> usize {
    let (mut i, mut j) = (0, ids.len());
    while i < j {
        if left(ids[i]) {
            i += 1;
        } else {
            j -= 1;
            ids.swap(i, j);
        }
    }
    i
}

/// A ray prepared for slab tests against the four boxes of a [`Node4`].
struct RayBoxes {
    o: [Vec4; 3],
    inv_d: [Vec4; 3],
    /// 1 where the direction is negative (sign bit set, so −0 counts): the box's max is entered.
    neg: [usize; 3],
}

impl RayBoxes {
    #[inline(always)]
    fn new(ray: &Ray) -> Self {
        let inv = Vec3::ONE / ray.d;
        Self {
            o: [ray.o.x, ray.o.y, ray.o.z].map(Vec4::splat),
            inv_d: [inv.x, inv.y, inv.z].map(Vec4::splat),
            neg: [
                usize::from(inv.x.is_sign_negative()),
                usize::from(inv.y.is_sign_negative()),
                usize::from(inv.z.is_sign_negative()),
            ],
        }
    }

    /// The lanes of `node` whose box the ray meets at some t in [0, t_max], conservatively, as
    /// a bit mask, and each lane's entry distance.
    #[inline(always)]
    fn hits(&self, node: &Node4, t_max: f32) -> (u32, Vec4) {
        let mut t0 = Vec4::ZERO;
        let mut t1 = Vec4::INFINITY;
        for a in 0..3 {
            let near = self.neg[a] & 1;
            let t_in = (node.bounds[near][a] - self.o[a]) * self.inv_d[a];
            let t_out = (node.bounds[near ^ 1][a] - self.o[a]) * self.inv_d[a];
            // NaN (the ray lies in a slab plane) leaves t0, t1 unchanged.
            t0 = max_or_second(t_in, t0);
            t1 = min_or_second(t_out, t1);
        }
        // The entry distance t0 may round above the true one as the exit may round below it
        // (Ize), so both the exit and t_max are widened: a box is culled only if the ray
        // certainly enters it beyond t_max or after leaving it.
        let limit = min_or_second(t1, Vec4::splat(t_max)) * EXIT_SLACK;
        let inside: BVec4A = t0.cmple(limit);
        (inside.bitmask() & node.valid, t0)
    }
}

/// `a > b ? a : b` per lane: `b` where either is NaN. SSE's `maxps` is exactly this.
#[inline(always)]
fn max_or_second(a: Vec4, b: Vec4) -> Vec4 {
    #[cfg(all(
        any(target_arch = "x86", target_arch = "x86_64"),
        target_feature = "sse2"
    ))]
    {
        // glam's SSE2 `max` is `_mm_max_ps(a, b)`; its scalar fallback is `f32::max`, which
        // also returns `b` for a NaN `a` (and `b` is never NaN here).
        a.max(b)
    }
    #[cfg(not(all(
        any(target_arch = "x86", target_arch = "x86_64"),
        target_feature = "sse2"
    )))]
    {
        Vec4::select(a.cmpgt(b), a, b)
    }
}

/// `a < b ? a : b` per lane: `b` where either is NaN. SSE's `minps` is exactly this.
#[inline(always)]
fn min_or_second(a: Vec4, b: Vec4) -> Vec4 {
    #[cfg(all(
        any(target_arch = "x86", target_arch = "x86_64"),
        target_feature = "sse2"
    ))]
    {
        a.min(b)
    }
    #[cfg(not(all(
        any(target_arch = "x86", target_arch = "x86_64"),
        target_feature = "sse2"
    )))]
    {
        Vec4::select(a.cmplt(b), a, b)
    }
}

/// A traversal stack entry: a child and the distance at which the ray enters its box.
type Entry = (ChildRef, f32);

impl<T: PrimitiveTests> Bvh<T> {
    /// Prefetches what visiting child `r` reads first: an interior node's two cache lines, or
    /// the first pack of a leaf (three lines). A traversal calls it for the children it
    /// pushes, so that they are in the cache when it pops them.
    #[inline(always)]
    fn prefetch_child(&self, r: ChildRef) {
        if r & LEAF_BIT == 0 {
            let node = self.nodes.as_ptr().wrapping_add(r as usize).cast::<u8>();
            crate::simd::prefetch(node);
            crate::simd::prefetch(node.wrapping_add(64));
        } else {
            let pack = self.packs.as_ptr();
            let pack = pack.wrapping_add(leaf_parts(r).0).cast::<u8>();
            for line in 0..size_of::<TriPack>().div_ceil(64) {
                crate::simd::prefetch(pack.wrapping_add(64 * line));
            }
        }
    }

    /// Runs `f` with a zeroed traversal stack big enough for this tree: on the call stack for
    /// the common depths, so that small scenes do not pay for clearing a deep one.
    #[inline(always)]
    fn with_stack<R>(&self, f: impl FnOnce(&mut [Entry]) -> R) -> R {
        if self.stack_needed <= 16 {
            f(&mut [(0, 0.0); 16])
        } else if self.stack_needed <= 64 {
            f(&mut [(0, 0.0); 64])
        } else {
            f(&mut vec![(0, 0.0); self.stack_needed])
        }
    }

    /// The scalar test's answer for a candidate `lane` of `pack`, whose lane values are
    /// `values` (`None` if the pack holds no triangles).
    #[inline(always)]
    fn test_lane(
        &self,
        pack: &TriPack,
        values: Option<&LaneValues>,
        lane: usize,
        ray: &Ray,
        pre: &TriRay,
        t_max: f32,
    ) -> Option<PrimHit> {
        match (pack.lane(lane), values) {
            (Lane::Triangle(tri), Some(values)) => match values.finish(lane, t_max) {
                Finish::Hit(h) => Some(h),
                Finish::Miss => None,
                Finish::Scalar => tri.intersect(ray, pre, t_max),
            },
            (Lane::Triangle(tri), None) => tri.intersect(ray, pre, t_max),
            (Lane::Other, _) => {
                let prim = &self.prims[pack.id(lane) as usize];
                self.tests.intersect(prim, ray, pre, t_max)
            }
        }
    }

    /// Tests the candidate lanes `m` of `pack` in lane order, keeping the nearest hit in
    /// `best` (a lower id wins an exact tie, as in brute force). Out of line: few packs have
    /// candidates.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)] // the ray in its three prepared forms
    fn candidates(
        &self,
        pack: &TriPack,
        values: Option<&LaneValues>,
        mut m: u32,
        ray: &Ray,
        pre: &TriRay,
        t_max: f32,
        best: &mut Option<Hit>,
    ) {
        while m != 0 {
            let lane = m.trailing_zeros() as usize;
            m &= m - 1;
            let id = pack.id(lane);
            let tm = match best {
                Some(b) if id < b.prim => next_float_up(b.hit.t),
                Some(b) => b.hit.t,
                None => t_max,
            };
            if let Some(h) = self.test_lane(pack, values, lane, ray, pre, tm) {
                *best = Some(Hit { prim: id, hit: h });
            }
        }
    }

    /// Whether any candidate lane `m` of `pack` is hit with `t` below `t_max`.
    #[inline(never)]
    fn any_candidate_hit(
        &self,
        pack: &TriPack,
        mut m: u32,
        ray: &Ray,
        pre: &TriRay,
        pr: &PackRay,
        t_max: f32,
    ) -> bool {
        let values = (!pack.all_other()).then(|| pack.values(pr));
        while m != 0 {
            let lane = m.trailing_zeros() as usize;
            m &= m - 1;
            if self
                .test_lane(pack, values.as_ref(), lane, ray, pre, t_max)
                .is_some()
            {
                return true;
            }
        }
        false
    }

    /// Pushes the children of `node` in `mask`, entered at `t0`, onto `stack` above `base`
    /// (`sp` entries so far), far to near.
    #[inline(always)]
    fn push_far_to_near(
        &self,
        node: &Node4,
        mut mask: u32,
        t0: Vec4,
        stack: &mut [Entry],
        sp: &mut usize,
        base: usize,
    ) {
        let t0: [f32; 4] = t0.into();
        while mask != 0 {
            let lane = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            let e = (node.child[lane], t0[lane]);
            self.prefetch_child(e.0);
            let mut j = *sp;
            while j > base && stack[j - 1].1 < e.1 {
                stack[j] = stack[j - 1];
                j -= 1;
            }
            stack[j] = e;
            *sp += 1;
        }
    }

    #[inline(always)]
    fn intersect_with(
        &self,
        root: ChildRef,
        ray: &Ray,
        t_max: f32,
        stack: &mut [Entry],
    ) -> Option<Hit> {
        if !ray.is_finite() {
            return None;
        }
        let pre = TriRay::new(ray.d);
        let pr = PackRay::new(ray, &pre);
        let rb = RayBoxes::new(ray);
        let mut best: Option<Hit> = None;
        // The best t so far and one ulp above it (the packs filter with the latter); while
        // there is no hit, both are t_max.
        let (mut best_t, mut best_t_up) = (t_max, t_max);
        let (mut cur, mut sp) = (root, 0);
        if self.pair {
            // The top level: both nodes' children entered are pushed, far to near in each;
            // then the nearest is taken.
            for node in &self.nodes[root as usize..][..2] {
                let (mask, t0) = rb.hits(node, best_t);
                self.push_far_to_near(node, mask, t0, stack, &mut sp, 0);
            }
            if sp == 0 {
                return None;
            }
            sp -= 1;
            cur = stack[sp].0;
        }
        loop {
            if cur & LEAF_BIT == 0 {
                let node = &self.nodes[cur as usize];
                let (mask, t0) = rb.hits(node, best_t);
                if mask != 0 {
                    let rest = mask & (mask - 1);
                    if rest == 0 {
                        // One child entered: go straight down.
                        cur = node.child[mask.trailing_zeros() as usize];
                        continue;
                    }
                    // Push the children far to near, then go down into the nearest.
                    let base = sp;
                    self.push_far_to_near(node, mask, t0, stack, &mut sp, base);
                    sp -= 1;
                    cur = stack[sp].0;
                    continue;
                }
            } else {
                let (first, count) = leaf_parts(cur);
                for j in 0..count.div_ceil(4) {
                    // The pack filters with the larger of the two t_max below; the scalar test
                    // of each candidate decides.
                    let pack = &self.packs[first + j];
                    let lanes = pack_lanes(count, j);
                    let values = (!pack.all_other()).then(|| pack.eval(&pr));
                    let m = values
                        .as_ref()
                        .map_or(lanes, |v| v.candidates(best_t_up) & lanes);
                    if m != 0 {
                        self.candidates(pack, values.as_ref(), m, ray, &pre, t_max, &mut best);
                        if let Some(h) = best {
                            (best_t, best_t_up) = (h.hit.t, next_float_up(h.hit.t));
                        }
                    }
                }
            }
            // Pop the nearest pending child, skipping those a nearer hit found since has culled.
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                let (r, t_enter) = stack[sp];
                if t_enter <= best_t * EXIT_SLACK {
                    cur = r;
                    break;
                }
            }
        }
    }

    #[inline(always)]
    fn occluded_with(&self, root: ChildRef, ray: &Ray, t_max: f32, stack: &mut [ChildRef]) -> bool {
        if !ray.is_finite() {
            return false;
        }
        let rb = RayBoxes::new(ray);
        // The primitive tests' per-ray constants, made at the first leaf: many shadow rays
        // enter no leaf at all.
        let mut prepared: Option<(TriRay, PackRay)> = None;
        let (mut cur, mut sp) = (root, 0);
        if self.pair {
            // The top level: both nodes' children entered are pushed; then the last is taken.
            for node in &self.nodes[root as usize..][..2] {
                let (mut mask, _) = rb.hits(node, t_max);
                while mask != 0 {
                    stack[sp] = node.child[mask.trailing_zeros() as usize];
                    self.prefetch_child(stack[sp]);
                    sp += 1;
                    mask &= mask - 1;
                }
            }
            if sp == 0 {
                return false;
            }
            sp -= 1;
            cur = stack[sp];
        }
        loop {
            if cur & LEAF_BIT == 0 {
                let node = &self.nodes[cur as usize];
                let (mut mask, _) = rb.hits(node, t_max);
                if mask != 0 {
                    // Go down into the first child entered; push the others.
                    cur = node.child[mask.trailing_zeros() as usize];
                    mask &= mask - 1;
                    while mask != 0 {
                        stack[sp] = node.child[mask.trailing_zeros() as usize];
                        self.prefetch_child(stack[sp]);
                        sp += 1;
                        mask &= mask - 1;
                    }
                    continue;
                }
            } else {
                let (first, count) = leaf_parts(cur);
                let (pre, pr) = &*prepared.get_or_insert_with(|| {
                    let pre = TriRay::new(ray.d);
                    (pre, PackRay::new(ray, &pre))
                });
                for j in 0..count.div_ceil(4) {
                    let pack = &self.packs[first + j];
                    let lanes = pack_lanes(count, j);
                    let m = if pack.all_other() {
                        lanes
                    } else {
                        pack.candidates(pr, t_max) & lanes
                    };
                    if m != 0 && self.any_candidate_hit(pack, m, ray, pre, pr, t_max) {
                        return true;
                    }
                }
            }
            if sp == 0 {
                return false;
            }
            sp -= 1;
            cur = stack[sp];
        }
    }
}

impl<T: PrimitiveTests> Intersector for Bvh<T> {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        let root = self.root?;
        self.with_stack(|stack| self.intersect_with(root, ray, t_max, stack))
    }

    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        let Some(root) = self.root else {
            return false;
        };
        if self.stack_needed <= 16 {
            self.occluded_with(root, ray, t_max, &mut [0; 16])
        } else if self.stack_needed <= 64 {
            self.occluded_with(root, ray, t_max, &mut [0; 64])
        } else {
            self.occluded_with(root, ray, t_max, &mut vec![0; self.stack_needed])
        }
    }

    fn intersect_many(&self, rays: RaySlice<'_>, t_max: &[f32], out: &mut [Option<Hit>]) {
        self.many(rays, t_max, PacketOut::Hits(out));
    }

    fn intersect_lanes(&self, rays: RaySlice<'_>, t_max: &[f32], out: &mut HitLanes) {
        out.resize(rays.len());
        self.many(rays, t_max, PacketOut::Lanes(out));
    }

    fn occluded_many(&self, rays: RaySlice<'_>, t_max: &[f32], out: &mut [bool]) {
        self.many(rays, t_max, PacketOut::Blocked(out));
    }

    fn memory_bytes(&self) -> usize {
        size_of_val(self.nodes.as_slice())
            + size_of_val(self.packs.as_slice())
            + size_of_val(self.prims.as_slice())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::{Sphere, Triangle};

    fn grid_mesh(n: usize) -> Vec<Primitive> {
        let mut prims = Vec::new();
        let p = |i: usize, j: usize| {
            let (x, y) = (i as f32 / n as f32, j as f32 / n as f32);
            Vec3::new(x, y, 0.1 * (7.0 * x).sin() * (5.0 * y).cos())
        };
        for i in 0..n {
            for j in 0..n {
                prims.push(Primitive::Triangle(Triangle {
                    p: [p(i, j), p(i + 1, j), p(i + 1, j + 1)],
                }));
                prims.push(Primitive::Triangle(Triangle {
                    p: [p(i, j), p(i + 1, j + 1), p(i, j + 1)],
                }));
            }
        }
        prims
    }

    /// The held bytes are the nodes, the packs and the primitive copy: at least a pack slot
    /// and a primitive per triangle, and linear in the mesh (no build temporaries).
    #[test]
    fn memory_bytes_counts_nodes_packs_and_primitives() {
        let small = Bvh::new(&grid_mesh(16));
        let large = Bvh::new(&grid_mesh(64));
        for (bvh, n) in [(&small, 2 * 16 * 16), (&large, 2 * 64 * 64)] {
            let floor = n * (size_of::<TriPack>() / 4 + size_of::<Primitive>());
            assert!(
                bvh.memory_bytes() >= floor,
                "{} < {floor}",
                bvh.memory_bytes()
            );
            assert!(
                bvh.memory_bytes() < 3 * floor,
                "{} ≥ 3 × {floor}",
                bvh.memory_bytes()
            );
        }
    }

    #[test]
    fn node_sizes() {
        assert_eq!(size_of::<Node>(), 32);
        assert_eq!(size_of::<Node4>(), 128);
    }

    #[test]
    fn empty_scene_has_no_hits() {
        let bvh = Bvh::new(&[]);
        let ray = Ray::new(Vec3::ZERO, Vec3::Z);
        assert_eq!(bvh.intersect(&ray, f32::INFINITY), None);
        assert!(!bvh.occluded(&ray, f32::INFINITY));
        assert_eq!(bvh.depth(), 0);
    }

    #[test]
    fn single_primitive() {
        let s = Primitive::Sphere(Sphere {
            center: Vec3::new(0.0, 0.0, -5.0),
            radius: 1.0,
        });
        let bvh = Bvh::new(&[s]);
        assert_eq!(bvh.node_count(), 1);
        let ray = Ray::new(Vec3::ZERO, -Vec3::Z);
        let hit = bvh.intersect(&ray, f32::INFINITY).unwrap();
        assert_eq!((hit.prim, hit.hit.t), (0, 4.0));
        assert!(bvh.intersect(&ray, 4.0).is_none(), "t_max is exclusive");
        assert!(bvh.occluded(&ray, 4.5) && !bvh.occluded(&ray, 4.0));
    }

    #[test]
    fn identical_primitives_report_the_lowest_id() {
        // 1000 copies of one triangle: one centroid, median splits, every hit an exact tie.
        let tri = Primitive::Triangle(Triangle {
            p: [
                Vec3::new(-1.0, -1.0, -2.0),
                Vec3::new(1.0, -1.0, -2.0),
                Vec3::new(0.0, 1.0, -2.0),
            ],
        });
        let prims = vec![tri; 1000];
        let bvh = Bvh::new(&prims);
        assert!(
            bvh.depth() <= 12,
            "median splits keep the tree shallow: {}",
            bvh.depth()
        );
        for d in [-Vec3::Z, Vec3::new(0.1, 0.2, -1.0).normalize()] {
            let ray = Ray::new(Vec3::ZERO, d);
            let hit = bvh.intersect(&ray, f32::INFINITY).unwrap();
            assert_eq!(hit.prim, 0);
            assert_eq!(
                Some(hit),
                super::super::brute::Brute::new(&prims).intersect(&ray, f32::INFINITY)
            );
        }
    }

    #[test]
    fn coincident_centroids_of_different_sizes() {
        // Nested spheres share a centre; the ray from outside must hit the largest one.
        let prims: Vec<_> = (1..=100)
            .map(|k| {
                Primitive::Sphere(Sphere {
                    center: Vec3::ZERO,
                    radius: k as f32,
                })
            })
            .collect();
        let bvh = Bvh::new(&prims);
        let hit = bvh
            .intersect(
                &Ray::new(Vec3::new(0.0, 0.0, 500.0), -Vec3::Z),
                f32::INFINITY,
            )
            .unwrap();
        assert_eq!((hit.prim, hit.hit.t), (99, 400.0));
        let inside = bvh
            .intersect(&Ray::new(Vec3::new(0.0, 0.0, 0.5), Vec3::Z), f32::INFINITY)
            .unwrap();
        assert_eq!((inside.prim, inside.hit.t), (0, 0.5));
    }

    #[test]
    fn build_is_deterministic_across_runs_and_thread_counts() {
        let prims = grid_mesh(200); // 80k triangles: the top levels are built in parallel
        let reference = Bvh::new(&prims);
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let bvh = pool.install(|| Bvh::new(&prims));
            assert!(bvh == reference, "different tree with {threads} threads");
        }
        // Every primitive appears once in the leaves, and each pack lane holds its slot's.
        let mut ids = Vec::new();
        for node in &reference.nodes {
            for lane in 0..4 {
                let r = node.child[lane];
                if node.valid & (1 << lane) != 0 && r & LEAF_BIT != 0 {
                    let (first, count) = leaf_parts(r);
                    for k in 0..count {
                        ids.push(reference.packs[first + k / 4].id(k % 4));
                    }
                    for j in 0..count.div_ceil(4) {
                        let pack = &reference.packs[first + j];
                        let lanes = (4 * j..(4 * j + 4).min(count)).map(|k| {
                            let id = pack.id(k % 4);
                            match &prims[id as usize] {
                                Primitive::Triangle(t) => (id, Some(t)),
                                _ => (id, None),
                            }
                        });
                        assert!(*pack == TriPack::new(lanes));
                    }
                }
            }
        }
        ids.sort_unstable();
        assert_eq!(ids.len(), prims.len());
        assert!(ids.iter().enumerate().all(|(i, &id)| id as usize == i));
        assert!(reference.depth() <= MAX_DEPTH);
    }

    #[test]
    fn floor_and_ceiling_of_a_room_get_leaves_of_their_own() {
        // Two quads 20 apart: the SAH alone keeps the four triangles in one leaf whose box is
        // the whole room; a ray between them, going sideways, then enters neither flat box.
        let quad = |y: f32| {
            let p = |x: f32, z: f32| Vec3::new(x, y, z);
            [
                [p(-15.0, -30.0), p(15.0, -30.0), p(15.0, 30.0)],
                [p(-15.0, -30.0), p(15.0, 30.0), p(-15.0, 30.0)],
            ]
            .map(|p| Primitive::Triangle(Triangle { p }))
        };
        let prims: Vec<Primitive> = quad(-10.0).into_iter().chain(quad(10.0)).collect();
        let bvh = Bvh::new(&prims);
        assert_eq!((bvh.leaf_count, bvh.node_count()), (2, 3));
        let ray = Ray::new(Vec3::ZERO, Vec3::X);
        let mask = RayBoxes::new(&ray).hits(&bvh.nodes[0], f32::INFINITY).0;
        assert_eq!(mask, 0, "a sideways ray enters neither leaf");
        let up = Ray::new(Vec3::ZERO, Vec3::Y);
        assert_eq!(
            bvh.intersect(&up, f32::INFINITY).map(|h| h.hit.t),
            Some(10.0)
        );
        assert!(bvh.occluded(&up, 11.0) && !bvh.occluded(&up, 9.0));
    }

    /// The seed room's shape: five walls of two triangles each around the origin, and four
    /// spheres near the floor.
    fn room() -> Vec<Primitive> {
        let quad = |c: [Vec3; 4]| {
            [[c[0], c[1], c[2]], [c[0], c[2], c[3]]].map(|p| Primitive::Triangle(Triangle { p }))
        };
        let v = Vec3::new;
        let mut prims = Vec::new();
        for x in [-15.0, 15.0] {
            prims.extend(quad([
                v(x, -10.0, -30.0),
                v(x, 10.0, -30.0),
                v(x, 10.0, 30.0),
                v(x, -10.0, 30.0),
            ]));
        }
        for y in [-10.0, 10.0] {
            prims.extend(quad([
                v(-15.0, y, -30.0),
                v(15.0, y, -30.0),
                v(15.0, y, 30.0),
                v(-15.0, y, 30.0),
            ]));
        }
        prims.extend(quad([
            v(-15.0, -10.0, -30.0),
            v(15.0, -10.0, -30.0),
            v(15.0, 10.0, -30.0),
            v(-15.0, 10.0, -30.0),
        ]));
        for x in [-8.0, -3.0, 3.0, 8.0] {
            prims.push(Primitive::Sphere(Sphere {
                center: v(x, -8.0, -20.0),
                radius: 2.0,
            }));
        }
        prims
    }

    #[test]
    fn a_room_has_its_walls_side_by_side_in_the_top_level() {
        let prims = room();
        let bvh = Bvh::new(&prims);
        assert!(bvh.pair, "a top level of two nodes");
        let root = bvh.root.expect("not empty") as usize;
        let top = &bvh.nodes[root..root + 2];
        let children: u32 = top.iter().map(|n| n.valid.count_ones()).sum();
        assert_eq!(children, 8);
        // No box of the top level holds a point in the middle of the room: no node there
        // holds two walls, so no node is visited by every ray from inside.
        let p = Vec3::new(0.0, 0.0, -5.0);
        for node in top {
            for c in 0..4 {
                if node.valid & (1 << c) != 0 {
                    let lo = Vec3::new(
                        node.bounds[0][0][c],
                        node.bounds[0][1][c],
                        node.bounds[0][2][c],
                    );
                    let hi = Vec3::new(
                        node.bounds[1][0][c],
                        node.bounds[1][1][c],
                        node.bounds[1][2][c],
                    );
                    assert!(
                        !(p.cmpge(lo).all() && p.cmple(hi).all()),
                        "box {lo} {hi} holds {p}"
                    );
                }
            }
        }
        // Rays from inside (towards the walls, or out of the open side), one at a time and in
        // packets, find brute force's hits.
        let brute = crate::accel::brute::Brute::new(&prims);
        let mut rng = crate::testing::Rng::new(5);
        let rays: Vec<Ray> = (0..2000)
            .map(|_| {
                let o = Vec3::new(
                    rng.range_f32(-14.0, 14.0),
                    rng.range_f32(-9.0, 9.0),
                    rng.range_f32(-29.0, 29.0),
                );
                let d = Vec3::new(
                    rng.range_f32(-1.0, 1.0),
                    rng.range_f32(-1.0, 1.0),
                    rng.range_f32(-1.0, 1.0),
                );
                Ray::new(o, d)
            })
            .collect();
        let lanes: crate::ray::RayLanes = rays.iter().copied().collect();
        let t_max = vec![f32::INFINITY; rays.len()];
        let mut hits = vec![None; rays.len()];
        bvh.intersect_many(lanes.slice(), &t_max, &mut hits);
        let short = vec![5.0; rays.len()];
        let mut blocked = vec![false; rays.len()];
        bvh.occluded_many(lanes.slice(), &short, &mut blocked);
        for (k, ray) in rays.iter().enumerate() {
            let want = brute.intersect(ray, f32::INFINITY);
            assert_eq!(bvh.intersect(ray, f32::INFINITY), want);
            assert_eq!(hits[k], want, "ray {k} in a packet");
            let want = brute.occluded(ray, 5.0);
            assert_eq!(bvh.occluded(ray, 5.0), want);
            assert_eq!(blocked[k], want, "shadow ray {k} in a packet");
        }
    }

    #[test]
    fn ray_in_a_slab_plane_is_not_culled() {
        // The ray runs exactly in the plane x = 1 of the box's face (0·∞ = NaN in the slab test)
        // and hits the triangle's edge there.
        let tri = Primitive::Triangle(Triangle {
            p: [
                Vec3::new(0.0, -1.0, -3.0),
                Vec3::new(1.0, -1.0, -3.0),
                Vec3::new(1.0, 1.0, -3.0),
            ],
        });
        let bvh = Bvh::new(std::slice::from_ref(&tri));
        let ray = Ray::new(Vec3::new(1.0, 0.5, 0.0), -Vec3::Z);
        let brute = super::super::brute::Brute::new(&[tri]).intersect(&ray, f32::INFINITY);
        assert_eq!(bvh.intersect(&ray, f32::INFINITY), brute);
        assert!(brute.is_some());
    }
}
