//! The values a property takes when the scene file leaves it out, all in one place.
//!
//! refray's defaults are Mitsuba 3.9.1's, so that a file renders the same scene in both; each
//! constant names the Mitsuba plugin (or base class) whose constructor sets it. The one
//! exception is the `whitted` integrator, which Mitsuba does not ship: its default is the one of
//! the integrator registered for validation (`validation/mitsuba_whitted.py`).

use glam::{DVec3, Vec3};

use crate::camera::FovAxis;
use crate::texture::{Filter, Wrap};

// ---------------------------------------------------------------------------------------------
// Transforms (Mitsuba's XML parser, `src/core/parser.cpp`).

/// A component `<translate>` leaves out: no offset along that axis.
pub const TRANSLATE_COMPONENT: f64 = 0.0;
/// A component `<scale>` leaves out: that axis is not scaled.
pub const SCALE_COMPONENT: f64 = 1.0;
/// A component of the `<rotate>` axis that is left out.
pub const ROTATE_AXIS_COMPONENT: f64 = 0.0;

// ---------------------------------------------------------------------------------------------
// Sensor, film, sampler.

/// Film width in pixels: Mitsuba's `Film` base class gives an `hdrfilm` 768 × 576.
pub const FILM_WIDTH: u32 = 768;
/// Film height in pixels (see [`FILM_WIDTH`]).
pub const FILM_HEIGHT: u32 = 576;

/// Samples per pixel: the `Sampler` base class reads `sample_count` with this default, and a
/// sensor without a `<sampler>` gets an `independent` sampler set to the same count.
pub const SAMPLE_COUNT: u32 = 4;

/// Standard deviation in pixels of the `gaussian` filter, which is also the filter of an
/// `hdrfilm` without `<rfilter>` (Mitsuba's `Film` base class).
pub const GAUSSIAN_STDDEV: f32 = 0.5;
/// Radius in pixels of the `tent` filter.
pub const TENT_RADIUS: f32 = 1.0;
/// The `mitchell` filter's B and C (`mitchell.cpp`); `catmullrom` fixes B = 0, C = ½.
pub const MITCHELL_B: f64 = 1.0 / 3.0;
pub const MITCHELL_C: f64 = 1.0 / 3.0;
/// The `lanczos` filter's lobes, which are also its radius in pixels.
pub const LANCZOS_LOBES: u32 = 3;

/// The axis `fov` is measured along: `x`, as the sensors' shared field-of-view parsing reads
/// `fov_axis`.
pub const FOV_AXIS: FovAxis = FovAxis::X;

/// Without `fov`, Mitsuba's sensors read `focal_length` with this default (a "normal" lens).
pub const FOCAL_LENGTH: &str = "50mm";
/// The frame a focal length refers to: Mitsuba converts it to a field of view on a 36 × 24 mm
/// (35 mm film) frame, measured along the frame's diagonal. Width in millimetres.
pub const FOCAL_FRAME_WIDTH_MM: f64 = 36.0;
/// Height in millimetres of the frame of [`FOCAL_FRAME_WIDTH_MM`].
pub const FOCAL_FRAME_HEIGHT_MM: f64 = 24.0;
/// The axis a field of view derived from a focal length is measured along.
pub const FOCAL_FOV_AXIS: FovAxis = FovAxis::Diagonal;

/// Distance to the near clipping plane: the `ProjectiveCamera` base of `perspective`.
pub const NEAR_CLIP: f64 = 1e-2;
/// Distance to the far clipping plane: the `ProjectiveCamera` base of `perspective`.
pub const FAR_CLIP: f64 = 1e4;

/// When the shutter opens: the `Sensor` base class.
pub const SHUTTER_OPEN: f64 = 0.0;
/// When the shutter closes: the `Sensor` base class (so that by default it is open for no time).
pub const SHUTTER_CLOSE: f64 = 0.0;

// ---------------------------------------------------------------------------------------------
// Integrator.

/// Specular bounces per path of the `whitted` integrator: not a Mitsuba plugin, the default of
/// the one refray is validated with (`validation/mitsuba_whitted.py`).
pub const WHITTED_MAX_DEPTH: u32 = 5;

// ---------------------------------------------------------------------------------------------
// Shapes.

/// Mitsuba's `flip_normals`, read by `sphere` and by the `Mesh` base of `rectangle` and `obj`.
pub const FLIP_NORMALS: bool = false;
/// `face_normals` of the `Mesh` base (of `obj`): off, so vertex normals are interpolated.
pub const FACE_NORMALS: bool = false;
/// `flip_tex_coords` of `ply`: off in Mitsuba 3.9.1 (`ply.cpp`), so v is used as stored.
pub const PLY_FLIP_TEX_COORDS: bool = false;
/// `shape_index` of `serialized`: the file's first shape.
pub const SERIALIZED_SHAPE_INDEX: u32 = 0;
/// `flip_tex_coords` of `obj`: on, OBJ's v axis points up, Mitsuba's down (v ↦ 1 − v).
pub const FLIP_TEX_COORDS: bool = true;
/// Centre of a `sphere` in object space.
pub const SPHERE_CENTER: DVec3 = DVec3::ZERO;
/// Radius of a `sphere`: the unit sphere.
pub const SPHERE_RADIUS: f64 = 1.0;
/// Start of a `cylinder`'s axis in object space.
pub const CYLINDER_P0: DVec3 = DVec3::ZERO;
/// End of a `cylinder`'s axis in object space.
pub const CYLINDER_P1: DVec3 = DVec3::Z;
/// Radius of a `cylinder`.
pub const CYLINDER_RADIUS: f64 = 1.0;

