"""refray against the reference images Mitsuba 3 ships with its own render tests.

Mitsuba's test-data repository (``mitsuba-data``) holds, under ``tests/scenes/<group>/``,
scenes with the reference images its render test compares against:
``refs/<name>_ref_rgb.exr`` (a path-traced mean over many samples) and ``_ref_rgb_var.exr``
(the per-sample variance). That test (``src/render/tests/test_renders.py``) renders a scene
with ``spp = 2·10⁶ // pixels`` and accepts it if, with both images converted to XYZ,

    z = |image − ref| · √(spp / max(var, 10⁻⁴)),   p = 2 (1 − Φ(z)),

``p`` exceeds the Šidák-corrected ``α = 1 − 0.99^(1/pixels)`` for at least 99.75 % of the
pixel-channels. This script renders every such scene with ``refray render --whitted`` at that
spp (rounded up to a square: refray traces N × N cell centres) and applies that very test to
refray's image, so a published scene refray renders is checked against a reference neither
refray nor its own validation produced.

    .venv/bin/python validation/published.py MITSUBA_DATA [--json OUT.json] [--refray BIN]
    .venv/bin/python validation/published.py MITSUBA_DATA --all

With ``--all`` it instead tries every scene file of the repository (test, documentation and
example scenes; XML files whose root is not ``<scene>`` are fragments for ``<include>`` and
skipped): each must either render (a 16 × 16 crop at 1 spp, so the whole scene is loaded and
built but little is traced) or be refused cleanly; it prints the count of each and the
refusals grouped by their cause.

Each scene ends in one of:

- ``match``: refray renders it and passes Mitsuba's test;
- ``refused``: refray declines it with an error naming file, line and element (an area light,
  a rough BSDF, a medium: what Whitted transport cannot compute exactly);
- ``environment``: refray renders it and differs, and an environment emitter (``constant``,
  ``envmap``) is in the scene: Mitsuba lights surfaces with it, refray shows it as a
  background only (documented in docs/design.md §1), so a difference is expected;
- ``MISMATCH``: refray renders it, has only point-like lights, and fails the test;
- ``CRASH``: refray exits other than by a clean refusal (a panic, a signal).

The exit status is non-zero if any scene is a ``MISMATCH`` or a ``CRASH``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import reference as ref

SAMPLE_BUDGET = 2_000_000  # Mitsuba's render test: samples per image
SIGNIFICANCE = 0.01
PASS_FRACTION = 0.9975
VAR_FLOOR = 1e-4
ENVIRONMENTS = {"constant", "envmap"}

_erfc = np.vectorize(math.erfc, otypes=[np.float64])


def read_xyz(path: Path) -> np.ndarray:
    """An RGB EXR converted to XYZ as Mitsuba's render test converts it."""
    mi = ref.mw.mi
    if mi.variant() is None:
        mi.set_variant("scalar_rgb")
    bmp = mi.Bitmap(str(path)).convert(mi.Bitmap.PixelFormat.XYZ, mi.Struct.Type.Float32, False)
    return np.array(bmp, dtype=np.float64)


def z_test(image: np.ndarray, spp: int, mean: np.ndarray, var: np.ndarray) -> dict:
    """Mitsuba's per-pixel z-test of ``image`` against the reference ``mean``/``var``."""
    z = np.abs(image - mean) * np.sqrt(spp / np.maximum(var, VAR_FLOOR))
    p = _erfc(z / math.sqrt(2.0))
    pixels = image.shape[0] * image.shape[1]
    alpha = 1.0 - (1.0 - SIGNIFICANCE) ** (1.0 / pixels)
    passing = int(np.count_nonzero(p > alpha))
    return {
        "pixels": pixels,
        "alpha": alpha,
        "passing_fraction": passing / p.size,
        "min_p": float(p.min()),
        "passes": passing / 3 >= PASS_FRACTION * pixels,
    }


def emitter_types(scene: Path) -> set[str]:
    """The emitter plugins a scene file and the fragments it includes name."""
    found, todo, seen = set(), [scene], set()
    while todo:
        f = todo.pop()
        if f in seen or not f.exists():
            continue
        seen.add(f)
        text = f.read_text(errors="replace")
        found |= set(re.findall(r'<emitter[^>]*\btype="([A-Za-z_]+)"', text))
        todo += [f.parent / m for m in re.findall(r'<include[^>]*filename="([^"]+)"', text)]
    return found


