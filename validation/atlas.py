"""The stability atlas: where each of refray's method variants breaks, in one command.

Three parts, written to validation/report/atlas/ (tables as CSV and JSON, PNG plots, an HTML
page, and ``atlas.json`` with a one-line finding per method):

1. **Scale and translation sweep.** The seed room, the glass-torus mesh scene and the small
   room (a few metres) are scaled about the origin by s = 10^k (k = -4 ... 6) and, at s = 1,
   translated by 10^j (j = 0 ... 7) along a fixed oblique unit direction, and to UTM-like
   coordinates (easting 5e5, northing 5e6). Every position (camera origin and target, sphere
   centres, point lights) is moved, radii and near/far clip distances are scaled, shapes'
   ``to_world`` gets ``<scale>`` and ``<translate>`` appended (they compose in document order,
   each after the previous), and point light intensities are multiplied by s^2, so in exact
   arithmetic every transformed image equals the untransformed one. The reference is refray's
   default render of the untransformed scene (the image the validation suite checks against
   Mitsuba). Each transformed scene is rendered with the default methods and with variants:
   ``f32 world coordinates`` (``--anchor off``: every position rounded to f32 where it lies,
   as f32 renderers hold a scene, and as refray did before it anchored scenes), and the
   classic methods, each changing one method from that one: they run in f32 world coordinates
   too, so that they keep measuring what they are known for (a fixed offset's acne far from the
   origin, a scene-relative offset's failure under translation). The **Mitsuba** column renders
   the same translated scenes with Mitsuba 3 (``llvm_ad_rgb``, the validation's Whitted
   integrator, its own offsets) and judges them against Mitsuba's untranslated render by the
   same rule. A pixel is wrong where any channel has
   |delta| > 1e-2 * ref + 1e-3 * S (S = the reference's bright level, ``compare.image_scale``,
   as in the validation's tolerances), *darker* (acne,
   lost light: self-shadowing, missing hits) or *brighter* (leaks: light or background seen
   through geometry) by the sign of its worst channel; RMSE is relative to S. Also counted:
   pixels off by more than 1e-3 relative (any channel, no absolute floor), the translation
   goal's metric (at most 0.2 % of pixels).
2. **Watertightness.** ``examples/watertight.rs`` shoots rays from inside closed meshes at
   several scales and translations and counts those that escape, per triangle test.
3. **Fresnel.** ``fresnel_curves.py`` (Schlick vs exact, checked against Mitsuba).

Usage:  .venv/bin/python validation/atlas.py [--quick] [--replot]
(20 minutes on 2 cores under a load average of 12, half of it the watertightness census;
--quick, with every other scale and the translations 1, 1e3, 1e5, 1e7 and UTM, 1.5 to 3 minutes
under that load)
Needs ``cargo build --release`` first (the script renders with target/release/refray).
"""

from __future__ import annotations

import argparse
import csv
import html
import io
import json
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import compare  # noqa: E402
import reference  # noqa: E402
from reference import read_exr  # noqa: E402

REPO = reference.REPO
OUT = REPO / "validation" / "report" / "atlas"
WORK = REPO / "validation" / "out" / "atlas"
REFRAY = reference.DEFAULT_REFRAY
SCENES = ("seed-room", "glass-torus", "small-room")
# A unit vector in f64 (0.48² + 0.6² + 0.64² = 1), oblique to every axis.
DIRECTION = np.array([0.48, 0.6, 0.64])
SCALE_EXPONENTS = list(range(-4, 7))
TRANSLATION_EXPONENTS = list(range(0, 8))
# UTM-like coordinates: easting 5e5, northing 5e6 (x, y), as GIS and radio scenes come.
UTM = np.array([5e5, 5e6, 0.0])
# (label, refray arguments). The classic methods change one method from "f32 world
# coordinates" (refray's methods without the anchor), where they are known to fail.
WORLD = ("--anchor", "off")
VARIANTS = (
    ("default", ()),
    ("f32 world coordinates", WORLD),
    ("fixed offset 1e-3", (*WORLD, "--offset", "fixed")),
    ("scene offset 1e-3", (*WORLD, "--offset", "scene:1e-3")),
    ("scene offset 1e-5", (*WORLD, "--offset", "scene:1e-5")),
    ("quadratic sphere", (*WORLD, "--sphere", "quadratic")),
    ("Möller–Trumbore", (*WORLD, "--triangle", "moller-trumbore")),
)
MITSUBA = "Mitsuba 3"
# The translations of --quick (refray and Mitsuba); "utm" is always included.
QUICK_TRANSLATION_EXPONENTS = (0, 3, 5, 7)
REL_TOL, ABS_TOL = 1e-2, 1e-3
GOAL_REL, GOAL_PERCENT = 1e-3, 0.2  # translation goal: <= 0.2 % of pixels beyond 1e-3 relative
BREAK_PERCENT = 1.0  # a variant "breaks" at a setting where more pixels than this are wrong


# ---------------------------------------------------------------------------------------------
# Transformed scenes

def _floats(s: str) -> list[float]:
    return [float(v) for v in s.replace(",", " ").split()]


def _fmt(v) -> str:
    return ", ".join(repr(float(x)) for x in v)


def _move_point(el: ET.Element, move) -> None:
    """A ``<point>`` given by x/y/z or value, moved."""
    if "value" in el.attrib:
        p = _floats(el.get("value"))
    else:
        p = [float(el.get(a, "0")) for a in "xyz"]
    for a in ("x", "y", "z", "value"):
        el.attrib.pop(a, None)
    el.set("value", _fmt(move(np.array(p))))


