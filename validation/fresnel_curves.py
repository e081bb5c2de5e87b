"""Fresnel at grazing angles and at the critical angle: Schlick vs exact (stability atlas).

Plots refray's exact and Schlick reflectance (printed by ``examples/fresnel_curves.rs``) for
glass and diamond (from outside and from inside, where total internal reflection starts at the
critical angle) and for the RGB gold, aluminium and chromium of the validation scenes (their
eta and k from conventions.json, as refray's example takes them), checks
refray's exact values against Mitsuba's own ``mi.fresnel`` / ``mi.fresnel_conductor`` (an
independent implementation; they must agree to 1e-5), and writes
validation/report/atlas/fresnel.png, fresnel.csv and fresnel.json with a one-line finding per
material. Exit status 1 if refray's exact Fresnel disagrees with Mitsuba's.

Usage:  .venv/bin/python validation/fresnel_curves.py
"""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import reference  # noqa: E402

REPO = reference.REPO
OUT = REPO / "validation" / "report" / "atlas"
AGREEMENT = 1e-5


def refray_table() -> list[dict]:
    text = subprocess.run(
        ["cargo", "run", "--release", "--quiet", "--example", "fresnel_curves"],
        cwd=REPO, check=True, capture_output=True, text=True).stdout
    return list(csv.DictReader(io.StringIO(text)))


def mitsuba_exact(rows: list[dict]) -> np.ndarray:
    """Mitsuba's exact reflectance for every row (scalar_rgb: plain floats)."""
    mi = reference.mw.mi
    mi.set_variant("scalar_rgb")
    conductors = reference.CONDUCTORS
    dielectrics = {"glass": 1.5, "diamond": 2.417}
    out = []
    for r in rows:
        c = float(np.float32(np.cos(np.radians(float(r["theta_deg"])))))
        if r["material"] in dielectrics:
            cos = c if r["side"] == "outside" else -c
            out.append(float(mi.fresnel(mi.Float(cos), mi.Float(dielectrics[r["material"]]))[0]))
        else:
            eta, k = conductors[r["material"]]
            ch = int(r["channel"])
            out.append(float(mi.fresnel_conductor(mi.Float(c), mi.Complex2f(eta[ch], k[ch]))))
    return np.array(out)


def main() -> int:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = refray_table()
    exact = np.array([float(r["exact"]) for r in rows])
    schlick = np.array([float(r["schlick"]) for r in rows])
    theta = np.array([float(r["theta_deg"]) for r in rows])
    ref = mitsuba_exact(rows)
    worst_vs_mitsuba = float(np.max(np.abs(exact - ref)))

    OUT.mkdir(parents=True, exist_ok=True)
    with open(OUT / "fresnel.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["material", "side", "theta_deg", "channel", "refray_exact", "refray_schlick",
                    "mitsuba_exact"])
        for r, m in zip(rows, ref):
            w.writerow([r["material"], r["side"], r["theta_deg"], r["channel"], r["exact"],
                        r["schlick"], f"{m:.9f}"])

    curves = sorted({(r["material"], r["side"], r["channel"]) for r in rows})
    findings = []
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8))
    for mat, side, ch in curves:
        sel = np.array([(r["material"], r["side"], r["channel"]) == (mat, side, ch) for r in rows])
        err = schlick[sel] - exact[sel]
        i = int(np.argmax(np.abs(err)))
        label = f"{mat} {side}" + (f" {'RGB'[int(ch)]}" if mat not in ("glass", "diamond") else "")
        ax = axes[0] if mat in ("glass", "diamond") else axes[1]
        ax.plot(theta[sel], err, label=label, lw=1)
        rel = np.abs(err) / np.maximum(exact[sel], 1e-6)
        findings.append({
            "curve": label, "max_abs_error": float(abs(err[i])), "at_deg": float(theta[sel][i]),
            "max_rel_error": float(rel.max()), "rel_at_deg": float(theta[sel][int(np.argmax(rel))])})
    for ax, title in zip(axes, ("dielectrics (η = 1.5, 2.417)", "conductors (RGB η + ik)")):
        ax.set_title(f"Schlick − exact: {title}")
        ax.set_xlabel("angle of incidence θ (degrees)")
        ax.set_ylabel("reflectance error")
        ax.axhline(0, color="k", lw=0.5)
        ax.legend(fontsize=7, ncol=2)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT / "fresnel.png", dpi=110)

    summary = {"refray_exact_vs_mitsuba_max_abs": worst_vs_mitsuba, "agreement_limit": AGREEMENT,
               "curves": findings}
    (OUT / "fresnel.json").write_text(json.dumps(summary, indent=1))
    print(f"refray exact vs Mitsuba exact: max |Δ| = {worst_vs_mitsuba:.2e} (limit {AGREEMENT:g})")
    for f in findings:
        print(f"Schlick, {f['curve']}: max |error| {f['max_abs_error']:.3f} at {f['at_deg']:.2f}°, "
              f"max relative {100 * f['max_rel_error']:.1f} % at {f['rel_at_deg']:.2f}°")
    return 0 if worst_vs_mitsuba <= AGREEMENT else 1


if __name__ == "__main__":
    sys.exit(main())
