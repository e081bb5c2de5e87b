//! A wave's point-light terms at its diffuse hits, and its dielectric hits' lobes, many hits at
//! a time.
//!
//! [`point_terms`] computes for one point light, at every diffuse hit of a wave, what
//! `Whitted::light_terms` computes at one hit under the [`super::Robust`] policy: the direction
//! and squared distance to the light ([`crate::light::towards`]), the Lambertian value times the
//! cosine ([`crate::bsdf::lambert`]), the spawned origin ([`crate::ray::spawn_point`]) and the
//! shadow ray to the light, and the term `f · I / d²` ([`crate::light::intensity_term`] with
//! `Robust`'s falloff). [`dielectric_lobes`] likewise computes, at every dielectric hit of a
//! wave, what `Bsdf::scatter` and the spawned origins give one hit at a time: the exact Fresnel
//! parts ([`crate::fresnel::fresnel_dielectric`], in f64 lanes), the reflected and refracted
//! directions and weights ([`crate::bsdf::dielectric_lobes`]), and each lobe's origin. The
//! triangle and sphere surface points of a wave's hits are made here too
//! ([`crate::shape::triangle_point`], [`crate::shape::sphere_point`]), and a triangle hit seen
//! from behind is dropped by [`crate::bsdf::sees_front`].
//!
//! Each of those is the one function the scalar code calls, `#[inline(always)]` and without
//! branches: the kernels are loops over arrays of [`LANES`] hits that call it lane by lane,
//! compiled inside the SIMD dispatch ([`crate::simd::run`]) so that LLVM turns the loops into
//! vector code at every level. Rust contracts no multiply and add into an FMA, so the values
//! are the scalar ones bit for bit, whether or not the loops are vectorised. What is this
//! module's own is the plumbing: blocks, runs, partial blocks and compaction.

use glam::Vec3;

use super::{LightTerms, Policy, Robust};
use crate::accel::HitLanes;
use crate::bsdf;
use crate::fresnel::fresnel_dielectric;
use crate::light::{PointLight, intensity_term, towards};
use crate::ray::{Ray, RaySlice, dot, spawn_point};
use crate::scene::Interaction;
use crate::shape::{Sphere, SurfacePoint, Triangle, sphere_point, triangle_point};
use crate::simd::{Kernel, Lanes};

/// Hits computed side by side.
const LANES: usize = 16;

/// Three coordinates of `LANES` hits.
type V3 = [[f32; LANES]; 3];

/// Sets lane `j` of `v` to `x`.
#[inline(always)]
fn set(v: &mut V3, j: usize, x: Vec3) {
    v[0][j] = x.x;
    v[1][j] = x.y;
    v[2][j] = x.z;
}

/// Lane `j` of `v`.
#[inline(always)]
fn get(v: &V3, j: usize) -> Vec3 {
    Vec3::from(lane(v, j))
}

/// Lane `j` of `v`, as coordinates (a function, not a closure: a closure left out of line is
/// compiled without the kernels' target features).
#[inline(always)]
fn lane(v: &V3, j: usize) -> [f32; 3] {
    [v[0][j], v[1][j], v[2][j]]
}

/// Where rays leave [`LANES`] surface points: each point, its error bound and its geometric
/// normal (all that `Robust`'s spawn origin reads).
#[derive(Clone, Copy, Debug)]
struct Surfaces {
    p: V3,
    p_error: V3,
    n_geo: V3,
}

impl Surfaces {
    const ZERO: Self = Self {
        p: [[0.0; LANES]; 3],
        p_error: [[0.0; LANES]; 3],
        n_geo: [[0.0; LANES]; 3],
    };

    /// [`spawn_point`] (the one spawn-origin formula) in lane `j`.
    #[inline(always)]
    fn spawn(&self, j: usize, w: [f32; 3]) -> [f32; 3] {
        spawn_point(
            lane(&self.p, j),
            lane(&self.p_error, j),
            lane(&self.n_geo, j),
            w,
        )
    }
}

