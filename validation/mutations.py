"""Proof that validation can fail: deliberate errors, each of which must be caught.

This module owns the mutation suite. A mutation is applied to a *candidate* renderer and the
candidate's image is judged by the same checks as a normal run (``compare``: exact per pixel,
stochastic per pixel and per region) against the unmutated Mitsuba reference. A mutation is
caught when at least one of its scenes fails. The table also shows whether Mitsuba's own
render-test rule (99.75 % of pixels pass a Sidak z-test) alone would have caught it.

How each error is made, without touching a renderer's normal code paths:

- scene edits (any candidate): ``glass_eta_1.52`` (every dielectric int_ior 1.5 -> 1.52),
  ``fov_wrong_axis`` (the fov measured on the other image axis), ``swap_eta_k`` (conductor
  eta and k exchanged), ``bitmap_not_srgb`` (every bitmap read ``raw``: 8-bit data not
  decoded from sRGB), ``bitmap_format_ignored`` (every bitmap's ``format`` dropped, so its
  texels are stored as ``auto``), ``uv_offset_after_scale`` (a version < 2.0 file's ``uoffset``/``uscale``
  and the like upgraded into a ``to_uv`` that scales before it offsets);
- an image edit (any candidate): ``shift_1px`` (the image moved one pixel to the right);
- a switch: ``schlick`` (Schlick's approximation for Fresnel: refray's product option
  ``--fresnel schlick``), and three deliberate errors that exist only in a refray built with the
  ``mutations`` cargo feature (``--mutate NAME``, with these very names): ``no_eta2`` (no
  eta_ti^2 factor on refraction), ``one_sided_dielectric`` (a dielectric hit from inside is
  black), ``falloff_1_over_d`` (point lights fall off as 1/d), ``spot_falloff_cos`` (a spot
  light fades linearly in cos(theta) between beam and cutoff, not in theta),
  ``plastic_no_internal_reflection`` (plastic's diffuse base without the 1/(1 - Fdr_int) of
  light reflected back inside the coat), ``spot_texture_v_flipped`` (a spot light's texture
  read at v -> 1 - v), ``projector_aspect_ignored`` (a projector's image read as if square),
  ``mesh_attribute_not_interpolated`` (a vertex attribute read at each triangle's first
  corner), ``gaussian_radius_3sigma`` (a film's gaussian filter
  cut off at 3 sigma instead of Mitsuba's 4), ``cylinder_caps`` (every cylinder closed by a disk
  at each end; Mitsuba's cylinders are open), ``spectrum_emission_d65`` (emission spectra
  converted with the D65 weighting reflectances get), ``normalmap_no_shadowing`` (normal maps
  without Mitsuba's shadowing term), ``normalmap_no_flip`` (a normal map's normal facing away
  from the viewer never mirrored), ``jpeg_draft_decode`` (JPEG textures decoded as a draft:
  libjpeg's fast IDCT, chroma upsampled by replication), ``principal_point_axes_swapped`` (a
  camera's principal point offsets read on the other axis), ``sample_border_dropped`` (a film's
  ``sample_border`` ignored: no samples beyond its edges), ``bumpmap_gradient_flipped`` (a bump
  map's height gradient negated). A default build refuses
  ``--mutate``, so the binary that is validated and shipped carries none of them; the suite
  builds its own (``mutant_binary``). For the Mitsuba candidate the switch is the ``whitted``
  integrator's ``mutation`` property; for the film mutation it is Mitsuba's own samples
  developed with the wrong filter (``mitsuba_whitted.FilmDevelop``); for ``cylinder_caps`` it is
  a scene edit that adds Mitsuba disks over the ends of every cylinder given by ``to_world``
  alone, for ``spectrum_emission_d65`` one that writes each emitter's spectrum as the RGB
  of its D65-weighted conversion, for the two normal-map ones one that turns the
  ``normalmap``'s own switch off, for ``jpeg_draft_decode`` one that replaces each JPEG
  bitmap by a PNG of Pillow's draft decoding of it (the same two settings), and for
  ``principal_point_axes_swapped`` and ``sample_border_dropped`` the same error written into
  the scene, and for the bump-map one one that negates each ``bumpmap``'s ``scale``
  (``MITSUBA_SCENE_EDITS``).

The candidate is refray when its binary is given, else Mitsuba itself (which shows the checks'
power before refray exists). Run it with ``validate.py --mutations``.
"""

