//! A native bounding volume hierarchy (placeholder: brute force until the BVH lands).

use super::{Hit, Intersector, brute::Brute};
use crate::ray::Ray;
use crate::shape::Primitive;

/// The native BVH.
#[derive(Debug)]
pub struct Bvh {
    inner: Brute,
}

impl Bvh {
    #[must_use]
    pub fn new(prims: &[Primitive]) -> Self {
        Self {
            inner: Brute::new(prims),
        }
    }
}

impl Intersector for Bvh {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        self.inner.intersect(ray, t_max)
    }
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.inner.occluded(ray, t_max)
    }
}
