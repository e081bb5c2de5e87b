"""Whitted radiance in Mitsuba 3: the independent reference that refray is validated against.

This module owns the Mitsuba side of the comparison. It registers an integrator named
``whitted`` so that ``mi.load_file("scenes/X.xml", ...)`` renders the very same scene file that
refray renders, with Mitsuba's own intersection code, BSDFs, Fresnel terms, camera and film.

What is computed (refray's "Whitted radiance", RGB):

- miss: radiance of the ``constant`` or ``envmap`` environment emitter (if any), Mitsuba's own
  ``eval``; the environment is a background only and lights nothing (in Mitsuba's own
  integrators it would also light the scene);
- non-delta BSDF (diffuse, twosided): sum over the delta lights (``point``, ``spot``,
  ``projector``, ``directional``) of ``bsdf.eval`` (which includes the cosine) times what the
  light's own ``sample_direction`` returns (``I / d^2``, the spot's falloff and texture, the
  projector's image and normalisation, the directional irradiance; ``mesh_attribute``
  textures are evaluated by ``bsdf.eval`` itself), behind a shadow ray to the ``ds.p`` it returns;
  every light is evaluated once, deterministically (a delta light has nothing to sample), not
  one light picked at random as Mitsuba's next-event estimation does; then the path stops (no
  indirect light);
- delta BSDF (conductor, dielectric, thindielectric): Mitsuba's ``bsdf.sample`` gives the
  outgoing direction and its weight (conductor Fresnel, dielectric Fresnel with the eta_ti^2
  radiance factor, thindielectric's 2R/(1+R) and its straight-through ``Null`` lobe);
- a BSDF with both (plastic, blendbsdf): its smooth part is lit as a non-delta BSDF's
  (``bsdf.eval`` has only the smooth part) and its delta lobes are traced. A blendbsdf's delta
  lobes are its children's, forced through the *child's* ``sample`` and weighted by
  ``1 - w`` or ``w`` (``w`` = the weight texture's ``eval_1``, clipped to [0, 1]): Mitsuba's
  own ``blendbsdf.sample`` mixes a delta lobe's pdf with a smooth lobe's and cannot be used
  lobe by lobe. Textures are Mitsuba's own (``bsdf.eval`` and ``bsdf.sample`` evaluate them);
- ``max_depth`` is the number of specular bounces a path may take; a path that reaches a
  specular surface with no bounce left contributes 0.

Two modes, chosen with the integrator's string property ``mode``:

- ``exact`` (default): no random numbers at all. At a dielectric both lobes are followed: the
  paths of one camera sample are enumerated depth-first, one path at a time, with the lobe
  choices held as the bits of a counter (bit k = 1: refract at the k-th dielectric; a
  blendbsdf with L delta lobes consumes ceil(log2 L) bits, a choice beyond its lobes gives 0). Each
  lobe is forced through ``bsdf.sample`` (``sample1 = 0`` selects reflection, ``sample1 = 1``
  refraction unless there is total internal reflection) and weighted by Mitsuba's own value,
  ``weight * pdf``. At most ``2^max_depth`` paths per camera sample, no stack, and no ``break``
  (not allowed in ``@dr.syntax`` loops). With the ``stratified`` sampler without jitter the
  camera samples are the N x N cell centres, so the image is deterministic and comparable with
  refray pixel by pixel.
- ``stochastic``: ``bsdf.sample`` with a random ``sample1`` picks one lobe (Mitsuba's own
  Fresnel-proportional choice); one path per sample. Its mean equals the exact result, so it
  checks the enumeration independently.

Pixels from samples (``FilmDevelop``): with the box filter a pixel is the mean of its own
N x N samples. With a wider filter (``gaussian``, ``tent``) Mitsuba's film splats every sample
into the pixels p with |p - floor(s)| <= ceil(r - 1/2) per axis, weighted by the filter's own
``eval(p + 1/2 - s)`` in each axis (the coalesced ``ImageBlock::put`` of the JIT variants), and
develops a pixel as sum(w L) / sum(w); samples exist only inside the film unless the film says
``sample_border``: then the pixels up to the filter's ``border_size()`` beyond each edge of
the film have their samples too (Mitsuba's render loop widens its grid of pixels by that much
on each side), and they splat into the film's pixels by the same rule. ``FilmDevelop``
computes exactly that from per-sample radiance, with Mitsuba's filter evaluating the weights,
so the check "mitsuba-film-vs-trace" also confirms the splatting rule and the border.

Besides the plugin, ``render_samples`` traces chosen camera samples directly (``sensor.sample_ray``
at the cell centres, the same positions as the stratified sampler), repeated with independent
random lobe choices. It returns per-pixel means, second moments and the variance of each
pixel's mean, and the first-hit shape of every camera sample (used for regions and silhouettes).
It can also scale Mitsuba's ray-origin offset (``offset_scale``, see ``spawn_scaled``), which
validation uses to extrapolate Mitsuba's image to a zero offset.

Test-only: the string property ``mutation`` (exact mode, JIT variants) makes the integrator
wrong on purpose, for the mutation suite: ``falloff_1_over_d``, ``no_eta2``,
``one_sided_dielectric``, ``schlick``, ``spot_falloff_cos``, ``spot_texture_v_flipped``,
``projector_aspect_ignored``, ``mesh_attribute_not_interpolated``. ``none`` (the default) is
the only normal setting.

Environment: the ``llvm_ad_rgb`` variant needs LLVM 19 on Debian 12; ``select_variant`` points
Dr.Jit at it through ``DRJIT_LIBLLVM_PATH`` and falls back to ``scalar_rgb`` (slow: a Python
integrator then runs once per sample).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

LIBLLVM = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
if os.path.exists(LIBLLVM):  # read when Dr.Jit's LLVM backend starts, i.e. at set_variant
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", LIBLLVM)

import drjit as dr  # noqa: E402
import mitsuba as mi  # noqa: E402

_registered_for = None


def select_variant(prefer: str = "llvm_ad_rgb") -> str:
    """Select ``prefer`` (``scalar_rgb`` if its backend cannot start) and register ``whitted``."""
    global _registered_for
    try:
        mi.set_variant(prefer)
    except Exception:  # LLVM backend unavailable: slow but correct
        mi.set_variant("scalar_rgb")
    if _registered_for != mi.variant():
        _register()
        _registered_for = mi.variant()
    return mi.variant()


def _register() -> None:
    class WhittedIntegrator(mi.SamplingIntegrator):
        """Whitted radiance, exact (lobe enumeration) or stochastic (sampled lobes)."""

        def __init__(self, props):
            super().__init__(props)
            self.max_depth = int(props.get("max_depth", 5))
            self.mode = str(props.get("mode", "exact"))
            # Deliberate errors for the mutation suite only (see validation/mutations.py).
            self.mutation = str(props.get("mutation", "none"))
            if self.mutation not in MUTATIONS:
                raise ValueError(f"whitted: unknown mutation {self.mutation!r}")
            if self.mode not in ("exact", "stochastic"):
                raise ValueError(f"whitted: mode must be 'exact' or 'stochastic', not {self.mode!r}")
            if not 0 <= self.max_depth <= 24:
                raise ValueError("whitted: max_depth must be in [0, 24]")

        def sample(self, scene, sampler, ray, medium=None, active=True):
            L, _ = trace(scene, sampler, mi.Ray3f(ray), self.max_depth,
                         self.mode == "stochastic", active, self.mutation)
            return L, mi.Bool(active), []

        def aov_names(self):
            return []

        def to_string(self):
            return f"WhittedIntegrator[max_depth={self.max_depth}, mode={self.mode}]"

    mi.register_integrator("whitted", lambda props: WhittedIntegrator(props))


# How the supported environments (`constant`, `envmap`) name themselves in `str(emitter)`.
ENVIRONMENTS = ("constant", "environmentmap")


def _point_lights(scene):
    """The scene's delta lights (point, spot, projector, directional); the environment
    (constant or envmap) is handled as the background."""
    lights = []
    for emitter in scene.emitters():
        name = emitter.class_().name() if hasattr(emitter, "class_") else type(emitter).__name__
        if emitter.is_environment() and not mi.has_flag(emitter.flags(),
                                                        mi.EmitterFlags.DeltaDirection):
            text = str(emitter).lower()
            if not any(e in text for e in ENVIRONMENTS):
                raise ValueError(f"unsupported environment emitter: {name}")
            continue
        if not (mi.has_flag(emitter.flags(), mi.EmitterFlags.DeltaPosition)
                or mi.has_flag(emitter.flags(), mi.EmitterFlags.DeltaDirection)):
            raise ValueError(f"unsupported emitter (only delta lights and environments): {name}")
        lights.append(emitter)
    return lights


MUTATIONS = ("none", "falloff_1_over_d", "no_eta2", "one_sided_dielectric", "schlick",
             "spot_falloff_cos", "plastic_no_internal_reflection", "spot_texture_v_flipped",
             "projector_aspect_ignored", "mesh_attribute_not_interpolated")
# Mutations that change only what a light delivers or what a smooth BSDF reflects of it.
LIGHT_MUTATIONS = ("falloff_1_over_d", "spot_falloff_cos", "spot_texture_v_flipped",
                   "projector_aspect_ignored", "mesh_attribute_not_interpolated")


def _spot_falloff_cos(light, si, value):
    """A spot light's value with its falloff made linear in cos(theta) between the beam and the
    cutoff instead of linear in theta (mutation suite only); other lights unchanged."""
    if "spot" not in str(light).lower():
        return value
    params = mi.traverse(light)
    cutoff = dr.deg2rad(mi.Float(params["cutoff_angle"]))
    beam = dr.deg2rad(mi.Float(params["beam_width"]))
    to_world = params["to_world"]
    local = dr.normalize(to_world.inverse() @ (si.p - to_world.translation()))
    cos_t, cos_c, cos_b = local.z, dr.cos(cutoff), dr.cos(beam)
    in_ramp = (cos_t > cos_c) & (cos_t < cos_b)
    linear_angle = (cutoff - dr.acos(cos_t)) / (cutoff - beam)
    linear_cos = (cos_t - cos_c) / (cos_b - cos_c)
    return dr.select(in_ramp & (linear_angle > 0.0), value * (linear_cos / linear_angle), value)


def _spot_texture_v_flipped(light, si, ds, value):
    """A textured spot light's value with its texture read at (u, 1 - v) (mutation suite
    only): intensity, falloff and 1/d^2 recomputed from the light's own parameters."""
    if "spot" not in str(light).lower():
        return value
    kids = _children(light)
    texture = kids.get("texture")
    if texture is None or not texture.is_spatially_varying():
        return value
    params = mi.traverse(light)
    cutoff = dr.deg2rad(mi.Float(params["cutoff_angle"]))
    beam = dr.deg2rad(mi.Float(params["beam_width"]))
    to_world = params["to_world"]
    local = dr.normalize(to_world.inverse() @ (si.p - to_world.translation()))
    cos_t = local.z
    falloff = dr.select(cos_t >= dr.cos(beam), 1.0, (cutoff - dr.acos(cos_t)) / (cutoff - beam))
    falloff = dr.select(cos_t > dr.cos(cutoff), falloff, 0.0)
    query = dr.zeros(mi.SurfaceInteraction3f)
    k = 0.5 / (local.z * dr.tan(cutoff))
    query.uv = mi.Point2f(0.5 + k * local.x, 1.0 - (0.5 + k * local.y))
    flipped = kids["intensity"].eval(query) * texture.eval(query) * falloff / dr.square(ds.dist)
    return dr.select(falloff > 0.0, mi.Color3f(flipped), value)