from __future__ import annotations

import json
import re
import subprocess
import time
from pathlib import Path

import numpy as np

import compare
import mitsuba_whitted as mw
import reference
from reference import SCENES_DIR

# name -> (kind, how, scenes)
MUTATIONS = {
    "glass_eta_1.52": ("scene", "dielectric int_ior 1.5 -> 1.52",
                       ["glass-sphere-stripes", "glass-torus"]),
    "fov_wrong_axis": ("scene", "fov_axis swapped (x <-> y)",
                       ["seed-room", "glass-sphere-stripes"]),
    "swap_eta_k": ("scene", "conductor eta and k exchanged", ["conductors-grazing"]),
    "shift_1px": ("image", "image moved right by one pixel", ["seed-room", "diffuse-plane"]),
    "schlick": ("switch", "Schlick Fresnel for dielectrics",
                ["glass-sphere-stripes", "tir-prism"]),
    "no_eta2": ("switch", "no eta_ti^2 on refraction", ["inside-glass"]),
    "one_sided_dielectric": ("switch", "dielectric black from inside",
                             ["glass-sphere-stripes", "inside-glass"]),
    "falloff_1_over_d": ("switch", "point lights fall off as 1/d",
                         ["diffuse-plane", "seed-room"]),
    "spot_falloff_cos": ("switch", "spot falloff linear in cos(theta), not in theta",
                         ["delta-lights"]),
    "bitmap_not_srgb": ("scene", "8-bit bitmaps read as linear (raw), not sRGB-decoded",
                        ["textured-diffuse"]),
    "plastic_no_internal_reflection": ("switch", "plastic's base without 1/(1 - Fdr_int)",
                                       ["plastic-spheres"]),
    "spot_texture_v_flipped": ("switch", "spot texture read at (u, 1 - v)", ["light-textures"]),
    "projector_aspect_ignored": ("switch", "projector image read as square (aspect 1)",
                                 ["light-textures"]),
    "mesh_attribute_not_interpolated": ("switch", "vertex attributes flat per triangle",
                                        ["mesh-attributes"]),
    "gaussian_radius_3sigma": ("film", "gaussian filter cut off at 3 sigma, not 4",
                               ["gaussian-film-edges"]),
    "cylinder_caps": ("switch", "cylinders closed by a disk at each end", ["disk-cylinder"]),
    "spectrum_emission_d65": ("switch", "emission spectra D65-weighted like reflectances",
                              ["envmap-metals"]),
    "normalmap_no_shadowing": ("switch", "normal maps without the shadowing term",
                               ["normalmap"]),
    "normalmap_no_flip": ("switch", "normal maps never flip a normal facing away",
                          ["normalmap"]),
    "bumpmap_gradient_flipped": ("switch", "bump maps with the height gradient negated",
                                 ["bumpmap"]),
    "bitmap_format_ignored": ("scene", "every bitmap's format dropped (auto storage)",
                              ["bitmap-formats"]),
    "uv_offset_after_scale": ("scene", "an old file's uoffset/voffset applied after "
                              "uscale/vscale in its to_uv", ["old-room"]),
    "jpeg_draft_decode": ("switch", "JPEG decoded with the fast IDCT, chroma replicated",
                          ["jpeg-texture"]),
    "principal_point_axes_swapped": ("switch", "principal point offsets read on the other axis",
                                     ["principal-point"]),
    "sample_border_dropped": ("switch", "sample_border ignored: no samples beyond the film",
                              ["sample-border"]),
}


