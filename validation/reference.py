"""What every validation script shares: the two renderers, their images and the reference.

This module owns how refray's command line and Mitsuba are invoked and how their images are
read: refray writes float32 linear RGB OpenEXR (``refray render SCENE -o OUT.exr --spp N
-D width=W -D height=H``), which is read back with Mitsuba's own ``Bitmap``; Mitsuba renders
the same XML through ``mi.load_file`` with the same ``$spp``/``$width``/``$height`` values.
Scene copies made for mutations get absolute mesh paths, so they can live anywhere.

It also owns the Mitsuba reference of a scene (``MitsubaReference``: the exact image
extrapolated to a zero ray offset, see ``compare``), the settings validation renders at, and
the quantities shared with refray's Rust side, read from ``conventions.json`` at the
repository root (the relative-MSE offset, the metals' eta and k, the JSON schema versions).
Mitsuba itself is imported through ``mitsuba_whitted``, which points Dr.Jit at LLVM first.

Layering: ``compare`` and ``mitsuba_whitted`` import no other validation module, this one
imports only those two, and the scripts (validate, mutations, atlas, speed_accuracy,
fresnel_curves, published) import this one, never each other (except validate running mutations).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import time
from pathlib import Path

import numpy as np

import compare
import mitsuba_whitted as mw

REPO = Path(__file__).resolve().parent.parent
DEFAULT_REFRAY = REPO / "target" / "release" / "refray"
SCENES_DIR = REPO / "scenes"

CONVENTIONS_PATH = REPO / "conventions.json"
CONVENTIONS = json.loads(CONVENTIONS_PATH.read_text())
REL_MSE_OFFSET = CONVENTIONS["rel_mse_offset"]
SCHEMA_VERSION = CONVENTIONS["schema_version"]  # by file kind: render_sidecar, ...
CONDUCTORS = {name: (tuple(m["eta"]), tuple(m["k"]))
              for name, m in CONVENTIONS["conductors"].items() if name != "why"}

QUICK = {"width": 150, "height": 100, "spp": 4}
OFFSET_SCALES = (1 / 8, 1 / 16, 1 / 32)  # Mitsuba ray-offset scales for the extrapolation
CONDITIONING_SCALES = (1 / 128, 1 / 256)  # smaller scales: ill-conditioned samples (compare)


def read_versioned_json(path: Path, kind: str) -> dict:
    """A JSON file exchanged with refray, refused unless its ``schema_version`` is this
    checkout's for ``kind`` (a key of conventions.json's ``schema_version``)."""
    data = json.loads(Path(path).read_text())
    expected = SCHEMA_VERSION[kind]
    found = data.get("schema_version") if isinstance(data, dict) else None
    if found != expected:
        raise ValueError(f"{path}: schema_version {found}, but this checkout reads {kind} "
                         f"version {expected}")
    return data


def read_sidecar(exr: Path) -> dict:
    """The JSON sidecar refray writes beside ``exr``, refused unless it describes that very EXR
    (its ``exr_sha256``): an EXR and a sidecar of different renders are never taken together."""
    side = read_versioned_json(Path(exr).with_suffix(".json"), "render_sidecar")
    digest = hashlib.sha256(Path(exr).read_bytes()).hexdigest()
    if side.get("exr_sha256") != digest:
        raise ValueError(f"{exr}: its sidecar describes another EXR (sha256 "
                         f"{side.get('exr_sha256')}, the file's is {digest})")
    return side


def rel_mse(image: np.ndarray, ref: np.ndarray) -> float:
    """Relative MSE over all pixels and channels, as refray's ``compare``."""
    return float(((image - ref) ** 2 / (ref ** 2 + REL_MSE_OFFSET)).mean())


def scene_defaults(path: Path) -> dict:
    """The scene's ``<default name=... value=...>`` parameters."""
    text = Path(path).read_text()
    return dict(re.findall(r'<default\s+name="(\w+)"\s+value="([^"]*)"\s*/>', text))


def load_mitsuba(path: Path, params: dict):
    mi = mw.mi
    return mi.load_file(str(path), **{k: str(v) for k, v in params.items()})


