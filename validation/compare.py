"""Decisions of refray's validation: does a test image agree with the Mitsuba 3 reference?

This module owns the tolerances and the statistical tests; it knows nothing of renderers or
files. Images are float arrays of shape (H, W, 3), linear RGB radiance.

Exact mode (both images use the same N x N cell-centre camera samples and deterministic lobe
enumeration, so they differ only by floating-point rounding):

    |a - b| <= REL * max(|a|, |b|) + ABS * S          per pixel and channel

- REL = 1e-4. Both renderers work in float32 (unit roundoff u = 2^-24 = 6e-8). A Whitted path
  of up to max_depth + 1 = 6 segments performs a few hundred roundings (intersection, normal,
  normalisations, Fresnel, inverse-square falloff); added linearly that is ~200 u = 1.2e-5.
  The shading is a smooth function of the hit point, whose two independent computations differ
  by a few u relative to the scene's coordinates; its condition number (grazing cosines,
  Fresnel near the critical angle, lens-like refraction) we bound by 8: 8 * 1.2e-5 = 1e-4.
- ABS = 1e-5, S = the image's 99.9th percentile of the largest channel (its bright level).
  Factors that go to zero (cos theta at a terminator, 1 - F next to total internal reflection)
  are differences of O(1) numbers, so their absolute error is ~100 u = 6e-6 < 1e-5 times the
  radiance the same point would have without the vanishing factor, which S bounds.
- Silhouettes: a camera sample that grazes an edge (seen directly, reflected or refracted)
  may hit one object in one renderer and the neighbouring one in the other. Such a flip
  replaces a sample's value by that of a point next to what a neighbouring sample sees. A
  straight edge can lie along a whole row or column of the N x N sample grid and flip all N
  of them at once (seen: a stripe edge refracted by the prism onto the column x + 1.5/N),
  so a flip moves the pixel by at most N * 2 * (max - min of the sample values in the
  pixel's 3x3 neighbourhood, per channel) / N^2; the factor 2: that point's value may lie
  beyond the neighbours' range by as much as the range again (seen: 1.02 x the range). An outlier within that bound is a *flip*; at most FLIP_FRACTION = 0.2 %
  of the pixels may be flips. Any other outlier fails. With a gaussian or tent filter a pixel
  is a weighted mean of the samples of the pixels up to its reach n away: a flipped column
  of samples then moves it by at most that column's share of the pixel's weights
  (max_c w_c / sum_c w_c per axis, 1/N for the box) times twice the range of the samples up to
  n + 1 pixels away. FLIP_FRACTION bounds the share of the image where a sample grazes a
  silhouette; one such sample lies within the reach of (2n + 1)^2 pixels and can make each of
  them an outlier, so a filtered film may have (2n + 1)^2 times as many flip pixels. (Seen: the
  stripes, chrome sphere and hot spot of gaussian-film-edges at 480x320, 16 spp: 70 flip pixels
  with a box filter, 383 with the gaussian, n = 2.)

Mitsuba's ray offsets: Mitsuba moves every spawned ray's origin by ~1e-4 scene units along
the normal (RayEpsilon = 1500 * 2^-24, times 1 + max|p_i|); refray offsets by a bound on the
hit point's rounding error. The effect on a pixel is linear in the offset and reaches ~1e-3
relative at grazing refraction, 10-30x the tolerance, so the reference for refray is
Mitsuba's image extrapolated to a zero offset, L0 = 2 L(1/32) - L(1/16) (L(k): origin offsets
scaled by k; 1/32 still leaves ~47 ulps, above the hit point's rounding error), and
|L0 - (2 L(1/16) - L(1/8))|, the change of that extrapolation when the offsets are doubled,
is added to the tolerance as the reference's own uncertainty. Edges that the offset moves
remain as flips, fewer for smaller k. (Seen: glass sphere, 150x100, 4 spp: 1639 pixels over
tolerance against L(1), 43 against 2 L(1/8) - L(1/4); 480x320, 16 spp: 316 flips with
(1/4, 1/8), 223 with (1/16, 1/32).)

Ill-conditioned samples: the extrapolation assumes that each camera sample's value is a smooth
(linear) function of the offset scale on [0, 1/8]. A path that meets a surface at a grazing
angle can make a discrete choice on the sign of a tiny quantity, and then its value jumps at
some small scale k* instead. (Seen: glass-torus, 300x200, raster (108.5, 60.5): the camera ray
hits a triangle whose geometric normal faces it while the interpolated shading normal faces
away, so it is treated as inside and totally reflected five times; at the fifth hit the
reflected direction has wi . n_geo = -3.0e-4 at k = 1/32 and +1.1e-4 at k = 1/256, i.e. the
ray stays inside the torus, ending black at max_depth, for k >= 1/64 and leaves it towards the
lit wall for k <= 1/128. refray, whose offset is ~2e-7 units, about k = 1/700 here, exits;
Mitsuba at k <= 1/128 then agrees with refray to 2e-5 relative, but the extrapolation from
1/16 and 1/32 says black.) Such a sample's zero-offset value is not determined by the
extrapolation, and a difference in the last bits of either renderer could flip it as well.
``offset_conditioning`` detects them from Mitsuba alone: it renders again at smaller scales
(validate's CONDITIONING_SCALES, 1/128 and 1/256; 1/256 is ~6 ulps of the coordinates, the
smallest power of two at which no scene's image changes wholesale: at 1/512 and 1/1024 the
offset falls below Mitsuba's own sphere hit-point error, and 1145 and 12152 of the 15000
pixels of inside-glass at 150x100 change) and marks a sample
*ill-conditioned* when its value there departs from the linear prediction
L0 + (k/k3) (L(k3) - L0) by more than the exact tolerance (plus its extrapolation
uncertainty). An outlier pixel with ill-conditioned samples is *unstable* (not a failure) if
its value lies in the interval that Mitsuba's own values span: the reference plus, per
ill-conditioned sample, any deviation between 0 and the ones seen at the conditioning scales
(averaged over the pixel's samples), widened by the tolerance. So every unstable outlier
coincides with a pixel that Mitsuba itself showed to be unstable, and differs from the
reference only as much as Mitsuba's own renders do. The pixels with an ill-conditioned sample
are counted; more than UNSTABLE_FRACTION = 1 % of the image fails the check (the scene would
then not be fit for an exact comparison). Other outliers are flips or failures as above.
(Camera samples displaced by 1e-4 px do not flip that sample: wi . n_geo moves by only 2e-5;
they mark 1148 pixels of glass-torus at 480x320, 16 spp as unstable and explain 51 of its
outliers, against 444 and 195 for the offset scales 1/128 and 1/256.)

Stochastic mode (the reference is a mean over random lobe choices at the same camera samples,
with a known variance of that mean):

- per-pixel z = (a - mean) / sqrt(var + floor + tol^2), with tol the exact-mode tolerance
  (so pixels whose reference has no variance are held to the exact tolerance). The floor is
  for rare outcomes a finite run may not have seen: each of the pixel's C cells has R paths,
  and an outcome that none of them showed may still have a probability up to 3/R (the 95 %
  'rule of three'); with a deviation up to M (the largest |radiance| of one path in the 3x3
  neighbourhood) it adds 3 M^2 / R^2 to the variance of that cell's mean, so
  floor = 3 M^2 / (R^2 C). (Seen: inside a glass sphere 4 % of the paths of some cells are cut
  off by max_depth; 7 of 8 such cells showed none of them in 64 paths, a sample variance of
  exactly 0 and z = -8.7 for a correct pixel; 800 000 paths put it at z = -1.1.) Also,
  radiance is often two-valued (a rare path of radiance ~M, else ~0, or the reverse), where var ~ M^2 q / n with
  q the rare fraction, so a run that happened to see too few rare paths also underestimates
  its own variance. var is therefore scaled by max(1, a / mean, (M - a) / (M - mean)): the
  variance that the null hypothesis (true mean = a) implies for such a distribution.
  Sidak correction over all pixel-channel tests at family-wise alpha = 0.01: |z| <= Phi^-1(1 - alpha_i / 2),
  alpha_i = 1 - 0.99^(1/n). Zero failing pixels are allowed (Mitsuba's own render tests allow
  0.25 %, which lets a glass IOR of 1.52 pass for 1.5).
- per-region: regions are the pixels whose camera samples all first hit the same shape
  (background = all miss); mixed pixels form the region 'edges'. For each region and channel
  the summed difference must satisfy |sum(a - mean)| <= z_r * sqrt(sum var) + sum tol, with a
  Sidak-corrected z_r over all region-channel tests. A small bias spread over a region (a
  wrong IOR, a missing eta^2) adds up linearly while the noise grows as the square root.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from statistics import NormalDist

import numpy as np

REL = 1e-4
ABS = 1e-5
# The margin below which refray's map excuses a pixel from the exact check against Mitsuba
# (the map's unit: the relative perturbation of the scene's coordinates, as a fraction of its
# bounding-box diagonal D, that can flip one of the pixel's decisions; docs/design.md section
# 6). Mitsuba's zero-offset reference is extrapolated from renders whose ray origins are offset
# by up to RayEpsilon / 16 * (1 + |p|) (RayEpsilon = 1500 * 2^-24), so a decision whose margin
# lies below that, in the map's unit, may come out either way there:
#     M = TRUST_FACTOR * RayEpsilon / 16 * (1 + P) / D,
# P the scene's largest absolute coordinate. TRUST_FACTOR = 4 covers the first-order
# constants of the margins (a factor the perturbation's direction can gain or lose).
RAY_EPSILON = 1500 * 2.0 ** -24
TRUST_FACTOR = 4.0
TRUST_MARGIN = 1e-5  # the default of refray's own map threshold, for reference


# refray's classic methods as variants a user would write, each with the margin matching its
# precision (the map's unit): the f32 tests err by some tens of roundings of the coordinates,
# 64 * 2^-24 * (1 + P) / D; a fixed offset moves origins by its distance, 4 * eps / D; Schlick's
# Fresnel decides nothing differently, its error is in the values, so nothing is excused.
VARIANTS = {
    "moller-trumbore": (("--triangle", "moller-trumbore"), "f32"),
    "f32-quadratic-sphere": (("--sphere", "quadratic"), "f32"),
    "fixed-offset-1e-4": (("--offset", "fixed:1e-4"), ("offset", 1e-4)),
    "schlick": (("--fresnel", "schlick"), "none"),
}


def variant_margin(kind, diagonal: float, max_abs_coordinate: float) -> float:
    if kind == "f32":
        return 64 * 2.0 ** -24 * (1 + max_abs_coordinate) / diagonal
    if kind == "none":
        return 0.0
    _, eps = kind
    return 4 * eps / diagonal


def classify_variant(test: np.ndarray, ref: np.ndarray, margins: np.ndarray,
                     margin: float) -> dict:
    """A variant's pixels against refray's reference: outliers beyond the exact tolerance,
    those the map excuses at ``margin`` and those it exposes as errors."""
    scale = image_scale(ref)
    outlier = np.any(np.abs(test - ref) > tolerance(test, ref, scale), axis=2)
    flagged = margins < margin
    return {"margin": margin, "outliers": int(outlier.sum()),
            "excused": int((outlier & flagged).sum()),
            "exposed": int((outlier & ~flagged).sum()), "flagged": int(flagged.sum())}


def mitsuba_trust_margin(diagonal: float, max_abs_coordinate: float) -> float:
    return TRUST_FACTOR * RAY_EPSILON / 16 * (1 + max_abs_coordinate) / diagonal
FLIP_FRACTION = 0.002
UNSTABLE_FRACTION = 0.01
ALPHA = 0.01


BRIGHT_PERCENTILE = 99.9


def image_scale(reference: np.ndarray) -> float:
    """The bright level S of an image: the BRIGHT_PERCENTILE-th percentile of the per-pixel
    largest channel (1 for a black image). Every tolerance that scales with "how bright the
    image is" uses this one definition (the atlas too). Per pixel, not over the channel values
    pooled: S stands for the radiance a point would have without a vanishing factor, so a
    saturated pixel (1, 0, 0) counts as bright, where pooling would let its dark channels pull
    S down by hue; the 99.9th percentile, not the maximum, so a few lights or highlights seen
    directly do not set it."""
    s = float(np.percentile(reference.max(axis=2), BRIGHT_PERCENTILE))
    return s if s > 0 else 1.0


def tolerance(a: np.ndarray, b: np.ndarray, scale: float) -> np.ndarray:
    return REL * np.maximum(np.abs(a), np.abs(b)) + ABS * scale


def sidak_z(n_tests: int, alpha: float = ALPHA) -> float:
    """Two-sided critical |z| for n independent tests at family-wise level alpha."""
    alpha_i = 1.0 - (1.0 - alpha) ** (1.0 / max(n_tests, 1))
    return NormalDist().inv_cdf(1.0 - alpha_i / 2.0)


def _neighbourhood(x: np.ndarray, reduce, radius: int = 1) -> np.ndarray:
    """``reduce`` (np.max or np.min) over each pixel's (2 radius + 1)^2 neighbourhood (3x3 by
    default), edges clamped; ``x`` has shape (H, W) or (H, W, C)."""
    pad = ((radius, radius), (radius, radius)) + ((0, 0),) * (x.ndim - 2)
    p = np.pad(x, pad, mode="edge")
    h, w = x.shape[:2]
    side = 2 * radius + 1
    return reduce([p[dy:dy + h, dx:dx + w] for dy in range(side) for dx in range(side)], axis=0)


def _neighbourhood_max(x: np.ndarray) -> np.ndarray:
    return _neighbourhood(x, np.max)


@dataclass
class Conditioning:
    """Per pixel, what Mitsuba's ill-conditioned samples allow (see the module doc)."""

    lo: np.ndarray  # (H, W, 3) mean over the pixel's samples of min(0, deviations) (<= 0)
    hi: np.ndarray  # (H, W, 3) the same with max (>= 0)
    mask: np.ndarray  # (H, W) bool: the pixel has an ill-conditioned sample
    ill_samples: int