# The deliberate errors of refray's `mutations` feature: `--mutate NAME` takes these names.
MUTANT_SWITCHES = ("no_eta2", "one_sided_dielectric", "falloff_1_over_d", "spot_falloff_cos",
                   "plastic_no_internal_reflection", "gaussian_radius_3sigma",
                   "spot_texture_v_flipped", "projector_aspect_ignored",
                   "mesh_attribute_not_interpolated", "cylinder_caps", "spectrum_emission_d65",
                   "normalmap_no_shadowing", "normalmap_no_flip", "jpeg_draft_decode",
                   "principal_point_axes_swapped", "sample_border_dropped",
                   "bumpmap_gradient_flipped")

# Switches whose Mitsuba candidate is a scene edit rather than an integrator property.
MITSUBA_SCENE_EDITS = ("cylinder_caps", "spectrum_emission_d65", "normalmap_no_shadowing",
                       "normalmap_no_flip", "jpeg_draft_decode", "principal_point_axes_swapped",
                       "sample_border_dropped", "bumpmap_gradient_flipped")

REFRAY_ARGS = {
    "schlick": ("--fresnel", "schlick"),
    **{name: ("--mutate", name) for name in MUTANT_SWITCHES},
}


def mutant_binary() -> Path:
    """refray built with the ``mutations`` feature, in a target directory of its own so that
    the binary being validated (and shipped) is never replaced by one that accepts --mutate."""
    target = reference.REPO / "target" / "mutations"
    subprocess.run(["cargo", "build", "--quiet", "--release", "--features", "mutations",
                    "--target-dir", str(target)], cwd=reference.REPO, check=True)
    return target / "release" / "refray"


def edit_scene(text: str, mutation: str) -> str:
    if mutation == "glass_eta_1.52":
        return re.sub(r'(<float name="int_ior" value=")1\.5(")', r"\g<1>1.52\2", text)
    if mutation == "fov_wrong_axis":
        if 'name="fov_axis"' in text:
            return re.sub(r'(name="fov_axis" value=")([xy])(")',
                          lambda m: m.group(1) + ("y" if m.group(2) == "x" else "x") + m.group(3),
                          text)
        return text.replace('<float name="fov"', '<string name="fov_axis" value="y"/>\n'
                            '        <float name="fov"', 1)
    if mutation == "bitmap_not_srgb":
        return re.sub(r'(<texture type="bitmap"[^>]*>)',
                      r'\1<boolean name="raw" value="true"/>', text)
    if mutation == "cylinder_caps":
        return add_cylinder_caps(text)
    if mutation == "spectrum_emission_d65":
        return emission_spectra_with_d65(text)
    if mutation in ("normalmap_no_shadowing", "normalmap_no_flip"):
        name = ("use_shadowing_function" if mutation == "normalmap_no_shadowing"
                else "flip_invalid_normals")
        return text.replace('<bsdf type="normalmap">',
                            f'<bsdf type="normalmap"><boolean name="{name}" value="false"/>')
    if mutation == "bumpmap_gradient_flipped":
        return bump_scales_negated(text)
    if mutation == "bitmap_format_ignored":
        return re.sub(r'<string name="format" value="[a-z0-9]+"/>', "", text)
    if mutation == "uv_offset_after_scale":
        return uv_offset_after_scale(text)
    if mutation == "jpeg_draft_decode":
        return jpeg_bitmaps_as_drafts(text)
    if mutation == "principal_point_axes_swapped":
        return re.sub(r'name="principal_point_offset_([xy])"',
                      lambda m: f'name="principal_point_offset_{"y" if m.group(1) == "x" else "x"}"',
                      text)
    if mutation == "sample_border_dropped":
        return re.sub(r'(<boolean name="sample_border" value=")true(")', r"\g<1>false\2", text)
    if mutation == "swap_eta_k":
        text = re.sub(r'<rgb name="eta"', '<rgb name="SWAP_k"', text)
        text = re.sub(r'<rgb name="k"', '<rgb name="eta"', text)
        return text.replace('<rgb name="SWAP_k"', '<rgb name="k"')
    raise ValueError(mutation)