def check(binary: Path, scene: Path, work: Path) -> dict:
    name = scene.stem.rsplit("_", 1)[0]
    mean_path = scene.parent / "refs" / f"{name}_ref_rgb.exr"
    var_path = scene.parent / "refs" / f"{name}_ref_rgb_var.exr"
    row = {"scene": f"{scene.parent.name}/{scene.name}",
           "emitters": sorted(emitter_types(scene))}
    mean, var = read_xyz(mean_path), read_xyz(var_path)
    pixels = mean.shape[0] * mean.shape[1]
    spp = SAMPLE_BUDGET // pixels
    out = work / f"{scene.parent.name}-{scene.stem}.exr"
    cmd = [str(binary), "render", str(scene), "--whitted", "--spp", str(spp), "-o", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=scene.parent)
    if proc.returncode != 0:
        message = proc.stderr.strip().splitlines()[-1:] or [""]
        clean = proc.returncode in (1, 2) and message[0].startswith("error:")
        row.update(verdict="refused" if clean else "CRASH", message=message[0][:300],
                   exit=proc.returncode)
        return row
    row.update(z_test(read_xyz(out), spp, mean, var), spp=spp)
    if row["passes"]:
        row["verdict"] = "match"
    elif ENVIRONMENTS & set(row["emitters"]):
        row["verdict"] = "environment"
    else:
        row["verdict"] = "MISMATCH"
    return row


def refusal_cause(message: str) -> str:
    """The element a refusal names, e.g. ``<bsdf type="roughconductor">``, for grouping."""
    m = re.search(r"<(\w+)[^>]*?\btype=\"(\w+)\"", message)
    return f'<{m.group(1)} type="{m.group(2)}">' if m else message.split(": ", 2)[-1][:80]


def try_all(binary: Path, data: Path) -> int:
    """Every scene file of the repository renders a small crop or is refused cleanly."""
    scenes = sorted(p for p in data.rglob("*.xml")
                    if re.search(r"<scene\b", p.read_text(errors="replace")))
    rendered, refused, crashed = [], {}, []
    with tempfile.TemporaryDirectory() as tmp:
        for scene in scenes:
            out = Path(tmp) / "crop.exr"
            cmd = [str(binary), "render", str(scene), "--whitted", "--spp", "1",
                   "--crop", "0,0,16,16", "-o", str(out)]
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=scene.parent)
            last = (proc.stderr.strip().splitlines() or [""])[-1]
            if proc.returncode == 0:
                rendered.append(scene)
            elif proc.returncode in (1, 2) and last.startswith("error:"):
                refused.setdefault(refusal_cause(last), []).append(scene)
            else:
                crashed.append((scene, proc.returncode, last))
    print(f"{len(scenes)} scene files: {len(rendered)} render, "
          f"{sum(map(len, refused.values()))} refused, {len(crashed)} crash")
    for scene in rendered:
        print(f"  renders  {scene.relative_to(data)}")
    for cause, files in sorted(refused.items(), key=lambda kv: -len(kv[1])):
        print(f"  refused  {len(files):3}  {cause}  (e.g. {files[0].relative_to(data)})")
    for scene, code, last in crashed:
        print(f"  CRASH    {scene.relative_to(data)}: exit {code}: {last[:200]}")
    return 1 if crashed else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data", type=Path, help="a checkout of Mitsuba's mitsuba-data")
    parser.add_argument("--refray", type=Path, default=ref.DEFAULT_REFRAY)
    parser.add_argument("--json", type=Path, help="write the per-scene rows here")
    parser.add_argument("--all", action="store_true",
                        help="try every scene file: renders or is refused cleanly")
    args = parser.parse_args()
    if args.all:
        return try_all(args.refray, args.data)
    scenes = sorted(
        s for s in (args.data / "tests" / "scenes").glob("*/*.xml")
        if (s.parent / "refs" / f"{s.stem.rsplit('_', 1)[0]}_ref_rgb.exr").exists()
        and (s.parent / "refs" / f"{s.stem.rsplit('_', 1)[0]}_ref_rgb_var.exr").exists()
    )
    if not scenes:
        print(f"{args.data}: no tests/scenes/*/*.xml with refs/*_ref_rgb(_var).exr",
              file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for scene in scenes:
            row = check(args.refray, scene, Path(tmp))
            rows.append(row)
            detail = (f"{row['passing_fraction'] * 100:.2f} % of pixel-channels pass "
                      f"(need {PASS_FRACTION * 100} %), min p {row['min_p']:.2g}, spp {row['spp']}"
                      if "passes" in row else row.get("message", ""))
            print(f"{row['verdict']:>11}  {row['scene']}  [{', '.join(row['emitters'])}]  {detail}")
    counts = {v: sum(r["verdict"] == v for r in rows)
              for v in ("match", "refused", "environment", "MISMATCH", "CRASH")}
    print("summary: " + ", ".join(f"{n} {v}" for v, n in counts.items()))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 1 if counts["MISMATCH"] or counts["CRASH"] else 0


if __name__ == "__main__":
    sys.exit(main())
