"""Validate refray against Mitsuba 3: the same XML, two renderers, a verdict for every pixel.

This module owns the validation run: which scenes, at which settings, which checks, and the
exit code. Each scene is rendered by refray's CLI and by Mitsuba with the ``whitted``
integrator of ``mitsuba_whitted`` (same file, same ``spp``/``width``/``height`` overrides);
``compare`` decides, ``report`` writes validation/report/index.html and summary.json.

Checks per scene (thresholds and their derivation: see ``compare``):

1. mitsuba-film-vs-trace: Mitsuba's own render loop (stratified sampler without jitter, the
   scene's filter) against tracing the N x N cell centres directly and weighing them into
   pixels as ``mitsuba_whitted.FilmDevelop`` (and refray) do. Confirms that the camera samples
   are where refray puts them, and that a gaussian or tent film splats them as refray does.
2. mitsuba-exact-vs-stochastic (stochastic scenes): the lobe enumeration against Mitsuba's own
   Fresnel-weighted lobe sampling at the same camera samples, per pixel and per region.
3. analytic (diffuse-plane only): Mitsuba against the closed form rho/pi * I * cos / d^2 with the
   camera model of docs/design.md §2, computed in numpy.
4. refray-exact: refray against Mitsuba exact extrapolated to a zero ray offset (Mitsuba's
   fixed ~1e-4 origin offset is the largest difference otherwise; see ``compare``), per
   pixel, with the silhouette-flip allowance; outliers at samples that Mitsuba itself shows
   to be ill-conditioned (their value jumps at a smaller offset scale) are counted as
   unstable, each within Mitsuba's own values (see ``compare``).
5. refray-stochastic (stochastic scenes): refray against Mitsuba's stochastic mean, moved to a
   zero ray offset by the same exact-mode correction. Box-filtered films only: a scene with a
   gaussian or tent filter gets the exact checks alone.

Modes: ``--quick`` (150x100, 4 spp; stochastic checks on two scenes) for CI and the README's
test command; ``--full`` (each scene's own defaults; stochastic checks on every scene).
``--mitsuba-only`` skips refray (checks 1-3 only). ``--mutations`` also runs the mutation suite
(``mutations``), ``--mutation NAME`` (repeatable) only the named ones. Exit status 0 only if every
check passes.

Usage:  .venv/bin/python validation/validate.py --quick [scene names or paths...]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import compare  # noqa: E402
import mitsuba_whitted as mw  # noqa: E402
import mutations  # noqa: E402
import reference  # noqa: E402
import report  # noqa: E402
from reference import CONDITIONING_SCALES, SCENES_DIR  # noqa: E402

QUICK_STOCHASTIC = ("glass-sphere-stripes", "inside-glass")
PATHS_PER_PIXEL = 1024  # stochastic: random lobe choices per pixel, over all its N*N cells


def resolve_scenes(names: list) -> list:
    if not names:
        return sorted(SCENES_DIR.glob("*.xml"))
    out = []
    for n in names:
        p = Path(n)
        if not p.suffix:
            p = SCENES_DIR / f"{n}.xml"
        if not p.exists():
            raise SystemExit(f"no such scene: {n}")
        out.append(p.resolve())
    return out


def scene_purpose(path: Path) -> str:
    m = re.match(r"\s*<!--(.*?)-->", path.read_text(), re.S)
    return m.group(1).strip() if m else ""


# --- the analytic check -------------------------------------------------------------------

def _floats(s: str) -> np.ndarray:
    return np.array([float(x) for x in re.split(r"[,\s]+", s.strip()) if x])


def analytic_diffuse_plane(path: Path, width: int, height: int, n: int) -> np.ndarray:
    """Closed-form image of a scene with one diffuse rectangle and point lights (no occluders),
    using the camera model of docs/design.md §2: d ~ right*(2px/W - 1)*t + up*(1 - 2py/H)*t*H/W + dir,
    t = tan(fov_x / 2) (fov_axis x); float64 throughout."""
    root = ET.parse(path).getroot()
    sensor = root.find("sensor")
    look = sensor.find("transform/lookat")
    origin, target, up = (_floats(look.get(k)) for k in ("origin", "target", "up"))
    fov = float(sensor.find("float[@name='fov']").get("value"))
    axis_el = sensor.find("string[@name='fov_axis']")
    axis = axis_el.get("value") if axis_el is not None else "x"
    forward = (target - origin) / np.linalg.norm(target - origin)
    left = np.cross(up, forward)
    left /= np.linalg.norm(left)
    cam_up = np.cross(forward, left)
    right = -left
    t = np.tan(np.radians(fov) / 2)
    tx = t if axis == "x" else t * width / height
    ty = tx * height / width
    shape = root.find("shape[@type='rectangle']")
    m = _floats(shape.find("transform/matrix").get("value")).reshape(4, 4)
    p0 = m[:3, 3]
    normal = np.cross(m[:3, 0], m[:3, 1])
    normal /= np.linalg.norm(normal)
    rho = _floats(shape.find("bsdf/rgb[@name='reflectance']").get("value"))
    lights = [(_floats(",".join(e.find("point").get(k) for k in "xyz")),
               _floats(e.find("rgb[@name='intensity']").get("value")))
              for e in root.findall("emitter[@type='point']")]

    cells = np.arange(n)[None, :]
    px = mw.cell_centre(np.arange(width)[:, None], cells, 1 / n).ravel()  # (W*n,)
    py = mw.cell_centre(np.arange(height)[:, None], cells, 1 / n).ravel()
    X, Y = np.meshgrid(px, py)  # (H*n, W*n)
    d = (right[None, None] * ((2 * X / width - 1) * tx)[..., None]
         + cam_up[None, None] * ((1 - 2 * Y / height) * ty)[..., None] + forward[None, None])
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    tt = ((p0 - origin) @ normal) / (d @ normal)
    hit = origin + tt[..., None] * d
    L = np.zeros(hit.shape)
    for pos, intensity in lights:
        to_l = pos - hit
        dist2 = (to_l ** 2).sum(axis=2)
        cos = np.maximum((to_l @ normal) / np.sqrt(dist2), 0.0)
        L += (rho / np.pi) * intensity * (cos / dist2)[..., None]
    L = np.where((tt > 0)[..., None], L, 0.0)
    return L.reshape(height, n, width, n, 3).mean(axis=(1, 3))


# --- one scene ----------------------------------------------------------------------------

def check_exact(name, test, reference, samples, extra_tol=0.0, conditioning=None,
                flip_args=None):
    r = compare.compare_exact(test, reference, samples, extra_tol=extra_tol,
                              conditioning=conditioning, **(flip_args or {}))
    unstable = (f"{r.unstable} unstable (Mitsuba ill-conditioned px: {r.unstable_pixels}, "
                f"limit {r.unstable_limit}); " if conditioning is not None else "")
    detail = (f"{r.outliers} outliers of {r.pixels} px ({unstable}{r.flips} silhouette flips, "
              f"limit {r.flip_limit}; {r.failures} failures); max |Δ| {r.max_abs_diff:.3g}, "
              f"max |Δ|/tol {r.max_ratio:.3g}, S = {r.scale:.4g}")
    outliers = [dict(o, check=name) for o in r.outlier_list]
    return {"name": name, "passed": r.passed, "detail": detail, "outliers": outliers,
            "numbers": r.summary()}, r


def variants_against(refray_bin, path, params, out_dir, ref, margins, side) -> dict:
    """refray's classic methods rendered as variants and held to refray's image with its map
    (``compare.VARIANTS``); not a check: what the map excuses and what it exposes."""
    out = {}
    for name, (args, kind) in compare.VARIANTS.items():
        exr = out_dir / "variants" / f"{path.stem}-{name}.exr"
        try:
            img, _ = reference.render_refray(refray_bin, path, exr, params, extra_args=args)
        except RuntimeError as e:  # e.g. a variant the scene's shapes do not support
            out[name] = {"error": str(e).splitlines()[-1][:200]}
            continue
        m = compare.variant_margin(kind, side["diagonal"], side["max_abs_coordinate"])
        out[name] = compare.classify_variant(img, ref, margins, m)
    return out


def trust_check(t) -> dict:
    recall = (f"{t.outliers_flagged} of {t.outliers} outliers flagged" if t.outliers
              else "no outliers")
    excused = (f"; {t.excused} unflagged outliers excused as Mitsuba's own unstable pixels"
               if t.excused else "")
    detail = (f"{t.failures} outliers outside the map's {t.flagged} flagged px "
              f"({100 * t.flagged / t.pixels:.2f} % of {t.pixels}, margin < {t.margin:g}); "
              f"{recall}, the largest outlier margin {t.outlier_margin_max:.2g}; flagged at "
              + ", ".join(f"{k}: {v}" for k, v in t.flagged_at.items()) + excused)
    outliers = [dict(o, check="refray-exact-trusted", kind="unflagged") for o in t.failure_list]
    return {"name": "refray-exact-trusted", "passed": t.passed, "detail": detail,
            "outliers": outliers, "numbers": t.summary()}


def check_stochastic(name, test, st, labels, region_names, flip_mask=None, ref=None):
    """``ref`` given: move the stochastic mean to a zero ray offset as for the exact check."""
    mean, extra = st.mean, 0.0
    if ref is not None:
        mean = st.mean + (ref.zero_offset - ref.exact.mean)
        extra = ref.offset_uncertainty
    r = compare.compare_stochastic(test, mean, st.var_of_mean, st.max_sample,
                                   st.repetitions, st.first_hit.shape[2], labels, region_names, flip_mask, extra)
    bad = [g["name"] for g in r.regions if not g["passed"]]
    worst = max(r.regions, key=lambda g: max(g["bias_z"]))
    detail = (f"{r.failing_pixels} failing px ({r.pixel_tests} tests, |z| <= "
              f"{r.z_crit_pixel:.2f}; max |z| {r.max_abs_z:.2f}; {r.flip_pixels_skipped} "
              f"flip/unstable px skipped); regions: {len(r.regions)}, bias z_crit {r.region_z_crit:.2f}, worst "
              f"{worst['name']} {max(worst['bias_z']):.2f}"
              + (f"; FAILING regions: {', '.join(bad)}" if bad else "")
              + f"; Mitsuba's 99.75 % rule: {'pass' if r.weak_rule_passed else 'fail'}")
    return {"name": name, "passed": r.passed, "detail": detail, "numbers": r.summary()}, r


def validate_scene(path: Path, params: dict, stochastic: bool, refray_bin: Path | None,
                   out_dir: Path, paths_per_pixel: int) -> dict:
    name = path.stem
    t0 = time.perf_counter()
    ref = reference.MitsubaReference(path, params, stochastic, paths_per_pixel)
    checks = []
    c, _ = check_exact("mitsuba-film-vs-trace", ref.film, ref.exact.mean, ref.exact.samples,
                       flip_args=ref.flip_args)
    checks.append(c)
    if ref.stochastic is not None:
        c, _ = check_stochastic("mitsuba-exact-vs-stochastic", ref.exact.mean, ref.stochastic,
                                ref.labels, ref.region_names)
        checks.append(c)
    if name == "diffuse-plane":
        closed = analytic_diffuse_plane(path, params["width"], params["height"], ref.n)
        c, _ = check_exact("analytic-vs-mitsuba", closed, ref.film, ref.exact.samples)
        checks.append(c)

    entry = {"name": name, "purpose": scene_purpose(path), **params,
             "filter": ref.develop.name,
             "mitsuba_seconds": ref.seconds,
             "mitsuba_offset_effect": ref.offset_effect}
    scale = compare.image_scale(ref.film)
    img_dir = out_dir / "img"
    img_dir.mkdir(parents=True, exist_ok=True)
    report.save_radiance(img_dir / f"{name}-mitsuba.png", ref.film, scale)
    entry["mitsuba_png"] = f"img/{name}-mitsuba.png"

    if refray_bin is not None:
        try:
            exr = out_dir / "exr" / f"{name}.exr"
            test, secs = reference.render_refray(refray_bin, path, exr, params,
                                                 extra_args=("--margins",))
            margins = reference.read_margins(exr)
            entry["refray_seconds"] = secs
        except Exception as e:  # a crash or a missing CLI is a failed check, with its message
            checks.append({"name": "refray-exact", "passed": False, "detail": str(e)})
            test = None
        if test is not None and test.shape != ref.film.shape:
            checks.append({"name": "refray-exact", "passed": False,
                           "detail": f"image shape {test.shape} != {ref.film.shape}"})
            test = None
        if test is not None:
            c, r = check_exact("refray-exact", test, ref.zero_offset, ref.exact.samples,
                               ref.offset_uncertainty, ref.conditioning, ref.flip_args)
            checks.append(c)
            side = json.loads(exr.with_suffix(".json").read_text())["margins"]
            trust = compare.mitsuba_trust_margin(side["diagonal"], side["max_abs_coordinate"])
            t = compare.compare_trusted(r, margins, test, ref.zero_offset, trust)
            checks.append(trust_check(t))
            entry["margins"] = {"flagged": t.flagged, "pixels": t.pixels,
                                "outliers": t.outliers, "outliers_flagged": t.outliers_flagged,
                                "margin": t.margin}
            report.save_margins(img_dir / f"{name}-margins.png", margins, t.margin)
            entry["variants"] = variants_against(refray_bin, path, params, out_dir, test,
                                                 margins, side)
            entry["margins_png"] = f"img/{name}-margins.png"
            report.save_radiance(img_dir / f"{name}-refray.png", test, scale)
            report.save_heat(img_dir / f"{name}-heat.png", r.ratio)
            report.save_classes(img_dir / f"{name}-classes.png", r)
            entry["refray_png"] = f"img/{name}-refray.png"
            entry["heat_png"] = f"img/{name}-heat.png"
            entry["classes_png"] = f"img/{name}-classes.png"
            if ref.stochastic is not None:
                c, rs = check_stochastic("refray-stochastic", test, ref.stochastic, ref.labels,
                                         ref.region_names, r.flip_mask | r.unstable_mask, ref)
                checks.append(c)
                report.save_z(img_dir / f"{name}-z.png", rs.z, rs.z_crit_pixel)
                entry["z_png"] = f"img/{name}-z.png"
    if "heat_png" not in entry:  # no refray image: show Mitsuba's own consistency instead
        r = compare.compare_exact(ref.film, ref.exact.mean, ref.exact.samples, **ref.flip_args)
        report.save_heat(img_dir / f"{name}-heat.png", r.ratio)
        entry["heat_png"] = f"img/{name}-heat.png"
        if ref.stochastic is not None:
            st = ref.stochastic
            rs = compare.compare_stochastic(ref.exact.mean, st.mean, st.var_of_mean,
                                            st.max_sample, st.repetitions, st.first_hit.shape[2], ref.labels,
                                            ref.region_names)
            report.save_z(img_dir / f"{name}-z.png", rs.z, rs.z_crit_pixel)
            entry["z_png"] = f"img/{name}-z.png"
    entry["checks"] = checks
    entry["passed"] = all(c["passed"] for c in checks)
    entry["seconds"] = time.perf_counter() - t0
    return entry


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Validate refray against Mitsuba 3.")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="150x100, 4 spp (default)")
    mode.add_argument("--full", action="store_true", help="each scene's own defaults")
    ap.add_argument("--mitsuba-only", action="store_true", help="skip refray (checks 1-3)")
    ap.add_argument("--refray", type=Path, default=reference.DEFAULT_REFRAY)
    ap.add_argument("--out", type=Path, default=reference.REPO / "validation" / "report")
    ap.add_argument("--paths-per-pixel", type=int, default=PATHS_PER_PIXEL,
                    help="stochastic checks: paths per pixel (N*N cells x repetitions)")
    ap.add_argument("--stochastic", default=None,
                    help="comma-separated scenes with stochastic checks ('all' / 'none')")
    ap.add_argument("--mutations", action="store_true", help="also run the mutation suite")
    ap.add_argument("--mutation", action="append", default=None, metavar="NAME",
                    help="with --mutations: run only this mutation (repeatable)")
    ap.add_argument("scenes", nargs="*")
    args = ap.parse_args(argv)
    quick = not args.full

    variant = mw.select_variant()
    scenes = resolve_scenes(args.scenes)
    if args.stochastic is None:
        stoch = set(QUICK_STOCHASTIC) if quick else {p.stem for p in scenes}
    elif args.stochastic == "all":
        stoch = {p.stem for p in scenes}
    elif args.stochastic == "none":
        stoch = set()
    else:
        stoch = set(args.stochastic.split(","))
    refray_bin = None if args.mitsuba_only else args.refray
    args.out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    entries = []
    for path in scenes:
        params = reference.settings_for(path, quick)
        e = validate_scene(path, params, path.stem in stoch, refray_bin, args.out,
                           args.paths_per_pixel)
        entries.append(e)
        print(f"{'PASS' if e['passed'] else 'FAIL'} {e['name']} ({e['seconds']:.1f} s)")
        for c in e["checks"]:
            print(f"   {'ok  ' if c['passed'] else 'FAIL'} {c['name']}: {c['detail']}")
        sys.stdout.flush()

    summary = {"schema_version": reference.SCHEMA_VERSION["validation_summary"],
               "mode": ("quick" if quick else "full") + (", Mitsuba only (refray not run)"
                                                         if args.mitsuba_only else ""),
               "mitsuba": mw.mi.__version__,
               "variant": variant, "scenes": entries,
               "tolerance": (f"exact: |Δ| <= {compare.REL:g}·max(|a|,|b|) + {compare.ABS:g}·S "
                             f"(S = {compare.BRIGHT_PERCENTILE:g}th percentile of the image's per-pixel "
                             f"largest channel), silhouette flips <= "
                             f"{compare.FLIP_FRACTION:.1%} of pixels; unstable outliers within "
                             f"Mitsuba's own values at offset scales "
                             f"{', '.join(f'1/{round(1 / k)}' for k in CONDITIONING_SCALES)}, "
                             f"ill-conditioned pixels <= {compare.UNSTABLE_FRACTION:.0%}; "
                             f"stochastic: Šidák "
                             f"α = {compare.ALPHA} per pixel and per region, "
                             f"{args.paths_per_pixel} random-lobe paths per pixel")}
    if args.mutations:
        summary["mutations"] = mutations.run_suite(refray_bin, quick, args.out,
                                                   args.paths_per_pixel, only=args.mutation)
    summary["seconds"] = time.perf_counter() - t0
    summary["passed"] = all(e["passed"] for e in entries) and (
        not args.mutations or summary["mutations"]["all_caught"])
    report.write_json(args.out, summary)
    page = report.write_html(args.out, summary)
    n_pass = sum(e["passed"] for e in entries)
    print(f"validation: {n_pass} passed, {len(entries) - n_pass} failed "
          f"({summary['seconds']:.1f} s); report: {page}")
    return 0 if summary["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