/// [`LANES`] diffuse hits of a wave, coordinate by coordinate, waiting for their light terms:
/// the surface point, its error bound and geometric normal, and what its BSDF does
/// (`Scatter::Diffuse`'s reflectance and normal), with the vertex the terms belong to.
#[derive(Clone, Copy, Debug)]
struct Block {
    vertex: [u32; LANES],
    surface: Surfaces,
    n: V3,
    reflectance: V3,
    /// The hits whose point and error bound are still to be made from `corners` and `bary`
    /// ([`DiffuseHits::finish_points`]).
    pending: [bool; LANES],
    /// A pending hit's triangle, corner by corner (`corners[3 k + a]`: coordinate `a` of
    /// corner `k`), and its barycentrics (b1, b2).
    corners: [[f32; LANES]; 9],
    bary: [[f32; LANES]; 2],
}

impl Block {
    const ZERO: Self = Self {
        vertex: [0; LANES],
        surface: Surfaces::ZERO,
        n: [[0.0; LANES]; 3],
        reflectance: [[0.0; LANES]; 3],
        pending: [false; LANES],
        corners: [[0.0; LANES]; 9],
        bary: [[0.0; LANES]; 2],
    };
}

/// The fewest hits on one triangle in a row that `Whitted::flat_diffuse_hits` adds together
/// ([`DiffuseHits::push_triangle_run`]); shorter runs are added one hit at a time.
pub(super) const MIN_RUN: usize = 4;

/// The vertices and barycentrics of the first [`LANES`] hits of `slots` (hit `s` of `hits`,
/// vertex `index[s]`, ray `s` of `rays`) if there are that many and every one sees the front
/// of `n` ([`bsdf::sees_front`], as one hit at a time tests it).
#[inline(always)]
fn whole_block(
    rays: RaySlice<'_>,
    index: &[usize],
    hits: &HitLanes,
    slots: std::ops::Range<usize>,
    n: Vec3,
) -> Option<WholeBlock> {
    let end = slots.start.checked_add(LANES).filter(|&e| e <= slots.end)?;
    let part = slots.start..end;
    let lanes = |v: &[f32]| -> [f32; LANES] { v[part.clone()].try_into().expect("LANES") };
    let (dx, dy, dz) = (lanes(rays.d[0]), lanes(rays.d[1]), lanes(rays.d[2]));
    let n = n.to_array();
    let mut front = true;
    for l in 0..LANES {
        front &= bsdf::sees_front([-dx[l], -dy[l], -dz[l]], n);
    }
    if !front {
        return None;
    }
    let index: &[usize; LANES] = index[part.clone()].try_into().expect("LANES");
    let mut vertex = [0; LANES];
    for l in 0..LANES {
        vertex[l] = index[l] as u32;
    }
    Some(WholeBlock {
        vertex,
        bary: [lanes(&hits.b1), lanes(&hits.b2)],
    })
}

/// What [`whole_block`] finds: a block's vertices and barycentrics.
struct WholeBlock {
    vertex: [u32; LANES],
    bary: [[f32; LANES]; 2],
}

/// Sets lanes `first..` of `block` to a pending triangle hit on the triangle with `corners`,
/// normal `n` and reflectance `rho` (the per-hit vertex and barycentrics are written apart).
/// Inlined, so that `first = 0` becomes whole-array stores.
#[inline(always)]
fn fill_block(block: &mut Block, corners: &[f32; 9], n: &[f32; 3], rho: &[f32; 3], first: usize) {
    for (k, &c) in corners.iter().enumerate() {
        block.corners[k][first..].fill(c);
    }
    for a in 0..3 {
        block.surface.n_geo[a][first..].fill(n[a]);
        block.n[a][first..].fill(n[a]);
        block.reflectance[a][first..].fill(rho[a]);
    }
    block.pending[first..].fill(true);
}

/// A wave's diffuse hits in blocks of [`LANES`], in the order they were pushed. The blocks are
/// kept from wave to wave; the lanes past the last hit hold old values, computed and dropped.
#[derive(Debug, Default)]
pub(super) struct DiffuseHits {
    blocks: Vec<Block>,
    len: usize,
}

struct TrianglePoints<'a> {
    hits: &'a mut DiffuseHits,
}

impl Kernel for TrianglePoints<'_> {
    #[inline(always)]
    fn run<const W: usize, S: Lanes<W>>(self) {
        let blocks = self.hits.len.div_ceil(LANES);
        for block in &mut self.hits.blocks[..blocks] {
            if block.pending.contains(&true) {
                triangle_points(block);
            }
        }
    }
}

