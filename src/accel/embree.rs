//! The Embree 3 intersector: a minimal hand-written FFI to `libembree3` and a safe
//! [`EmbreeScene`] that implements [`Intersector`]. This is the only module with `unsafe`.
//!
//! **What it owns.** An [`EmbreeScene`] owns one Embree device, one committed scene
//! (`RTC_SCENE_FLAG_ROBUST`, build quality high) and copies of the spheres and triangles that the
//! callbacks read; it releases the scene and the device on drop. A committed Embree scene may be
//! queried from any number of threads, so the type is `Send + Sync`.
//!
//! **Representation.**
//! - All triangles form one `RTC_GEOMETRY_TYPE_TRIANGLE` mesh with three unshared vertices per
//!   triangle, in scene order. Shared edges stay watertight: neighbours carry bit-identical
//!   vertices, and robust mode uses Embree's Plücker test, whose edge functions are exact
//!   negations of each other across a shared edge.
//! - All spheres, disks and cylinders (the analytic primitives) form one
//!   `RTC_GEOMETRY_TYPE_USER` geometry whose callbacks call refray's own tests
//!   ([`Primitive::intersect_analytic`]). Embree's `RTC_GEOMETRY_TYPE_SPHERE_POINT` would be
//!   faster to traverse, but it solves the textbook quadratic in f32, which loses precision for
//!   small spheres far from the ray origin (`docs/design.md` §3), and Embree has no disks or
//!   cylinders of Mitsuba's kind. With the user geometry, their hits are bit-identical to the
//!   native intersectors'.
//! - The triangle mesh has intersection and occlusion filter callbacks (below), so Embree's own
//!   triangle test only proposes candidates and refray's decides.
//! - Each geometry keeps a table from Embree's `primID` to refray's primitive index.
//!
//! **Self-hits, and why every triangle candidate is re-tested.** Embree computes a triangle's
//! `t` in f32 as `(n·(p₀ − o)) / (n·d)` with no bound on its error and no guarantee of its
//! sign. For a ray spawned from a large tilted triangle far from the hit point (a floor in
//! millimetres, a ramp, a big panel), the rounding of `n` and `p₀ − o` is about ε·R, R the
//! distance to the farthest vertex, while refray moves the origin off the surface by only the
//! bound on the hit point's own error, about ε·|p|; when R ≫ |p| Embree re-reports the surface
//! the ray leaves at a small positive `t` whose exact value is negative: shadow acne and dark
//! speckles in mirrors (15 % of the pixels of `scenes/mm-floor-grazing.xml` before this filter).
//! So the filter runs refray's watertight [`Triangle::intersect`] on every candidate, with the
//! query's own `t_max`, and rejects what it rejects (`t` not provably in `(0, t_max)`, or a
//! ray outside the triangle by refray's exact-on-edges rule); Embree then goes on to the next
//! candidate. A hit Embree reports is therefore always one refray's own intersectors accept.
//!
//! **Hits carry refray's numbers.** For a triangle, the reported `t`, `b1`, `b2` are those of
//! refray's test in the filter (stored in the per-query context), not Embree's: they are the
//! very values the native intersectors report for that triangle, so the surface point, its
//! error bound and the normals are bit-identical to the native ones, and the `t` has refray's
//! error bound ([`Triangle::t_error_bound`]), which Embree's lacks. What remains Embree's is
//! which candidate wins: Embree orders candidates by its own `t`, so where two triangles meet
//! within their `t` errors it may pick the other one (either gives the same point), and where
//! Embree's test misses a triangle refray's would hit (a ray through an edge, which Embree's
//! Plücker test and refray's place differently by an ulp, or a hit whose Embree `t` falls
//! outside `[tnear, tfar]`) the next candidate is reported. Sphere, disk and cylinder hits come from refray's tests
//! in the user geometry. Nothing else is taken from Embree (its normals are unnormalised and its
//! hit points unbounded): refray rebuilds the hit point, its error bound and the normals from
//! `(prim, t, b1, b2)` with [`crate::shape::Primitive::surface_point`], so spawned-ray offsets
//! still come from refray's rounding-error bounds. Embree adds no epsilon of its own and
//! accepts hits with `tnear ≤ t ≤ tfar` (a closed interval); rays are traced with `tnear` = the
//! smallest normal float, `tfar` = the float below `t_max` and an all-ones mask. `tnear` only
//! saves filter calls: a ray spawned from a plane that is exact in floats (e.g. `x = 0`, where
//! the hit point's error bound is zero and `offset_ray_origin` does not move the origin) starts
//! exactly on it, and Embree would propose the triangle itself at `t = 0` (or `−0`), which the
//! filter would reject anyway.
//!
//! **Rays Embree does not define** (a coordinate that is not finite or beyond Embree's
//! 1.844e18, or a NaN `t_max`) never reach Embree: they miss and are not blocked, as rays that
//! are not finite do in refray's own intersectors.
//!
//! **Cost.** One filter call and one watertight test per candidate Embree proposes, and
//! Embree's slower filter-aware leaf code: on the 100k-triangle torus of
//! `examples/accel_bench.rs` the BVH/Embree throughput ratio went from 0.73 to 1.14 (medians of
//! five runs each, one thread), i.e. Embree lost about a third of its closest-hit throughput
//! and no longer outruns the native BVH there. Correct images come first; the native BVH remains
//! the default.
//!
//! **Moving to Embree 4** is a change to this module only: link `embree4` instead of `embree3`
//! (headers in `embree4/`); `rtcIntersect1(scene, &mut rayhit, &mut args)` and
//! `rtcOccluded1(scene, &mut ray, &mut args)` take `RTCIntersectArguments` /
//! `RTCOccludedArguments` (flags, feature mask, optional context, filter and intersect callbacks;
//! `rtcInitIntersectArguments` is again an inline header function to replicate) instead of an
//! `RTCIntersectContext` as their second argument; user-geometry callbacks receive an
//! `RTCRayQueryContext*` in place of the context, with the same argument layout otherwise, and
//! so do the filter callbacks (the per-query data then extends an `RTCRayQueryContext` passed
//! in the arguments' `context`).
//! `RTCRay`, `RTCHit`, the geometry and buffer calls and the scene flags are unchanged.