def render_mitsuba_film(scene) -> np.ndarray:
    """Mitsuba's own render loop (sampler, film, box filter) with the scene's integrator."""
    img = mw.mi.render(scene)
    return np.array(img, dtype=np.float64)[..., :3]


def read_exr_channels(path: Path) -> dict:
    """Every channel of a float32 EXR by name, each (H, W) float64."""
    if mw.mi.variant() is None:  # Bitmap needs a variant; reading needs no JIT backend
        mw.mi.set_variant("scalar_rgb")
    bmp = mw.mi.Bitmap(str(path))
    if bmp.component_format() != mw.mi.Struct.Type.Float32:
        raise ValueError(f"{path}: expected float32 EXR, found {bmp.component_format()}")
    a = np.array(bmp, dtype=np.float64)
    if a.ndim == 2:
        a = a[..., None]
    names = [bmp.struct_()[i].name for i in range(bmp.channel_count())]
    return {n: a[..., i] for i, n in enumerate(names)}


def read_exr(path: Path) -> np.ndarray:
    """A float32 RGB(A) EXR as float64 RGB (other channels, such as a margin map, ignored)."""
    ch = read_exr_channels(path)
    return np.stack([ch["R"], ch["G"], ch["B"]], axis=-1)


MARGIN_CHANNEL = "margin"


def read_margins(path: Path) -> np.ndarray:
    """The (H, W) margin map refray wrote beside RGB (``render --margins``)."""
    ch = read_exr_channels(path)
    if MARGIN_CHANNEL not in ch:
        raise ValueError(f"{path}: no {MARGIN_CHANNEL!r} channel (render with --margins)")
    return ch[MARGIN_CHANNEL]


def run_refray(binary: Path, scene: Path, out_exr: Path, params: dict,
               env: dict | None = None, extra_args: tuple = ()) -> float:
    """Render with refray's CLI; returns the wall-clock time in seconds."""
    cmd = [str(binary), "render", str(scene), "-o", str(out_exr), *extra_args]
    for key, value in params.items():
        if key == "spp":
            cmd += ["--spp", str(value)]
        else:
            cmd += ["-D", f"{key}={value}"]
    out_exr.parent.mkdir(parents=True, exist_ok=True)
    out_exr.unlink(missing_ok=True)  # never judge a stale image
    full_env = dict(os.environ, **(env or {}))
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=full_env)
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"refray failed ({proc.returncode}): {' '.join(cmd)}\n"
                           f"{proc.stderr.strip()[-2000:]}")
    if not out_exr.exists():
        raise RuntimeError(f"refray exited 0 but wrote no {out_exr.name}: {' '.join(cmd)}")
    return seconds


def render_refray(binary: Path, scene: Path, out_exr: Path, params: dict,
                  env: dict | None = None, extra_args: tuple = ()) -> tuple[np.ndarray, float]:
    """Render with refray's CLI; returns the image and the wall-clock time in seconds."""
    seconds = run_refray(binary, scene, out_exr, params, env, extra_args)
    return read_exr(out_exr), seconds


def absolutise_paths(xml_text: str, scene_dir: Path) -> str:
    """Make a scene copy that can live elsewhere and still finds its files.

    Relative ``<string name="filename">`` values that exist beside the scene, ``<include
    filename>`` and ``<path value>`` become absolute, and the scene's own directory is added as
    the first (lowest-priority) ``<path>``, so that names resolved through the search path
    (Mitsuba: later ``<path>`` > earlier ``<path>`` > scene directory) still resolve there.
    """
    scene_dir = Path(scene_dir).resolve()

    def absolute(value: str, must_exist: bool) -> str:
        if os.path.isabs(value) or (must_exist and not (scene_dir / value).exists()):
            return value
        return str((scene_dir / value).resolve())

    def fix_filename(m):
        return f'{m.group(1)}"{absolute(m.group(2), True)}"'

    def fix_attr(m):
        return f'{m.group(1)}"{absolute(m.group(2), False)}"'

    text = re.sub(r'(<string\s+name="filename"\s+value=)"([^"]*)"', fix_filename, xml_text)
    text = re.sub(r'(<include\s+filename=)"([^"]*)"', fix_attr, text)
    text = re.sub(r'(<path\s+value=)"([^"]*)"', fix_attr, text)
    return re.sub(r'(<scene\b[^>]*>)', lambda m: f'{m.group(1)}\n<path value="{scene_dir}"/>',
                  text, count=1)


