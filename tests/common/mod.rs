//! Helpers shared by the integration tests (each test crate includes this with `mod common;`):
//! the deterministic random numbers of [`refray::testing`], proptest strategies built on the
//! same samplers, scratch directories, and an image's bits.
//!
//! Each test crate uses only part of this module.
#![allow(dead_code, unused_imports)]

use std::path::PathBuf;

use glam::DVec3;
use proptest::prelude::*;
pub use refray::testing::{Rng, unit_vector_at};

/// The configuration of every property test: `cases` cases (or `PROPTEST_CASES`), drawn from
/// the fixed seed [`refray::testing::PROPTEST_SEED`] (or `PROPTEST_RNG_SEED`), so that each run
/// draws the same cases; failures are persisted in the test's `.proptest-regressions` file
/// beside it (committed), whose cases run first.
pub fn proptest_config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases: refray::testing::proptest_cases(cases),
        rng_seed: proptest::test_runner::RngSeed::Fixed(refray::testing::proptest_seed()),
        ..ProptestConfig::default()
    }
}

/// A uniformly distributed unit vector (the sampler of [`Rng::unit_vector`]).
pub fn unit_vector() -> impl Strategy<Value = DVec3> {
    (-1.0f64..1.0, 0.0..std::f64::consts::TAU).prop_map(|(z, phi)| unit_vector_at(z, phi))
}

/// `exp(uniform(ln lo, ln hi))`: every decade between `lo` and `hi` equally likely (the sampler
/// of [`Rng::log_uniform`]).
pub fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo.ln()..hi.ln()).prop_map(f64::exp)
}

/// A fresh, empty directory for one test, unique to the test crate, `name` and this process.
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "refray-{}-{name}-{}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The bits of `scene`'s image rendered through the BVH with `samples_per_axis`² samples a
/// pixel on two threads, pixel by pixel, channel by channel.
pub fn image_bits(scene: &refray::scene::Scene, samples_per_axis: u32) -> Vec<u32> {
    let accel = refray::accel::build(refray::accel::AccelKind::Bvh, &scene.primitives).unwrap();
    let settings = refray::render::RenderSettings {
        samples_per_axis,
        threads: Some(2),
        progress: false,
        window: None,
    };
    let (img, _) = refray::render::render(scene, accel.as_ref(), &settings).unwrap();
    img.pixels
        .iter()
        .flat_map(|p| p.to_array().map(f32::to_bits))
        .collect()
}

/// A small scene around `body`: a camera looking at the origin from (0.3, 0.4, 3) on a 48×32
/// box-filtered film and a point light at (1, 2, 2) (the normal- and bump-map tests' stage).
pub fn lit_scene(body: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective">
        <transform name="to_world"><lookat origin="0.3, 0.4, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="48"/><integer name="height" value="32"/><rfilter type="box"/></film>
    </sensor>
    <emitter type="point"><point name="position" x="1" y="2" z="2"/><rgb name="intensity" value="5, 5, 5"/></emitter>
    {body}
</scene>"#
    )
}