def _projector_aspect_ignored(light, si, ds, value):
    """A projector's value with its image read as if square (mutation suite only): v about
    the centre scaled back by the image's aspect; the normalisation recomputed."""
    if "projector" not in str(light).lower():
        return value
    texture = _children(light)["irradiance"]
    res = texture.resolution()
    aspect = float(res[0]) / float(res[1])
    params = mi.traverse(light)
    to_world = params["to_world"]
    local = to_world.inverse() @ si.p
    query = dr.zeros(mi.SurfaceInteraction3f)
    query.uv = mi.Point2f(ds.uv.x, 0.5 + (ds.uv.y - 0.5) / aspect)
    inside = (dr.all((query.uv >= 0.0) & (query.uv <= 1.0))) & (local.z > 0.0)
    e = texture.eval(query) * (dr.pi * mi.Float(params["scale"])) / (
        dr.square(local.z) * -dr.dot(ds.n, ds.d))
    return dr.select(inside, mi.Color3f(e), 0.0)


def _at_first_corner(si, active):
    """``si`` moved to the first corner of its triangle, so that a ``mesh_attribute`` reads
    the corner's value instead of interpolating (mutation suite only; Mitsuba computes the
    barycentrics of an attribute lookup from ``si.p``). Every shape must be a mesh."""
    mesh = mi.MeshPtr(si.shape)
    corner = mesh.face_indices(si.prim_index, active)
    moved = mi.SurfaceInteraction3f(si)
    moved.p = dr.select(active, mesh.vertex_position(corner.x, active), si.p)
    return moved


