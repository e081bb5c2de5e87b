//! Ray–scene intersection behind one small trait, with interchangeable implementations:
//! a brute-force reference loop ([`brute`]), a native BVH ([`bvh`]) and, behind the `embree`
//! feature, Embree 3 (`embree`, with `crate::simd` the only `unsafe` code). The native intersectors run the
//! primitive tests they are built with ([`PrimitiveTests`]); Embree runs its own triangle test
//! and refray's robust sphere test.
//!
//! Every implementation answers in terms of the scene's primitive ids and [`PrimHit`]s, and the
//! surface point is rebuilt from those by [`crate::shape::Primitive::surface_point`], so hit
//! points, normals and spawned-ray offsets do not depend on which intersector found the hit.

pub mod brute;
pub mod bvh;
#[cfg(feature = "embree")]
#[allow(unsafe_code)]
pub mod embree;
mod packed;

use crate::ray::{Ray, RaySlice};
use crate::shape::{PrimHit, Primitive, TriRay};

/// The nearest hit along a ray: which primitive, and where on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Index into `Scene::primitives`.
    pub prim: u32,
    pub hit: PrimHit,
}

/// The nearest hits of many rays, coordinate by coordinate: ray `i` hit primitive `prim[i]`
/// at `t[i]` with barycentrics `(b1[i], b2[i])` ([`PrimHit`]'s fields), or nothing where
/// `prim[i]` is [`HitLanes::NONE`] (its other entries are then unspecified). A packet writes its
/// lanes' hits here whole.
#[derive(Clone, Debug, Default)]
pub struct HitLanes {
    pub prim: Vec<u32>,
    pub t: Vec<f32>,
    pub b1: Vec<f32>,
    pub b2: Vec<f32>,
}

impl HitLanes {
    /// No hit (above every primitive id).
    pub const NONE: u32 = u32::MAX;

    /// Makes room for `len` rays' hits (their values unspecified until written).
    pub fn resize(&mut self, len: usize) {
        self.prim.resize(len, Self::NONE);
        for v in [&mut self.t, &mut self.b1, &mut self.b2] {
            v.resize(len, 0.0);
        }
    }

    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.prim.len()
    }

    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.prim.is_empty()
    }

    /// The hit of ray `i`.
    #[inline(always)]
    #[must_use]
    pub fn get(&self, i: usize) -> Option<Hit> {
        (self.prim[i] != Self::NONE).then(|| Hit {
            prim: self.prim[i],
            hit: PrimHit {
                t: self.t[i],
                b1: self.b1[i],
                b2: self.b2[i],
            },
        })
    }

    /// Sets the hit of ray `i`.
    #[inline(always)]
    pub fn set(&mut self, i: usize, hit: Option<Hit>) {
        match hit {
            Some(h) => {
                (self.prim[i], self.t[i]) = (h.prim, h.hit.t);
                (self.b1[i], self.b2[i]) = (h.hit.b1, h.hit.b2);
            }
            None => self.prim[i] = Self::NONE,
        }
    }
}

/// A ray–scene intersector over a fixed list of primitives.
pub trait Intersector: Send + Sync {
    /// The nearest hit with `t` in `(0, t_max)`.
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit>;

    /// Whether any primitive is hit with `t` in `(0, t_max)` (shadow rays).
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool;

    /// The nearest hits of several rays, `out[i]` for `rays[i]` with `t` in `(0, t_max[i])`:
    /// exactly [`Intersector::intersect`]'s answers, which an intersector may find for
    /// coherent rays together (the BVH traces them in packets; the rays come coordinate by
    /// coordinate, [`RaySlice`], so that a packet loads them whole). Every entry of `out` is
    /// written, whatever it held (callers reuse the buffer from call to call).
    fn intersect_many(&self, rays: RaySlice<'_>, t_max: &[f32], out: &mut [Option<Hit>]) {
        for ((ray, &t), o) in rays.iter().zip(t_max).zip(out) {
            *o = self.intersect(&ray, t);
        }
    }

    /// [`Intersector::intersect_many`]'s answers into `out`, resized to the rays' number.
    fn intersect_lanes(&self, rays: RaySlice<'_>, t_max: &[f32], out: &mut HitLanes) {
        const CHUNK: usize = 64;
        out.resize(rays.len());
        let mut hits = [None; CHUNK];
        for start in (0..rays.len()).step_by(CHUNK) {
            let end = (start + CHUNK).min(rays.len());
            let hits = &mut hits[..end - start];
            self.intersect_many(rays.range(start..end), &t_max[start..end], hits);
            for (k, &h) in hits.iter().enumerate() {
                out.set(start + k, h);
            }
        }
    }