def _child(el: ET.Element, tag: str, name: str) -> ET.Element | None:
    return next((c for c in el if c.tag == tag and c.get("name") == name), None)


def _append_to_world(el: ET.Element, scale: float, t: np.ndarray) -> None:
    tf = _child(el, "transform", "to_world")
    if tf is None:
        tf = ET.SubElement(el, "transform", name="to_world")
    if scale != 1.0:
        ET.SubElement(tf, "scale", value=repr(scale))
    if np.any(t != 0):
        ET.SubElement(tf, "translate", value=_fmt(t))


def transformed_scene(src: Path, dst: Path, scale: float, t: np.ndarray) -> None:
    """Writes ``src`` scaled by ``scale`` about the origin, then translated by ``t``."""
    tree = ET.parse(src)
    root = tree.getroot()
    move = lambda p: p * scale + t  # noqa: E731
    for el in root.iter("string"):
        if el.get("name") == "filename" and not os.path.isabs(el.get("value")):
            el.set("value", str((src.parent / el.get("value")).resolve()))
    for sensor in root.iter("sensor"):
        tf = _child(sensor, "transform", "to_world")
        ops = list(tf) if tf is not None else []
        if [op.tag for op in ops] != ["lookat"]:
            raise ValueError(f"{src}: the sensor's to_world must be a single lookat")
        for key in ("origin", "target"):
            ops[0].set(key, _fmt(move(np.array(_floats(ops[0].get(key))))))
        for name, default in (("near_clip", 1e-2), ("far_clip", 1e4)):
            el = _child(sensor, "float", name)
            if el is None:
                el = ET.SubElement(sensor, "float", name=name, value=repr(default))
            el.set("value", repr(float(el.get("value")) * scale))
    for shape in root.iter("shape"):
        center, radius = _child(shape, "point", "center"), _child(shape, "float", "radius")
        if shape.get("type") == "sphere" and _child(shape, "transform", "to_world") is None:
            if center is None:
                center = ET.SubElement(shape, "point", name="center", value="0, 0, 0")
            _move_point(center, move)
            if radius is None:
                radius = ET.SubElement(shape, "float", name="radius", value="1")
            radius.set("value", repr(float(radius.get("value")) * scale))
        else:
            _append_to_world(shape, scale, t)
    for em in root.iter("emitter"):
        if em.get("type") != "point":
            continue
        pos = _child(em, "point", "position")
        if pos is not None:
            _move_point(pos, move)
        else:
            _append_to_world(em, scale, t)
        for tag in ("rgb", "float"):
            el = _child(em, tag, "intensity")
            if el is not None:
                el.set("value", _fmt(np.array(_floats(el.get("value"))) * scale**2))
    dst.parent.mkdir(parents=True, exist_ok=True)
    tree.write(dst, encoding="unicode")


def _to_world_matrix(tf: ET.Element | None) -> np.ndarray:
    """A ``to_world`` of translate / scale / rotate / matrix operations, composed in document
    order (each after the previous), as refray and Mitsuba compose it."""
    m = np.eye(4)
    for op in (tf if tf is not None else []):
        step = np.eye(4)
        xyz = (_floats(op.get("value")) if "value" in op.attrib
               else [float(op.get(a, "0")) for a in "xyz"])
        if op.tag == "translate":
            step[:3, 3] = xyz
        elif op.tag == "scale":
            v = (_floats(op.get("value")) if "value" in op.attrib
                 else [float(op.get(a, "1")) for a in "xyz"])
            step[:3, :3] = np.diag(v * 3 if len(v) == 1 else v)
        elif op.tag == "rotate":
            axis = np.array([float(op.get(a, "0")) for a in "xyz"])
            axis /= np.linalg.norm(axis)
            a = np.radians(float(op.get("angle")))
            k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]],
                          [-axis[1], axis[0], 0]])
            step[:3, :3] = np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k
        elif op.tag == "matrix":
            v = _floats(op.get("value"))
            if len(v) == 9:
                step[:3, :3] = np.reshape(v, (3, 3))
            else:
                step = np.reshape(v, (4, 4))
        else:
            raise ValueError(f"unsupported to_world operation <{op.tag}>")
        m = step @ m
    return m