use std::ffi::{c_char, c_void};
use std::ptr;
use std::sync::atomic::{AtomicIsize, Ordering};

use anyhow::{Context as _, bail};
use glam::Vec3;

use crate::accel::{Hit, Intersector};
use crate::ray::{Ray, next_float_down, next_float_up};
use crate::shape::{PrimHit, Primitive, TriRay, Triangle};

// ---- FFI: the subset of rtcore.h (Embree 3.13) that refray uses --------------------------

type RtcDevice = *mut c_void;
type RtcScene = *mut c_void;
type RtcGeometry = *mut c_void;

const RTC_GEOMETRY_TYPE_TRIANGLE: u32 = 0;
const RTC_GEOMETRY_TYPE_USER: u32 = 120;
const RTC_BUFFER_TYPE_INDEX: u32 = 0;
const RTC_BUFFER_TYPE_VERTEX: u32 = 1;
const RTC_FORMAT_UINT3: u32 = 0x5003;
const RTC_FORMAT_FLOAT3: u32 = 0x9003;
const RTC_BUILD_QUALITY_HIGH: u32 = 2;
const RTC_SCENE_FLAG_ROBUST: u32 = 1 << 2;
const RTC_INVALID_GEOMETRY_ID: u32 = u32::MAX;
const RTC_DEVICE_PROPERTY_FILTER_FUNCTION_SUPPORTED: u32 = 66;

#[repr(C, align(16))]
#[derive(Clone, Copy, Debug, Default)]
struct RtcRay {
    org: [f32; 3],
    tnear: f32,
    dir: [f32; 3],
    time: f32,
    tfar: f32,
    mask: u32,
    id: u32,
    flags: u32,
}

