//! The native bounding volume hierarchy: a binary BVH over the scene's primitives, built with
//! the binned surface area heuristic and flattened into depth-first 32-byte nodes.
//!
//! This module owns the tree, its build and its traversal; the primitive tests themselves are
//! [`Primitive::intersect`], called unchanged, so a hit's `t` and barycentrics are bit-identical
//! to brute force.
//!
//! # Build
//! Binned SAH (Wald, "On fast construction of SAH-based bounding volume hierarchies", 2007):
//! the centroids of a node's primitives are sorted into [`BINS`] equal bins along each axis of
//! their bounds, and the node is split at the bin boundary of lowest surface area cost, or
//! made a leaf if that is cheaper and it holds at most [`MAX_LEAF`] primitives. Primitives with
//! coinciding centroids (or a tree deeper than [`MAX_SAH_DEPTH`]) are split at the object
//! median, ordered by centroid then by id, which bounds the depth and so the traversal stack.
//! Large subtrees are built in parallel with `rayon::join`; each split depends only on the
//! primitives, so the node array is identical for every run and thread count.
//!
//! Nodes are stored depth-first: an interior node's first child follows it, and it stores the
//! index of the second. Leaves index a contiguous run of a reordered copy of the primitives,
//! next to their original ids, which is what [`Hit::prim`] reports.
//!
//! # Traversal
//! Depth-first with a fixed-size stack, the near child first by the sign of the ray direction
//! along the node's split axis, and `t_max` shrinking as hits are found. The ray–box test is
//! the slab test with precomputed reciprocal directions, made robust as by Ize ("Robust BVH Ray
//! Traversal", JCGT 2013): each box's exit distance is multiplied by 1 + 2γ(3), so rounding never
//! culls a box the ray really passes through. Slabs the ray lies in exactly (0·∞ = NaN) are
//! ignored rather than culled.
//!
//! # Agreement with brute force
//! A primitive test accepts a hit exactly when its computed `t` is below `t_max` (see
//! [`crate::shape`]), so the nearest hit does not depend on the order of the tests. On an exact
//! tie in `t` brute force keeps the lowest primitive id; the BVH does the same by testing a
//! primitive with a lower id than the current best against `t_max` one ulp above the best `t`
//! (and it never culls a box whose entry distance equals the best `t`). So `intersect` returns
//! the same `Hit` as [`super::brute::Brute`] on every ray.

use super::{Hit, Intersector};
use crate::ray::{Ray, gamma, next_float_up};
use crate::shape::{Aabb, PrimHit, Primitive, TriRay};
use glam::Vec3;

/// Number of SAH bins per axis.
const BINS: usize = 16;
/// The most primitives a leaf may hold (larger nodes are always split).
const MAX_LEAF: usize = 8;
/// SAH cost of visiting a node, relative to one primitive test.
const TRAVERSAL_COST: f32 = 1.0;
/// Below this depth nodes are split by SAH; deeper ones at the object median.
const MAX_SAH_DEPTH: usize = 64;
/// Traversal stack size: at least the deepest possible tree (median splits halve the count).
const STACK_SIZE: usize = MAX_SAH_DEPTH + 40;
/// Subtrees with more primitives than this are built in parallel.
const PARALLEL_MIN_PRIMS: usize = 16 * 1024;
/// Ize's factor on a box's exit distance: covers the rounding of `(b − o) · (1/d)`.
const EXIT_SLACK: f32 = 1.0 + 2.0 * gamma(3);

/// One node of the flattened tree: 32 bytes, two per cache line.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Node {
    /// `[min, max]` of the node's box, indexed by `[is_negative(d[axis])][axis]` in traversal.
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

/// The native BVH over a fixed list of primitives.
#[derive(Clone, Debug, PartialEq)]
pub struct Bvh {
    nodes: Vec<Node>,
    /// The primitives in leaf order.
    prims: Vec<Primitive>,
    /// `ids[i]` is the index in the input list of `prims[i]`.
    ids: Vec<u32>,
}