def offset_conditioning(zero: np.ndarray, base: np.ndarray, base_scale: float,
                        probes: dict, uncertainty: np.ndarray, scale: float,
                        develop=None) -> Conditioning:
    """Ill-conditioned samples from renders at small offset scales. ``zero`` is the per-sample
    zero-offset extrapolation, ``base`` the per-sample render at ``base_scale`` it was made
    from, ``probes`` maps a smaller scale to its per-sample render, ``uncertainty`` is the
    per-sample extrapolation uncertainty; arrays (H, W, N*N, 3); ``scale`` is S. ``develop``
    (a filtered film's ``pixels`` and ``any``) replaces the mean over each pixel's samples,
    with a filter's positive weights in place of 1/N^2."""
    lo = np.zeros(zero.shape, np.float32)
    hi = np.zeros(zero.shape, np.float32)
    ill = np.zeros(zero.shape[:3], bool)
    for k, value in probes.items():
        pred = zero + (k / base_scale) * (base - zero)
        dev = value - pred
        bad = np.any(np.abs(dev) > tolerance(value, pred, scale) + uncertainty, axis=3)
        dev = np.where(bad[..., None], dev, 0.0)
        np.minimum(lo, dev, out=lo, casting="unsafe")
        np.maximum(hi, dev, out=hi, casting="unsafe")
        ill |= bad
    if develop is not None:
        return Conditioning(develop.pixels(lo), develop.pixels(hi), develop.any(ill),
                            int(ill.sum()))
    return Conditioning(lo.mean(axis=2, dtype=np.float64), hi.mean(axis=2, dtype=np.float64),
                        ill.any(axis=2), int(ill.sum()))