#[repr(C, align(16))]
#[derive(Clone, Copy, Debug, Default)]
struct RtcHit {
    ng: [f32; 3],
    u: f32,
    v: f32,
    prim_id: u32,
    geom_id: u32,
    /// `RTC_MAX_INSTANCE_LEVEL_COUNT` is 1 in Debian's build.
    inst_id: [u32; 1],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
struct RtcRayHit {
    ray: RtcRay,
    hit: RtcHit,
}

#[repr(C)]
#[derive(Debug)]
struct RtcIntersectContext {
    flags: u32,
    filter: *const c_void,
    inst_id: [u32; 1],
}

impl RtcIntersectContext {
    /// `rtcInitIntersectContext`, an inline function of the header: incoherent, no filter.
    fn new() -> Self {
        Self {
            flags: 0,
            filter: ptr::null(),
            inst_id: [RTC_INVALID_GEOMETRY_ID],
        }
    }
}

#[repr(C, align(16))]
#[derive(Debug)]
struct RtcBounds {
    lower: [f32; 3],
    align0: f32,
    upper: [f32; 3],
    align1: f32,
}

#[repr(C)]
struct RtcBoundsFunctionArguments {
    geometry_user_ptr: *mut c_void,
    prim_id: u32,
    time_step: u32,
    bounds_o: *mut RtcBounds,
}

/// The arguments of both the intersect and the occluded callback (`rayhit` is an `RTCRayN*` for
/// occlusion); with `rtcIntersect1`/`rtcOccluded1` the packet size `n` is 1.
#[repr(C)]
struct RtcUserFunctionNArguments {
    valid: *mut i32,
    geometry_user_ptr: *mut c_void,
    prim_id: u32,
    context: *mut RtcIntersectContext,
    rayhit: *mut c_void,
    n: u32,
    geom_id: u32,
}

/// The arguments of a filter callback. `ray` and `hit` are an `RTCRayN*` / `RTCHitN*`; with
/// `rtcIntersect1`/`rtcOccluded1` `n` is 1, and an `RTCHitN` of one ray is laid out as an
/// `RTCHit` (but not necessarily 16-byte aligned).
#[repr(C)]
struct RtcFilterFunctionNArguments {
    valid: *mut i32,
    geometry_user_ptr: *mut c_void,
    context: *mut RtcIntersectContext,
    ray: *mut c_void,
    hit: *mut c_void,
    n: u32,
}

type BoundsFn = unsafe extern "C" fn(*const RtcBoundsFunctionArguments);
type UserFn = unsafe extern "C" fn(*const RtcUserFunctionNArguments);
type FilterFn = unsafe extern "C" fn(*const RtcFilterFunctionNArguments);
type MemoryMonitorFn = unsafe extern "C" fn(*mut c_void, isize, bool) -> bool;

#[link(name = "embree3")]
unsafe extern "C" {
    fn rtcNewDevice(config: *const c_char) -> RtcDevice;
    fn rtcReleaseDevice(device: RtcDevice);
    fn rtcGetDeviceError(device: RtcDevice) -> u32;
    fn rtcGetDeviceProperty(device: RtcDevice, property: u32) -> isize;
    fn rtcSetDeviceMemoryMonitorFunction(
        device: RtcDevice,
        monitor: MemoryMonitorFn,
        user_ptr: *mut c_void,
    );
    fn rtcNewScene(device: RtcDevice) -> RtcScene;
    fn rtcSetSceneFlags(scene: RtcScene, flags: u32);
    fn rtcSetSceneBuildQuality(scene: RtcScene, quality: u32);
    fn rtcAttachGeometry(scene: RtcScene, geometry: RtcGeometry) -> u32;
    fn rtcCommitScene(scene: RtcScene);
    fn rtcReleaseScene(scene: RtcScene);
    fn rtcNewGeometry(device: RtcDevice, kind: u32) -> RtcGeometry;
    fn rtcSetGeometryBuildQuality(geometry: RtcGeometry, quality: u32);
    fn rtcSetNewGeometryBuffer(
        geometry: RtcGeometry,
        kind: u32,
        slot: u32,
        format: u32,
        byte_stride: usize,
        item_count: usize,
    ) -> *mut c_void;
    fn rtcSetGeometryUserPrimitiveCount(geometry: RtcGeometry, count: u32);
    fn rtcSetGeometryUserData(geometry: RtcGeometry, ptr: *mut c_void);
    fn rtcSetGeometryBoundsFunction(geometry: RtcGeometry, bounds: BoundsFn, user_ptr: *mut c_void);
    fn rtcSetGeometryIntersectFunction(geometry: RtcGeometry, intersect: UserFn);
    fn rtcSetGeometryOccludedFunction(geometry: RtcGeometry, occluded: UserFn);
    fn rtcSetGeometryIntersectFilterFunction(geometry: RtcGeometry, filter: FilterFn);
    fn rtcSetGeometryOccludedFilterFunction(geometry: RtcGeometry, filter: FilterFn);
    fn rtcCommitGeometry(geometry: RtcGeometry);
    fn rtcReleaseGeometry(geometry: RtcGeometry);
    fn rtcIntersect1(scene: RtcScene, context: *mut RtcIntersectContext, rayhit: *mut RtcRayHit);
    fn rtcOccluded1(scene: RtcScene, context: *mut RtcIntersectContext, ray: *mut RtcRay);
}

/// Embree's memory monitor: adds each allocation's size (positive before it is made) and each
/// release's (negative after it) to the device's byte counter, and never refuses one.
unsafe extern "C" fn count_bytes(user_ptr: *mut c_void, bytes: isize, _post: bool) -> bool {
    // SAFETY: the user pointer is the `Box<AtomicIsize>` of the `EmbreeScene` that owns the
    // device, which outlives it (the box is dropped after `rtcReleaseDevice`).
    let counter = unsafe { &*user_ptr.cast::<AtomicIsize>() };
    counter.fetch_add(bytes, Ordering::Relaxed);
    true
}

// ---- Analytic user geometry ------------------------------------------------------------------

/// Embree's box for sphere `prim_id`, rounded outwards so it contains the real sphere.
unsafe extern "C" fn analytic_bounds(args: *const RtcBoundsFunctionArguments) {
    // SAFETY: Embree passes valid arguments; the user pointer is the `Box<[Primitive]>` of the
    // `EmbreeScene` that owns this geometry, and `prim_id` < its length.
    let (args, out) = unsafe { (&*args, &mut *(*args).bounds_o) };
    let s = unsafe {
        &*args
            .geometry_user_ptr
            .cast::<Primitive>()
            .add(args.prim_id as usize)
    };
    let b = s.bounds();
    out.lower = b.min.to_array().map(next_float_down);
    out.upper = b.max.to_array().map(next_float_up);
}

/// The analytic primitive `prim_id` hit by an Embree ray: refray's test on `(0, tfar]`
/// (Embree's interval).
unsafe fn analytic_hit(args: &RtcUserFunctionNArguments, ray: &RtcRay) -> Option<PrimHit> {
    // SAFETY: as in `analytic_bounds`.
    let s = unsafe {
        &*args
            .geometry_user_ptr
            .cast::<Primitive>()
            .add(args.prim_id as usize)
    };
    let r = Ray::new(ray.org.into(), ray.dir.into());
    s.intersect_analytic(&r, next_float_up(ray.tfar))
}

unsafe extern "C" fn analytic_intersect(args: *const RtcUserFunctionNArguments) {
    // SAFETY: Embree passes valid arguments with n = 1 for rtcIntersect1, so `rayhit` is one
    // `RTCRayHit` and `valid` one int.
    let args = unsafe { &*args };
    debug_assert_eq!(args.n, 1);
    let rayhit = unsafe { &mut *args.rayhit.cast::<RtcRayHit>() };
    if unsafe { *args.valid } == 0 {
        return;
    }
    if let Some(h) = unsafe { analytic_hit(args, &rayhit.ray) } {
        rayhit.ray.tfar = h.t;
        rayhit.hit = RtcHit {
            ng: [0.0; 3], // unused: refray rebuilds normals
            u: 0.0,
            v: 0.0,
            prim_id: args.prim_id,
            geom_id: args.geom_id,
            inst_id: unsafe { (*args.context).inst_id },
        };
    }
}

unsafe extern "C" fn analytic_occluded(args: *const RtcUserFunctionNArguments) {
    // SAFETY: as in `analytic_intersect`, with `rayhit` one `RTCRay`.
    let args = unsafe { &*args };
    debug_assert_eq!(args.n, 1);
    let ray = unsafe { &mut *args.rayhit.cast::<RtcRay>() };
    if unsafe { *args.valid } != 0 && unsafe { analytic_hit(args, ray) }.is_some() {
        ray.tfar = f32::NEG_INFINITY; // Embree's "occluded" marker
    }
}

// ---- Triangle filter ---------------------------------------------------------------------

/// The context of one query: Embree's context first (Embree hands the filters a pointer to it,
/// which is a pointer to this struct), then what the triangle filter needs to re-test a
/// candidate exactly as refray's own intersectors would, and what it found.
#[repr(C)]
struct QueryContext {
    rtc: RtcIntersectContext,
    ray: Ray,
    pre: TriRay,
    /// The query's own `t_max` (Embree's `tfar` shrinks as hits are accepted).
    t_max: f32,
    /// refray's hit on the last triangle the filter accepted, with its Embree `primID`.
    accepted: Option<(u32, PrimHit)>,
}

impl QueryContext {
    fn new(ray: &Ray, t_max: f32) -> Self {
        Self {
            rtc: RtcIntersectContext::new(),
            ray: *ray,
            pre: TriRay::new(ray.d),
            t_max,
            accepted: None,
        }
    }
}

/// The filter of both triangle queries: Embree found a candidate with its own test; keep it only
/// if refray's watertight test hits the same triangle with `t` in `(0, t_max)`. A rejected
/// candidate makes Embree go on to the next one.
unsafe extern "C" fn triangle_filter(args: *const RtcFilterFunctionNArguments) {
    // SAFETY: Embree passes valid arguments with n = 1 (`rtcIntersect1`/`rtcOccluded1`), so
    // `valid` is one int and `hit` one (possibly unaligned) `RTCHit`; `context` is the
    // `rtc` field at offset 0 of the `QueryContext` that `intersect`/`occluded` passed, alive and
    // not otherwise accessed during the query; the user pointer is the `Box<[Triangle]>` of
    // the `EmbreeScene` that owns this geometry, indexed by `primID`.
    let args = unsafe { &*args };
    debug_assert_eq!(args.n, 1);
    if unsafe { *args.valid } == 0 {
        return;
    }
    let prim_id = unsafe {
        args.hit
            .cast::<u8>()
            .add(std::mem::offset_of!(RtcHit, prim_id))
            .cast::<u32>()
            .read_unaligned()
    };
    let query = unsafe { &mut *args.context.cast::<QueryContext>() };
    let tri = unsafe {
        &*args
            .geometry_user_ptr
            .cast::<Triangle>()
            .add(prim_id as usize)
    };
    match tri.intersect(&query.ray, &query.pre, query.t_max) {
        Some(hit) => query.accepted = Some((prim_id, hit)),
        // SAFETY: as above.
        None => unsafe { *args.valid = 0 },
    }
}

// ---- The safe scene ------------------------------------------------------------------------

/// An Embree scene over refray's primitives. See the module doc.
#[derive(Debug)]
pub struct EmbreeScene {
    device: RtcDevice,
    scene: RtcScene,
    /// The analytic primitives, read by the user-geometry callbacks; must outlive `scene`
    /// (released first, in `Drop`).
    _analytic: Box<[Primitive]>,
    /// Read by the triangle filter, in Embree's `primID` order; must outlive `scene` too.
    _triangles: Box<[Triangle]>,
    /// For each Embree geometry id, refray's primitive index of each Embree `primID`.
    prim_index: Vec<Vec<u32>>,
    /// The Embree geometry id of the triangle mesh, if there is one.
    triangle_geom_id: Option<u32>,
    /// The bytes Embree's device has allocated and not released, by its memory monitor.
    /// Dropped after the device (fields drop after `Drop::drop`), whose release reports to it.
    embree_bytes: Box<AtomicIsize>,
}

// SAFETY: a committed Embree scene is immutable and thread-safe to query; the callbacks only
// read `_analytic` and `_triangles`, which are never mutated, and write only to the per-query
// context on the calling thread's stack.
unsafe impl Send for EmbreeScene {}
unsafe impl Sync for EmbreeScene {}

impl EmbreeScene {
    /// Builds and commits a robust, high-quality Embree scene over `prims`.
    ///
    /// # Errors
    /// If Embree cannot create the device or reports an error while building.
    pub fn new(prims: &[Primitive]) -> anyhow::Result<Self> {
        let mut triangles = Vec::new();
        let (mut analytic, mut analytic_index) = (Vec::new(), Vec::new());
        for (i, p) in prims.iter().enumerate() {
            let i = u32::try_from(i).context("too many primitives for Embree")?;
            match p {
                Primitive::Triangle(t) => triangles.push((i, t)),
                Primitive::Sphere(_) | Primitive::Disk(_) | Primitive::Cylinder(_) => {
                    analytic.push(p.clone());
                    analytic_index.push(i);
                }
            }
        }
        let mut analytic = analytic.into_boxed_slice();

        // SAFETY: a plain constructor; a null config asks for the defaults.
        let device = unsafe { rtcNewDevice(ptr::null()) };
        if device.is_null() {
            bail!("rtcNewDevice failed (is this CPU supported by Embree 3?)");
        }
        // SAFETY: `device` is valid (checked above).
        let scene = unsafe { rtcNewScene(device) };
        if scene.is_null() {
            // SAFETY: `device` is valid and released once, here.
            let err = unsafe {
                let err = rtcGetDeviceError(device);
                rtcReleaseDevice(device);
                err
            };
            bail!("rtcNewScene failed: Embree error {err}");
        }
        // The scene's allocations happen after this, so the counter sees them all.
        let embree_bytes = Box::new(AtomicIsize::new(0));
        // SAFETY: `device` is valid; the counter lives at a fixed address until after the
        // device is released (see `embree_bytes`).
        unsafe {
            rtcSetDeviceMemoryMonitorFunction(
                device,
                count_bytes,
                std::ptr::from_ref(embree_bytes.as_ref()).cast_mut().cast(),
            );
        }
        // From here on `Drop` releases the scene and the device, on every error path too.
        let mut this = Self {
            device,
            scene,
            _analytic: Box::new([]),
            _triangles: Box::new([]),
            prim_index: Vec::new(),
            triangle_geom_id: None,
            embree_bytes,
        };
        // SAFETY: `device` is valid.
        let filters =
            unsafe { rtcGetDeviceProperty(device, RTC_DEVICE_PROPERTY_FILTER_FUNCTION_SUPPORTED) };
        if filters == 0 {
            bail!(
                "this Embree 3 library was built without filter functions (EMBREE_FILTER_FUNCTION), \
                 which refray needs to reject Embree's self-hits; use --accel bvh"
            );
        }
        // SAFETY: `scene` is valid and not yet committed.
        unsafe {
            rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
            rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
        }

        if !triangles.is_empty() {
            let n = triangles.len();
            let geom = this.new_geometry(RTC_GEOMETRY_TYPE_TRIANGLE)?;
            // SAFETY: `geom` is a valid triangle geometry; each buffer is checked below.
            let (vb, ib) = unsafe {
                rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_HIGH);
                let vb = rtcSetNewGeometryBuffer(
                    geom,
                    RTC_BUFFER_TYPE_VERTEX,
                    0,
                    RTC_FORMAT_FLOAT3,
                    12,
                    3 * n,
                );
                let ib = rtcSetNewGeometryBuffer(
                    geom,
                    RTC_BUFFER_TYPE_INDEX,
                    0,
                    RTC_FORMAT_UINT3,
                    12,
                    n,
                );
                (vb, ib)
            };
            if vb.is_null() || ib.is_null() {
                // SAFETY: `geom` is ours and released once; the device is valid.
                let err = unsafe {
                    rtcReleaseGeometry(geom);
                    rtcGetDeviceError(device)
                };
                bail!("Embree could not allocate {n} triangles: error {err}");
            }
            // SAFETY: Embree allocated `3n` float3 vertices and `n` uint3 triangles (checked
            // non-null), 16-byte aligned, owned by `geom`, which nothing else touches yet.
            let (vb, ib) = unsafe {
                (
                    std::slice::from_raw_parts_mut(vb.cast::<[f32; 3]>(), 3 * n),
                    std::slice::from_raw_parts_mut(ib.cast::<[u32; 3]>(), n),
                )
            };
            for (k, (_, t)) in triangles.iter().enumerate() {
                for j in 0..3 {
                    vb[3 * k + j] = t.p[j].to_array();
                }
                let base = u32::try_from(3 * k).context("too many triangle vertices for Embree")?;
                ib[k] = [base, base + 1, base + 2];
            }
            let mut copies: Box<[Triangle]> = triangles.iter().map(|&(_, t)| *t).collect();
            let data = copies.as_mut_ptr().cast::<c_void>();
            // SAFETY: `geom` is a valid triangle geometry; `data` points at the triangles, which
            // `this` keeps alive (and unmoved: a boxed slice) until the scene is released.
            unsafe {
                rtcSetGeometryUserData(geom, data);
                rtcSetGeometryIntersectFilterFunction(geom, triangle_filter);
                rtcSetGeometryOccludedFilterFunction(geom, triangle_filter);
            }
            this._triangles = copies;
            let id = this.attach(geom, triangles.iter().map(|&(i, _)| i).collect());
            this.triangle_geom_id = Some(id);
        }
        if !analytic.is_empty() {
            let geom = this.new_geometry(RTC_GEOMETRY_TYPE_USER)?;
            let count =
                u32::try_from(analytic.len()).context("too many analytic primitives for Embree")?;
            let data = analytic.as_mut_ptr().cast::<c_void>();
            // SAFETY: `geom` is a valid user geometry; `data` points at the primitives, which
            // `this` keeps alive (and unmoved: a boxed slice) until the scene is released.
            unsafe {
                rtcSetGeometryUserPrimitiveCount(geom, count);
                rtcSetGeometryUserData(geom, data);
                rtcSetGeometryBoundsFunction(geom, analytic_bounds, ptr::null_mut());
                rtcSetGeometryIntersectFunction(geom, analytic_intersect);
                rtcSetGeometryOccludedFunction(geom, analytic_occluded);
            }
            this._analytic = analytic;
            this.attach(geom, analytic_index);
        }
        // SAFETY: `scene` is valid; every attached geometry is committed.
        let err = unsafe {
            rtcCommitScene(scene);
            rtcGetDeviceError(device)
        };
        if err != 0 {
            bail!("Embree failed to build the scene: error {err}");
        }
        Ok(this)
    }