def _direct(scene, lights, si, bsdf, active, mutation="none"):
    """Sum over the delta lights of bsdf.eval (cosine included) times what the light's own
    ``sample_direction`` says arrives (I / d^2 for a point light), behind shadow rays."""
    ctx = mi.BSDFContext()
    L = mi.Color3f(0.0)
    at = _at_first_corner(si, active) if mutation == "mesh_attribute_not_interpolated" else si
    for light in lights:
        ds, arriving = light.sample_direction(si, mi.Point2f(0.5, 0.5), active)
        visible = active & dr.select(scene.ray_test(si.spawn_ray_to(ds.p), active), False, True)
        f = bsdf.eval(ctx, at, si.to_local(ds.d), visible)
        if mutation == "falloff_1_over_d":
            arriving = arriving * ds.dist
        if mutation == "spot_falloff_cos":
            arriving = _spot_falloff_cos(light, si, arriving)
        if mutation == "spot_texture_v_flipped":
            arriving = _spot_texture_v_flipped(light, si, ds, arriving)
        if mutation == "projector_aspect_ignored":
            arriving = _projector_aspect_ignored(light, si, ds, arriving)
        L += dr.select(visible, f * arriving, 0.0)
    return L


def trace(scene, sampler, ray0, max_depth: int, stochastic: bool, active=True,
          mutation: str = "none", offset_scale: float = 1.0):
    """Whitted radiance along the rays ``ray0`` and the first-hit shape (its registry id as a
    UInt32, 0 on a miss). ``stochastic`` is a Python bool, fixed when the kernel is traced;
    ``mutation`` (exact mode only) is a deliberate error for the mutation suite.
    ``offset_scale`` scales Mitsuba's ray-origin offset of specular bounces (see
    ``spawn_scaled``); 1 is Mitsuba's own ``spawn_ray``."""
    if mutation != "none" and stochastic:
        raise ValueError("mutations are implemented in exact mode only")
    lights = _point_lights(scene)
    if not dr.is_jit_v(mi.Float):  # scalar fallback: one sample at a time, plain recursion
        if mutation != "none" or offset_scale != 1.0:
            raise ValueError("mutations and offset scales need a JIT (llvm) variant")
        for shape in scene.shapes():
            f = int(shape.bsdf().flags())
            if (f & _DELTA and f & _SMOOTH) or f & _NULL:
                raise ValueError("plastic, thindielectric and blendbsdf need a JIT (llvm) variant")
        if not active:
            return mi.Color3f(0.0), 0
        return _trace_scalar(scene, sampler, ray0, lights, int(max_depth), bool(stochastic)), 0
    return _trace_loop(scene, sampler, ray0, lights, int(max_depth), bool(stochastic),
                       mi.Bool(active), mutation, float(offset_scale))


