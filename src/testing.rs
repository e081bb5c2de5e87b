//! Procedural geometry and small helpers shared by the tests, benchmarks and examples: a
//! reproducible bumpy torus mesh of any size, and the median used to report timings.

use glam::Vec3;

use crate::shape::{Primitive, Triangle};

/// SplitMix64: a tiny deterministic hash/generator, so generated meshes are identical
/// everywhere.
fn splitmix(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The two triangles (a, b, c) and (a, c, d) of a quad; their shared edge a–c has
/// bit-identical vertices, so the pair is watertight.
#[must_use]
pub fn quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> [Primitive; 2] {
    [
        Primitive::Triangle(Triangle { p: [a, b, c] }),
        Primitive::Triangle(Triangle { p: [a, c, d] }),
    ]
}

/// A closed bumpy torus (R = 10, r = 3 ± 2.5 % per vertex) of `2·n·m` triangles; vertex (i, j)
/// is shared bit for bit by all the triangles around it.
#[must_use]
pub fn noisy_torus(n: u32, m: u32) -> Vec<Primitive> {
    let vertex = |i: u32, j: u32| {
        let (i, j) = (i % n, j % m);
        let noise =
            (splitmix(u64::from(i) << 32 | u64::from(j)) >> 40) as f32 / (1u64 << 24) as f32;
        let r = 3.0 * (1.0 + 0.05 * (noise - 0.5));
        let (u, v) = (
            i as f32 / n as f32 * std::f32::consts::TAU,
            j as f32 / m as f32 * std::f32::consts::TAU,
        );
        Vec3::new(
            (10.0 + r * v.cos()) * u.cos(),
            r * v.sin(),
            (10.0 + r * v.cos()) * u.sin(),
        )
    };
    let mut prims = Vec::with_capacity((2 * n * m) as usize);
    for i in 0..n {
        for j in 0..m {
            prims.extend(quad(
                vertex(i, j),
                vertex(i, j + 1),
                vertex(i + 1, j + 1),
                vertex(i + 1, j),
            ));
        }
    }
    prims
}

/// The median of `v` (the mean of the middle two for an even count); NaN for an empty slice.
#[must_use]
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => v[n / 2],
        _ => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torus_is_closed_and_sized() {
        let t = noisy_torus(8, 6);
        assert_eq!(t.len(), 96);
        // Every edge of a closed mesh is used by exactly two triangles.
        let mut edges = std::collections::HashMap::new();
        for p in &t {
            let Primitive::Triangle(tri) = p else {
                unreachable!()
            };
            for k in 0..3 {
                let (a, b) = (
                    tri.p[k].to_array().map(f32::to_bits),
                    tri.p[(k + 1) % 3].to_array().map(f32::to_bits),
                );
                *edges
                    .entry(if a < b { (a, b) } else { (b, a) })
                    .or_insert(0) += 1;
            }
        }
        assert!(edges.values().all(|&c| c == 2));
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&mut []).is_nan());
    }
}