# --- the settings and the Mitsuba reference -----------------------------------------------

def settings_for(path: Path, quick: bool) -> dict:
    """Width, height and spp of a validation run: QUICK, or the scene's own defaults."""
    d = scene_defaults(path)
    if quick:
        return dict(QUICK)
    return {"width": int(d["width"]), "height": int(d["height"]), "spp": int(d["spp"])}


def samples_per_axis(spp: int) -> int:
    n = int(round(spp ** 0.5))
    if n * n != spp:
        raise SystemExit(f"spp must be a square (N x N cell centres), got {spp}")
    return n


def zero_offset(scaled: dict) -> tuple[np.ndarray, np.ndarray]:
    """Mitsuba's renders at the OFFSET_SCALES (``scaled[k]``) extrapolated linearly to a zero
    ray offset, L0 = 2 L(k3) - L(k2), and that estimate's uncertainty, the change of the
    extrapolation when the offsets are doubled (see ``compare``'s module doc)."""
    k1, k2, k3 = OFFSET_SCALES
    zero = 2 * scaled[k3].astype(np.float64) - scaled[k2]
    uncertainty = np.abs(zero - (2 * scaled[k2].astype(np.float64) - scaled[k1]))
    return zero, uncertainty


class MitsubaReference:
    """Everything Mitsuba computes for one scene at one setting (reused by the mutations)."""

    def __init__(self, path: Path, params: dict, stochastic: bool, paths_per_pixel: int):
        n = samples_per_axis(params["spp"])
        self.path, self.params, self.n = path, params, n
        t0 = time.perf_counter()
        scene = load_mitsuba(path, params)
        self.scene = scene
        self.film = render_mitsuba_film(scene)
        # The film's filter: pixels from per-sample values (the mean for the box).
        self.develop = mw.FilmDevelop(scene, n)
        self.exact = mw.render_samples(scene, n)
        # Per sample first, for the conditioning test; the pixel values are their means.
        # Whole grids: a film with a sampled border develops its pixels from the border too.
        scaled = {k: mw.render_samples(scene, n, offset_scale=k).grid for k in OFFSET_SCALES}
        zero, uncertainty = zero_offset(scaled)
        self.zero_offset = self.develop.pixels(zero)
        self.offset_uncertainty = self.develop.pixels(uncertainty)
        self.offset_effect = float(np.max(np.abs(self.zero_offset - self.exact.mean)))
        # Samples whose value is not a smooth function of the offset (compare's module doc).
        probes = {k: mw.render_samples(scene, n, offset_scale=k).grid
                  for k in CONDITIONING_SCALES}
        k3 = OFFSET_SCALES[-1]
        self.conditioning = compare.offset_conditioning(
            zero, scaled[k3], k3, probes, uncertainty, compare.image_scale(self.zero_offset),
            develop=None if self.develop.box else self.develop)
        del scaled, zero, uncertainty, probes
        # How far one flipped row or column of samples moves a pixel (compare_exact).
        self.flip_args = ({} if self.develop.box else
                          {"flip_weight": self.develop.flip_weight(),
                           "reach": self.develop.reach})
        self.labels, self.region_names = compare.regions_of(self.exact.first_hit,
                                                            self.exact.shape_names)
        repetitions = max(2, paths_per_pixel // (n * n))
        # Stochastic checks exist for box-filtered films only (mitsuba_whitted.render_samples).
        self.stochastic = (mw.render_samples(scene, n, repetitions, stochastic=True, seed=1)
                           if stochastic and self.develop.box else None)
        self.seconds = time.perf_counter() - t0