def spawn_scaled(si, d, offset_scale: float):
    """``si.spawn_ray(d)`` with its origin offset scaled by ``offset_scale``.

    Mitsuba moves a spawned ray's origin along the normal by (1 + max|p_i|) * RayEpsilon,
    RayEpsilon = 1500 * 2^-24 = 8.9e-5: about 1e-4 scene units, far above the hit point's
    rounding error (refray offsets by a bound on that error instead). At grazing refraction
    that shift changes a pixel by up to ~1e-3 relative. Rendering with scales 1/2 and 1/4
    lets validation extrapolate Mitsuba's image to a zero offset (``render_samples``)."""
    if offset_scale == 1.0:
        return si.spawn_ray(d)
    mag = (1.0 + dr.max(dr.abs(si.p))) * (mi.math.RayEpsilon * offset_scale)
    origin = dr.fma(dr.mulsign(mag, dr.dot(si.n, d)), si.n, si.p)
    return mi.Ray3f(origin, d, si.time, si.wavelengths)


def _trace_scalar(scene, sampler, ray, lights, bounces_left, stochastic):
    """The same Whitted radiance for scalar variants, where masks are Python bools and
    ``si.bsdf()`` must not be called on a miss: the enumeration is plain recursion."""
    si = scene.ray_intersect(ray)
    if not si.is_valid():
        env = scene.environment()
        return env.eval(si) if env is not None else mi.Color3f(0.0)
    bsdf = si.bsdf()
    flags = int(bsdf.flags())
    if not flags & _DELTA:
        return _direct(scene, lights, si, bsdf, True)
    if bounces_left == 0:
        return mi.Color3f(0.0)
    ctx = mi.BSDFContext()
    if stochastic or not flags & _DELTA_T:  # one lobe: sampled, or the conductor's only one
        u = sampler.next_1d() if stochastic else 0.0
        bs, weight = bsdf.sample(ctx, si, u, mi.Point2f(0.5, 0.5))
        if dr.max(weight) <= 0.0:
            return mi.Color3f(0.0)
        value = weight if stochastic else weight * bs.pdf
        return value * _trace_scalar(scene, sampler, si.spawn_ray(si.to_world(bs.wo)), lights,
                                     bounces_left - 1, stochastic)
    total = mi.Color3f(0.0)
    for want_refraction, u in ((False, 0.0), (True, 1.0)):
        bs, weight = bsdf.sample(ctx, si, u, mi.Point2f(0.5, 0.5))
        if bool(int(bs.sampled_type) & _DELTA_T) != want_refraction:
            continue  # refraction asked for under total internal reflection
        value = weight * bs.pdf
        if dr.max(value) > 0.0:
            total += value * _trace_scalar(scene, sampler, si.spawn_ray(si.to_world(bs.wo)),
                                           lights, bounces_left - 1, stochastic)
    return total


def _mutate_dielectric(mutation, bsdf, ctx, si, dielectric, want_refraction, value):
    """The forced-lobe value of a dielectric with a deliberate error (mutation suite only)."""
    cos_i = mi.Frame3f.cos_theta(si.wi)
    if mutation == "one_sided_dielectric":  # black when hit from inside
        return dr.select(dielectric & (cos_i < 0), 0.0, value)
    probe, _ = bsdf.sample(ctx, si, 1.0, mi.Point2f(0.5, 0.5), dielectric)
    refracts = dielectric & ((probe.sampled_type & _DELTA_T) != 0)  # False under TIR
    eta_it = dr.select(refracts, probe.eta, 1.0)
    if mutation == "no_eta2":  # drop the eta_ti^2 radiance factor of refraction
        return dr.select(refracts & want_refraction, value * dr.square(eta_it), value)
    if mutation == "schlick":  # Schlick's approximation with the incident-side cosine
        f0 = dr.square((eta_it - 1.0) / (eta_it + 1.0))
        f = f0 + (1.0 - f0) * dr.power(1.0 - dr.abs(cos_i), 5)
        schlick = mi.Color3f(dr.select(want_refraction, (1.0 - f) / dr.square(eta_it), f))
        return dr.select(refracts, schlick, value)
    return value


def _children(obj) -> dict:
    """The objects ``obj`` holds, by name (a blendbsdf's ``weight``, ``bsdf_0``, ``bsdf_1``)."""

    class Traversal(mi.TraversalCallback):  # defined here: needs a variant to be set
        def __init__(self):
            super().__init__()
            self.objects = {}

        def put_object(self, name, child, *flags):
            self.objects[name] = child

        def put(self, name, child, *flags):  # Mitsuba may pass a type after the flags
            self.objects[name] = child

        def put_parameter(self, *args):
            pass

    cb = Traversal()
    obj.traverse(cb)
    return cb.objects