/// [`TrianglePoints`] for one block: every lane computed ([`triangle_point`], the one
/// formula), the pending ones kept.
#[inline(always)]
fn triangle_points(block: &mut Block) {
    let (c, bary) = (&block.corners, &block.bary);
    let mut p: V3 = [[0.0; LANES]; 3];
    let mut err: V3 = [[0.0; LANES]; 3];
    for j in 0..LANES {
        let mut corners = [[0.0f32; 3]; 3];
        for (k, corner) in corners.iter_mut().enumerate() {
            for a in 0..3 {
                corner[a] = c[3 * k + a][j];
            }
        }
        let (pj, ej) = triangle_point(corners, bary[0][j], bary[1][j]);
        for a in 0..3 {
            p[a][j] = pj[a];
            err[a][j] = ej[a];
        }
    }
    for a in 0..3 {
        for j in 0..LANES {
            if block.pending[j] {
                block.surface.p[a][j] = p[a][j];
                block.surface.p_error[a][j] = err[a][j];
            }
        }
    }
}

/// [`LANES`] sphere hits of a wave: each sphere, ray and `t`, and once made, the surface point
/// ([`SphereHits::finish`]).
#[derive(Clone, Copy, Debug)]
struct SphereBlock {
    centre: V3,
    radius: [f32; LANES],
    o: V3,
    d: V3,
    t: [f32; LANES],
    p: V3,
    p_error: V3,
    n: V3,
}

/// A wave's sphere hits in blocks of [`LANES`], in the order they were pushed, whose surface
/// points ([`Sphere::surface_point`]) are made together in f64 lanes. The blocks are kept from
/// wave to wave; the lanes past the last hit hold old values, computed and dropped.
#[derive(Debug, Default)]
pub(super) struct SphereHits {
    blocks: Vec<SphereBlock>,
    len: usize,
}

impl SphereHits {
    pub(super) fn clear(&mut self) {
        self.len = 0;
    }

    /// Adds the hit of ray `i` of `rays` on `sphere` at `t`. The ray is read coordinate by
    /// coordinate from the wave's lanes (a `Ray` made first would be stored piecewise and
    /// read back by wider loads, a store-forwarding stall).
    #[inline(always)]
    pub(super) fn push(&mut self, sphere: &Sphere, rays: RaySlice<'_>, i: usize, t: f32) {
        let (b, j) = (self.len / LANES, self.len % LANES);
        self.len += 1;
        if b == self.blocks.len() {
            let zero = [[0.0; LANES]; 3];
            self.blocks.push(SphereBlock {
                centre: zero,
                radius: [0.0; LANES],
                o: zero,
                d: zero,
                t: [0.0; LANES],
                p: zero,
                p_error: zero,
                n: zero,
            });
        }
        let block = &mut self.blocks[b];
        set(&mut block.centre, j, sphere.center);
        block.radius[j] = sphere.radius;
        for a in 0..3 {
            block.o[a][j] = rays.o[a][i];
            block.d[a][j] = rays.d[a][i];
        }
        block.t[j] = t;
    }

    /// Makes every hit's surface point ([`sphere_point`], the function `Sphere::surface_point`
    /// is), 16 hits at a time.
    pub(super) fn finish(&mut self) {
        if self.len > 0 {
            crate::simd::run(SpherePoints { hits: self });
        }
    }

    /// The surface point of hit `k`, in push order.
    #[inline(always)]
    pub(super) fn point(&self, k: usize) -> SurfacePoint {
        debug_assert!(k < self.len);
        let (block, j) = (&self.blocks[k / LANES], k % LANES);
        SurfacePoint {
            p: get(&block.p, j),
            p_error: get(&block.p_error, j),
            n: get(&block.n, j),
        }
    }
}

/// [`SphereHits::finish`], compiled for each SIMD level.
struct SpherePoints<'a> {
    hits: &'a mut SphereHits,
}

impl Kernel for SpherePoints<'_> {
    #[inline(always)]
    fn run<const W: usize, S: Lanes<W>>(self) {
        let blocks = self.hits.len.div_ceil(LANES);
        for block in &mut self.hits.blocks[..blocks] {
            sphere_points(block);
        }
    }
}