    /// A new geometry of `kind` on this scene's device.
    fn new_geometry(&self, kind: u32) -> anyhow::Result<RtcGeometry> {
        // SAFETY: the device is valid for the lifetime of `self`.
        let geom = unsafe { rtcNewGeometry(self.device, kind) };
        if geom.is_null() {
            // SAFETY: as above.
            let err = unsafe { rtcGetDeviceError(self.device) };
            bail!("rtcNewGeometry failed: Embree error {err}");
        }
        Ok(geom)
    }

    /// Commits `geom` (a valid, configured geometry of this device), attaches it to the scene
    /// (which keeps it alive), records its primitive ids and returns its geometry id.
    fn attach(&mut self, geom: RtcGeometry, index: Vec<u32>) -> u32 {
        // SAFETY: `geom` and the scene are valid; the scene takes its own reference to `geom`.
        let id = unsafe {
            rtcCommitGeometry(geom);
            let id = rtcAttachGeometry(self.scene, geom);
            rtcReleaseGeometry(geom);
            id
        };
        let slot = id as usize;
        self.prim_index
            .resize(self.prim_index.len().max(slot + 1), Vec::new());
        self.prim_index[slot] = index;
        id
    }

    /// The Embree ray for `ray` with `t_max`, or `None` for a ray Embree does not define: a
    /// coordinate of the origin or direction that is not finite or whose magnitude exceeds
    /// [`EMBREE_LARGE`], or a NaN `t_max` (Embree asserts on such rays where it is built with
    /// assertions, and traces them to no defined answer where it is not). Those get a miss and
    /// are not blocked: refray's answer for rays that are not finite, and for the finite rays
    /// beyond Embree's range (which refray's own intersectors do trace) the one answer this
    /// intersector can give without Embree. A render never makes such rays (its directions are
    /// unit vectors and its scenes lie far within the range).
    fn embree_ray(ray: &Ray, t_max: f32) -> Option<RtcRay> {
        let in_range = |v: Vec3| v.abs().cmple(Vec3::splat(EMBREE_LARGE)).all();
        if !(in_range(ray.o) && in_range(ray.d)) || t_max.is_nan() {
            return None;
        }
        Some(RtcRay {
            org: ray.o.to_array(),
            tnear: f32::MIN_POSITIVE,
            dir: ray.d.to_array(),
            tfar: next_float_down(t_max),
            mask: u32::MAX,
            ..RtcRay::default()
        })
    }
}

