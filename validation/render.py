"""Running the two renderers on one scene file, with the same parameter overrides.

This module owns how refray's command line and Mitsuba are invoked and how their images are
read: refray writes float32 linear RGB OpenEXR (``refray render SCENE -o OUT.exr --spp N
-D width=W -D height=H``), which is read back with Mitsuba's own ``Bitmap``; Mitsuba renders
the same XML through ``mi.load_file`` with the same ``$spp``/``$width``/``$height`` values.
Scene copies made for mutations get absolute mesh paths, so they can live anywhere.
"""

from __future__ import annotations

import os
import re
import subprocess
import time
from pathlib import Path

import numpy as np

import mitsuba_whitted as mw

REPO = Path(__file__).resolve().parent.parent
DEFAULT_REFRAY = REPO / "target" / "release" / "refray"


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


def read_exr(path: Path) -> np.ndarray:
    bmp = mw.mi.Bitmap(str(path))
    if bmp.component_format() != mw.mi.Struct.Type.Float32:
        raise ValueError(f"{path}: expected float32 EXR, found {bmp.component_format()}")
    return np.array(bmp, dtype=np.float64)[..., :3]


def render_refray(binary: Path, scene: Path, out_exr: Path, params: dict,
                  env: dict | None = None, extra_args: tuple = ()) -> tuple[np.ndarray, float]:
    """Render with refray's CLI; returns the image and the wall-clock time in seconds."""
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
    return read_exr(out_exr), seconds


def absolutise_paths(xml_text: str, scene_dir: Path) -> str:
    """Make relative ``filename`` values absolute, so a scene copy can live elsewhere."""
    def fix(m):
        value = m.group(2)
        if not os.path.isabs(value):
            value = str((scene_dir / value).resolve())
        return f'{m.group(1)}"{value}"'
    return re.sub(r'(<string\s+name="filename"\s+value=)"([^"]*)"', fix, xml_text)