def quantized_scene(src: Path, dst: Path, t: np.ndarray) -> None:
    """Writes ``src`` with every position p replaced by fl32(p + t) - t: the scene exactly as
    f32 holds it once translated by ``t``, moved back to the origin. Rendering it (where f32
    is fine-grained again) shows what translating by ``t`` does to the scene itself, whatever
    the ray tracing methods; rendering the translated scene and comparing against it shows
    what the methods add."""
    def q(p):
        p = np.asarray(p, dtype=np.float64)
        return (p + t).astype(np.float32).astype(np.float64) - t
    tree = ET.parse(src)
    root = tree.getroot()
    for sensor in root.iter("sensor"):
        look = _child(sensor, "transform", "to_world")[0]
        o, g = np.array(_floats(look.get("origin"))), np.array(_floats(look.get("target")))
        look.set("origin", _fmt(q(o)))
        look.set("target", _fmt(g + (q(o) - o)))
    for em in root.iter("emitter"):
        pos = _child(em, "point", "position")
        if pos is not None:
            _move_point(pos, q)
    for n, shape in enumerate(root.iter("shape")):
        tf = _child(shape, "transform", "to_world")
        if shape.get("type") == "sphere" and tf is None:
            _move_point(_child(shape, "point", "center"), q)
            continue
        m = _to_world_matrix(tf)
        if tf is not None:
            shape.remove(tf)
        new = ET.SubElement(shape, "transform", name="to_world")
        if shape.get("type") == "rectangle":
            c = {(x, y): q(m[:3, :3] @ [x, y, 0] + m[:3, 3]) for x in (-1, 1) for y in (-1, 1)}
            fit = np.eye(4)
            fit[:3, 0] = (c[1, -1] - c[-1, -1]) / 2
            fit[:3, 1] = (c[-1, 1] - c[-1, -1]) / 2
            fit[:3, 2] = m[:3, 2]
            fit[:3, 3] = c[-1, -1] + fit[:3, 0] + fit[:3, 1]
            ET.SubElement(new, "matrix", value=" ".join(repr(float(v)) for v in fit.ravel()))
        elif shape.get("type") == "obj":
            shape.remove(new)
            fn = next(el for el in shape.iter("string") if el.get("name") == "filename")
            lines = []
            normal_m = np.linalg.inv(m[:3, :3]).T
            for line in Path(fn.get("value")).read_text().splitlines():
                w = line.split()
                if w and w[0] == "v":
                    lines.append("v " + " ".join(repr(float(v)) for v in q(
                        m[:3, :3] @ np.array(w[1:4], dtype=float) + m[:3, 3])))
                elif w and w[0] == "vn":
                    nv = normal_m @ np.array(w[1:4], dtype=float)
                    lines.append("vn " + " ".join(repr(float(v)) for v in nv / np.linalg.norm(nv)))
                else:
                    lines.append(line)
            obj = dst.parent / f"mesh{n}.obj"
            obj.parent.mkdir(parents=True, exist_ok=True)
            obj.write_text("\n".join(lines) + "\n")
            fn.set("value", str(obj.resolve()))
        else:
            raise ValueError(f"{src}: cannot quantize a {shape.get('type')} with a to_world")
    dst.parent.mkdir(parents=True, exist_ok=True)
    tree.write(dst, encoding="unicode")


def settings(quick: bool = False) -> list[dict]:
    """The sweep: scales about the origin, then translations at scale 1 (``quick``: every
    other scale and the translations of QUICK_TRANSLATION_EXPONENTS)."""
    scales = SCALE_EXPONENTS[::2] if quick else SCALE_EXPONENTS
    shifts = QUICK_TRANSLATION_EXPONENTS if quick else TRANSLATION_EXPONENTS
    out = [{"sweep": "scale", "exponent": k, "scale": 10.0**k, "distance": 0.0,
            "name": f"s1e{k}"} for k in scales]
    out += [{"sweep": "translation", "exponent": j, "scale": 1.0, "distance": 10.0**j,
             "t": list(DIRECTION * 10.0**j), "name": f"t1e{j}"} for j in shifts]
    out += [{"sweep": "utm", "exponent": round(float(np.log10(np.linalg.norm(UTM))), 2),
             "scale": 1.0, "distance": float(np.linalg.norm(UTM)), "t": list(UTM),
             "name": "utm"}]
    for st in out:
        st.setdefault("t", [0.0, 0.0, 0.0])
    return out


# ---------------------------------------------------------------------------------------------
# Rendering and judging

def render(scene: Path, out: Path, size: tuple, spp: int, args=()) -> float:
    """refray's render of ``scene`` at ``size`` and ``spp``; its wall-clock time in seconds."""
    params = {"spp": spp, "width": size[0], "height": size[1]}
    return reference.run_refray(REFRAY, scene, out, params, extra_args=tuple(args))


def judge(img: np.ndarray, ref: np.ndarray, s: float) -> dict:
    finite = np.isfinite(img).all(-1)
    img = np.where(np.isfinite(img), img, 0.0)
    d = img - ref
    tol = REL_TOL * np.abs(ref) + ABS_TOL * s
    ratio = np.abs(d) / tol
    wrong = (ratio > 1).any(-1) | ~finite
    worst = np.take_along_axis(d, ratio.argmax(-1)[..., None], -1)[..., 0]
    n = wrong.size
    goal_off = (np.abs(d) > GOAL_REL * np.abs(ref)).any(-1) | ~finite
    return {"wrong_pct": 100 * wrong.sum() / n,
            "off_1e3_pct": 100 * goal_off.sum() / n,
            "darker_pct": 100 * (wrong & (worst < 0)).sum() / n,
            "brighter_pct": 100 * (wrong & (worst > 0)).sum() / n,
            "nonfinite_px": int((~finite).sum()),
            "rmse_rel": float(np.sqrt(np.mean(d**2)) / s)}


def wrong_map(img: np.ndarray, ref: np.ndarray, s: float) -> np.ndarray:
    """Black where right, orange where darker, cyan where brighter."""
    d = img - ref
    tol = REL_TOL * np.abs(ref) + ABS_TOL * s
    ratio = np.abs(d) / tol
    worst = np.take_along_axis(d, ratio.argmax(-1)[..., None], -1)[..., 0]
    wrong = (ratio > 1).any(-1)
    out = np.zeros_like(img)
    out[wrong & (worst < 0)] = (1.0, 0.45, 0.0)
    out[wrong & (worst >= 0)] = (0.0, 0.85, 1.0)
    return out


def mitsuba_render(scene: Path, size: tuple, spp: int) -> np.ndarray:
    """Mitsuba 3's render of ``scene`` (its film and sampler, the validation's Whitted
    integrator, its own ray offsets)."""
    params = {"spp": spp, "width": size[0], "height": size[1]}
    return reference.render_mitsuba_film(reference.load_mitsuba(scene, params))