/// Per-primitive build inputs, indexed by primitive id.
struct BuildInput {
    bounds: Vec<Aabb>,
    centroids: Vec<Vec3>,
}

impl Bvh {
    /// Builds the tree over `prims`; `Hit::prim` will be an index into `prims`.
    ///
    /// # Panics
    /// If there are 2³² or more primitives.
    #[must_use]
    pub fn new(prims: &[Primitive]) -> Self {
        assert!(
            u32::try_from(prims.len()).is_ok(),
            "a BVH holds fewer than 2^32 primitives"
        );
        let bounds: Vec<Aabb> = prims.iter().map(Primitive::bounds).collect();
        let centroids = bounds.iter().map(Aabb::centroid).collect();
        let input = BuildInput { bounds, centroids };
        let mut ids: Vec<u32> = (0..prims.len() as u32).collect();
        let nodes = if prims.is_empty() {
            Vec::new()
        } else {
            build_subtree(&input, &mut ids, 0, 0)
        };
        let prims = ids.iter().map(|&i| prims[i as usize]).collect();
        Self { nodes, prims, ids }
    }

    /// Number of nodes (interior and leaves).
    #[must_use]
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The depth of the tree (a single leaf has depth 1; an empty tree 0).
    #[must_use]
    pub fn depth(&self) -> usize {
        fn depth_of(nodes: &[Node], i: usize) -> usize {
            let n = &nodes[i];
            if n.count > 0 {
                1
            } else {
                1 + depth_of(nodes, i + 1).max(depth_of(nodes, n.offset as usize))
            }
        }
        if self.nodes.is_empty() {
            0
        } else {
            depth_of(&self.nodes, 0)
        }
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
    let mut counts = [[0u32; BINS]; 3];
    let mut boxes = [[Aabb::EMPTY; BINS]; 3];
    let scale = [
        bin_scale(cbounds, 0),
        bin_scale(cbounds, 1),
        bin_scale(cbounds, 2),
    ];
    for &i in ids {
        let c = input.centroids[i as usize];
        let b = input.bounds[i as usize];
        for a in 0..3 {
            if extent[a] > 0.0 {
                let k = bin_index(c[a], cbounds.min[a], scale[a]);
                counts[a][k] += 1;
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
        let (mut rb, mut rn) = (Aabb::EMPTY, 0u32);
        for k in (1..BINS).rev() {
            rb = rb.union(boxes[a][k]);
            rn += counts[a][k];
            right_cost[k - 1] = if rn > 0 { rb.area() * rn as f32 } else { 0.0 };
        }
        let (mut lb, mut ln) = (Aabb::EMPTY, 0u32);
        for k in 0..BINS - 1 {
            lb = lb.union(boxes[a][k]);
            ln += counts[a][k];
            if ln == 0 || ln as usize == n {
                continue;
            }
            let cost = lb.area() * ln as f32 + right_cost[k];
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
    let split_cost = TRAVERSAL_COST * area + cost;
    if n <= MAX_LEAF && split_cost >= n as f32 * area {
        return Split::Leaf;
    }
    Split::Bin { axis, bin }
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

/// A ray prepared for slab tests.
struct RayBoxes {
    o: [f32; 3],
    inv_d: [f32; 3],
    /// 1 where the direction is negative (sign bit set, so −0 counts): the box's max is entered.
    neg: [usize; 3],
}

impl RayBoxes {
    #[inline]
    fn new(ray: &Ray) -> Self {
        let inv = Vec3::ONE / ray.d;
        Self {
            o: ray.o.into(),
            inv_d: inv.into(),
            neg: [
                usize::from(inv.x.is_sign_negative()),
                usize::from(inv.y.is_sign_negative()),
                usize::from(inv.z.is_sign_negative()),
            ],
        }
    }

    /// Whether the ray meets the box of `node` at some t in [0, t_max], conservatively.
    #[inline(always)]
    fn hits(&self, node: &Node, t_max: f32) -> bool {
        let mut t0 = 0.0f32;
        let mut t1 = f32::INFINITY;
        for a in 0..3 {
            let t_in = (node.bounds[self.neg[a]][a] - self.o[a]) * self.inv_d[a];
            let t_out = (node.bounds[1 - self.neg[a]][a] - self.o[a]) * self.inv_d[a];
            // Written so that NaN (the ray lies in a slab plane) leaves t0, t1 unchanged.
            t0 = if t_in > t0 { t_in } else { t0 };
            t1 = if t_out < t1 { t_out } else { t1 };
        }
        let t1 = t1 * EXIT_SLACK;
        t0 <= if t1 < t_max { t1 } else { t_max }
    }
}

impl Intersector for Bvh {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        if self.nodes.is_empty() {
            return None;
        }
        let pre = TriRay::new(ray.d);
        let rb = RayBoxes::new(ray);
        let mut best: Option<PrimHit> = None;
        // The best t so far, one ulp above it, and its primitive id. While there is no hit,
        // best_id = 0 makes every primitive use the exclusive t_max.
        let (mut best_t, mut best_t_up, mut best_id) = (t_max, t_max, 0u32);
        let mut stack = [0u32; STACK_SIZE];
        let mut sp = 0;
        let mut i = 0usize;
        loop {
            let node = &self.nodes[i];
            if rb.hits(node, best_t) {
                if node.count > 0 {
                    let range = node.offset as usize..node.offset as usize + node.count as usize;
                    for (prim, &id) in self.prims[range.clone()].iter().zip(&self.ids[range]) {
                        // A lower id wins an exact tie, as in brute force.
                        let tm = if id < best_id { best_t_up } else { best_t };
                        if let Some(h) = prim.intersect(ray, &pre, tm) {
                            best = Some(h);
                            (best_t, best_t_up, best_id) = (h.t, next_float_up(h.t), id);
                        }
                    }
                } else {
                    let (near, far) = if rb.neg[node.axis as usize] == 1 {
                        (node.offset, i as u32 + 1)
                    } else {
                        (i as u32 + 1, node.offset)
                    };
                    stack[sp] = far;
                    sp += 1;
                    i = near as usize;
                    continue;
                }
            }
            if sp == 0 {
                break;
            }
            sp -= 1;
            i = stack[sp] as usize;
        }
        best.map(|hit| Hit { prim: best_id, hit })
    }

    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        if self.nodes.is_empty() {
            return false;
        }
        let pre = TriRay::new(ray.d);
        let rb = RayBoxes::new(ray);
        let mut stack = [0u32; STACK_SIZE];
        let mut sp = 0;
        let mut i = 0usize;
        loop {
            let node = &self.nodes[i];
            if rb.hits(node, t_max) {
                if node.count > 0 {
                    let range = node.offset as usize..node.offset as usize + node.count as usize;
                    if self.prims[range]
                        .iter()
                        .any(|p| p.intersect(ray, &pre, t_max).is_some())
                    {
                        return true;
                    }
                } else {
                    let (near, far) = if rb.neg[node.axis as usize] == 1 {
                        (node.offset, i as u32 + 1)
                    } else {
                        (i as u32 + 1, node.offset)
                    };
                    stack[sp] = far;
                    sp += 1;
                    i = near as usize;
                    continue;
                }
            }
            if sp == 0 {
                return false;
            }
            sp -= 1;
            i = stack[sp] as usize;
        }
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

    #[test]
    fn node_is_32_bytes() {
        assert_eq!(size_of::<Node>(), 32);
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
        // Every primitive appears once.
        let mut ids = reference.ids.clone();
        ids.sort_unstable();
        assert!(ids.iter().enumerate().all(|(i, &id)| id as usize == i));
        assert!(reference.depth() < STACK_SIZE);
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
        let bvh = Bvh::new(&[tri]);
        let ray = Ray::new(Vec3::new(1.0, 0.5, 0.0), -Vec3::Z);
        let brute = super::super::brute::Brute::new(&[tri]).intersect(&ray, f32::INFINITY);
        assert_eq!(bvh.intersect(&ray, f32::INFINITY), brute);
        assert!(brute.is_some());
    }
}