def _is(obj, class_name: str) -> bool:
    return obj.class_name() == class_name if hasattr(obj, "class_name") else False


@dataclass
class _Blend:
    """A ``blendbsdf`` of the scene, taken apart for lobe enumeration: its weight texture and
    its delta lobes, each (child index, child BSDF, sample1 forcing the lobe, whether the lobe
    transmits)."""

    ptr: object
    weight: object
    lobes: list
    bits: int  # lobe-choice bits a vertex of this BSDF consumes in exact mode


def _delta_lobes(child) -> list:
    """The delta lobes of a non-blend BSDF as (sample1, transmits) pairs."""
    flags = int(child.flags())
    if not flags & _DELTA:
        return []
    if flags & (_DELTA_T | _NULL):
        return [(0.0, False), (1.0, True)]
    return [(0.0, False)]


def _scene_blends(scene) -> list:
    """Every blendbsdf a shape of ``scene`` uses directly. Mitsuba's own blendbsdf.sample mixes
    a delta lobe's pdf with a smooth lobe's, so its weights cannot be used lobe by lobe; its
    children's can."""
    blends, seen = [], set()
    for shape in scene.shapes():
        bsdf = shape.bsdf()
        if bsdf is None or not _is(bsdf, "BlendBSDF") or id(bsdf) in seen:
            continue
        seen.add(id(bsdf))
        objs = _children(bsdf)
        lobes = []
        for c, key in enumerate(("bsdf_0", "bsdf_1")):
            child = objs[key]
            if _is(child, "BlendBSDF"):
                raise ValueError("whitted: nested blendbsdfs are not supported by the validation")
            lobes += [(c, child, u, t) for u, t in _delta_lobes(child)]
        bits = max(0, (len(lobes) - 1).bit_length())
        blends.append(_Blend(mi.BSDFPtr(bsdf), objs["weight"], lobes, bits))
    return blends


def _scene_plastics(scene) -> list:
    """(BSDF pointer, 1 - Fdr_int) of every plastic a shape uses directly (mutation suite)."""
    out = []
    for shape in scene.shapes():
        bsdf = shape.bsdf()
        if bsdf is not None and _is(bsdf, "SmoothPlastic"):
            eta = float(mi.traverse(bsdf)["eta"])
            inv = 1.0 / eta
            fdr_int = -1.4399 * inv * inv + 0.7099 * inv + 0.6681 + 0.0636 / inv
            out.append((mi.BSDFPtr(bsdf), 1.0 - fdr_int))
    return out


def _same_bsdf(a, b):
    return dr.reinterpret_array(mi.UInt32, a) == dr.reinterpret_array(mi.UInt32, b)


_DELTA = int(mi.BSDFFlags.Delta)  # includes Null (thindielectric's straight-through lobe)
_DELTA_T = int(mi.BSDFFlags.DeltaTransmission)
_NULL = int(mi.BSDFFlags.Null)
_SMOOTH = int(mi.BSDFFlags.Smooth)


