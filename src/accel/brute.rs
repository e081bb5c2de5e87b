//! The reference intersector: every ray is tested against every primitive.

use super::{Hit, Intersector, PrimitiveTests, RobustTests};
use crate::ray::Ray;
use crate::shape::{Primitive, TriRay};

/// Brute force over a copy of the primitive list, with the primitive tests `T`. O(n) per ray;
/// the ground truth for the others.
#[derive(Debug)]
pub struct Brute<T = RobustTests> {
    prims: Vec<Primitive>,
    tests: T,
}

impl Brute {
    /// Brute force with refray's robust tests.
    #[must_use]
    pub fn new(prims: &[Primitive]) -> Self {
        Self::with_tests(prims, RobustTests)
    }
}

impl<T: PrimitiveTests> Brute<T> {
    /// Brute force with the primitive tests `tests`.
    #[must_use]
    pub fn with_tests(prims: &[Primitive], tests: T) -> Self {
        Self {
            prims: prims.to_vec(),
            tests,
        }
    }
}

impl<T: PrimitiveTests> Intersector for Brute<T> {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        if !ray.is_finite() {
            return None;
        }
        let pre = TriRay::new(ray.d);
        let mut best: Option<Hit> = None;
        let mut t_max = t_max;
        for (i, prim) in self.prims.iter().enumerate() {
            if let Some(hit) = self.tests.intersect(prim, ray, &pre, t_max) {
                t_max = hit.t;
                best = Some(Hit {
                    prim: i as u32,
                    hit,
                });
            }
        }
        best
    }

    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        if !ray.is_finite() {
            return false;
        }
        let pre = TriRay::new(ray.d);
        self.prims
            .iter()
            .any(|p| self.tests.intersect(p, ray, &pre, t_max).is_some())
    }

    fn memory_bytes(&self) -> usize {
        size_of_val(self.prims.as_slice())
    }
}
