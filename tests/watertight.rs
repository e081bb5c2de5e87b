//! Rays from inside a closed mesh, aimed at its shared edges and vertices, never escape through
//! the watertight triangle test, at small, unit and large scales; the same rays do escape
//! through Möller–Trumbore (so the check can fail). `examples/watertight.rs` runs the full
//! census (more rays, more placements, Embree).

use glam::DVec3;
use refray::accel::{self, AccelKind};
use refray::methods::{PrimitiveMethods, TriangleMethod};
use refray::testing::{Aim, ClosedMesh, Placement, probe_rays, transformed};

#[test]
fn no_ray_escapes_the_watertight_test_through_shared_edges() {
    let mesh = ClosedMesh::Torus { n: 64, m: 32 };
    let local = mesh.triangles();
    let mt = PrimitiveMethods {
        triangle: TriangleMethod::MollerTrumbore,
        ..PrimitiveMethods::default()
    };
    for scale in [1e-3, 1.0, 1e3] {
        let place = Placement {
            scale,
            translation: DVec3::ZERO,
        };
        let world = transformed(&local, place);
        let watertight = accel::build(AccelKind::Bvh, &world).unwrap();
        let classic = accel::build_native(AccelKind::Bvh, &world, mt).unwrap();
        for aim in [Aim::Edge, Aim::Vertex] {
            let rays = probe_rays(mesh, &local, &world, place, aim, 50_000, 7);
            let escapes = |acc: &dyn accel::Intersector| {
                rays.iter()
                    .filter(|r| acc.intersect(r, f32::INFINITY).is_none())
                    .count()
            };
            assert_eq!(
                escapes(watertight.as_ref()),
                0,
                "scale {scale}, {aim:?}: rays escaped the watertight test"
            );
            let leaks = escapes(classic.as_ref());
            assert!(
                leaks > 100,
                "scale {scale}, {aim:?}: Möller–Trumbore let only {leaks} of 50000 rays escape"
            );
        }
    }
}
