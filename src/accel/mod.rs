//! Ray–scene intersection behind one small trait, with interchangeable implementations:
//! a brute-force reference loop ([`brute`]), a native BVH ([`bvh`]) and, behind the `embree`
//! feature, Embree 3 (`embree`).
//!
//! Every implementation answers in terms of the scene's primitive ids and [`PrimHit`]s, and the
//! surface point is rebuilt from those by [`crate::shape::Primitive::surface_point`], so hit
//! points, normals and spawned-ray offsets do not depend on which intersector found the hit.

pub mod brute;
pub mod bvh;
mod packed;

use crate::methods::PrimitiveMethods;
use crate::ray::Ray;
use crate::shape::PrimHit;

/// The nearest hit along a ray: which primitive, and where on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Index into `Scene::primitives`.
    pub prim: u32,
    pub hit: PrimHit,
}

/// A ray–scene intersector over a fixed list of primitives.
pub trait Intersector: Send + Sync {
    /// The nearest hit with `t` in `(0, t_max)`.
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit>;

    /// Whether any primitive is hit with `t` in `(0, t_max)` (shadow rays).
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool;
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
/// As [`build_with`].
pub fn build(
    kind: AccelKind,
    prims: &[crate::shape::Primitive],
) -> anyhow::Result<Box<dyn Intersector>> {
    build_with(kind, prims, PrimitiveMethods::default())
}

/// Builds the chosen intersector over `prims`, intersecting them with the tests `methods` asks
/// for: the one place where the sphere and triangle methods are switched. Primitive ids and
/// surface points are those of `prims` whatever the methods.
///
/// # Errors
/// If `kind` is [`AccelKind::Embree`] and this build has no Embree support, Embree fails, or
/// `methods` asks Embree for other tests than its own triangle test and refray's robust sphere
/// test; if the scene has more primitives than the native BVH can hold.
pub fn build_with(
    kind: AccelKind,
    prims: &[crate::shape::Primitive],
    methods: PrimitiveMethods,
) -> anyhow::Result<Box<dyn Intersector>> {
    if kind == AccelKind::Embree && methods != PrimitiveMethods::default() {
        anyhow::bail!(
            "--sphere and --triangle alternatives need a native intersector (--accel bvh or brute): \
             Embree intersects triangles its own way"
        );
    }
    let swapped: Vec<_>;
    let prims = if methods == PrimitiveMethods::default() {
        prims
    } else {
        swapped = prims.iter().map(|p| p.with_methods(methods)).collect();
        &swapped
    };
    build_robust(kind, prims)
}

/// Builds the chosen intersector over `prims` as they are.
fn build_robust(
    kind: AccelKind,
    prims: &[crate::shape::Primitive],
) -> anyhow::Result<Box<dyn Intersector>> {
    if kind == AccelKind::Bvh && prims.len() > bvh::Bvh::MAX_PRIMITIVES {
        anyhow::bail!(
            "the scene has {} primitives; the native BVH holds at most {} (try --accel embree)",
            prims.len(),
            bvh::Bvh::MAX_PRIMITIVES
        );
    }
    Ok(match kind {
        AccelKind::Brute => Box::new(brute::Brute::new(prims)),
        AccelKind::Bvh => Box::new(bvh::Bvh::new(prims)),
        AccelKind::Embree => build_embree(prims)?,
    })
}

#[cfg(feature = "embree")]
fn build_embree(prims: &[crate::shape::Primitive]) -> anyhow::Result<Box<dyn Intersector>> {
    Ok(Box::new(crate::embree::EmbreeScene::new(prims)?))
}

#[cfg(not(feature = "embree"))]
fn build_embree(_prims: &[crate::shape::Primitive]) -> anyhow::Result<Box<dyn Intersector>> {
    anyhow::bail!(
        "this refray was built without Embree support; rebuild with `cargo build --release --features embree` \
         (needs Debian's libembree-dev), or use --accel bvh"
    )
}
