//! The reference intersector: every ray is tested against every primitive.

use super::{Hit, Intersector};
use crate::ray::Ray;
use crate::shape::{Primitive, TriRay};

/// Brute force over a copy of the primitive list. O(n) per ray; the ground truth for the others.
#[derive(Debug)]
pub struct Brute {
    prims: Vec<Primitive>,
}

impl Brute {
    #[must_use]
    pub fn new(prims: &[Primitive]) -> Self {
        Self {
            prims: prims.to_vec(),
        }
    }
}

impl Intersector for Brute {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        let pre = TriRay::new(ray.d);
        let mut best: Option<Hit> = None;
        let mut t_max = t_max;
        for (i, prim) in self.prims.iter().enumerate() {
            if let Some(hit) = prim.intersect(ray, &pre, t_max) {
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
        let pre = TriRay::new(ray.d);
        self.prims
            .iter()
            .any(|p| p.intersect(ray, &pre, t_max).is_some())
    }
}