@dr.syntax
def _trace_loop(scene, sampler, ray0, lights, max_depth, stochastic, active, mutation,
                offset_scale):
    env = scene.environment()
    ctx = mi.BSDFContext()
    blends = _scene_blends(scene)
    plastics = _scene_plastics(scene) if mutation == "plastic_no_internal_reflection" else []

    ray = mi.Ray3f(ray0)
    throughput = mi.Color3f(1.0)
    result = mi.Color3f(0.0)
    depth = mi.UInt32(0)  # specular bounces on the current path
    n_choices = mi.UInt32(0)  # lobe-choice bits consumed on the current path (exact mode)
    choices = mi.UInt32(0)  # bit k set: the other lobe at the k-th choice (exact mode)
    first_hit = mi.UInt32(0)
    first_segment = mi.Bool(True)
    running = mi.Bool(active)

    while running:
        si = scene.ray_intersect(ray, running)
        valid = si.is_valid()
        hit = running & valid
        miss = running & dr.select(valid, False, True)
        first_hit = dr.select(first_segment, dr.reinterpret_array(mi.UInt32, si.shape), first_hit)
        first_segment = mi.Bool(False)

        # Radiance that ends the path here: background, or direct light at a non-delta BSDF.
        # A BSDF with both parts (plastic, blendbsdf) is lit here and its delta lobes traced;
        # in exact mode its direct light is counted on the first path through the vertex
        # only (no lobe choice made at or after it yet).
        contrib = (throughput * env.eval(si, miss)) if env is not None else mi.Color3f(0.0)
        contrib = dr.select(miss, contrib, 0.0)
        bsdf = si.bsdf()
        flags = dr.select(hit, bsdf.flags(), mi.UInt32(0))
        delta = hit & ((flags & _DELTA) != 0)
        has_smooth = hit & ((flags & _SMOOTH) != 0)
        smooth = has_smooth & ~delta
        mixed = has_smooth & delta
        direct = _direct(scene, lights, si, bsdf, has_smooth, mutation)
        for ptr, factor in plastics:  # mutation: no 1/(1 - Fdr_int) on plastic's base
            direct = dr.select(_same_bsdf(bsdf, ptr), direct * factor, direct)
        contrib = dr.select(smooth, throughput * direct, contrib)
        first_visit = mi.Bool(True) if stochastic else (choices >> n_choices) == 0
        result += dr.select(mixed & first_visit, throughput * direct, 0.0)

        # A specular bounce if one is left; with none left the path contributes 0.
        specular = delta & (depth < max_depth)
        in_blend = mi.Bool(False)
        for b in blends:
            in_blend |= _same_bsdf(bsdf, b.ptr)
        two_lobes = specular & ~in_blend & ((flags & (_DELTA_T | _NULL)) != 0)
        want_other = ((choices >> n_choices) & 1) == 1
        sample1 = (sampler.next_1d(specular) if stochastic
                   else dr.select(two_lobes & want_other, 1.0, 0.0))
        bs, weight = bsdf.sample(ctx, si, sample1, mi.Point2f(0.5, 0.5), specular)
        # Exact mode: the forced lobe's value (weight * pdf), 0 if the other lobe was asked
        # for under TIR, or a smooth lobe came back. Stochastic mode: Mitsuba's own estimator,
        # value / pdf of the sampled lobe, ended where a smooth lobe was sampled.
        got_delta = (bs.sampled_type & _DELTA) != 0
        got_other = (bs.sampled_type & (_DELTA_T | _NULL)) != 0
        lobe_ok = got_delta & dr.select(two_lobes, want_other == got_other, True)
        forced = dr.select(lobe_ok, weight * bs.pdf, 0.0)
        forced = (forced if mutation in ("none", *LIGHT_MUTATIONS,
                                         "plastic_no_internal_reflection", "spot_falloff_cos") else
                  _mutate_dielectric(mutation, bsdf, ctx, si, two_lobes, want_other, forced))
        value = dr.select(got_delta, weight, 0.0) if stochastic else forced
        wo = mi.Vector3f(bs.wo)
        bits_used = dr.select(two_lobes, 1, 0)
        for b in blends:
            # The k-th delta lobe of a blend: its child's forced lobe, times (1 - w) or w.
            at_b = specular & _same_bsdf(bsdf, b.ptr)
            w = dr.clip(b.weight.eval_1(si, at_b), 0.0, 1.0)
            n_lobes = len(b.lobes)
            if stochastic:
                k = dr.minimum(mi.UInt32(sampler.next_1d(at_b) * n_lobes), n_lobes - 1)
            else:
                k = (choices >> n_choices) & ((1 << b.bits) - 1)
            b_value = mi.Color3f(0.0)
            b_wo = mi.Vector3f(wo)
            for lobe_index, (c, child, u, transmits) in enumerate(b.lobes):
                at_j = at_b & (k == lobe_index)
                cbs, cweight = child.sample(ctx, si, u, mi.Point2f(0.5, 0.5), at_j)
                ok = (((cbs.sampled_type & _DELTA) != 0)
                      & (((cbs.sampled_type & (_DELTA_T | _NULL)) != 0) == transmits))
                share = (1.0 - w) if c == 0 else w
                v = dr.select(ok, cweight * cbs.pdf * share, 0.0)
                if stochastic:
                    v = v * n_lobes
                b_value = dr.select(at_j, v, b_value)
                b_wo = dr.select(at_j, cbs.wo, b_wo)
            value = dr.select(at_b, b_value, value)
            wo = dr.select(at_b, b_wo, wo)
            bits_used = dr.select(at_b, b.bits, bits_used)
        n_choices = n_choices if stochastic else n_choices + bits_used
        throughput = dr.select(specular, throughput * value, throughput)
        depth = dr.select(specular, depth + 1, depth)
        ray = spawn_scaled(si, si.to_world(wo), offset_scale)
        go_on = specular & (dr.max(throughput) > 0.0)
        leaf = running & dr.select(go_on, False, True)
        result += dr.select(leaf, contrib, 0.0)

        if stochastic:
            running = go_on
        else:
            # Next path in depth-first order: flip the last unset choice bit and forget the
            # choices after it; none left means every path has been traced.
            open_choices = ~choices & ((mi.UInt32(1) << n_choices) - 1)
            restart = leaf & (open_choices != 0)
            j = dr.select(restart, 31 - dr.lzcnt(open_choices), 0)
            choices = dr.select(restart, (choices & ((mi.UInt32(1) << j) - 1)) | (mi.UInt32(1) << j),
                                choices)
            ray = dr.select(restart, ray0, ray)
            throughput = dr.select(restart, 1.0, throughput)
            depth = dr.select(restart, 0, depth)
            n_choices = dr.select(restart, 0, n_choices)
            running = go_on | restart

    return result, first_hit