@dataclass
class ExactResult:
    passed: bool
    pixels: int
    outliers: int  # pixels with any channel over tolerance
    flips: int  # outliers explained by one flipped sample
    failures: int  # outliers that are neither unstable nor flips
    flip_limit: int
    unstable: int  # outliers explained by Mitsuba's ill-conditioned samples
    unstable_pixels: int  # pixels with an ill-conditioned sample in the reference
    unstable_limit: int
    max_abs_diff: float
    max_ratio: float  # largest |a - b| / tol
    scale: float
    outlier_list: list = field(default_factory=list)  # (y, x, a, b, kind) of the worst ones
    ratio: np.ndarray | None = None  # (H, W) |a - b| / tol, for the heat map
    flip_mask: np.ndarray | None = None
    unstable_mask: np.ndarray | None = None  # the unstable outliers
    conditioning_mask: np.ndarray | None = None  # the reference's ill-conditioned pixels

    def summary(self) -> dict:
        keys = ("passed", "pixels", "outliers", "flips", "failures", "flip_limit", "unstable",
                "unstable_pixels", "unstable_limit", "max_abs_diff", "max_ratio", "scale",
                "outlier_list")
        return {k: getattr(self, k) for k in keys}


def compare_exact(test: np.ndarray, reference: np.ndarray, samples: np.ndarray,
                  max_listed: int = 20, extra_tol: np.ndarray | float = 0.0,
                  conditioning: Conditioning | None = None,
                  flip_weight: np.ndarray | None = None, reach: int = 0) -> ExactResult:
    """Exact-mode verdict; ``samples`` is the reference's (H, W, N*N, 3) per-sample radiance,
    ``extra_tol`` a measured uncertainty of the reference itself (added to the tolerance),
    ``conditioning`` the reference's ill-conditioned samples (``offset_conditioning``).
    A filtered film (``flip_weight``, ``reach``): a pixel is a weighted mean of the samples of
    the pixels up to ``reach`` away, a flipped row or column of them moves it by at most its
    share ``flip_weight`` (H, W) of the pixel (1/N for the box) times twice the sample range of
    the pixels up to ``reach + 1`` away."""
    scale = image_scale(reference)
    tol = tolerance(test, reference, scale) + extra_tol
    diff = np.abs(test - reference)
    ratio_c = np.where(np.isfinite(diff), diff / tol, np.inf)
    ratio = ratio_c.max(axis=2)
    outlier = ratio > 1.0
    cells = samples.shape[2]
    radius = reach + 1
    spread = (_neighbourhood(samples.max(axis=2), np.max, radius)
              - _neighbourhood(samples.min(axis=2), np.min, radius))
    if flip_weight is None:
        flip_bound = 2.0 * spread / np.sqrt(cells) + tol  # N = sqrt(cells) samples per row
    else:
        flip_bound = 2.0 * spread * flip_weight[..., None] + tol
    if conditioning is not None:
        cmask = conditioning.mask
        inside = ((test >= reference + conditioning.lo - tol)
                  & (test <= reference + conditioning.hi + tol))
        unstable = outlier & cmask & np.all(inside, axis=2)
    else:
        cmask = np.zeros(outlier.shape, bool)
        unstable = np.zeros(outlier.shape, bool)
    flip = outlier & ~unstable & np.all(diff <= flip_bound, axis=2)
    failure = outlier & ~unstable & ~flip
    # The limit is on grazing samples; with a filter one of them lies within the reach of
    # (2 reach + 1)^2 pixels, each of which it can make an outlier (module doc).
    limit = int(FLIP_FRACTION * outlier.size) * (2 * reach + 1) ** 2
    unstable_limit = int(UNSTABLE_FRACTION * outlier.size)
    passed = bool(failure.sum() == 0 and flip.sum() <= limit
                  and cmask.sum() <= unstable_limit and np.isfinite(test).all())
    order = np.argsort(ratio.ravel())[::-1][:max_listed]
    listed = []
    for idx in order:
        y, x = divmod(int(idx), ratio.shape[1])
        if not outlier[y, x]:
            break
        listed.append({"y": y, "x": x, "test": test[y, x].tolist(),
                       "reference": reference[y, x].tolist(),
                       "kind": ("unstable" if unstable[y, x] else
                                "flip" if flip[y, x] else "failure"),
                       "ratio": float(ratio[y, x])})
    return ExactResult(passed, int(outlier.size), int(outlier.sum()), int(flip.sum()),
                       int(failure.sum()), limit, int(unstable.sum()), int(cmask.sum()),
                       unstable_limit, float(np.nanmax(diff)), float(np.max(ratio)), scale,
                       listed, ratio, flip, unstable, cmask)