/// [`SpherePoints`] for one block, every lane computed: [`sphere_point`], the one formula.
#[inline(always)]
fn sphere_points(block: &mut SphereBlock) {
    for j in 0..LANES {
        let [p, p_error, n] = sphere_point(
            lane(&block.centre, j),
            block.radius[j],
            lane(&block.o, j),
            lane(&block.d, j),
            block.t[j],
        );
        for a in 0..3 {
            block.p[a][j] = p[a];
            block.p_error[a][j] = p_error[a];
            block.n[a][j] = n[a];
        }
    }
}

/// One hit of [`DiffuseHits`], as the lights other than point lights take it.
pub(super) struct DiffuseHit {
    pub vertex: u32,
    /// The surface: position, error bound and geometric normal (all that a light's incidence
    /// and `Robust`'s spawn origin read), the shading normal `n`, the rest zero.
    pub it: Interaction,
    pub reflectance: Vec3,
    pub n: Vec3,
}

impl DiffuseHits {
    pub(super) fn clear(&mut self) {
        self.len = 0;
    }

    /// Adds the diffuse hit at `it` of vertex `vertex`, whose BSDF scatters as
    /// `Scatter::Diffuse { reflectance, n }`.
    #[inline(always)]
    pub(super) fn push(&mut self, vertex: u32, it: &Interaction, reflectance: Vec3, n: Vec3) {
        self.push_parts(vertex, [it.p, it.p_error, it.n_geo], reflectance, n);
    }

    /// [`DiffuseHits::push`] from the interaction's point, error bound and geometric normal.
    #[inline(always)]
    pub(super) fn push_parts(
        &mut self,
        vertex: u32,
        [p, p_error, n_geo]: [Vec3; 3],
        reflectance: Vec3,
        n: Vec3,
    ) {
        let (block, j) = self.add(vertex, false, [n_geo, n, reflectance]);
        set(&mut block.surface.p, j, p);
        set(&mut block.surface.p_error, j, p_error);
    }

    /// Adds the diffuse hit of vertex `vertex` at barycentrics (`b1`, `b2`) of `tri`, with its
    /// geometric normal `n` as the shading normal, whose BSDF scatters as
    /// `Scatter::Diffuse { reflectance, n }`: as [`DiffuseHits::push`] of its interaction,
    /// with the point and error bound (`Triangle::point`) left to
    /// [`DiffuseHits::finish_points`].
    #[inline(always)]
    pub(super) fn push_triangle(
        &mut self,
        vertex: u32,
        tri: &Triangle,
        (b1, b2): (f32, f32),
        reflectance: Vec3,
        n: Vec3,
    ) {
        let (block, j) = self.add(vertex, true, [n, n, reflectance]);
        for (k, corner) in tri.p.iter().enumerate() {
            for a in 0..3 {
                block.corners[3 * k + a][j] = corner[a];
            }
        }
        (block.bary[0][j], block.bary[1][j]) = (b1, b2);
    }