def mitsuba_sweep(size, spp, quick: bool) -> list[dict]:
    """Mitsuba on the translated scenes, each against Mitsuba's untranslated render."""
    import mitsuba_whitted as mw
    mw.select_variant()
    rows = []
    for scene in SCENES:
        absolute = WORK / scene / "s1e0" / "absolute.xml"
        ref = mitsuba_render(absolute, size, spp)
        s = compare.image_scale(ref)
        for st in settings(quick):
            if st["sweep"] == "scale":
                continue
            t0 = time.perf_counter()
            img = mitsuba_render(WORK / scene / st["name"] / "scene.xml", size, spp)
            rows.append({"scene": scene, **st, "variant": MITSUBA, **judge(img, ref, s),
                         "seconds": round(time.perf_counter() - t0, 3)})
            print(f"{scene} {st['name']}: Mitsuba {rows[-1]['wrong_pct']:.2f}% "
                  f"({rows[-1]['off_1e3_pct']:.2f}% beyond 1e-3)", flush=True)
    return rows


def sweep(size, spp, quick: bool) -> list[dict]:
    rows = []
    for scene in SCENES:
        src = REPO / "scenes" / f"{scene}.xml"
        ref_path = WORK / scene / "reference.exr"
        render(src, ref_path, size, spp)
        ref = read_exr(ref_path)
        s = compare.image_scale(ref)
        for st in settings(quick):
            xml = WORK / scene / st["name"] / "scene.xml"
            absolute = WORK / scene / st["name"] / "absolute.xml"
            transformed_scene(src, absolute, 1.0, np.zeros(3))
            transformed_scene(absolute, xml, st["scale"], np.array(st["t"]))
            qref = None
            if st["distance"] > 0:
                qxml = WORK / scene / st["name"] / "quantized" / "scene.xml"
                quantized_scene(absolute, qxml, np.array(st["t"]))
                render(qxml, qxml.with_suffix(".exr"), size, spp)
                qref = read_exr(qxml.with_suffix(".exr"))
                input_effect = judge(qref, ref, s)
            for label, args in VARIANTS:
                exr = WORK / scene / st["name"] / f"{slug(label)}.exr"
                seconds = render(xml, exr, size, spp, args)
                img = read_exr(exr)
                m = judge(img, ref, s)
                if qref is not None:
                    # Against the scene as f32 holds it: what the method adds to the input's
                    # own rounding.
                    m["vs_quantized_wrong_pct"] = judge(img, qref, s)["wrong_pct"]
                    m["quantized_input_wrong_pct"] = input_effect["wrong_pct"]
                rows.append({"scene": scene, **st, "variant": label, **m,
                             "seconds": round(seconds, 3), "exr": str(exr.relative_to(REPO))})
            print(f"{scene} {st['name']}: " + ", ".join(
                f"{r['variant']} {r['wrong_pct']:.2f}%"
                + (f" ({r['vs_quantized_wrong_pct']:.2f}% vs f32 input)" if qref is not None
                   else "") for r in rows[-len(VARIANTS):]), flush=True)
    return rows


def slug(label: str) -> str:
    return label.lower().replace(" ", "-").replace("ö", "o").replace("–", "-")


# ---------------------------------------------------------------------------------------------
# Watertightness

def watertight(rays: int) -> list[dict]:
    base = ["cargo", "run", "--release", "--quiet"]
    for features in (["--features", "embree"], []):
        proc = subprocess.run([*base, *features, "--example", "watertight", "--",
                               "--rays", str(rays)], cwd=REPO, capture_output=True, text=True)
        if proc.returncode == 0:
            break
        print(f"watertight example failed with {features or 'no features'}:\n"
              f"{proc.stderr[-1500:]}", file=sys.stderr)
    else:
        raise RuntimeError("examples/watertight.rs failed")
    rows = list(csv.DictReader(io.StringIO(proc.stdout)))
    for r in rows:
        for k in ("triangles", "rays"):
            r[k] = int(r[k])
        for k in ("scale", "translation"):
            r[k] = float(r[k])
        for k in ("watertight", "moller_trumbore", "embree"):
            r[k] = int(r[k]) if r[k] != "" else None
    return rows


# ---------------------------------------------------------------------------------------------
# Findings

def _ranges(points: list[tuple[int, float]], unit: str) -> str:
    """Describes where values exceed BREAK_PERCENT: '≤ 1e-2', '≥ 1e4', or a list."""
    bad = [k for k, v in points if v > BREAK_PERCENT]
    ks = [k for k, _ in points]
    if not bad:
        return ""
    if bad == ks:
        return f"every {unit}"
    parts, run = [], [bad[0]]
    for k in bad[1:]:
        if k == run[-1] + 1:
            run.append(k)
        else:
            parts.append(run)
            run = [k]
    parts.append(run)
    out = []
    for r in parts:
        if r[0] == ks[0] and len(r) > 1:
            out.append(f"{unit} ≤ 1e{r[-1]}")
        elif r[-1] == ks[-1] and len(r) > 1:
            out.append(f"{unit} ≥ 1e{r[0]}")
        elif len(r) == 1:
            out.append(f"{unit} 1e{r[0]}")
        else:
            out.append(f"{unit} 1e{r[0]} … 1e{r[-1]}")
    return ", ".join(out)


def _kind(r: dict) -> str:
    if r["darker_pct"] >= 2 * r["brighter_pct"]:
        return "darker: acne / lost light"
    if r["brighter_pct"] >= 2 * r["darker_pct"]:
        return "brighter: leaks"
    return "darker and brighter"