@dataclass
class TrustResult:
    """The exact check with refray's margin map: outliers outside the flagged pixels fail."""

    passed: bool
    margin: float
    pixels: int
    flagged: int  # pixels with a margin below ``margin``
    outliers: int
    outliers_flagged: int  # recall = outliers_flagged / outliers
    failures: int  # outliers outside the flagged pixels, not excused
    excused: int  # outliers outside them that Mitsuba's own renders show unstable
    failure_list: list = field(default_factory=list)
    outlier_margin_max: float = 0.0  # the largest margin of an outlier (recall needs M above)
    flagged_at: dict = field(default_factory=dict)  # flagged pixels at other margins
    flagged_mask: np.ndarray | None = None

    def summary(self) -> dict:
        keys = ("passed", "margin", "pixels", "flagged", "outliers", "outliers_flagged",
                "failures", "excused", "failure_list", "outlier_margin_max", "flagged_at")
        return {k: getattr(self, k) for k in keys}


def compare_trusted(exact: ExactResult, margins: np.ndarray, test: np.ndarray,
                    reference: np.ndarray, margin: float = TRUST_MARGIN,
                    max_listed: int = 20) -> TrustResult:
    """The exact verdict ``exact`` (its per-pixel ratio to the tolerance) held against the
    margin map: every outlier must lie in a pixel whose margin is below ``margin``, or be one
    that Mitsuba's own renders at smaller offsets show to be unstable (``exact``'s unstable
    pixels: the reference's uncertainty, not a decision of refray's); no flip allowance."""
    flagged = margins < margin
    outlier = exact.ratio > 1.0
    excused = outlier & ~flagged & exact.unstable_mask
    fail = outlier & ~flagged & ~excused
    order = np.argsort(np.where(fail, exact.ratio, -1.0).ravel())[::-1][:max_listed]
    listed = []
    for idx in order:
        y, x = divmod(int(idx), exact.ratio.shape[1])
        if not fail[y, x]:
            break
        listed.append({"y": y, "x": x, "test": test[y, x].tolist(),
                       "reference": reference[y, x].tolist(),
                       "margin": float(margins[y, x]), "ratio": float(exact.ratio[y, x])})
    worst = float(margins[outlier].max()) if outlier.any() else 0.0
    at = {f"{m:g}": int((margins < m).sum()) for m in (1e-8, 1e-7, 1e-6, 1e-5, 1e-4)}
    return TrustResult(bool(fail.sum() == 0 and np.isfinite(test).all()), margin,
                       int(outlier.size), int(flagged.sum()), int(outlier.sum()),
                       int((outlier & flagged).sum()), int(fail.sum()), int(excused.sum()), listed,
                       worst, at, flagged)