/// The largest magnitude of a ray's coordinates that Embree accepts (its `FLT_LARGE`,
/// 1.844e18); a NaN is not `<=` it, so the comparison rejects NaNs too.
const EMBREE_LARGE: f32 = 1.844e18;

impl Intersector for EmbreeScene {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        let embree_ray = Self::embree_ray(ray, t_max)?;
        let mut rayhit = RtcRayHit {
            ray: embree_ray,
            hit: RtcHit {
                geom_id: RTC_INVALID_GEOMETRY_ID,
                ..RtcHit::default()
            },
        };
        let mut query = QueryContext::new(ray, t_max);
        let context: *mut QueryContext = &mut query;
        // SAFETY: the scene is committed; the structs are valid and suitably aligned, and the
        // context pointer covers the whole `QueryContext`, which the filter writes to.
        unsafe { rtcIntersect1(self.scene, context.cast(), &mut rayhit) };
        let h = &rayhit.hit;
        if h.geom_id == RTC_INVALID_GEOMETRY_ID {
            return None;
        }
        let prim = self.prim_index[h.geom_id as usize][h.prim_id as usize];
        let hit = match self.triangle_geom_id {
            Some(id) if id == h.geom_id => {
                // Embree commits each hit the filter accepts, and later ones only if nearer, so
                // the reported triangle is the one accepted last.
                let accepted = query.accepted.filter(|&(p, _)| p == h.prim_id);
                debug_assert!(accepted.is_some(), "the reported triangle was not accepted");
                accepted?.1
            }
            _ => PrimHit {
                t: rayhit.ray.tfar,
                b1: h.u,
                b2: h.v,
            },
        };
        Some(Hit { prim, hit })
    }

    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        let Some(mut r) = Self::embree_ray(ray, t_max) else {
            return false;
        };
        let mut query = QueryContext::new(ray, t_max);
        let context: *mut QueryContext = &mut query;
        // SAFETY: as in `intersect`.
        unsafe { rtcOccluded1(self.scene, context.cast(), &mut r) };
        r.tfar == f32::NEG_INFINITY
    }

    /// Embree's own allocations (its BVH, vertex and index buffers) plus refray's tables for
    /// the filters and the id mapping.
    fn memory_bytes(&self) -> usize {
        let embree = usize::try_from(self.embree_bytes.load(Ordering::Relaxed)).unwrap_or(0);
        embree
            + size_of_val(&*self._analytic)
            + size_of_val(&*self._triangles)
            + self
                .prim_index
                .iter()
                .map(|ids| size_of_val(ids.as_slice()))
                .sum::<usize>()
    }
}