def findings(rows: list[dict], census: list[dict]) -> dict:
    """One line per method: where the default is off the exact image (and how much of that the
    f32-rounded input explains), and where each variant is worse than the default."""
    out = {}
    for label, _ in VARIANTS:
        parts = []
        for scene in SCENES:
            bits = []
            for sw, unit in (("scale", "scale"), ("translation", "translation")):
                sel = [r for r in rows if r["scene"] == scene and r["variant"] == label
                       and r["sweep"] == sw]
                if label == "default":
                    where = _ranges([(r["exponent"], r["wrong_pct"]) for r in sel], unit)
                    if where:
                        bad = [r for r in sel if r["wrong_pct"] > BREAK_PERCENT]
                        vals = " / ".join(f"{r['wrong_pct']:.1f}" for r in bad)
                        exps = " / ".join(f"1e{r['exponent']}" for r in bad)
                        bits.append(f"{vals} % wrong at {unit} {exps}" + (
                            " (the f32-rounded input alone: " + " / ".join(
                                f"{r['quantized_input_wrong_pct']:.1f}" for r in bad) + " %)"
                            if "quantized_input_wrong_pct" in bad[0] else ""))
                    continue
                where = _ranges([(r["exponent"], excess(rows, r)) for r in sel], unit)
                if where:
                    w = max(sel, key=lambda r: excess(rows, r))
                    bits.append(f"{where} (worst {w['wrong_pct']:.1f} % wrong, default "
                                f"{default_of(rows, w)['wrong_pct']:.1f} %, at {unit} "
                                f"1e{w['exponent']}; {_kind(w)})")
            sel = [r for r in rows if r["scene"] == scene and r["variant"] == label]
            if not bits and label == "default":
                bits.append(f"≤ {max(r['wrong_pct'] for r in sel):.2f} % wrong pixels at every "
                            "scale and translation")
            elif not bits and label == "quadratic sphere" and 'type="sphere"' not in (
                    REPO / "scenes" / f"{scene}.xml").read_text():
                bits.append("no spheres")
            elif not bits:
                bits.append(f"never more than {BREAK_PERCENT:g} % worse than the default (at "
                            f"most +{max(excess(rows, r) for r in sel):.2f} %)")
            elif label != "default":
                bits[0] = f"> {BREAK_PERCENT:g} % more wrong pixels than the default at " + bits[0]
            parts.append(f"{scene}: " + "; ".join(bits))
        out[label] = f"{label}: " + " | ".join(parts)
    for label in ("default", "f32 world coordinates", MITSUBA):
        out[f"goal: {label}"] = goal_line(rows, label)
    if census:
        def per_million(key, aim=None):
            sel = [r for r in census if (aim is None or r["aim"] == aim)]
            n = sum(r["rays"] for r in sel)
            e = sum(r[key] for r in sel if r[key] is not None)
            return e, n, 1e6 * e / n
        total = per_million("watertight")
        line = (f"watertight triangles: {total[0]} escapes in {total[1]:,} rays from inside "
                f"closed meshes (scales 1e-3 … 1e3, translations to 1e5)")
        out["watertight"] = line
        mt = [per_million("moller_trumbore", a) for a in ("uniform", "vertex", "edge")]
        out["Möller–Trumbore (census)"] = (
            "Möller–Trumbore: escapes per million rays: "
            f"{mt[0][2]:.1f} uniform, {mt[1][2]:.0f} aimed at vertices, "
            f"{mt[2][2]:.0f} aimed at shared edges")
        if any(r["embree"] is not None for r in census):
            em = [per_million("embree", a) for a in ("uniform", "vertex", "edge")]
            out["Embree"] = (
                "Embree 3 (robust mode): escapes per million rays: "
                f"{em[0][2]:.1f} uniform, {em[1][2]:.0f} aimed at vertices, "
                f"{em[2][2]:.0f} aimed at shared edges")
    return out


def goal_line(rows: list[dict], label: str) -> str:
    """Where ``label`` meets the translation goal (at most GOAL_PERCENT % of pixels beyond
    GOAL_REL relative), per scene: the largest translation it holds to and the UTM point."""
    parts = []
    for scene in SCENES:
        sel = sorted((r for r in rows if r["scene"] == scene and r["variant"] == label
                      and r["sweep"] == "translation"), key=lambda r: r["exponent"])
        utm = next((r for r in rows if r["scene"] == scene and r["variant"] == label
                    and r["sweep"] == "utm"), None)
        if not sel:
            continue
        bad = [r for r in sel if r["off_1e3_pct"] > GOAL_PERCENT]
        if not bad:
            where = (f"within it up to 1e{sel[-1]['exponent']} (at most "
                     f"{max(r['off_1e3_pct'] for r in sel):.2f} %)")
        else:
            where = (f"beyond it from 1e{bad[0]['exponent']} ({bad[0]['off_1e3_pct']:.1f} %; "
                     + ", ".join(f"1e{r['exponent']}: {r['off_1e3_pct']:.1f} %" for r in bad[1:])
                     + ")").replace("; )", ")")
        if utm is not None:
            where += f"; UTM (5e5, 5e6, 0): {utm['off_1e3_pct']:.2f} %"
        parts.append(f"{scene}: {where}")
    return (f"{label}, translated (goal: ≤ {GOAL_PERCENT:g} % of pixels beyond "
            f"{GOAL_REL:g} relative of its own untranslated image): " + " | ".join(parts))


# ---------------------------------------------------------------------------------------------
# Plots and pages