def jpeg_bitmaps_as_drafts(text: str) -> str:
    """Mitsuba's side of ``jpeg_draft_decode``: every JPEG a bitmap names (paths absolutised
    first) replaced by a PNG of Pillow's draft decoding of it, which sets libjpeg's fast IDCT
    and turns fancy upsampling off, as refray's error does."""
    import tempfile

    from PIL import Image

    out_dir = Path(tempfile.gettempdir()) / "refray-mutation-jpeg-drafts"
    out_dir.mkdir(exist_ok=True)

    def draft(m: re.Match) -> str:
        jpg = Path(m.group(2))
        png = out_dir / f"{jpg.stem}-draft.png"
        with Image.open(jpg) as im:
            im.decoderconfig = (1, 1)  # scale 1, draft: JDCT_IFAST, no fancy upsampling
            im.load()
            im.save(png)
        return f"{m.group(1)}{png}{m.group(3)}"

    return re.sub(r'(<string name="filename" value=")([^"]+\.jpe?g)(")', draft, text,
                  flags=re.IGNORECASE)


def bump_scales_negated(text: str) -> str:
    """Mitsuba's side of ``bumpmap_gradient_flipped``: every ``bumpmap``'s ``scale`` negated
    (each bumpmap of a scene it runs on gives its scale first, so none is left at the default)."""
    edited, count = re.subn(r'(<bsdf type="bumpmap">\s*<float name="scale" value=")([^"]+)(")',
                            lambda m: f"{m.group(1)}{-float(m.group(2))!r}{m.group(3)}", text)
    if count != text.count('<bsdf type="bumpmap">'):
        raise ValueError("bumpmap_gradient_flipped: a bumpmap without a leading scale")
    return edited


def emission_spectra_with_d65(text: str) -> str:
    """Mitsuba's side of ``spectrum_emission_d65``: every ``λ:v`` spectrum inside an
    ``<emitter>`` replaced by the ``<rgb>`` of its D65-weighted conversion (Mitsuba's own
    ``spectrum_list_to_srgb``, unbounded), where the emitter would have used none."""
    mw.select_variant()

    def convert(m: re.Match) -> str:
        pairs = [p.split(":") for p in m.group(2).split(",")]
        rgb = mw.mi.spectrum_list_to_srgb([float(w) for w, _ in pairs],
                                          [float(v) for _, v in pairs], False, True)
        return f'<rgb name="{m.group(1)}" value="{rgb[0]!r}, {rgb[1]!r}, {rgb[2]!r}"/>'

    def in_emitter(m: re.Match) -> str:
        return re.sub(r'<spectrum name="(\w+)" value="([^"]*:[^"]*)"\s*/>', convert, m.group(0))
    return re.sub(r"<emitter\b.*?</emitter>", in_emitter, text, flags=re.S)


def uv_offset_after_scale(text: str) -> str:
    """Each object's old ``uoffset``/``voffset``/``uscale``/``vscale`` (a file older than 2.0.0)
    written as the ``to_uv`` of the wrong order: scaled first, then offset (Mitsuba's upgrade
    offsets first)."""
    uv = re.compile(r'\s*<(?:float|integer) name="([uv](?:offset|scale))" value="([^"]*)"\s*/>')

    def rewrite(m: re.Match) -> str:
        body = m.group(2)
        found = dict(uv.findall(body))
        if not found:
            return m.group(0)
        get = lambda k, d: found.get(k, d)  # noqa: E731
        wrong = (f'<transform name="to_uv"><scale x="{get("uscale", "1")}" '
                 f'y="{get("vscale", "1")}"/><translate x="{get("uoffset", "0")}" '
                 f'y="{get("voffset", "0")}"/></transform>')
        return m.group(1) + uv.sub("", body) + wrong + m.group(3)

    return re.sub(r'(<texture\b[^>]*>)(.*?)(</texture>)', rewrite, text, flags=re.S)