class FilmDevelop:
    """How the scene's film turns per-sample values (H + 2b, W + 2b, N*N, ...) into pixels
    (see the module doc; ``b`` = ``border``, the sampled border, 0 without ``sample_border``).
    ``wrong`` replaces the filter by (radius, weight function of numpy offsets), for the
    mutation suite's Mitsuba self-test only (the samples, border included, stay the film's)."""

    def __init__(self, scene, n: int, wrong=None):
        film = scene.sensors()[0].film()
        self.width, self.height = (int(v) for v in film.crop_size())
        self.n = n
        rfilter = film.rfilter()
        self.name = str(rfilter)
        self.box = bool(rfilter.is_box_filter()) and wrong is None
        self.reach = 0
        self.border = int(rfilter.border_size()) if film.sample_border() else 0
        if self.box:
            return
        if wrong is None:
            radius = float(rfilter.radius())
            weigh = lambda x: np.asarray(rfilter.eval(mi.Float(x)), dtype=np.float64)
        else:
            radius, weigh = wrong
        self.reach = int(np.ceil(np.float32(radius) - np.float32(0.5)))
        self.wx = self._axis(weigh, self.width)
        self.wy = self._axis(weigh, self.height)

    def _axis(self, weigh, size: int) -> np.ndarray:
        """(pixels, samples) weights along one axis: sample k is cell k % N of pixel
        k // N - border."""
        n = self.n
        b = self.border
        q = np.repeat(np.arange(-b, size + b), n).astype(np.float32)
        c = np.tile(np.arange(n), size + 2 * b).astype(np.float32)
        s = cell_centre(q, c, np.float32(1) / np.float32(n))  # float32, as the sampler
        p = np.arange(size).astype(np.float32)[:, None]
        x = (p + np.float32(0.5)) - s[None, :]
        inside = np.abs(p - np.floor(s)[None, :]) <= self.reach
        return np.where(inside, weigh(x.ravel()).reshape(x.shape), 0.0)

    def pixels(self, values: np.ndarray, dtype=None) -> np.ndarray:
        """Pixel values (H, W, k) of per-sample values (H + 2b, W + 2b, N*N, k)."""
        if self.box:
            return values.mean(axis=2, dtype=dtype)
        h, w, cells, k = values.shape
        n = self.n
        grid = values.reshape(h, w, n, n, k).transpose(0, 2, 1, 3, 4).reshape(h * n, w * n * k)
        rows = (self.wy @ grid.astype(np.float64)).reshape(self.wy.shape[0], w * n, k)
        num = np.einsum("hck,wc->hwk", rows, self.wx)
        den = np.outer(self.wy.sum(axis=1), self.wx.sum(axis=1))[..., None]
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)

    def film(self, values: np.ndarray) -> np.ndarray:
        """The film's own pixels (H, W, ...) of per-sample values (H + 2b, W + 2b, ...)."""
        b = self.border
        return values[b:values.shape[0] - b, b:values.shape[1] - b] if b else values

    def any(self, mask: np.ndarray) -> np.ndarray:
        """(H, W): some sample of (H + 2b, W + 2b, N*N) ``mask`` with a weight in the pixel
        is set."""
        if self.box:
            return mask.any(axis=2)
        return self.pixels(mask[..., None].astype(np.float64))[..., 0] > 0

    def flip_weight(self) -> np.ndarray | None:
        """(H, W): the largest share of a pixel that one row or one column of samples has
        (1/N for the box; ``compare``'s silhouette-flip bound), None for the box."""
        if self.box:
            return None
        ax = (self.wx.max(axis=1) / self.wx.sum(axis=1))[None, :]
        ay = (self.wy.max(axis=1) / self.wy.sum(axis=1))[:, None]
        return np.maximum(ax, ay)


@dataclass
class SampleRender:
    """Per-pixel results of ``render_samples``; arrays are (H, W, 3) unless noted."""

    mean: np.ndarray  # pixel value: the film's filter over the cells (``FilmDevelop``), of the
    # mean over the repetitions
    second_moment: np.ndarray  # mean over cells and repetitions of the squared radiance
    var_of_mean: np.ndarray  # variance of `mean` from the lobe choices (0 in exact mode)
    first_hit: np.ndarray  # (H, W, N*N) int32: scene.shapes() index per camera sample, -1 = miss
    samples: np.ndarray | None  # (H, W, N*N, 3) radiance per camera sample (exact mode)
    grid: np.ndarray | None  # (H + 2b, W + 2b, N*N, 3): ``samples`` and those of the film's
    # sampled border (``FilmDevelop.border``; the same array as ``samples`` without one)
    shape_names: list  # scene.shapes() index -> shape id
    repetitions: int
    max_sample: np.ndarray  # (H, W) largest |radiance| of any single path of the pixel
    samples_per_pixel: int  # N*N * repetitions


def shape_names(scene) -> list:
    """The ``id`` of every shape, in ``scene.shapes()`` order (generated names if absent)."""
    names = []
    for i, shape in enumerate(scene.shapes()):
        sid = shape.id()
        names.append(sid if sid else f"shape{i}")
    return names


def _shape_registry_ids(scene) -> dict:
    ids = {}
    for i, shape in enumerate(scene.shapes()):
        ids[int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0])] = i
    return ids


def scene_max_depth(scene) -> int:
    integrator = scene.integrator()
    if not hasattr(integrator, "max_depth"):
        raise ValueError("the scene's integrator is not 'whitted'")
    return integrator.max_depth


def cell_centre(pixel, cell, inv_n):
    """Raster coordinate of camera sample ``cell`` (0..N-1) of ``pixel`` along one axis (or
    both, for 2-vectors): ``pixel + (cell + 0.5) * (1/N)``, the operations of refray's
    ``film::cell_centre``, in the type of the arguments (Dr.Jit float32 here, numpy float64
    for the analytic check)."""
    return pixel + (cell + 0.5) * inv_n


