"""Speed against accuracy: render time against error from a converged reference (atlas).

This script owns validation/report/atlas/speed_accuracy.png, .csv and .json: for the seed
room and the glass torus, every renderer setting below is rendered and timed in the same run
on the same machine, and its image is compared with one converged reference.

Conventions (the validation suite's, reused rather than restated):

- Renderers are run as ``reference`` runs them: refray's CLI on the scene file with ``--spp``
  and ``-D width/height`` (``reference.render_refray``); Mitsuba through ``mi.load_file`` of the
  same XML with the ``whitted`` integrator of ``mitsuba_whitted``, rendered by ``mi.render``.
- Reference: Mitsuba's exact mode (the N x N cell centres, both dielectric lobes enumerated,
  checked by validate.py) at a high N, extrapolated to a zero ray offset as validate.py does
  for the exact check: L0 = 2 L(1/32) - L(1/16) (L(k): Mitsuba's origin offsets scaled by k,
  ``mitsuba_whitted.spawn_scaled``), with |L0 - (2 L(1/16) - L(1/8))| as its uncertainty.
  It is traced by ``cell_centre_means``, which keeps only pixel means (the per-sample arrays
  of ``mitsuba_whitted.render_samples`` would not fit at N = 32) and is checked against
  ``render_samples`` at N = 2 in every run.
- Errors as refray's ``compare``: RMSE over all pixels and channels, and relative MSE,
  the mean over pixels and channels of (test - ref)^2 / (ref^2 + c), c the offset of
  conventions.json (``reference.rel_mse``).
- Output files as fresnel_curves.py: one PNG, one CSV, one JSON in validation/report/atlas,
  findings printed; report.py adds the PNG, table and findings to index.html if they exist
  (and this script rewrites index.html from summary.json if validate.py has written one).

Curves: refray exact at N = 1, 2, 4, 8, 16 (spp = N^2) with each intersector (bvh, brute,
embree; brute only up to N = 2 on the 4096-triangle torus, where it is ~60x slower), refray
with Schlick's Fresnel (bvh), Mitsuba's stochastic Whitted (``mode=stochastic``: one lobe
per path from Mitsuba's own ``bsdf.sample``, an ``independent`` sampler for camera positions
and lobes) at 4 to 4096 spp, and Mitsuba's exact mode (the scene's stratified sampler without
jitter) at N = 1..16.

Times: refray's is ``render_seconds`` of its JSON sidecar (tracing and shading on all
cores; not scene loading, the BVH build, or writing files; those, and the process's
wall-clock time, are in the CSV). Mitsuba's is the wall-clock time of ``mi.render`` plus the
copy of the image to numpy, in this process, with the scene already loaded. Each Mitsuba
setting is rendered once first (``first call``: Python tracing of the kernel, code generation
and LLVM compilation, unless Dr.Jit finds the kernel in its on-disk cache, which earlier runs
on the machine fill; Dr.Jit's kernel history of that call, compile times and disk-cache hits,
is kept in the JSON) and then again; the chart's time is the median of the later (``warm``)
renders, and the first-call time is in the CSV and plotted as a hollow marker. Because that
cache usually holds the kernels already, the cost of compiling them is measured separately:
``--jit-probe`` renders the seed room twice per mode in a child process whose Dr.Jit
kernel cache is empty (HOME pointed at a new temporary directory, which is where Dr.Jit keeps
it), and its times and compile times are in the JSON. refray's first render is likewise kept out of its median, so both renderers are timed in the
same rounds. Renders are interleaved: every round renders every setting once, in a shuffled
order, so load from other work on the machine falls on all of them alike; settings whose
first render took under TINY_SECONDS get 5 timed renders, under CHEAP_SECONDS 3 (the time is
their median), the others 1. The JSON also gives every ratio computed from the fastest timed
render of each setting instead of the median (on a shared machine the least disturbed one). Mitsuba's
stochastic renders use a new seed each time; their error is the median over those renders.

Usage:  .venv/bin/python validation/speed_accuracy.py [--quick] [--refray PATH]
        (full: 8-10 minutes on 2 cores; --quick: smaller images, N <= 8, Mitsuba
        stochastic <= 256 spp, about 1 minute)
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import random
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import mitsuba_whitted as mw  # noqa: E402
import reference  # noqa: E402
from reference import OFFSET_SCALES  # noqa: E402

REPO = reference.REPO
OUT = REPO / "validation" / "report" / "atlas"
WORK = REPO / "validation" / "out" / "speed_accuracy"
CHEAP_SECONDS = 12.0  # first render under this: 3 timed renders (median), else 1
TINY_SECONDS = 0.5  # first render under this: 5 timed renders
ACCELS = ("bvh", "brute", "embree")

FULL = {
    "seed-room": {"width": 320, "height": 213, "ref_n": 32, "ns": (1, 2, 4, 8, 16),
                  "stochastic_spp": (4, 16, 64, 256, 1024, 4096), "brute_max_n": 16},
    "glass-torus": {"width": 120, "height": 80, "ref_n": 32, "ns": (1, 2, 4, 8, 16),
                    "stochastic_spp": (4, 16, 64, 256, 1024, 4096), "brute_max_n": 2},
}
QUICK = {
    "seed-room": {"width": 160, "height": 107, "ref_n": 16, "ns": (1, 2, 4, 8),
                  "stochastic_spp": (4, 16, 64, 256), "brute_max_n": 8},
    "glass-torus": {"width": 60, "height": 40, "ref_n": 16, "ns": (1, 2, 4, 8),
                    "stochastic_spp": (4, 16, 64, 256), "brute_max_n": 1},
}
HEADLINE_SPP = (256, 1024)  # Mitsuba stochastic runs at whose error the ratio is stated


def load_average() -> dict:
    one, five, fifteen = os.getloadavg()
    try:
        text = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        text = ""
    return {"1min": one, "5min": five, "15min": fifteen, "uptime": text}


def errors(image: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """(RMSE, relative MSE) over all pixels and channels, as refray's ``compare``."""
    return float(np.sqrt(((image - ref) ** 2).mean())), reference.rel_mse(image, ref)


