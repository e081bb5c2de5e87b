"""Writes the expected values of refray's spectrum and conductor-material tests, computed by
Mitsuba 3.9.1 itself (``scalar_rgb``), so that refray's own conversion is checked against
Mitsuba's rather than against itself.

    .venv/bin/python validation/spectrum_fixture.py

writes ``tests/fixtures/spectra.json`` (each ``<spectrum value>`` as a diffuse reflectance, a
conductor ``eta`` and a point light's intensity, read back with ``mi.traverse``) and
``tests/fixtures/conductors.json`` (``eta`` and ``k`` of every named conductor material whose
data Mitsuba ships).
"""

from __future__ import annotations

import json
from pathlib import Path

import mitsuba as mi

REPO = Path(__file__).resolve().parent.parent
FIXTURES = REPO / "tests" / "fixtures"

SPECTRA = [
    "0.5",
    "2.5",
    "400:0.1, 500:0.5, 600:0.8",
    "360:1, 830:1",
    "450:0.9, 550:0.2",
    "380:0.0, 480:0.3, 580:0.95, 680:0.7, 780:0.1",
    "500:1, 510:1",
    "300:0.4, 700:0.6, 900:0.2",
    "420:3, 520:0.2, 620:5",
    "400:0.05 450:0.1 500:0.7 550:0.9 600:0.3 650:0.05",
    "600:1.0, 700:0.0",
    "350:0.8, 400:0.8",
]

# Where each style of conversion happens in Mitsuba, and the parameter read back.
ROLES = {
    "reflectance": ('<bsdf version="3.0.0" type="diffuse">{p}</bsdf>', "reflectance",
                    "reflectance.value"),
    "unbounded": ('<bsdf version="3.0.0" type="conductor">{p}</bsdf>', "eta", "eta.value"),
    "emission": ('<emitter version="3.0.0" type="point">{p}</emitter>', "intensity",
                 "intensity.value"),
}


def converted(style: str, value: str) -> list[float]:
    template, name, key = ROLES[style]
    obj = mi.load_string(template.format(p=f'<spectrum name="{name}" value="{value}"/>'))
    value = mi.traverse(obj)[key]
    if isinstance(value, float):  # a uniform texture holds one number
        return [value] * 3
    return [float(c) for c in value]


def main() -> None:
    mi.set_variant("scalar_rgb")
    spectra = [{"value": v, "style": s, "rgb": converted(s, v)} for v in SPECTRA for s in ROLES]
    data_dir = Path(mi.__file__).parent / "data" / "ior"
    materials = sorted({p.name.split(".")[0] for p in data_dir.glob("*.eta.spd")})
    conductors = []
    for m in materials:
        params = mi.traverse(mi.load_dict({"type": "conductor", "material": m}))
        conductors.append({"material": m,
                           "eta": [float(c) for c in params["eta.value"]],
                           "k": [float(c) for c in params["k.value"]]})
    FIXTURES.mkdir(parents=True, exist_ok=True)
    header = {"mitsuba": mi.__version__, "variant": mi.variant(),
              "command": ".venv/bin/python validation/spectrum_fixture.py"}
    (FIXTURES / "spectra.json").write_text(json.dumps({**header, "spectra": spectra}, indent=1) + "\n")
    (FIXTURES / "conductors.json").write_text(
        json.dumps({**header, "conductors": conductors}, indent=1) + "\n")
    print(f"{len(spectra)} spectra, {len(conductors)} conductor materials")


if __name__ == "__main__":
    main()