def render_samples(scene, n: int, repetitions: int = 1, stochastic: bool = False,
                   seed: int = 0, max_lanes: int = 1 << 22,
                   offset_scale: float = 1.0,
                   displacement: tuple = (0.0, 0.0)) -> SampleRender:
    """Trace the N x N cell-centre camera samples of every pixel ``repetitions`` times.

    The camera positions are exactly those of Mitsuba's ``stratified`` sampler without jitter,
    ``(x + (i + 0.5)/N, y + (j + 0.5)/N)``, mapped to film coordinates as Mitsuba's
    ``SamplingIntegrator`` does, and turned into rays by ``sensor.sample_ray``. In stochastic
    mode each repetition draws its own lobe choices from an ``independent`` sampler; the
    variance of a pixel's mean is then the sum over its cells of the per-cell sample variance
    divided by ``repetitions * N^4`` (the cell positions are fixed, not random).
    ``displacement`` (raster pixels) moves every camera sample, for conditioning studies.
    """
    if stochastic and repetitions < 2:
        raise ValueError("stochastic mode needs at least 2 repetitions for a variance")
    develop = FilmDevelop(scene, n)
    if stochastic and not develop.box:
        raise ValueError(f"stochastic checks are implemented for box-filtered films only, "
                         f"not {develop.name}")
    sensor = scene.sensors()[0]
    film_width, film_height = (int(v) for v in sensor.film().crop_size())
    # The traced pixels: the film's and its sampled border's, from (-b, -b).
    b = develop.border
    width, height = film_width + 2 * b, film_height + 2 * b
    max_depth = scene_max_depth(scene)
    cells = n * n
    per_row = width * cells * repetitions
    rows_per_chunk = max(1, min(height, max_lanes // per_row))
    registry = _shape_registry_ids(scene)

    mean = np.zeros((height, width, 3))
    second = np.zeros((height, width, 3))
    var_of_mean = np.zeros((height, width, 3))
    first_hit = np.full((height, width, cells), -1, dtype=np.int32)
    max_sample = np.zeros((height, width))
    samples = None if stochastic else np.zeros((height, width, cells, 3), dtype=np.float32)

    sampler = mi.load_dict({"type": "independent", "sample_count": 1})
    inv_n = dr.rcp(mi.ScalarFloat(n))
    scale = mi.ScalarVector2f(1.0 / film_width, 1.0 / film_height)
    for chunk, y0 in enumerate(range(0, height, rows_per_chunk)):
        rows = min(rows_per_chunk, height - y0)
        lanes = rows * per_row
        idx = dr.arange(mi.UInt32, lanes)
        t = idx // repetitions
        cell = t % cells
        pixel = t // cells
        px = mi.Int32(pixel % width) - b
        py = mi.Int32(pixel // width + y0) - b
        ci = cell % n
        cj = cell // n
        position = cell_centre(mi.Point2f(mi.Float(px), mi.Float(py)),
                               mi.Point2f(mi.Float(ci), mi.Float(cj)), inv_n)
        if displacement != (0.0, 0.0):
            position += mi.ScalarVector2f(displacement)
        position = dr.fma(position, scale, 0.0)
        sampler.seed(seed * 1000003 + chunk, lanes)
        ray, ray_weight = sensor.sample_ray(mi.Float(0.0), mi.Float(0.5), position,
                                            mi.Point2f(0.5, 0.5))
        L, hit = trace(scene, sampler, ray, max_depth, stochastic, offset_scale=offset_scale)
        L = L * ray_weight
        dr.eval(L, hit)
        Lnp = np.asarray(L, dtype=np.float64)
        if Lnp.shape[0] == 3 and Lnp.shape[-1] != 3:
            Lnp = Lnp.T
        Lnp = Lnp.reshape(rows, width, cells, repetitions, 3)
        cell_mean = Lnp.mean(axis=3)
        mean[y0:y0 + rows] = cell_mean.mean(axis=2)
        second[y0:y0 + rows] = (Lnp ** 2).mean(axis=(2, 3))
        max_sample[y0:y0 + rows] = np.abs(Lnp).max(axis=(2, 3, 4))
        if stochastic:
            cell_var = Lnp.var(axis=3, ddof=1)
            var_of_mean[y0:y0 + rows] = cell_var.sum(axis=2) / (repetitions * cells ** 2)
        else:
            samples[y0:y0 + rows] = cell_mean.astype(np.float32)
        hit_np = np.asarray(hit).reshape(rows, width, cells, repetitions)[..., 0]
        lut = np.vectorize(lambda r: registry.get(int(r), -1), otypes=[np.int32])
        first_hit[y0:y0 + rows] = lut(hit_np)
    grid = samples
    if not develop.box:  # filtered pixels mix the samples of neighbouring rows
        mean = develop.pixels(samples)
    else:
        mean = develop.film(mean)
    film = develop.film
    return SampleRender(mean, film(second), film(var_of_mean), film(first_hit),
                        None if samples is None else film(samples), grid, shape_names(scene),
                        repetitions, film(max_sample), cells * repetitions)