def plot_sweeps(rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, len(SCENES), figsize=(6 * len(SCENES), 8.5), sharey=True)
    for col, scene in enumerate(SCENES):
        for row, (sw, xlabel) in enumerate((("scale", "log10 scale factor s"),
                                            ("translation", "log10 translation distance"))):
            ax = axes[row, col]
            for i, (label, _) in enumerate(VARIANTS):
                sel = [r for r in rows if r["scene"] == scene and r["variant"] == label
                       and r["sweep"] == sw]
                ax.plot([r["exponent"] for r in sel], [r["wrong_pct"] for r in sel],
                        marker="os^v<>ph"[i], lw=2.5 if label == "default" else 1.2,
                        color="k" if label == "default" else None, label=label,
                        ms=4, alpha=0.9, zorder=5 if label == "default" else 2)
            if sw == "translation":
                sel = [r for r in rows if r["scene"] == scene and r["variant"] == MITSUBA
                       and r["sweep"] == sw]
                if sel:
                    ax.plot([r["exponent"] for r in sel], [r["wrong_pct"] for r in sel],
                            color="crimson", lw=2, ls="-.", marker="D", ms=4, label=MITSUBA)
                for label, color, marker in (("default", "k", "*"),
                                             ("f32 world coordinates", "C0", "*"),
                                             (MITSUBA, "crimson", "*")):
                    u = [r for r in rows if r["scene"] == scene and r["variant"] == label
                         and r["sweep"] == "utm"]
                    if u:
                        ax.plot([u[0]["exponent"]], [u[0]["wrong_pct"]], marker=marker, ms=11,
                                color=color, ls="none", mec="w",
                                label=f"{label} at UTM (5e5, 5e6, 0)")
                sel = [r for r in rows if r["scene"] == scene and r["variant"] == "default"
                       and r["sweep"] == sw and "quantized_input_wrong_pct" in r]
                ax.plot([r["exponent"] for r in sel],
                        [r["quantized_input_wrong_pct"] for r in sel], color="grey", ls="--",
                        lw=1.5, label="the input rounded to f32 in world coordinates alone "
                                      "(rendered at the origin)")
            ax.set_yscale("symlog", linthresh=0.1)
            ax.set_ylim(0, 100)
            ax.axhline(BREAK_PERCENT, color="grey", lw=0.6, ls=":")
            ax.set_title(f"{scene}: {sw}")
            ax.set_xlabel(xlabel)
            ax.set_ylabel("wrong pixels (%)")
            ax.grid(alpha=0.3)
    handles, labels = axes[1, -1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8)
    fig.suptitle("Stability atlas: pixels off the untransformed reference by > 1 % "
                 "(+1e-3 of the bright level)", fontsize=11)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path, dpi=100)
    plt.close(fig)


def default_of(rows: list[dict], r: dict) -> dict:
    """The default variant's row at the same scene and setting as ``r``."""
    return next(d for d in rows if d["scene"] == r["scene"] and d["name"] == r["name"]
                and d["variant"] == "default")


def excess(rows: list[dict], r: dict) -> float:
    """How many more pixels (percentage points) ``r`` gets wrong than the default does."""
    return r["wrong_pct"] - default_of(rows, r)["wrong_pct"]