# --- the reference ------------------------------------------------------------------------

def cell_centre_means(scene, n: int, offset_scale: float, max_lanes: int = 1 << 22):
    """Pixel means of Mitsuba's exact Whitted radiance over the N x N cell centres, traced as
    ``mitsuba_whitted.render_samples`` traces them (the same positions, ``sensor.sample_ray``
    and ``mitsuba_whitted.trace``), keeping only the means."""
    mi, dr = mw.mi, mw.dr
    sensor = scene.sensors()[0]
    width, height = (int(v) for v in sensor.film().crop_size())
    max_depth = mw.scene_max_depth(scene)
    cells = n * n
    rows_per_chunk = max(1, min(height, max_lanes // (width * cells)))
    mean = np.zeros((height, width, 3))
    sampler = mi.load_dict({"type": "independent", "sample_count": 1})  # unused in exact mode
    inv_n = dr.rcp(mi.ScalarFloat(n))
    scale = mi.ScalarVector2f(1.0 / width, 1.0 / height)
    for y0 in range(0, height, rows_per_chunk):
        rows = min(rows_per_chunk, height - y0)
        lanes = rows * width * cells
        idx = dr.arange(mi.UInt32, lanes)
        cell = idx % cells
        pixel = idx // cells
        px = pixel % width
        py = pixel // width + y0
        position = mw.cell_centre(mi.Point2f(mi.Float(px), mi.Float(py)),
                                  mi.Point2f(mi.Float(cell % n), mi.Float(cell // n)), inv_n)
        position = dr.fma(position, scale, 0.0)
        sampler.seed(0, lanes)
        ray, ray_weight = sensor.sample_ray(mi.Float(0.0), mi.Float(0.5), position,
                                            mi.Point2f(0.5, 0.5))
        L, _ = mw.trace(scene, sampler, ray, max_depth, False, offset_scale=offset_scale)
        L = L * ray_weight
        dr.eval(L)
        Lnp = np.asarray(L, dtype=np.float64)
        if Lnp.shape[0] == 3 and Lnp.shape[-1] != 3:
            Lnp = Lnp.T
        mean[y0:y0 + rows] = Lnp.reshape(rows, width, cells, 3).mean(axis=2)
    return mean


def make_reference(scene, n: int) -> dict:
    """Mitsuba exact at N, extrapolated to a zero ray offset (validate.py's scales)."""
    t0 = time.perf_counter()
    k1, k2, k3 = OFFSET_SCALES
    check = mw.render_samples(scene, 2, offset_scale=k3).mean
    mine = cell_centre_means(scene, 2, k3)
    self_check = float(np.max(np.abs(mine - check)))
    if self_check > 1e-6 * max(float(np.max(np.abs(check))), 1.0):
        raise SystemExit(f"reference tracer disagrees with render_samples: {self_check:.3g}")
    scaled = {k: cell_centre_means(scene, n, k) for k in OFFSET_SCALES}
    zero, uncertainty = reference.zero_offset(scaled)
    return {"image": zero, "n": n, "seconds": time.perf_counter() - t0,
            "offset_scales": [k1, k2, k3],
            "extrapolation_uncertainty_rmse": float(np.sqrt((uncertainty ** 2).mean())),
            "self_check_max_abs_vs_render_samples": self_check}


# --- the runs -----------------------------------------------------------------------------

class Setting:
    """One renderer setting: renders on demand, keeps every time and error."""

    def __init__(self, renderer, variant, accel, n, spp, run):
        self.renderer, self.variant, self.accel, self.n, self.spp = (renderer, variant, accel,
                                                                     n, spp)
        self.run = run  # (round) -> (image, seconds, extra dict)
        self.first_call = None  # the first render's time (not in the median)
        self.times, self.rmse, self.rel_mse, self.extra = [], [], [], []
        self.image = None

    @property
    def key(self):
        return (self.renderer, self.variant, self.accel, self.spp)

    @property
    def label(self):
        if self.renderer == "refray":
            return f"refray {self.variant} ({self.accel})"
        return f"Mitsuba {self.variant}"

    def wants_more(self) -> bool:
        first = self.first_call
        need = 5 if first < TINY_SECONDS else 3 if first < CHEAP_SECONDS else 1
        return len(self.times) < need

    def render(self, round_index: int, ref: np.ndarray):
        image, seconds, extra = self.run(round_index)
        rmse, rel = errors(image, ref)
        if self.first_call is None:
            self.first_call = seconds
        else:
            self.times.append(seconds)
        self.rmse.append(rmse)
        self.rel_mse.append(rel)
        self.extra.append(extra)
        if self.image is None:
            self.image = image

    def seconds(self, fastest: bool = False) -> float:
        return min(self.times) if fastest else statistics.median(self.times)

    def error(self, metric: str) -> float:
        return statistics.median(self.rmse if metric == "rmse" else self.rel_mse)


def refray_setting(binary, path, params, n, accel, fresnel, work) -> Setting:
    exr = work / f"{path.stem}-{accel}-{fresnel}-n{n}.exr"

    def run(_round):
        image, wall = reference.render_refray(
            binary, path, exr, dict(params, spp=n * n),
            extra_args=("--accel", accel, "--fresnel", fresnel, "-q"))
        side = reference.read_sidecar(exr)
        stats = side["stats"]
        if side["settings"]["samples_per_axis"] != n:
            raise SystemExit(f"refray rendered N = {side['settings']['samples_per_axis']}, not {n}")
        rays = sum(stats["rays"].values())
        return image, stats["render_seconds"], {
            "rays": rays, "mrays_per_s": stats["mrays_per_second"], "wall_seconds": wall,
            "build_seconds": side["build_seconds"], "load_seconds": side["load_seconds"]}

    return Setting("refray", "exact" if fresnel == "exact" else "schlick", accel, n, n * n, run)


def mitsuba_setting(scene, spp, n, integrator=None) -> Setting:
    mi = mw.mi

    dr = mw.dr

    def run(round_index):
        first = round_index == 0
        if first:  # what the first call compiles (kept off for the timed renders)
            dr.set_flag(dr.JitFlag.KernelHistory, True)
            dr.kernel_history()
        t0 = time.perf_counter()
        img = mi.render(scene, spp=spp, integrator=integrator, seed=round_index)
        image = np.array(img, dtype=np.float64)[..., :3]
        seconds = time.perf_counter() - t0
        extra = {}
        if first:
            jit = [k for k in dr.kernel_history() if k.get("type") == dr.KernelType.JIT]
            dr.set_flag(dr.JitFlag.KernelHistory, False)
            extra = {"kernels": len(jit),
                     "compiled": sum(1 for k in jit if not k.get("cache_hit")),
                     "from_disk_cache": sum(1 for k in jit if k.get("cache_disk")),
                     "codegen_ms": sum(k.get("codegen_time", 0.0) for k in jit),
                     "backend_compile_ms": sum(k.get("backend_time", 0.0) for k in jit),
                     "execution_ms": sum(k.get("execution_time", 0.0) for k in jit)}
        return image, seconds, extra

    return Setting("mitsuba", "stochastic" if integrator is not None else "exact", "",
                   n, spp, run)


def stochastic_scene(path: Path, params: dict):
    """The scene with an ``independent`` sampler in place of its stratified one."""
    text = reference.absolutise_paths(path.read_text(), path.parent)
    text, count = re.subn(r"<sampler\b.*?</sampler>",
                          '<sampler type="independent"><integer name="sample_count" '
                          'value="$spp"/></sampler>', text, flags=re.S)
    if count != 1:
        raise SystemExit(f"{path}: expected one <sampler>")
    return mw.mi.load_string(text, **{k: str(v) for k, v in params.items()})


def run_scene(name: str, cfg: dict, binary: Path, log) -> dict:
    path = REPO / "scenes" / f"{name}.xml"
    params = {"width": cfg["width"], "height": cfg["height"]}
    load_before = load_average()
    scene = reference.load_mitsuba(path, dict(params, spp=1))
    log(f"{name} {cfg['width']}x{cfg['height']}: reference, Mitsuba exact N = {cfg['ref_n']} "
        f"at offset scales {', '.join(f'1/{round(1 / k)}' for k in OFFSET_SCALES)} ...")
    ref = make_reference(scene, cfg["ref_n"])
    log(f"  reference done in {ref['seconds']:.1f} s")

    work = WORK / name
    settings = []
    for n in cfg["ns"]:
        for accel in ACCELS:
            if accel == "brute" and n > cfg["brute_max_n"]:
                continue
            settings.append(refray_setting(binary, path, params, n, accel, "exact", work))
        settings.append(refray_setting(binary, path, params, n, "bvh", "schlick", work))
        settings.append(mitsuba_setting(scene, n * n, n))
    st_scene = stochastic_scene(path, dict(params, spp=4))
    st_integrator = mw.mi.load_dict({"type": "whitted", "mode": "stochastic",
                                     "max_depth": mw.scene_max_depth(scene)})
    for spp in cfg["stochastic_spp"]:
        settings.append(mitsuba_setting(st_scene, spp, None, st_integrator))

    t0 = time.perf_counter()
    round_index = 0
    while True:
        todo = [s for s in settings if round_index == 0 or s.wants_more()]
        if not todo:
            break
        random.Random(round_index).shuffle(todo)
        for s in todo:
            s.render(round_index, ref["image"])
        log(f"  round {round_index}: {len(todo)} renders, {time.perf_counter() - t0:.0f} s so far")
        round_index += 1

    return {"name": name, "settings": cfg, "reference": ref, "runs": settings,
            "seconds": time.perf_counter() - t0 + ref["seconds"],
            "load_before": load_before, "load_after": load_average()}


def jit_probe(width: int, height: int, spp: int) -> dict:
    """In this process (meant to start with an empty kernel cache): each Mitsuba mode's first
    and second render of the seed room, with Dr.Jit's compile times of the first."""
    mi, dr = mw.mi, mw.dr
    path = REPO / "scenes" / "seed-room.xml"
    params = {"width": width, "height": height, "spp": 1}
    out = {"width": width, "height": height, "spp": spp}
    for mode in ("exact", "stochastic"):
        if mode == "exact":
            scene, integrator = reference.load_mitsuba(path, params), None
        else:
            scene = stochastic_scene(path, params)
            integrator = mi.load_dict({"type": "whitted", "mode": "stochastic",
                                       "max_depth": mw.scene_max_depth(scene)})
        times, jit = [], None
        for i in range(2):
            dr.set_flag(dr.JitFlag.KernelHistory, i == 0)
            dr.kernel_history()
            t0 = time.perf_counter()
            np.array(mi.render(scene, spp=spp, integrator=integrator, seed=i))
            times.append(time.perf_counter() - t0)
            if i == 0:
                k = [k for k in dr.kernel_history() if k.get("type") == dr.KernelType.JIT]
                jit = {"kernels": len(k), "compiled": sum(1 for x in k if not x.get("cache_hit")),
                       "codegen_ms": sum(x.get("codegen_time", 0.0) for x in k),
                       "backend_compile_ms": sum(x.get("backend_time", 0.0) for x in k)}
        out[mode] = {"first_seconds": times[0], "second_seconds": times[1], **jit}
    return out


def run_jit_probe(width: int, height: int, spp: int) -> dict:
    """``jit_probe`` in a child process with an empty Dr.Jit kernel cache."""
    with tempfile.TemporaryDirectory(prefix="drjit-cold-") as home:
        proc = subprocess.run(
            [sys.executable, __file__, "--jit-probe", f"{width},{height},{spp}"],
            capture_output=True, text=True, env=dict(os.environ, HOME=home))
        if proc.returncode != 0:
            return {"error": proc.stderr.strip()[-500:]}
        return json.loads(proc.stdout.strip().splitlines()[-1])


# --- findings -----------------------------------------------------------------------------

def curve(runs, renderer, variant, accel=""):
    pts = sorted((s for s in runs if (s.renderer, s.variant, s.accel) == (renderer, variant,
                                                                             accel)),
                 key=lambda s: s.spp)
    return pts


def time_at_error(pts, metric: str, target: float, fastest: bool = False):
    """Time of a deterministic curve at ``target`` error, interpolating log time against log
    error on its decreasing part. Returns (seconds, note): note is '' inside the curve,
    'above' if target is larger than the curve's first error (the cheapest run is already
    better; its time is returned, so a ratio is a lower bound), 'below' if the curve never
    gets that low (None)."""
    t = [p.seconds(fastest) for p in pts]
    e = [p.error(metric) for p in pts]
    keep = 1  # the prefix on which the error keeps falling
    while keep < len(e) and e[keep] < e[keep - 1]:
        keep += 1
    t, e = t[:keep], e[:keep]
    if target >= e[0]:
        return t[0], "above"
    if target < e[-1]:
        return None, "below"
    le, lt = np.log(e[::-1]), np.log(t[::-1])
    return float(np.exp(np.interp(math.log(target), le, lt))), ""


def power_law_floor(pts, metric: str, ref_n: int):
    """The reference's own error, estimated by fitting err = C N^-p to refray's errors at
    N = ref_n / 8 and ref_n / 4 (high enough for the asymptotic rate, low enough that the
    reference's own error is small against theirs) and evaluating it at the reference's N."""
    sel = [p for p in pts if p.n in (ref_n // 8, ref_n // 4)]
    if len(sel) < 2:
        return None, None
    x = np.log([p.n for p in sel])
    y = np.log([p.error(metric) for p in sel])
    slope, intercept = np.polyfit(x, y, 1)
    return float(math.exp(intercept + slope * math.log(ref_n))), float(-slope)


def findings(scene: dict) -> dict:
    runs = scene["runs"]
    bvh = curve(runs, "refray", "exact", "bvh")
    stoch = curve(runs, "mitsuba", "stochastic")
    exact = curve(runs, "mitsuba", "exact")
    out = {"vs_mitsuba_stochastic": [], "vs_mitsuba_exact_equal_n": []}
    for m in stoch:
        row = {"mitsuba_spp": m.spp, "mitsuba_seconds": m.seconds(),
               "mitsuba_first_call_seconds": m.first_call}
        for metric in ("rmse", "rel_mse"):
            target = m.error(metric)
            t, note = time_at_error(bvh, metric, target)
            row[metric] = target
            row[f"refray_seconds_at_{metric}"] = t
            row[f"speed_ratio_{metric}"] = None if t is None else m.seconds() / t
            t_fast, _ = time_at_error(bvh, metric, target, fastest=True)
            row[f"speed_ratio_{metric}_fastest_renders"] = (
                None if t_fast is None else m.seconds(True) / t_fast)
            row[f"note_{metric}"] = {"": "interpolated",
                                     "above": "refray's N = 1 is already more accurate: "
                                              "ratio is a lower bound",
                                     "below": "refray's curve does not reach this error"}[note]
        out["vs_mitsuba_stochastic"].append(row)
    by_n = {p.n: p for p in bvh}
    for m in exact:
        r = by_n.get(m.n)
        if r is None:
            continue
        out["vs_mitsuba_exact_equal_n"].append({
            "n": m.n, "refray_seconds": r.seconds(), "mitsuba_seconds": m.seconds(),
            "mitsuba_first_call_seconds": m.first_call,
            "speed_ratio_warm": m.seconds() / r.seconds(),
            "speed_ratio_fastest_renders": m.seconds(True) / r.seconds(True),
            "speed_ratio_first_call": m.first_call / r.seconds(),
            "refray_rmse": r.error("rmse"), "mitsuba_rmse": m.error("rmse"),
            # Same camera samples: what is left is Mitsuba's ray offset (and rounding).
            "mitsuba_minus_refray_rmse": errors(m.image, r.image)[0]})
    ref_n = scene["reference"]["n"]
    for metric in ("rmse", "rel_mse"):
        floor, p = power_law_floor(bvh, metric, ref_n)
        out[f"reference_own_{metric}_estimate"] = floor
        out[f"refray_convergence_order_{metric}"] = p
    schlick = curve(runs, "refray", "schlick", "bvh")
    out["schlick_rmse_at_max_n"] = schlick[-1].error("rmse")
    out["schlick_rmse_step"] = schlick[-1].error("rmse") / schlick[-2].error("rmse")
    out["exact_rmse_at_max_n"] = bvh[-1].error("rmse")
    out["max_n"] = bvh[-1].n
    return out


def faster(ratio: float, bound: str = "") -> str:
    """The time ratio other / refray in words: 'R× faster than', '1/R× slower than' or
    'about as fast as' (within 10 %)."""
    if not bound and 1 / 1.1 < ratio < 1.1:
        return f"about as fast ({ratio:.2f}×) as"
    if ratio >= 1:
        return f"{bound}{ratio:.1f}× faster than"
    return f"{1 / ratio:.1f}× slower than"


def headline(name: str, f: dict) -> list[str]:
    lines = []
    for row in f["vs_mitsuba_stochastic"]:
        if row["mitsuba_spp"] not in HEADLINE_SPP:
            continue
        for metric, label in (("rmse", "RMSE"), ("rel_mse", "relative MSE")):
            r = row[f"speed_ratio_{metric}"]
            if r is None:
                lines.append(f"{name}: refray (bvh) never reaches the {label} of Mitsuba "
                             f"stochastic at {row['mitsuba_spp']} spp")
                continue
            bound = "≥ " if row[f"note_{metric}"].startswith("refray's N = 1") else ""
            fast = row[f"speed_ratio_{metric}_fastest_renders"]
            lines.append(f"{name}: at the {label} of Mitsuba stochastic {row['mitsuba_spp']} spp "
                         f"({row[metric]:.3g}), refray (bvh) is {faster(r, bound)} Mitsuba "
                         f"({row[f'refray_seconds_at_{metric}']:.3f} s vs "
                         f"{row['mitsuba_seconds']:.2f} s; from the fastest renders: "
                         f"{faster(fast, bound).rsplit(' ', 1)[0]})")
    eq = f["vs_mitsuba_exact_equal_n"]
    if eq:
        top = eq[-1]
        lines.append(f"{name}: at equal N = {top['n']} (the same camera samples and paths), "
                     f"refray (bvh) is {faster(top['speed_ratio_warm'])} Mitsuba exact "
                     f"({top['refray_seconds']:.2f} s vs {top['mitsuba_seconds']:.2f} s warm, "
                     f"{top['mitsuba_first_call_seconds']:.2f} s first call; from the fastest "
                     f"renders: {faster(top['speed_ratio_fastest_renders']).rsplit(' ', 1)[0]})")
        lines.append(f"{name}: ray offsets: at N = {top['n']} Mitsuba exact's RMSE is "
                     f"{top['mitsuba_rmse']:.3g} against refray's {top['refray_rmse']:.3g} with "
                     f"the same samples; their difference, from Mitsuba's ~1e-4 ray offset (the "
                     f"reference has none), is {top['mitsuba_minus_refray_rmse']:.2g} RMSE, "
                     f"against Mitsuba stochastic's smallest RMSE here, "
                     f"{min(r['rmse'] for r in f['vs_mitsuba_stochastic']):.2g}")
    own = f["reference_own_rmse_estimate"]
    if own:
        lines.append(f"{name}: reference's own RMSE ≈ {own:.2g} (fit N^-"
                     f"{f['refray_convergence_order_rmse']:.2f}); refray's RMSE at N = "
                     f"{f['max_n']} is {f['exact_rmse_at_max_n']:.2g}, "
                     f"{f['exact_rmse_at_max_n'] / own:.1f}x that "
                     + ("(its curve flattens there)" if f['exact_rmse_at_max_n'] < 2 * own
                        else "(not yet flattening)"))
    flat = f["schlick_rmse_step"] > 0.8
    lines.append(f"{name}: Schlick's Fresnel: RMSE {f['schlick_rmse_at_max_n']:.2g} at N = "
                 f"{f['max_n']} (exact Fresnel {f['exact_rmse_at_max_n']:.2g}), "
                 f"{f['schlick_rmse_step']:.2f}x its value at N = {f['max_n'] // 2}"
                 + (": its error floor" if flat else ""))
    return lines


# --- outputs ------------------------------------------------------------------------------

STYLE = {  # (renderer, variant, accel) -> matplotlib style
    ("refray", "exact", "bvh"): dict(color="#1f5fbf", marker="o", ls="-", lw=2.2, ms=6),
    ("refray", "exact", "embree"): dict(color="#17a2b8", marker="D", ls="-", lw=1.2, ms=4),
    ("refray", "exact", "brute"): dict(color="#6c8ebf", marker="s", ls=":", lw=1.2, ms=4),
    ("refray", "schlick", "bvh"): dict(color="#8e44ad", marker="v", ls="--", lw=1.5, ms=5),
    ("mitsuba", "exact", ""): dict(color="#d35400", marker="s", ls="-", lw=1.8, ms=5),
    ("mitsuba", "stochastic", ""): dict(color="#c0392b", marker="^", ls="-", lw=1.8, ms=6),
}


def plot(scenes: list, path: Path, mode: str, note: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(scenes), 2, figsize=(13, 5.2 * len(scenes)), squeeze=False)
    for row, scene in zip(axes, scenes):
        f = scene["findings"]
        cfg = scene["settings"]
        for ax, metric, short, ylabel in (
                (row[0], "rmse", "RMSE", "RMSE (radiance)"),
                (row[1], "rel_mse", "relative MSE", f"relative MSE  mean Δ²/(ref²+{reference.REL_MSE_OFFSET:g})")):
            for key, style in STYLE.items():
                pts = curve(scene["runs"], *key)
                if not pts:
                    continue
                t = [p.seconds() for p in pts]
                e = [p.error(metric) for p in pts]
                ax.plot(t, e, label=pts[0].label, **style)
                if key[0] == "mitsuba":
                    ax.plot([p.first_call for p in pts], e, ls="none", marker=style["marker"],
                            mfc="none", mec=style["color"], ms=style["ms"], alpha=0.6)
                if key in (("refray", "exact", "bvh"), ("mitsuba", "exact", ""),
                           ("mitsuba", "stochastic", "")):
                    below = key == ("refray", "exact", "bvh")
                    for p, x, y in zip(pts, t, e):
                        txt = f"N={p.n}" if p.variant == "exact" else f"{p.spp}"
                        ax.annotate(txt, (x, y), textcoords="offset points",
                                    xytext=(-4, -11) if below else (4, 3), fontsize=7,
                                    color=style["color"],
                                    ha="right" if below else "left")
            floor = f[f"reference_own_{metric}_estimate"]
            if floor:
                ax.axhline(floor, color="0.45", ls="--", lw=1)
                ax.text(0.99, floor, f"reference's own error (estimated, N={cfg['ref_n']})",
                        transform=ax.get_yaxis_transform(), fontsize=7, color="0.35",
                        va="bottom", ha="right")
            eq = f["vs_mitsuba_exact_equal_n"]
            if eq and metric == "rmse":
                off = eq[-1]["mitsuba_minus_refray_rmse"]
                ax.axhline(off, color="#d35400", ls=":", lw=1)
                ax.text(0.01, off, f"Mitsuba exact − refray at equal N={eq[-1]['n']} "
                        "(Mitsuba's 1e-4 ray offset)", transform=ax.get_yaxis_transform(),
                        fontsize=7, color="#d35400", va="top", ha="left")
            ax.plot([], [], ls="none", marker="^", mfc="none", mec="0.3",
                    label="Mitsuba, first render in the process")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("render time (s), same machine, same run")
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3, which="both")
            ax.set_title(f"{scene['name']}, {cfg['width']}×{cfg['height']}: {short} against "
                         f"Mitsuba exact N={cfg['ref_n']}, zero ray offset", fontsize=10)
            if metric == "rmse":
                rows = [r for r in f["vs_mitsuba_stochastic"] if r["mitsuba_spp"] in HEADLINE_SPP]
                text = []
                for r in rows:
                    ratio = r["speed_ratio_rmse"]
                    if ratio is not None:
                        bound = "≥" if "lower bound" in r["note_rmse"] else ""
                        text.append(f"at the error of Mitsuba stochastic {r['mitsuba_spp']} "
                                    f"spp: refray (bvh) {faster(ratio, bound)} Mitsuba")
                if eq:
                    text.append(f"at equal N={eq[-1]['n']}: refray (bvh) "
                                f"{faster(eq[-1]['speed_ratio_warm'])} Mitsuba exact")
                if text:  # headroom above the curves for the box
                    lo, hi = ax.get_ylim()
                    ax.set_ylim(lo, hi * 5)
                    ax.text(0.98, 0.97, "\n".join(text), transform=ax.transAxes, ha="right",
                            va="top", fontsize=8.5,
                            bbox=dict(boxstyle="round", fc="white", ec="0.7"))
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8.5, frameon=False)
    la = scenes[0]["load_before"]
    fig.suptitle(f"refray vs Mitsuba 3: speed against accuracy ({mode} run; "
                 f"{os.cpu_count()} threads each; load average {la['1min']:.1f} at start)\n"
                 f"times: median of the renders after the first (hollow: Mitsuba's first); "
                 f"{note}", fontsize=10.5)
    fig.tight_layout(rect=(0, 0.055 / len(scenes), 1, 1 - 0.06 / len(scenes)))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def setting_row(scene, s: Setting) -> dict:
    ex = s.extra[-1] if s.renderer == "refray" else {}
    med = (lambda k: statistics.median(e[k] for e in s.extra)) if ex else None
    return {"scene": scene["name"], "width": scene["settings"]["width"],
            "height": scene["settings"]["height"], "renderer": s.renderer,
            "variant": s.variant, "accel": s.accel, "n": s.n if s.n else "", "spp": s.spp,
            "seconds": s.seconds(), "timed_runs": len(s.times),
            "seconds_all": ";".join(f"{t:.4f}" for t in s.times),
            "first_call_seconds": "" if s.first_call is None else s.first_call,
            "rmse": s.error("rmse"), "rel_mse": s.error("rel_mse"),
            "rays": med("rays") if ex else "", "mrays_per_s": med("mrays_per_s") if ex else "",
            "wall_seconds": med("wall_seconds") if ex else ""}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Render time against error, refray and Mitsuba.")
    ap.add_argument("--quick", action="store_true", help="small images, fewer settings")
    ap.add_argument("--refray", type=Path, default=reference.DEFAULT_REFRAY)
    ap.add_argument("--jit-probe", metavar="W,H,SPP", help=argparse.SUPPRESS)
    ap.add_argument("scenes", nargs="*", help="subset of: " + ", ".join(FULL))
    args = ap.parse_args(argv)
    if args.jit_probe:
        mw.select_variant()
        w, h, spp = (int(x) for x in args.jit_probe.split(","))
        print(json.dumps(jit_probe(w, h, spp)))
        return 0
    config = QUICK if args.quick else FULL
    names = args.scenes or list(config)
    t_start = time.perf_counter()
    variant = mw.select_variant()
    if variant == "scalar_rgb":
        raise SystemExit("needs Mitsuba's llvm_ad_rgb variant (timings would be meaningless)")

    def log(msg):
        print(msg, flush=True)

    load_start = load_average()
    log(f"load average at start: {load_start['1min']:.2f} {load_start['5min']:.2f} "
        f"{load_start['15min']:.2f}")
    probe_size = (160, 107, 16)
    jit = run_jit_probe(*probe_size)
    if "error" in jit:
        log(f"JIT probe failed: {jit['error']}")
    else:
        log(f"Mitsuba with an empty kernel cache, seed room {probe_size[0]}x{probe_size[1]}, "
            f"{probe_size[2]} spp: " + "; ".join(
                f"{m} first render {jit[m]['first_seconds']:.2f} s (LLVM compile "
                f"{jit[m]['backend_compile_ms'] / 1e3:.2f} s), second {jit[m]['second_seconds']:.2f} s"
                for m in ("exact", "stochastic")))
    scenes = []
    for name in names:
        if name not in config:
            raise SystemExit(f"unknown scene {name!r}; choose from {', '.join(config)}")
        scene = run_scene(name, config[name], args.refray, log)
        scene["findings"] = findings(scene)
        scenes.append(scene)

    lines = [line for sc in scenes for line in headline(sc["name"], sc["findings"])]
    extra_first = [s.first_call - s.seconds() for sc in scenes for s in sc["runs"]
                   if s.renderer == "mitsuba"]  # first render's extra time
    compiled = sum(s.extra[0].get("compiled", 0) for sc in scenes for s in sc["runs"]
                   if s.renderer == "mitsuba")
    cached = (f"in this run a first call took {statistics.median(extra_first):+.2f} s (median) "
              "more than a warm render" + (" (no kernel compiled: all from Dr.Jit's cache)"
                                           if compiled == 0 else
                                           f" ({compiled} kernels compiled)"))
    if "error" in jit:
        jit_note = "Mitsuba: " + cached
    else:
        jit_note = (f"with an empty kernel cache, Mitsuba's first render compiles for "
                    f"{jit['exact']['backend_compile_ms'] / 1e3:.2f} s (exact) / "
                    f"{jit['stochastic']['backend_compile_ms'] / 1e3:.2f} s (stochastic); "
                    + cached)
    lines.append(jit_note)

    OUT.mkdir(parents=True, exist_ok=True)
    mode = "quick" if args.quick else "full"
    chart_note = ("Mitsuba's JIT compile with an empty kernel cache: "
                  f"{jit['exact']['backend_compile_ms'] / 1e3:.2f} s (exact), "
                  f"{jit['stochastic']['backend_compile_ms'] / 1e3:.2f} s (stochastic)"
                  if "error" not in jit else "")
    plot(scenes, OUT / "speed_accuracy.png", mode, chart_note)
    rows = [setting_row(sc, s) for sc in scenes for s in sc["runs"]]
    with open(OUT / "speed_accuracy.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})

    summary = {
        "mode": mode, "mitsuba": mw.mi.__version__, "variant": variant,
        "cores": os.cpu_count(), "load_start": load_start, "load_end": load_average(),
        "seconds": time.perf_counter() - t_start,
        "timing": ("refray: render_seconds from its JSON sidecar (tracing + shading, all "
                   "cores; excludes scene load, BVH build, file output). Mitsuba: wall-clock "
                   "of mi.render + copy to numpy, scene loaded. Both: 'seconds' = median of the "
                   "renders after the first, 'first_call_seconds' = that first render (for "
                   "Mitsuba: kernel tracing + JIT compile or Dr.Jit kernel-cache load). "
                   "Interleaved rounds in shuffled order; "
                   f"median of 5 timed renders if the first took < {TINY_SECONDS} s, of 3 if "
                   f"< {CHEAP_SECONDS} s, else 1 timed render."),
        "error": ("against Mitsuba exact at the reference N, extrapolated to a zero ray offset "
                  "(2 L(1/32) - L(1/16)); rmse over pixels and channels, rel_mse = "
                  f"mean (Δ²/(ref²+{reference.REL_MSE_OFFSET:g}))"),
        "findings": lines,
        "jit_cold_cache": jit,
        "scenes": [{"name": sc["name"], **sc["settings"],
                    "reference": {k: v for k, v in sc["reference"].items() if k != "image"},
                    "seconds": sc["seconds"], "load_before": sc["load_before"],
                    "load_after": sc["load_after"], "findings": sc["findings"],
                    "runs": [dict(setting_row(sc, s), **({"first_call_jit": s.extra[0]}
                                                        if s.renderer == "mitsuba" else {}))
                             for s in sc["runs"]]} for sc in scenes],
    }
    (OUT / "speed_accuracy.json").write_text(json.dumps(summary, indent=1))
    validation_summary = OUT.parent / "summary.json"
    if validation_summary.exists():  # index.html gets the chart's section (report.py)
        import report
        report.write_html(OUT.parent,
                          reference.read_versioned_json(validation_summary, "validation_summary"))

    log("")
    log(f"{'scene':<12} {'renderer':<8} {'variant':<10} {'accel':<6} {'N':>3} {'spp':>5} "
        f"{'s (med)':>8} {'1st call':>8} {'RMSE':>9} {'relMSE':>9} {'Mrays/s':>7}")
    for r in rows:
        fc = f"{r['first_call_seconds']:8.3f}" if r["first_call_seconds"] != "" else " " * 8
        mr = f"{r['mrays_per_s']:7.1f}" if r["mrays_per_s"] != "" else " " * 7
        log(f"{r['scene']:<12} {r['renderer']:<8} {r['variant']:<10} {r['accel']:<6} "
            f"{str(r['n']):>3} {r['spp']:>5} {r['seconds']:8.3f} {fc} {r['rmse']:9.3g} "
            f"{r['rel_mse']:9.3g} {mr}")
    log("")
    for sc in scenes:
        ref = sc["reference"]
        f = sc["findings"]
        log(f"{sc['name']}: reference N = {ref['n']} ({ref['seconds']:.0f} s); zero-offset "
            f"extrapolation uncertainty RMSE {ref['extrapolation_uncertainty_rmse']:.2g}; "
            f"estimated own RMSE {f['reference_own_rmse_estimate']:.2g} (refray converges as "
            f"N^-{f['refray_convergence_order_rmse']:.2f} in RMSE)")
    for line in lines:
        log(line)
    log(f"total {summary['seconds']:.0f} s; load average at end "
        f"{summary['load_end']['1min']:.2f}; wrote {OUT.relative_to(REPO)}/speed_accuracy."
        "{png,csv,json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