    /// [`DiffuseHits::push_triangle`] of each hit of `slots` (all on `tri`) that sees the
    /// front of `n`, in order: hit `s` of `hits`, of vertex `index[s]`, with the direction of
    /// ray `s` of `rays`. The triangle's values are written once for each block's lanes.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn push_triangle_run(
        &mut self,
        tri: &Triangle,
        reflectance: Vec3,
        n: Vec3,
        rays: RaySlice<'_>,
        index: &[usize],
        hits: &HitLanes,
        slots: std::ops::Range<usize>,
    ) {
        let corners: [f32; 9] = std::array::from_fn(|i| tri.p[i / 3][i % 3]);
        let normal = n.to_array();
        let rho = reflectance.to_array();
        let mut s = slots.start;
        while s < slots.end {
            let b = self.len / LANES;
            if b == self.blocks.len() {
                self.blocks.push(Block::ZERO);
            }
            let block = &mut self.blocks[b];
            let (first, mut j) = (self.len % LANES, self.len % LANES);
            if first == 0
                && let Some(whole) = whole_block(rays, index, hits, s..slots.end, n)
            {
                // A whole block of hits that all see the front: copied as arrays.
                block.vertex = whole.vertex;
                block.bary = whole.bary;
                fill_block(block, &corners, &normal, &rho, 0);
                self.len += LANES;
                s += LANES;
                continue;
            }
            while j < LANES && s < slots.end {
                // `sees_front(−d, n)`, as one hit at a time: a hit seen from behind adds nothing
                // (its lane is written and then taken by the next).
                let wo = [-rays.d[0][s], -rays.d[1][s], -rays.d[2][s]];
                block.vertex[j] = index[s] as u32;
                (block.bary[0][j], block.bary[1][j]) = (hits.b1[s], hits.b2[s]);
                j += usize::from(bsdf::sees_front(wo, normal));
                s += 1;
            }
            // The lanes from `first` to the block's end: those past `j` are written again
            // by whatever hit takes them next (or lie past the last hit).
            if first == 0 {
                fill_block(block, &corners, &normal, &rho, 0);
            } else {
                fill_block(block, &corners, &normal, &rho, first);
            }
            self.len = b * LANES + j;
        }
    }

    /// Starts the next hit (a new block if need be): its vertex, whether its point is still to
    /// be made, and its geometric normal, shading normal and reflectance; the block and lane
    /// where the rest goes.
    #[inline(always)]
    fn add(
        &mut self,
        vertex: u32,
        pending: bool,
        [n_geo, n, reflectance]: [Vec3; 3],
    ) -> (&mut Block, usize) {
        let (b, j) = (self.len / LANES, self.len % LANES);
        self.len += 1;
        if b == self.blocks.len() {
            self.blocks.push(Block::ZERO);
        }
        let block = &mut self.blocks[b];
        block.pending[j] = pending;
        block.vertex[j] = vertex;
        set(&mut block.surface.n_geo, j, n_geo);
        set(&mut block.n, j, n);
        set(&mut block.reflectance, j, reflectance);
        (block, j)
    }

    /// Makes the point and error bound of every hit added by [`DiffuseHits::push_triangle`]:
    /// [`triangle_point`] (the function `Triangle::point` is), 16 hits at a time.
    pub(super) fn finish_points(&mut self) {
        if self.len > 0 {
            crate::simd::run(TrianglePoints { hits: self });
        }
    }

    /// The hits one at a time, in order.
    pub(super) fn iter(&self) -> impl Iterator<Item = DiffuseHit> + '_ {
        (0..self.len).map(|i| {
            let (block, j) = (&self.blocks[i / LANES], i % LANES);
            DiffuseHit {
                vertex: block.vertex[j],
                it: Interaction {
                    p: get(&block.surface.p, j),
                    p_error: get(&block.surface.p_error, j),
                    n_geo: get(&block.surface.n_geo, j),
                    n_shading: get(&block.n, j),
                    uv: glam::Vec2::ZERO,
                    shape: 0,
                    local_prim: 0,
                    bary: glam::Vec2::ZERO,
                },
                reflectance: get(&block.reflectance, j),
                n: get(&block.n, j),
            }
        })
    }
}

/// The blocks that hold the first `len` hits, each with its number of hits (the blocks past
/// them are left from earlier waves).
fn in_blocks<B>(blocks: &[B], len: usize) -> impl Iterator<Item = (&B, usize)> {
    let (full, rest) = (len / LANES, len % LANES);
    blocks[..full]
        .iter()
        .map(|b| (b, LANES))
        .chain((rest > 0).then(|| (&blocks[full], rest)))
}

/// Appends to `out` the terms of point light `light` at `hits`, in the order of `hits`: for
/// each hit that the light reaches with a non-zero value, the vertex and `f · I / d²`, and the
/// shadow ray from the spawned origin to the light (`t_max = 1`).
pub(super) fn point_terms(light: &PointLight, hits: &DiffuseHits, out: &mut LightTerms) {
    if hits.len == 0 {
        return;
    }
    crate::simd::run(PointTerms { light, hits, out });
}

struct PointTerms<'a> {
    light: &'a PointLight,
    hits: &'a DiffuseHits,
    out: &'a mut LightTerms,
}

impl Kernel for PointTerms<'_> {
    #[inline(always)]
    fn run<const W: usize, S: Lanes<W>>(self) {
        for (block, len) in in_blocks(&self.hits.blocks, self.hits.len) {
            point_block(self.light, block, len, self.out);
        }
    }
}