    /// Whether each of several rays is blocked, `out[i]` for `rays[i]` with `t` in
    /// `(0, t_max[i])`: exactly [`Intersector::occluded`]'s answers, every entry written.
    fn occluded_many(&self, rays: RaySlice<'_>, t_max: &[f32], out: &mut [bool]) {
        for ((ray, &t), o) in rays.iter().zip(t_max).zip(out) {
            *o = self.occluded(&ray, t);
        }
    }

    /// The bytes this intersector holds once built: its nodes, its packed or copied primitives
    /// and its lookup tables (not the caller's primitive list, not build-time temporaries).
    fn memory_bytes(&self) -> usize;
}

/// The ray–primitive tests a native intersector runs, injected where it is built: refray's
/// robust tests ([`RobustTests`]) or, to chart where methods fail, classic ones
/// ([`crate::methods::PrimitiveMethods`]). The intersectors are generic over them, so the
/// default build calls the robust tests directly.
pub trait PrimitiveTests: Send + Sync + 'static {
    /// The nearest hit on `prim` with `t` in `(0, t_max)`; `pre` must be `TriRay::new(ray.d)`.
    fn intersect(&self, prim: &Primitive, ray: &Ray, pre: &TriRay, t_max: f32) -> Option<PrimHit>;
}

/// refray's robust primitive tests ([`Primitive::intersect`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RobustTests;

impl PrimitiveTests for RobustTests {
    #[inline(always)]
    fn intersect(&self, prim: &Primitive, ray: &Ray, pre: &TriRay, t_max: f32) -> Option<PrimHit> {
        prim.intersect(ray, pre, t_max)
    }
}

/// Whether `T` is [`RobustTests`]: the BVH filters triangles four at a time in SIMD packs and
/// tests spheres in f64 lanes, both of which replay the robust tests' own arithmetic, for
/// these tests alone. A type comparison, not a flag a set of tests declares: any other set
/// (the classic tests of [`crate::methods::PrimitiveMethods`]) is run primitive by primitive
/// by its own `intersect`, which is always correct.
#[inline(always)]
#[must_use]
pub fn replays_robust<T: PrimitiveTests>() -> bool {
    std::any::TypeId::of::<T>() == std::any::TypeId::of::<RobustTests>()
}

/// Which intersector to build.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AccelKind {
    /// Test every primitive: the reference.
    Brute,
    /// The native bounding volume hierarchy (binned SAH).
    Bvh,
    /// Embree 3 (needs a build with `--features embree`).
    Embree,
}

/// Builds the chosen intersector over `prims` with refray's robust primitive tests.
///
/// # Errors
/// If `kind` is [`AccelKind::Embree`] and this build has no Embree support or Embree fails; if
/// the scene has more primitives than the native BVH can hold.
pub fn build(kind: AccelKind, prims: &[Primitive]) -> anyhow::Result<Box<dyn Intersector>> {
    match kind {
        AccelKind::Embree => build_embree(prims),
        AccelKind::Brute | AccelKind::Bvh => build_native(kind, prims, RobustTests),
    }
}

/// Builds the native intersector `kind` over `prims`, testing primitives with `tests`.
/// Primitive ids and surface points are those of `prims` whatever the tests.
///
/// # Errors
/// If `kind` is not a native intersector, or the scene has more primitives than the native
/// BVH can hold.
pub fn build_native<T: PrimitiveTests>(
    kind: AccelKind,
    prims: &[Primitive],
    tests: T,
) -> anyhow::Result<Box<dyn Intersector>> {
    Ok(match kind {
        AccelKind::Brute => Box::new(brute::Brute::with_tests(prims, tests)),
        AccelKind::Bvh => {
            if prims.len() > bvh::Bvh::MAX_PRIMITIVES {
                anyhow::bail!(
                    "the scene has {} primitives; the native BVH holds at most {} (try --accel embree)",
                    prims.len(),
                    bvh::Bvh::MAX_PRIMITIVES
                );
            }
            Box::new(bvh::Bvh::with_tests(prims, tests))
        }
        AccelKind::Embree => anyhow::bail!("Embree is not a native intersector"),
    })
}

#[cfg(feature = "embree")]
fn build_embree(prims: &[Primitive]) -> anyhow::Result<Box<dyn Intersector>> {
    Ok(Box::new(embree::EmbreeScene::new(prims)?))
}

#[cfg(not(feature = "embree"))]
fn build_embree(_prims: &[Primitive]) -> anyhow::Result<Box<dyn Intersector>> {
    anyhow::bail!(
        "this refray was built without Embree support; rebuild with `cargo build --release --features embree` \
         (needs Debian's libembree-dev), or use --accel bvh"
    )
}