def plot_strip(rows: list[dict], path: Path) -> list[dict]:
    """Reference, variant, default at the same setting, and the variant's wrong-pixel map, for
    the worst setting of every variant and for the fixed offset's two classic failures."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from report import srgb
    picks = []
    for label, _ in VARIANTS[1:]:
        sel = [r for r in rows if r["variant"] == label]
        w = max(sel, key=lambda r: excess(rows, r))
        if excess(rows, w) > BREAK_PERCENT:
            picks.append(w)
    for name in ("s1e-3", "t1e5"):
        picks += [r for r in rows if r["variant"] == "fixed offset 1e-3" and r["name"] == name
                  and r["scene"] == "seed-room"]
    picks += [max((r for r in rows if r["variant"] == "default"),
                  key=lambda r: r["wrong_pct"])]
    seen, unique = set(), []
    for p in picks:
        key = (p["scene"], p["name"], p["variant"])
        if key not in seen:
            seen.add(key)
            unique.append(p)
    fig, axes = plt.subplots(len(unique), 4, figsize=(12, 2.1 * len(unique)), squeeze=False)
    for i, p in enumerate(unique):
        ref = read_exr(WORK / p["scene"] / "reference.exr")
        s = compare.image_scale(ref)
        show = 0.9 / float(np.percentile(ref, 98))  # the seed room's lights would hide the room
        img = read_exr(REPO / p["exr"])
        default = next(r for r in rows if r["scene"] == p["scene"] and r["name"] == p["name"]
                       and r["variant"] == "default")
        dimg = read_exr(REPO / default["exr"])
        if p["variant"] == "default" and "quantized_input_wrong_pct" in p:
            qimg = read_exr(WORK / p["scene"] / p["name"] / "quantized" / "scene.exr")
        where = (f"scale 1e{p['exponent']}" if p["sweep"] == "scale"
                 else "at UTM (5e5, 5e6, 0)" if p["sweep"] == "utm"
                 else f"translated 1e{p['exponent']}")
        panels = ((srgb(ref * show), f"{p['scene']}: reference"),
                  (srgb(img * show), f"{p['variant']}, {where}: {p['wrong_pct']:.1f} %"),
                  (srgb(dimg * show), f"default, {where}: {default['wrong_pct']:.2f} %")
                  if p["variant"] != "default" or "quantized_input_wrong_pct" not in p else
                  (srgb(qimg * show), f"f32-rounded input, at the origin: "
                                      f"{p['quantized_input_wrong_pct']:.1f} %"),
                  (wrong_map(img, ref, s), "wrong: orange darker, cyan brighter"))
        for ax, (im, title) in zip(axes[i], panels):
            ax.imshow(im, interpolation="nearest")
            ax.set_title(title, fontsize=8)
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return [{k: p[k] for k in ("scene", "name", "variant", "wrong_pct")} for p in unique]


def plot_watertight(census: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    methods = [("watertight", "watertight"), ("moller_trumbore", "Möller–Trumbore")]
    if any(r["embree"] is not None for r in census):
        methods.append(("embree", "Embree 3 (robust)"))
    aims = ("uniform", "vertex", "edge")
    meshes = sorted({r["mesh"] for r in census}, reverse=True)
    fig, axes = plt.subplots(1, len(meshes), figsize=(13, 4.8), squeeze=False, sharey=True)
    for ax, mesh in zip(axes[0], meshes):
        sel = [r for r in census if r["mesh"] == mesh]
        places = list(dict.fromkeys((r["scale"], r["translation"]) for r in sel))
        labels = [f"s {s:g}" + (f"\n+{t:g}" if t else "") for s, t in places]
        width = 0.8 / (len(methods) * len(aims))
        for mi_, (key, mname) in enumerate(methods):
            for ai, aim in enumerate(aims):
                vals = []
                for pl in places:
                    r = next(r for r in sel if (r["scale"], r["translation"]) == pl
                             and r["aim"] == aim)
                    vals.append(1e6 * r[key] / r["rays"])
                x = np.arange(len(places)) + (mi_ * len(aims) + ai - 4) * width
                ax.bar(x, np.maximum(vals, 0.05), width, label=f"{mname}, {aim}",
                       color=f"C{mi_}", alpha=(0.45, 0.7, 1.0)[ai])
        ax.set_xticks(np.arange(len(places)), labels, fontsize=8)
        ax.set_yscale("log")
        ax.set_ylim(0.05, 2e5)
        ax.set_title(f"{mesh} ({sel[0]['triangles']} triangles), {sel[0]['rays'] * 2:,} "
                     "rays per placement", fontsize=9)
        ax.set_ylabel("escapes per million rays")
        ax.grid(alpha=0.3, axis="y")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, ncol=len(methods), loc="lower center")
    fig.suptitle("Rays from inside closed meshes that hit nothing (no bar: none)", fontsize=10)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_tables(rows, census) -> None:
    keys = ["scene", "sweep", "exponent", "scale", "distance", "variant", "wrong_pct",
            "darker_pct", "brighter_pct", "off_1e3_pct", "nonfinite_px", "rmse_rel", "seconds"]
    with open(OUT / "sweep.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys)
        for r in rows:
            w.writerow([f"{r[k]:.4g}" if isinstance(r[k], float) else r[k] for k in keys])
    if census:
        with open(OUT / "watertight.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(census[0]))
            w.writeheader()
            w.writerows(census)


def sweep_table_html(rows: list[dict], scene: str, sweep_name: str) -> str:
    sweeps = ("translation", "utm") if sweep_name == "translation" else (sweep_name,)
    sel = [r for r in rows if r["scene"] == scene and r["sweep"] in sweeps]
    exps = list(dict.fromkeys(r["name"] for r in sel if r["variant"] == "default"))
    head = "".join(f"<th>{k[1:] if k != 'utm' else 'UTM'}</th>" for k in exps)
    out = [f"<h3>{scene}: {sweep_name}</h3><p>wrong pixels % (darker / brighter); for "
           "translations also against the scene as f32 holds it once translated (moved back "
           "to the origin and rendered with the default methods), and that scene's own "
           "difference from the exact one; in brackets, pixels beyond 1e-3 relative (the "
           "translation goal: at most 0.2 %)</p>"
           f"<table><tr><th>variant</th>{head}</tr>"]
    labels = [label for label, _ in VARIANTS] + (
        [MITSUBA] if any(r["variant"] == MITSUBA for r in sel) else [])
    for label in labels:
        cells = []
        for k in exps:
            r = next((r for r in sel if r["variant"] == label and r["name"] == k), None)
            if r is None:
                cells.append("<td>–</td>")
                continue
            style = " style='background:#fdd'" if r["wrong_pct"] > BREAK_PERCENT else ""
            vs_q = (f"<br><small>vs f32 input {r['vs_quantized_wrong_pct']:.2f}</small>"
                    if "vs_quantized_wrong_pct" in r else "")
            goal = (f"<br><small>[{r['off_1e3_pct']:.2f}]</small>" if sweep_name ==
                    "translation" and "off_1e3_pct" in r else "")
            cells.append(f"<td{style}>{r['wrong_pct']:.2f}<br><small>{r['darker_pct']:.2f} / "
                         f"{r['brighter_pct']:.2f}</small>{vs_q}{goal}</td>")
        out.append(f"<tr><td>{html.escape(label)}</td>{''.join(cells)}</tr>")
    if sweep_name == "translation":
        cells = "".join(
            f"<td>{r.get('quantized_input_wrong_pct', 0.0):.2f}</td>"
            for k in exps for r in sel if r["variant"] == "default" and r["name"] == k)
        out.append(f"<tr><td>f32-rounded input alone</td>{cells}</tr>")
    out.append("</table>")
    return "\n".join(out)


def write_html(summary: dict, rows: list[dict], census: list[dict]) -> None:
    css = ("body{font-family:sans-serif;margin:1.5em;max-width:1300px}"
           "table{border-collapse:collapse;margin:.5em 0}"
           "td,th{border:1px solid #bbb;padding:2px 6px;font-size:85%;text-align:right}"
           "img{max-width:100%;border:1px solid #888}")
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>refray stability atlas"
             f"</title><style>{css}</style></head><body><h1>refray stability atlas</h1>",
             f"<p>{html.escape(summary['method'])}</p><h2>Findings</h2><ul>"]
    parts += [f"<li>{html.escape(line)}</li>" for line in summary["findings"].values()]
    parts.append("</ul><h2>Scale and translation sweep</h2><img src='sweeps.png'>"
                 "<h3>Worst cases</h3><img src='strip.png'>")
    for scene in SCENES:
        for sw in ("scale", "translation"):
            parts.append(sweep_table_html(rows, scene, sw))
    if census:
        parts.append("<h2>Watertightness</h2><img src='watertight.png'><table><tr>"
                     + "".join(f"<th>{k}</th>" for k in census[0]) + "</tr>")
        for r in census:
            parts.append("<tr>" + "".join(f"<td>{'' if v is None else v}</td>"
                                          for v in r.values()) + "</tr>")
        parts.append("</table>")
    if (OUT / "fresnel.png").exists():
        parts.append("<h2>Fresnel: Schlick vs exact</h2><img src='fresnel.png'>")
    parts.append(f"<p>Tables: sweep.csv, watertight.csv, fresnel.csv; atlas.json. Run time "
                 f"{summary['seconds']:.0f} s.</p></body></html>")
    (OUT / "index.html").write_text("\n".join(parts))


# ---------------------------------------------------------------------------------------------

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="smaller images, fewer settings and watertightness rays (1.5 to 3 minutes)")
    ap.add_argument("--no-watertight", action="store_true")
    ap.add_argument("--no-fresnel", action="store_true")
    ap.add_argument("--no-mitsuba", action="store_true",
                    help="skip the Mitsuba column (Mitsuba rendering the translated scenes)")
    ap.add_argument("--replot", action="store_true",
                    help="redo tables, plots and findings from the last run's atlas.json")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    if not REFRAY.exists():
        print(f"{REFRAY.relative_to(REPO)} is missing: run cargo build --release first",
              file=sys.stderr)
        return 2
    size, spp, rays = ((120, 80), 1, 500_000) if a.quick else ((240, 160), 4, 4_000_000)
    OUT.mkdir(parents=True, exist_ok=True)
    if a.replot:
        last = json.loads((OUT / "atlas.json").read_text())
        rows, census, fresnel_ok = last["sweep"], last["watertight"], last[
            "fresnel_agrees_with_mitsuba"]
        size, spp, a.quick = (last["width"], last["height"]), last["spp"], last["quick"]
        rays, t0 = last["watertight_rays_per_placement"], t0 - last["seconds"]
        parts = last.get("part_seconds", {})
    else:
        rows = sweep(size, spp, a.quick)
        parts = {"sweep": time.perf_counter() - t0}
        if not a.no_mitsuba:
            rows += mitsuba_sweep(size, spp, a.quick)
            parts["mitsuba"] = time.perf_counter() - t0 - sum(parts.values())
        census = [] if a.no_watertight else watertight(rays)
        parts["watertight"] = time.perf_counter() - t0 - sum(parts.values())
        fresnel_ok = None
        if not a.no_fresnel:
            import fresnel_curves
            fresnel_ok = fresnel_curves.main() == 0
        parts["fresnel"] = time.perf_counter() - t0 - sum(parts.values())
    write_tables(rows, census)
    plot_sweeps(rows, OUT / "sweeps.png")
    strip = plot_strip(rows, OUT / "strip.png")
    if census:
        plot_watertight(census, OUT / "watertight.png")
    lines = findings(rows, census)
    if fresnel_ok is not None:
        fj = json.loads((OUT / "fresnel.json").read_text())
        worst = max(fj["curves"], key=lambda c: c["max_abs_error"])
        glass = next(c for c in fj["curves"] if c["curve"] == "glass outside")
        lines["Schlick Fresnel"] = (
            f"Schlick Fresnel: max |error| {worst['max_abs_error']:.3f} ({worst['curve']}, at "
            f"{worst['at_deg']:.1f}°); glass from outside {glass['max_abs_error']:.3f} at "
            f"{glass['at_deg']:.1f}°; refray's exact Fresnel matches Mitsuba's to "
            f"{fj['refray_exact_vs_mitsuba_max_abs']:.1e}")
    summary = {
        "quick": a.quick, "width": size[0], "height": size[1], "spp": spp,
        "watertight_rays_per_placement": rays if census else 0,
        "method": (f"{len(SCENES)} scenes at {size[0]}×{size[1]}, {spp} spp, scaled by 1e-4 … "
                   f"1e6 and translated by 1e0 … 1e7 along (0.48, 0.6, 0.64) and to UTM-like "
                   f"(5e5, 5e6, 0); reference: the "
                   f"default render of the untransformed scene; a pixel is wrong where any "
                   f"channel is off by more than {REL_TOL:g}·ref + {ABS_TOL:g}·S (S = the "
                   f"reference's bright level, its {compare.BRIGHT_PERCENTILE:g}th percentile of the "
                   f"per-pixel largest channel)."),
        "findings": lines, "strip": strip, "fresnel_agrees_with_mitsuba": fresnel_ok,
        "sweep": rows, "watertight": census,
        "part_seconds": parts, "seconds": time.perf_counter() - t0}
    write_html(summary, rows, census)
    (OUT / "atlas.json").write_text(json.dumps(summary, indent=1, default=float))
    print("\n".join(lines.values()))
    print(f"atlas: {OUT.relative_to(REPO)}/index.html in {summary['seconds']:.0f} s ("
          + ", ".join(f"{k} {v:.0f} s" for k, v in parts.items()) + ")")
    return 0


if __name__ == "__main__":
    sys.exit(main())