/// [`point_terms`] for the first `len` hits of `block`.
#[inline(always)]
fn point_block(light: &PointLight, block: &Block, len: usize, out: &mut LightTerms) {
    let (p, n, rho) = (&block.surface.p, &block.n, &block.reflectance);
    let (lp, li) = (light.position.to_array(), light.intensity.to_array());
    let mut keep = [false; LANES];
    let mut l: V3 = [[0.0; LANES]; 3];
    let mut o: V3 = [[0.0; LANES]; 3];
    let mut d: V3 = [[0.0; LANES]; 3];
    for j in 0..LANES {
        // `Light::incident` of a point light, `diffuse_eval` and `Whitted::light_term`'s term
        // under `Robust`: the one formula of each, in this lane.
        let (wi, dist2) = towards(lp, lane(p, j));
        let f = bsdf::lambert(lane(rho, j), lane(n, j), wi);
        keep[j] = !(f[0] == 0.0 && f[1] == 0.0 && f[2] == 0.0);
        let origin = block.surface.spawn(j, wi);
        let term = intensity_term(f, li, Robust.falloff(dist2));
        for a in 0..3 {
            o[a][j] = origin[a];
            d[a][j] = lp[a] - o[a][j];
            l[a][j] = term[a];
        }
    }
    if len == LANES && keep == [true; LANES] {
        // Every hit of a full block kept (the common case): appended whole.
        out.vertex.extend_from_slice(&block.vertex);
        for a in 0..3 {
            out.l[a].extend_from_slice(&l[a]);
            out.rays.o[a].extend_from_slice(&o[a]);
            out.rays.d[a].extend_from_slice(&d[a]);
        }
        out.t_max.extend_from_slice(&[1.0; LANES]);
        return;
    }
    // Compacted without branches: every hit's term is written at the next free place, which
    // only a kept one takes.
    let base = out.vertex.len();
    out.vertex.resize(base + len, 0);
    for v in &mut out.l {
        v.resize(base + len, 0.0);
    }
    out.rays.resize(base + len);
    let vertices = &mut out.vertex[base..];
    let [lx, ly, lz] = &mut out.l;
    let (lx, ly, lz) = (&mut lx[base..], &mut ly[base..], &mut lz[base..]);
    let [ox, oy, oz] = &mut out.rays.o;
    let [dx, dy, dz] = &mut out.rays.d;
    let (ox, oy, oz) = (&mut ox[base..], &mut oy[base..], &mut oz[base..]);
    let (dx, dy, dz) = (&mut dx[base..], &mut dy[base..], &mut dz[base..]);
    let mut k = 0;
    for (j, (&vertex, &kept)) in block.vertex[..len].iter().zip(&keep).enumerate() {
        vertices[k] = vertex;
        (lx[k], ly[k], lz[k]) = (l[0][j], l[1][j], l[2][j]);
        (ox[k], oy[k], oz[k]) = (o[0][j], o[1][j], o[2][j]);
        (dx[k], dy[k], dz[k]) = (d[0][j], d[1][j], d[2][j]);
        k += usize::from(kept);
    }
    out.vertex.truncate(base + k);
    for v in &mut out.l {
        v.truncate(base + k);
    }
    out.rays.truncate(base + k);
    out.t_max.resize(base + k, 1.0);
}

/// [`LANES`] dielectric hits of a wave, coordinate by coordinate: the surface point, its error
/// bound and geometric normal, the shading normal `n`, the direction `wo` towards the ray's
/// origin, the BSDF's `eta` and its reflectance and transmittance there, with the vertex.
#[derive(Clone, Copy, Debug)]
struct GlassBlock {
    vertex: [u32; LANES],
    surface: Surfaces,
    n: V3,
    wo: V3,
    eta: [f32; LANES],
    reflectance: V3,
    transmittance: V3,
}

/// A wave's dielectric hits in blocks of [`LANES`], as [`DiffuseHits`].
#[derive(Debug, Default)]
pub(super) struct DielectricHits {
    blocks: Vec<GlassBlock>,
    len: usize,
}

/// The lobes of one dielectric hit: reflection, then refraction, each with its ray (from the
/// spawned origin) and weight where `valid` has its bit (a lobe that exists, with a non-zero
/// weight, as the integrator traces it).
#[derive(Clone, Copy, Debug)]
pub(super) struct GlassLobes {
    pub vertex: u32,
    pub valid: [bool; 2],
    pub rays: [Ray; 2],
    pub weights: [Vec3; 2],
}

impl DielectricHits {
    pub(super) fn clear(&mut self) {
        self.len = 0;
    }