def regions_of(first_hit: np.ndarray, names: list) -> tuple[np.ndarray, list]:
    """Region label per pixel from the per-sample first hits: shape index if all samples agree,
    len(names) for 'background' (all miss), len(names) + 1 for 'edges' (mixed)."""
    lo, hi = first_hit.min(axis=2), first_hit.max(axis=2)
    label = np.where(lo == hi, lo, len(names) + 1)
    label = np.where((lo == hi) & (lo < 0), len(names), label)
    return label, list(names) + ["background", "edges"]


@dataclass
class StochasticResult:
    passed: bool
    pixel_tests: int
    z_crit_pixel: float
    failing_pixels: int  # excluding known exact-mode flips
    flip_pixels_skipped: int
    max_abs_z: float
    region_z_crit: float
    regions: list  # dicts: name, pixels, failing_pixels, z (per channel), passed
    weak_rule_passed: bool  # Mitsuba's own rule: >= 99.75 % of pixels pass
    z: np.ndarray | None = None  # (H, W) signed z of the channel with the largest |z|

    def summary(self) -> dict:
        keys = ("passed", "pixel_tests", "z_crit_pixel", "failing_pixels", "flip_pixels_skipped",
                "max_abs_z", "region_z_crit", "regions", "weak_rule_passed")
        return {k: getattr(self, k) for k in keys}


