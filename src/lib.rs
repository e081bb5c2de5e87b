//! refray: a physically based Whitted-style reference ray tracer, validated against Mitsuba 3.
//!
//! Modules, in the order a ray meets them:
//! - [`scene`]: the scene data and its Mitsuba 3 XML loader ([`scene::xml`]);
//! - [`camera`]: primary rays (Mitsuba's `perspective` conventions);
//! - [`accel`]: the intersector trait and its implementations (brute force, BVH, and Embree
//!   behind the `embree` feature);
//! - [`shape`]: robust sphere and triangle tests, surface points with error bounds;
//! - [`ray`]: rays, error bounds and spawned-ray offsets;
//! - [`bsdf`], [`texture`], [`fresnel`], [`light`], [`envmap`]: what a surface, a light and the
//!   background do;
//! - [`integrator`]: where a ray gets its colour (Whitted radiance);
//! - [`film`]: the pixel grid, its crop windows and where camera samples lie in it;
//! - [`render`]: pixels, samples, tiles, threads; [`simd`]: the SIMD level of the packet kernels; [`output`]: EXR, PNG and JSON files;
//! - [`conventions`]: quantities shared with the Python validation (`conventions.json`).
//!
//! Around them: [`job`] (one render from a scene file to its files), [`limits`] (every bound on
//! what an input may cost) and [`budget`] (the work estimated before a render), [`compare`] (image metrics
//! and thresholds), [`assemble`] (merging crop tiles), [`references`] (the reference image set),
//! [`testing`] (procedural meshes and helpers for tests and benchmarks), and the method variants
//! and validation-only mutations. The design is in `docs/design.md`.
#![deny(unsafe_code)]
#![warn(missing_debug_implementations)]

pub mod accel;
pub mod assemble;
pub mod atomic;
pub mod bsdf;
pub mod budget;
pub mod camera;
pub mod compare;
pub mod console;
pub mod conventions;
pub mod envmap;
pub mod film;
pub mod filter;
pub mod fresnel;
pub mod integrator;
pub mod job;
pub mod jpeg;
pub mod light;
pub mod limits;
pub mod margins;
pub mod methods;
pub mod output;
pub mod ray;
pub mod references;
pub mod render;
pub mod scene;
pub mod shape;
pub mod simd;
pub mod testing;
pub mod texture;