// ---------------------------------------------------------------------------------------------
// BSDFs.

/// Albedo of `diffuse`; also the BSDF Mitsuba gives a shape that has none.
pub const DIFFUSE_REFLECTANCE: f32 = 0.5;
/// `specular_reflectance` of `dielectric` and `conductor`: no tint.
pub const SPECULAR_REFLECTANCE: f32 = 1.0;
/// `specular_transmittance` of `dielectric`: no tint.
pub const SPECULAR_TRANSMITTANCE: f32 = 1.0;
/// Interior IOR of `dielectric`, a name in Mitsuba's IOR table (BK7 glass, 1.5046).
pub const DIELECTRIC_INT_IOR: &str = "bk7";
/// Exterior IOR of `dielectric`, a name in Mitsuba's IOR table (air, 1.000277).
pub const DIELECTRIC_EXT_IOR: &str = "air";
/// Real part of a `conductor`'s IOR when only `k` is given (or `material="none"`).
pub const CONDUCTOR_ETA: Vec3 = Vec3::ZERO;
/// Imaginary part of a `conductor`'s IOR when only `eta` is given; with [`CONDUCTOR_ETA`] it
/// makes the perfect mirror of `material="none"`.
pub const CONDUCTOR_K: Vec3 = Vec3::ONE;
/// `twosided`'s `allow_transmission`: nesting a transmissive BSDF is refused.
pub const TWOSIDED_ALLOW_TRANSMISSION: bool = false;
/// `normalmap`'s `flip_invalid_normals`: a map normal facing away from the viewer is mirrored.
pub const NORMALMAP_FLIP_INVALID_NORMALS: bool = true;
/// `normalmap`'s `use_shadowing_function`: Estevez et al.'s shadowing term applies.
pub const NORMALMAP_USE_SHADOWING_FUNCTION: bool = true;
/// `bumpmap`'s `scale`, the factor on its texture's gradient.
pub const BUMPMAP_SCALE: f32 = 1.0;
/// Interior IOR of `plastic`, a name in Mitsuba's IOR table (polypropylene, 1.49).
pub const PLASTIC_INT_IOR: &str = "polypropylene";
/// Exterior IOR of `plastic` (air, 1.000277).
pub const PLASTIC_EXT_IOR: &str = "air";
/// `diffuse_reflectance` of `plastic`.
pub const PLASTIC_DIFFUSE_REFLECTANCE: f32 = 0.5;
/// `plastic`'s `nonlinear`: off, the denominator of the diffuse base is `1 − Fdr_int`.
pub const PLASTIC_NONLINEAR: bool = false;
/// Interior IOR of `thindielectric` (BK7 glass, as `dielectric`).
pub const THIN_INT_IOR: &str = "bk7";
/// Exterior IOR of `thindielectric` (air).
pub const THIN_EXT_IOR: &str = "air";

// ---------------------------------------------------------------------------------------------
// Textures.

/// `bitmap`'s `filter_type`: bilinear.
pub const BITMAP_FILTER: Filter = Filter::Bilinear;
/// `bitmap`'s `wrap_mode`: repeat.
pub const BITMAP_WRAP: Wrap = Wrap::Repeat;
/// `bitmap`'s `raw`: off, so 8- and 16-bit data is decoded from sRGB.
pub const BITMAP_RAW: bool = false;
/// `checkerboard`'s `color0`.
pub const CHECKERBOARD_COLOR0: f32 = 0.4;
/// `checkerboard`'s `color1`.
pub const CHECKERBOARD_COLOR1: f32 = 0.2;
/// `mesh_attribute`'s `scale` (`mesh_attribute.cpp`).
pub const MESH_ATTRIBUTE_SCALE: f64 = 1.0;

// ---------------------------------------------------------------------------------------------
// Emitters.

/// Radiant intensity (W/sr) of a `point` emitter.
pub const POINT_INTENSITY: f32 = 1.0;
/// Where a `point` emitter without `position` or `to_world` sits: the translation of an
/// identity `to_world`.
pub const POINT_POSITION: DVec3 = DVec3::ZERO;
/// Radiance of the `constant` environment emitter.
pub const CONSTANT_RADIANCE: f32 = 1.0;
/// Irradiance (W/m²) of a `directional` emitter (`directional.cpp`).
pub const DIRECTIONAL_IRRADIANCE: f32 = 1.0;
/// Radiant intensity (W/sr) of a `spot` emitter on its axis (`spot.cpp`).
pub const SPOT_INTENSITY: f32 = 1.0;
/// A `spot` emitter's `cutoff_angle`, degrees (`spot.cpp`).
pub const SPOT_CUTOFF_ANGLE: f64 = 20.0;
/// A `spot` emitter's `beam_width` as a fraction of its cutoff angle (`spot.cpp`: 3/4).
pub const SPOT_BEAM_WIDTH_FRACTION: f32 = 0.75;
/// A `projector`'s constant `irradiance` (`projector.cpp`).
pub const PROJECTOR_IRRADIANCE: f32 = 1.0;
/// A `projector`'s `scale` (`projector.cpp`).
pub const PROJECTOR_SCALE: f64 = 1.0;
/// An `envmap`'s `scale` (`envmap.cpp`).
pub const ENVMAP_SCALE: f64 = 1.0;