def compare_stochastic(test: np.ndarray, mean: np.ndarray, var_of_mean: np.ndarray,
                       max_sample: np.ndarray, repetitions: int, cells: int,
                       labels: np.ndarray, region_names: list,
                       flip_mask: np.ndarray | None = None,
                       extra_tol: np.ndarray | float = 0.0) -> StochasticResult:
    """Stochastic-mode verdict for ``test`` against a reference mean; ``var_of_mean`` is the
    sample variance of that mean, ``max_sample`` the largest single-path |radiance| per pixel
    over its ``cells`` cells of ``repetitions`` paths each."""
    scale = image_scale(mean)
    tol = tolerance(test, mean, scale) + extra_tol
    diff = test - mean
    M = _neighbourhood_max(max_sample)[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(mean > 0, test / mean, 1.0)
        down = np.where(M > mean, (M - test) / (M - mean), 1.0)
    null_scale = np.maximum(1.0, np.maximum(np.nan_to_num(up, nan=1.0, posinf=1.0),
                                            np.nan_to_num(down, nan=1.0, posinf=1.0)))
    var_of_mean = var_of_mean * null_scale + 3.0 * M ** 2 / (repetitions ** 2 * cells)
    sigma = np.sqrt(var_of_mean + tol ** 2)
    z = diff / sigma
    n_tests = z.size
    zc = sidak_z(n_tests)
    abs_z = np.abs(z).max(axis=2)
    failing = abs_z > zc
    flips = flip_mask if flip_mask is not None else np.zeros(failing.shape, bool)
    failing_counted = failing & ~flips
    worst = np.take_along_axis(z, np.abs(z).argmax(axis=2)[..., None], axis=2)[..., 0]

    # Mitsuba's own per-pixel rule, for comparison only (alpha 0.01 Sidak, 99.75 % must pass).
    weak = bool((~failing).mean() >= 0.9975)

    present = [r for r in range(len(region_names)) if np.any(labels == r)]
    zr = sidak_z(3 * len(present))
    regions, all_ok = [], True
    for r in present:
        m = (labels == r) & ~flips  # the exact check's allowed flips are accounted for there
        if not m.any():
            continue
        d = diff[m].sum(axis=0)
        v = var_of_mean[m].sum(axis=0)
        t = tol[m].sum(axis=0)
        excess = np.maximum(np.abs(d) - t, 0.0)
        zreg = np.where(v > 0, excess / np.sqrt(np.maximum(v, 1e-300)), np.where(excess > 0, np.inf, 0.0))
        n_fail = int((failing_counted & m).sum())
        ok = bool(np.all(zreg <= zr) and n_fail == 0)
        all_ok &= ok
        regions.append({"name": region_names[r], "pixels": int(m.sum()),
                        "failing_pixels": n_fail, "bias_z": [float(x) for x in zreg],
                        "mean_diff": [float(x) for x in d / m.sum()], "passed": ok})
    passed = bool(all_ok and failing_counted.sum() == 0 and np.isfinite(test).all())
    return StochasticResult(passed, n_tests, zc, int(failing_counted.sum()),
                            int((failing & flips).sum()), float(np.abs(z).max()), zr,
                            regions, weak, worst)