impl Drop for EmbreeScene {
    fn drop(&mut self) {
        // SAFETY: both handles are owned by `self`, valid, and released exactly once; the
        // scene goes first, while the primitives its callbacks read are still alive.
        unsafe {
            rtcReleaseScene(self.scene);
            rtcReleaseDevice(self.device);
        }
    }
}

#[cfg(test)]
mod tests {
    use std::mem::{align_of, offset_of, size_of};

    use glam::Vec3;

    use super::*;
    use crate::shape::{Sphere, Triangle};

    /// Sizes and offsets as laid out by the C compiler for Embree 3.13's headers (x86-64).
    #[test]
    fn struct_layouts_match_the_c_headers() {
        assert_eq!((size_of::<RtcRay>(), align_of::<RtcRay>()), (48, 16));
        let ray_offsets = [
            offset_of!(RtcRay, org),
            offset_of!(RtcRay, tnear),
            offset_of!(RtcRay, dir),
            offset_of!(RtcRay, time),
            offset_of!(RtcRay, tfar),
            offset_of!(RtcRay, mask),
            offset_of!(RtcRay, id),
            offset_of!(RtcRay, flags),
        ];
        assert_eq!(ray_offsets, [0, 12, 16, 28, 32, 36, 40, 44]);
        assert_eq!((size_of::<RtcHit>(), align_of::<RtcHit>()), (32, 16));
        let hit_offsets = [
            offset_of!(RtcHit, ng),
            offset_of!(RtcHit, u),
            offset_of!(RtcHit, v),
            offset_of!(RtcHit, prim_id),
            offset_of!(RtcHit, geom_id),
            offset_of!(RtcHit, inst_id),
        ];
        assert_eq!(hit_offsets, [0, 12, 16, 20, 24, 28]);
        assert_eq!((size_of::<RtcRayHit>(), align_of::<RtcRayHit>()), (80, 16));
        assert_eq!(offset_of!(RtcRayHit, hit), 48);
        assert_eq!(size_of::<RtcIntersectContext>(), 24);
        assert_eq!(
            [
                offset_of!(RtcIntersectContext, filter),
                offset_of!(RtcIntersectContext, inst_id)
            ],
            [8, 16]
        );
        assert_eq!((size_of::<RtcBounds>(), align_of::<RtcBounds>()), (32, 16));
        assert_eq!(offset_of!(RtcBounds, upper), 16);
        assert_eq!(size_of::<RtcBoundsFunctionArguments>(), 24);
        assert_eq!(
            [
                offset_of!(RtcBoundsFunctionArguments, prim_id),
                offset_of!(RtcBoundsFunctionArguments, bounds_o)
            ],
            [8, 16]
        );
        assert_eq!(size_of::<RtcUserFunctionNArguments>(), 48);
        let user_offsets = [
            offset_of!(RtcUserFunctionNArguments, geometry_user_ptr),
            offset_of!(RtcUserFunctionNArguments, prim_id),
            offset_of!(RtcUserFunctionNArguments, context),
            offset_of!(RtcUserFunctionNArguments, rayhit),
            offset_of!(RtcUserFunctionNArguments, n),
            offset_of!(RtcUserFunctionNArguments, geom_id),
        ];
        assert_eq!(user_offsets, [8, 16, 24, 32, 40, 44]);
    }