def add_cylinder_caps(text: str) -> str:
    """Mitsuba's side of ``cylinder_caps``: after each ``<shape type="cylinder">`` given by its
    ``to_world`` alone (default p0, p1, radius: the unit cylinder), two disks with its BSDF, one
    at each end: the same ``to_world`` after a translation to z = 0 and z = 1."""
    def caps(m: re.Match) -> str:
        body = m.group(1)
        if re.search(r'name="(p0|p1|radius)"', body):
            return m.group(0)
        tf = re.search(r'<transform name="to_world">(.*?)</transform>', body, re.S)
        ops = tf.group(1) if tf else ""
        rest = re.sub(r'<transform name="to_world">.*?</transform>', "", body, flags=re.S)
        rest = re.sub(r'\bid="[^"]*"', "", rest)
        disks = "".join(
            f'<shape type="disk"><transform name="to_world"><translate z="{z}"/>{ops}'
            f'</transform>{rest}</shape>' for z in (0, 1))
        return m.group(0) + disks
    return re.sub(r'<shape type="cylinder"[^>]*>(.*?)</shape>', caps, text, flags=re.S)


def add_integrator_mutation(text: str, mutation: str) -> str:
    return text.replace('<integrator type="whitted">',
                        f'<integrator type="whitted">\n        <string name="mutation" '
                        f'value="{mutation}"/>', 1)


def candidate_image(mutation: str, scene: Path, params: dict, ref, refray_bin, work: Path,
                    mutant_bin=None):
    kind = MUTATIONS[mutation][0]
    text = reference.absolutise_paths(scene.read_text(), scene.parent)
    work.mkdir(parents=True, exist_ok=True)
    if refray_bin is not None:
        if kind == "scene":
            text = edit_scene(text, mutation)
        path = work / f"{scene.stem}-{mutation}.xml"
        path.write_text(text)
        binary = mutant_bin if mutation in MUTANT_SWITCHES else refray_bin
        img, _ = reference.render_refray(binary, path, work / f"{scene.stem}-{mutation}.exr",
                                      params, extra_args=REFRAY_ARGS.get(mutation, ()))
    else:
        if kind == "scene" or mutation in MITSUBA_SCENE_EDITS:
            text = edit_scene(text, mutation)
        elif kind == "switch":
            text = add_integrator_mutation(text, mutation)
        if kind == "image":
            img = ref.film.copy()
        elif kind == "film":
            img = wrong_film(mutation, ref).pixels(ref.exact.grid)
        else:
            path = work / f"{scene.stem}-{mutation}.xml"
            path.write_text(text)
            img = reference.render_mitsuba_film(reference.load_mitsuba(path, params))
    if kind == "image":
        img = np.roll(img, 1, axis=1)
        img[:, 0] = 0.0
    return img


def wrong_film(mutation: str, ref):
    """The Mitsuba candidate of a film mutation: the scene's filter made wrong."""
    if mutation != "gaussian_radius_3sigma":
        raise ValueError(mutation)
    sigma = float(ref.scene.sensors()[0].film().rfilter().radius()) / 4
    radius = 3 * sigma

    def weigh(x):
        g = np.exp(-np.square(x.astype(np.float64)) / (2 * sigma ** 2))
        return np.where(np.abs(x) <= radius, np.maximum(g - np.exp(-4.5), 0.0), 0.0)
    return mw.FilmDevelop(ref.scene, ref.n, wrong=(radius, weigh))


def clean_margins(refray_bin, scene: Path, params: dict, work: Path):
    """refray's (unmutated) margin map of ``scene`` and the trust margin the exact check uses
    with it (``compare.mitsuba_trust_margin``)."""
    exr = work / f"{scene.stem}-margins.exr"
    reference.run_refray(refray_bin, scene, exr, params, extra_args=("--margins",))
    side = json.loads(exr.with_suffix(".json").read_text())["margins"]
    return (reference.read_margins(exr),
            compare.mitsuba_trust_margin(side["diagonal"], side["max_abs_coordinate"]))