    /// Adds the hit at `it` of vertex `vertex`, seen from `wo`, on a `dielectric` BSDF with
    /// `eta` and the given reflectance and transmittance at the hit.
    #[inline(always)]
    pub(super) fn push(
        &mut self,
        vertex: u32,
        it: &Interaction,
        wo: Vec3,
        eta: f32,
        reflectance: Vec3,
        transmittance: Vec3,
    ) {
        let surface = [it.p, it.p_error, it.n_geo];
        self.push_parts(
            vertex,
            surface,
            it.n_shading,
            wo,
            eta,
            reflectance,
            transmittance,
        );
    }

    /// [`DielectricHits::push`] from the interaction's point, error bound and geometric normal,
    /// and its shading normal `n`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn push_parts(
        &mut self,
        vertex: u32,
        [p, p_error, n_geo]: [Vec3; 3],
        n: Vec3,
        wo: Vec3,
        eta: f32,
        reflectance: Vec3,
        transmittance: Vec3,
    ) {
        let (b, j) = (self.len / LANES, self.len % LANES);
        if b == self.blocks.len() {
            let zero = [[0.0; LANES]; 3];
            self.blocks.push(GlassBlock {
                vertex: [0; LANES],
                surface: Surfaces::ZERO,
                n: zero,
                wo: zero,
                eta: [1.0; LANES],
                reflectance: zero,
                transmittance: zero,
            });
        }
        let block = &mut self.blocks[b];
        block.vertex[j] = vertex;
        block.eta[j] = eta;
        set(&mut block.surface.p, j, p);
        set(&mut block.surface.p_error, j, p_error);
        set(&mut block.surface.n_geo, j, n_geo);
        set(&mut block.n, j, n);
        set(&mut block.wo, j, wo);
        set(&mut block.reflectance, j, reflectance);
        set(&mut block.transmittance, j, transmittance);
        self.len += 1;
    }

    pub(super) fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Appends to `out` the lobes of each hit of `hits`, in order: what `Bsdf::scatter` gives for
/// a `dielectric` BSDF under exact Fresnel, with the rays spawned as [`super::Robust`] spawns
/// them.
pub(super) fn dielectric_lobes(hits: &DielectricHits, out: &mut Vec<GlassLobes>) {
    if hits.is_empty() {
        return;
    }
    crate::simd::run(Lobes { hits, out });
}

struct Lobes<'a> {
    hits: &'a DielectricHits,
    out: &'a mut Vec<GlassLobes>,
}

impl Kernel for Lobes<'_> {
    #[inline(always)]
    fn run<const W: usize, S: Lanes<W>>(self) {
        for (block, len) in in_blocks(&self.hits.blocks, self.hits.len) {
            glass_block(block, len, self.out);
        }
    }
}