    /// Rays spawned refray's way from a large tilted quad in millimetres (a sloped 40 m floor,
    /// hit points ~2 m from the origin) towards a light just above it: nothing else is in the
    /// scene, so every hit or occlusion would be the quad re-reporting itself. Without the
    /// triangle filter Embree does so for about 4 % of these rays.
    #[test]
    fn rays_leaving_a_large_tilted_quad_do_not_hit_it_again() {
        let (slope, half) = (0.14f32, 20_000.0f32);
        let corner = |x: f32, z: f32| Vec3::new(x, -1500.0 + slope * z + 0.05 * x, z);
        let prims = crate::testing::quad(
            corner(-half, -half),
            corner(half, -half),
            corner(half, half),
            corner(-half, half),
        );
        let scene = EmbreeScene::new(&prims).unwrap();
        let mut rng = crate::testing::Rng::new(3);
        let eye = Vec3::new(300.0, 200.0, 3000.0);
        let light = Vec3::new(1200.0, -1900.0, -4500.0);
        let (mut spawned, mut self_hits) = (0, 0);
        for _ in 0..20_000 {
            let target = Vec3::new(
                rng.range_f32(-3000.0, 3000.0),
                -1500.0,
                rng.range_f32(-9000.0, 2000.0),
            );
            let ray = Ray::new(eye, target - eye);
            let Some(hit) = scene.intersect(&ray, f32::INFINITY) else {
                continue;
            };
            let sp = prims[hit.prim as usize].surface_point(&ray, &hit.hit);
            for w in [light - sp.p, sp.p - light] {
                let o = crate::ray::offset_ray_origin(sp.p, sp.p_error, sp.n, w);
                let leaving = Ray::new(o, w);
                spawned += 1;
                if scene.intersect(&leaving, f32::INFINITY).is_some()
                    || scene.occluded(&leaving, 1.0)
                {
                    self_hits += 1;
                }
            }
        }
        assert!(spawned > 10_000, "only {spawned} spawned rays");
        assert_eq!(
            self_hits, 0,
            "{self_hits} of {spawned} spawned rays hit the quad again"
        );
    }