def run_suite(refray_bin, quick: bool, out_dir: Path, paths_per_pixel: int,
              only=None) -> dict:
    """Runs every mutation, or those named in ``only``."""
    unknown = set(only or ()) - set(MUTATIONS)
    if unknown:
        raise ValueError(f"unknown mutations {sorted(unknown)}; the suite has {list(MUTATIONS)}")
    t0 = time.perf_counter()
    mutant_bin = mutant_binary() if refray_bin is not None else None
    refs = {}
    maps = {}
    results = []
    for mutation, (kind, how, scenes) in MUTATIONS.items():
        if only and mutation not in only:
            continue
        caught_by, weak_caught, pixel_caught = [], False, False
        for name in scenes:
            scene = SCENES_DIR / f"{name}.xml"
            params = reference.settings_for(scene, quick)
            if name not in refs:
                refs[name] = reference.MitsubaReference(scene, params, True, paths_per_pixel)
            ref = refs[name]
            try:
                img = candidate_image(mutation, scene, params, ref, refray_bin,
                                      out_dir / "mutants", mutant_bin)
            except Exception as e:  # a candidate that cannot render at all is caught too
                caught_by.append((name, f"render failed: {str(e)[:200]}"))
                continue
            # refray is judged against the zero-offset reference, Mitsuba against its own.
            zero = refray_bin is not None
            target = ref.zero_offset if zero else ref.film
            extra = ref.offset_uncertainty if zero else 0.0
            ex = compare.compare_exact(img, target, ref.exact.samples, extra_tol=extra,
                                       conditioning=ref.conditioning if zero else None,
                                       **ref.flip_args)
            tests = []
            if not ex.passed:
                tests.append(f"exact ({ex.failures} failing px, {ex.flips} flips, "
                             f"{ex.unstable} unstable)")
            if zero:
                # The reference's margin map (refray's own, unmutated): outside it, any
                # outlier is a failing pixel.
                if name not in maps:
                    maps[name] = clean_margins(refray_bin, scene, params, out_dir / "mutants")
                margins, trust = maps[name]
                tr = compare.compare_trusted(ex, margins, img, target, trust)
                if not tr.passed:
                    tests.append(f"trusted ({tr.failures} failing px outside the map)")
                    pixel_caught = True
            st = ref.stochastic
            if st is None:  # a filtered film: exact checks only
                if tests:
                    caught_by.append((name, " + ".join(tests)))
                continue
            mean = st.mean + (ref.zero_offset - ref.exact.mean) if zero else st.mean
            sr = compare.compare_stochastic(img, mean, st.var_of_mean, st.max_sample,
                                            st.repetitions, st.first_hit.shape[2], ref.labels,
                                            ref.region_names, ex.flip_mask | ex.unstable_mask,
                                            extra)
            if not sr.passed:
                bad = [g["name"] for g in sr.regions if not g["passed"]]
                tests.append(f"stochastic ({sr.failing_pixels} failing px; regions "
                             f"{', '.join(bad) or '-'})")
            if tests:
                caught_by.append((name, " + ".join(tests)))
            weak_caught |= not sr.weak_rule_passed
        results.append({"name": mutation, "how": how, "kind": kind,
                        "caught": bool(caught_by), "caught_by": caught_by,
                        "caught_by_failing_pixels": pixel_caught,
                        "weak_rule_caught": weak_caught})
        print(f"mutation {mutation}: {'caught' if caught_by else 'MISSED'} "
              f"{'; '.join(f'{s}: {t}' for s, t in caught_by)}")
    return {"candidate": "refray" if refray_bin is not None else "Mitsuba (self-test)",
            "results": results, "all_caught": all(r["caught"] for r in results),
            "seconds": time.perf_counter() - t0}