/// [`dielectric_lobes`] for the first `len` hits of `block`.
#[inline(always)]
fn glass_block(block: &GlassBlock, len: usize, out: &mut Vec<GlassLobes>) {
    let (n, wo) = (&block.n, &block.wo);
    // Per lobe (reflection, refraction): whether it is traced, direction, weight, origin.
    let mut valid = [[false; LANES]; 2];
    let mut wi: [V3; 2] = [[[0.0; LANES]; 3]; 2];
    let mut weight: [V3; 2] = [[[0.0; LANES]; 3]; 2];
    let mut origin: [V3; 2] = [[[0.0; LANES]; 3]; 2];
    for j in 0..LANES {
        let (w, nn) = (lane(wo, j), lane(n, j));
        // `Bsdf::scatter` of a dielectric under exact Fresnel: the one Fresnel formula and the
        // one lobe formula, in this lane.
        let cos = dot(w, nn);
        let fr = fresnel_dielectric(cos, block.eta[j]);
        let lobes = bsdf::dielectric_lobes(
            w,
            nn,
            cos,
            &fr,
            lane(&block.reflectance, j),
            lane(&block.transmittance, j),
        );
        for k in 0..2 {
            let (d, wt) = (lobes.wi[k], lobes.weight[k]);
            valid[k][j] = lobes.exists[k] && !(wt[0] == 0.0 && wt[1] == 0.0 && wt[2] == 0.0);
            let o = block.surface.spawn(j, d);
            for a in 0..3 {
                origin[k][a][j] = o[a];
                wi[k][a][j] = d[a];
                weight[k][a][j] = wt[a];
            }
        }
    }
    for (j, &vertex) in block.vertex[..len].iter().enumerate() {
        out.push(GlassLobes {
            vertex,
            valid: [valid[0][j], valid[1][j]],
            rays: [0, 1].map(|k| Ray::new(get(&origin[k], j), get(&wi[k], j))),
            weights: [get(&weight[0], j), get(&weight[1], j)],
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ray::RayLanes;

    /// `finish_points` gives each hit added by `push_triangle` its own triangle's point and
    /// error bound (`Triangle::point`) and leaves those added by `push` as they were, in
    /// blocks mixing both, partly filled, and reused from a longer wave.
    #[test]
    fn finish_points_makes_the_pending_points_only() {
        use crate::testing::Rng;
        let mut rng = Rng::new(11);
        let mut hits = DiffuseHits::default();
        for round in 0..3 {
            hits.clear();
            let mut want = Vec::new();
            for k in 0..[45, 7, 30][round] {
                let mut corner = || Vec3::from([0, 1, 2].map(|_| rng.next_f32() - 0.5));
                let tri = Triangle {
                    p: [corner(), corner(), corner()],
                };
                let b1 = rng.next_f32();
                let b2 = rng.next_f32() * (1.0 - b1);
                let n = Vec3::new(0.0, 0.0, 1.0);
                if k % 3 == 2 {
                    // A hit whose surface was made one at a time, kept as given.
                    let p = Vec3::from([0, 1, 2].map(|_| rng.next_f32()));
                    let it = Interaction {
                        p,
                        p_error: p * 1e-7,
                        n_geo: n,
                        n_shading: n,
                        uv: glam::Vec2::ZERO,
                        shape: 0,
                        local_prim: 0,
                        bary: glam::Vec2::ZERO,
                    };
                    hits.push(k as u32, &it, Vec3::ONE, n);
                    want.push((p, p * 1e-7));
                } else {
                    hits.push_triangle(k as u32, &tri, (b1, b2), Vec3::ONE, n);
                    want.push(tri.point(b1, b2));
                }
            }
            hits.finish_points();
            let bits = |v: Vec3| v.to_array().map(f32::to_bits);
            for (k, (h, (p, err))) in hits.iter().zip(&want).enumerate() {
                assert_eq!(h.vertex, k as u32);
                assert_eq!(bits(h.it.p), bits(*p), "round {round}, hit {k}: point");
                assert_eq!(
                    bits(h.it.p_error),
                    bits(*err),
                    "round {round}, hit {k}: bound"
                );
            }
            assert_eq!(hits.iter().count(), want.len());
        }
    }

    /// `SphereHits` gives hit `k` the surface point of its own sphere, ray and `t`
    /// (`Sphere::surface_point`), in push order, across partly filled blocks and blocks reused
    /// from a longer wave.
    #[test]
    fn sphere_hits_keep_push_order() {
        use crate::testing::Rng;
        let mut rng = Rng::new(5);
        let mut hits = SphereHits::default();
        for round in 0..3 {
            hits.clear();
            let mut rays = RayLanes::default();
            let mut cases = Vec::new();
            for _ in 0..[40, 9, 21][round] {
                let mut unit = || (rng.next_f32() - 0.5) * 2.0;
                let center = Vec3::new(unit(), unit(), unit()) * 10.0;
                let sphere = Sphere {
                    center,
                    radius: 0.5 + unit().abs(),
                };
                let d = Vec3::new(unit(), unit(), unit()).normalize();
                let ray = Ray::new(center - 4.0 * d, d);
                let t = sphere.intersect(&ray, f32::INFINITY).map_or(3.0, |h| h.t);
                rays.push(ray);
                cases.push((sphere, ray, t));
            }
            for (i, (sphere, _, t)) in cases.iter().enumerate() {
                hits.push(sphere, rays.slice(), i, *t);
            }
            hits.finish();
            let bits = |v: Vec3| v.to_array().map(f32::to_bits);
            for (k, (sphere, ray, t)) in cases.iter().enumerate() {
                let want = sphere.surface_point(ray, *t);
                let got = hits.point(k);
                assert_eq!(bits(got.p), bits(want.p), "round {round}, hit {k}: point");
                assert_eq!(
                    bits(got.p_error),
                    bits(want.p_error),
                    "round {round}, hit {k}"
                );
                assert_eq!(bits(got.n), bits(want.n), "round {round}, hit {k}: normal");
            }
        }
    }
}