    /// Embree's memory monitor sees its vertex and index buffers and its BVH: more than the
    /// buffers alone, and released with the scene (the count is per device).
    #[test]
    fn memory_bytes_include_embrees_own_allocations() {
        let prims = crate::testing::noisy_torus(32, 32);
        let scene = EmbreeScene::new(&prims).expect("build");
        let buffers = prims.len() * (3 * 12 + 12);
        let tables = prims.len() * (size_of::<Triangle>() + 4);
        let embree = scene.memory_bytes() - tables;
        assert!(
            embree > buffers,
            "Embree holds {embree} B, its buffers alone {buffers} B"
        );
    }

    #[test]
    fn maps_hits_back_to_primitive_indices() {
        let tri = Triangle {
            p: [
                Vec3::new(-1.0, -1.0, -5.0),
                Vec3::new(1.0, -1.0, -5.0),
                Vec3::new(-1.0, 1.0, -5.0),
            ],
        };
        let prims = [
            Primitive::Sphere(Sphere {
                center: Vec3::new(10.0, 0.0, 0.0),
                radius: 1.0,
            }),
            Primitive::Triangle(tri),
            Primitive::Sphere(Sphere {
                center: Vec3::new(0.0, 0.0, -3.0),
                radius: 0.5,
            }),
        ];
        let scene = EmbreeScene::new(&prims).unwrap();
        let ray = Ray::new(Vec3::new(-0.6, -0.2, 0.0), -Vec3::Z);
        let hit = scene.intersect(&ray, f32::INFINITY).unwrap();
        assert_eq!(hit.prim, 1);
        // refray's own numbers (its t = t_scaled·(1/det) is an ulp above Embree's 5.0 here).
        assert_eq!(
            Some(hit.hit),
            tri.intersect(&ray, &TriRay::new(ray.d), f32::INFINITY)
        );
        assert!((hit.hit.t - 5.0).abs() <= 5.0 * f32::EPSILON);
        assert!((hit.hit.b1 - 0.2).abs() < 1e-6 && (hit.hit.b2 - 0.4).abs() < 1e-6);
        assert!(scene.intersect(&ray, 5.0).is_none(), "t_max is exclusive");
        assert!(scene.occluded(&ray, 5.5) && !scene.occluded(&ray, 5.0));
        let centre = Ray::new(Vec3::ZERO, -Vec3::Z);
        assert_eq!(
            scene.intersect(&centre, f32::INFINITY).unwrap(),
            Hit {
                prim: 2,
                hit: PrimHit {
                    t: 2.5,
                    b1: 0.0,
                    b2: 0.0
                }
            }
        );
        // A ray starting exactly on a triangle's plane does not hit it at t = 0 (or −0).
        for d in [Vec3::new(0.3, 0.1, 1.0), Vec3::new(0.3, 0.1, -1.0)] {
            let on_plane = Ray::new(Vec3::new(-0.9, -0.9, -5.0), d);
            assert!(scene.intersect(&on_plane, f32::INFINITY).is_none(), "{d}");
            assert!(!scene.occluded(&on_plane, f32::INFINITY), "{d}");
        }
        let side = Ray::new(Vec3::new(10.0, 0.0, 5.0), -Vec3::Z);
        assert_eq!(scene.intersect(&side, f32::INFINITY).unwrap().prim, 0);
        assert!(
            EmbreeScene::new(&[])
                .unwrap()
                .intersect(&side, f32::INFINITY)
                .is_none()
        );
    }
}
