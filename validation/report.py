"""The validation report: tone-mapped PNGs, an HTML page and a JSON summary.

This module owns presentation only. Radiance images are shown with one exposure per scene
(the Mitsuba image's bright level maps to 0.9), clamped and encoded with the sRGB transfer
function, so refray and Mitsuba look identical exactly when they agree. The difference heat
map shows log10(|delta| / tolerance) of the worst channel from -3 to +1: anything brighter
than the middle of the scale is an outlier. The class map shows how each outlier is counted
(unstable, silhouette flip, failure) over the pixels where Mitsuba's own samples are
ill-conditioned. The z-map shows z / z_crit from -1 (blue) to +1
(red), the per-pixel stochastic test.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def srgb(linear: np.ndarray) -> np.ndarray:
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def save_radiance(path: Path, image: np.ndarray, scale: float) -> None:
    plt.imsave(path, srgb(image * (0.9 / scale)))


def save_heat(path: Path, ratio: np.ndarray) -> None:
    v = np.log10(np.maximum(ratio, 1e-12))
    plt.imsave(path, np.clip(v, -3, 1), cmap="magma", vmin=-3, vmax=1)


def save_classes(path: Path, r) -> None:
    """The exact check's pixel classes: black = within tolerance, dark grey = Mitsuba's
    ill-conditioned pixels, cyan = unstable outliers, yellow = silhouette flips, red =
    failures (``r`` is a ``compare.ExactResult``)."""
    h, w = r.ratio.shape
    img = np.zeros((h, w, 3))
    img[r.conditioning_mask] = (0.35, 0.35, 0.35)
    img[r.unstable_mask] = (0.0, 0.9, 0.9)
    img[r.flip_mask] = (1.0, 0.85, 0.0)
    img[(r.ratio > 1.0) & ~r.flip_mask & ~r.unstable_mask] = (1.0, 0.0, 0.0)
    plt.imsave(path, img)


def save_margins(path: Path, margins: np.ndarray, trust: float) -> None:
    """refray's margin map: log10 of each pixel's smallest margin (dark = a decision near its
    boundary), the pixels below ``trust`` outlined in cyan."""
    v = np.log10(np.maximum(margins, 1e-12))
    rgb = plt.get_cmap("magma")(np.clip((v + 9.0) / 6.0, 0, 1))[..., :3]
    rgb[margins < trust] = 0.35 * rgb[margins < trust] + 0.65 * np.array([0.0, 0.9, 0.9])
    plt.imsave(path, rgb)


def save_z(path: Path, z: np.ndarray, z_crit: float) -> None:
    plt.imsave(path, np.clip(z / z_crit, -1, 1), cmap="coolwarm", vmin=-1, vmax=1)


_CSS = """
body { font-family: sans-serif; margin: 1.5em; }
table { border-collapse: collapse; margin: 0.5em 0; }
td, th { border: 1px solid #bbb; padding: 2px 8px; font-size: 90%; text-align: left; }
.pass { color: #070; font-weight: bold; } .fail { color: #b00; font-weight: bold; }
figure { display: inline-block; margin: 4px; } figcaption { font-size: 85%; max-width: 300px; }
img { width: 300px; image-rendering: pixelated; border: 1px solid #888; }
"""


def _verdict(ok) -> str:
    if ok is None:
        return '<span class="fail">NOT RUN</span>'
    return '<span class="pass">PASS</span>' if ok else '<span class="fail">FAIL</span>'


def write_html(out_dir: Path, summary: dict) -> Path:
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>refray validation"
             f"</title><style>{_CSS}</style></head><body>",
             "<h1>refray vs Mitsuba 3: validation report</h1>",
             f"<p>Mode <b>{html.escape(summary['mode'])}</b>, Mitsuba {summary['mitsuba']} "
             f"({summary['variant']}), total {summary['seconds']:.1f} s. "
             f"Verdict: {_verdict(summary['passed'])}</p>",
             f"<p>{html.escape(summary['tolerance'])}</p>"]
    parts.append("<table><tr><th>scene</th><th>size</th><th>verdict</th></tr>")
    for s in summary["scenes"]:
        parts.append(f"<tr><td><a href='#{s['name']}'>{s['name']}</a></td>"
                     f"<td>{s['width']}x{s['height']}, spp {s['spp']}</td>"
                     f"<td>{_verdict(s['passed'])}</td></tr>")
    parts.append("</table>")
    if summary.get("mutations"):
        parts.append(mutation_table_html(summary["mutations"]))
    for s in summary["scenes"]:
        parts.append(f"<h2 id='{s['name']}'>{s['name']} {_verdict(s['passed'])}</h2>")
        parts.append(f"<p>{html.escape(s.get('purpose', ''))}</p>")
        if "mitsuba_offset_effect" in s:
            parts.append(f"<p>Mitsuba's own ray-origin offset moves its image by up to "
                         f"{s['mitsuba_offset_effect']:.3g} here; refray is compared with the "
                         f"zero-offset extrapolation. Timings: Mitsuba {s['mitsuba_seconds']:.1f} s"
                         + (f", refray {s['refray_seconds']:.2f} s" if 'refray_seconds' in s else "")
                         + ".</p>")
        for caption, key in (("refray", "refray_png"), ("Mitsuba 3 (exact)", "mitsuba_png"),
                             ("log10 |Δ| / tol (exact)", "heat_png"),
                             ("outliers: unstable (cyan) / flip (yellow) / failure (red); "
                              "grey: Mitsuba ill-conditioned", "classes_png"),
                             ("refray's margin map: log10 margin, 1e-9 (dark) to 1e-3; "
                              "cyan: below the trust margin", "margins_png"),
                             ("z / z_crit (stochastic)", "z_png")):
            if s.get(key):
                parts.append(f"<figure><img src='{s[key]}'><figcaption>{caption}"
                             f"</figcaption></figure>")
        parts.append("<table><tr><th>check</th><th>verdict</th><th>numbers</th></tr>")
        for c in s["checks"]:
            parts.append(f"<tr><td>{html.escape(c['name'])}</td><td>{_verdict(c['passed'])}"
                         f"</td><td>{html.escape(c['detail'])}</td></tr>")
        parts.append("</table>")
        if s.get("variants"):
            parts.append("<p>refray's classic methods as variants held to refray's image and "
                         "map: outliers beyond the exact tolerance, those the map excuses at the "
                         "margin matching the variant's precision, and those it exposes.</p>"
                         "<table><tr><th>variant</th><th>margin</th><th>outliers</th>"
                         "<th>excused</th><th>exposed</th></tr>")
            for vname, v in s["variants"].items():
                if "error" in v:
                    parts.append(f"<tr><td>{html.escape(vname)}</td><td colspan=4>"
                                 f"{html.escape(v['error'])}</td></tr>")
                    continue
                parts.append(f"<tr><td>{html.escape(vname)}</td><td>{v['margin']:.2g}</td>"
                             f"<td>{v['outliers']}</td><td>{v['excused']}</td>"
                             f"<td>{v['exposed']}</td></tr>")
            parts.append("</table>")
        outliers = [o for c in s["checks"] for o in c.get("outliers", [])]
        if outliers:
            parts.append("<details><summary>largest outliers</summary><table><tr><th>check"
                         "</th><th>pixel (x, y)</th><th>test</th><th>reference</th><th>kind"
                         "</th><th>|Δ|/tol</th></tr>")
            for o in outliers:
                fmt = lambda v: ", ".join(f"{x:.6g}" for x in v)  # noqa: E731
                parts.append(f"<tr><td>{html.escape(o['check'])}</td><td>({o['x']}, {o['y']})"
                             f"</td><td>{fmt(o['test'])}</td><td>{fmt(o['reference'])}</td>"
                             f"<td>{o['kind']}</td><td>{o['ratio']:.3g}</td></tr>")
            parts.append("</table></details>")
    parts.append(atlas_section_html(out_dir))
    parts.append(speed_accuracy_html(out_dir))
    parts.append("</body></html>")
    path = out_dir / "index.html"
    path.write_text("\n".join(parts))
    return path


def atlas_section_html(out_dir: Path) -> str:
    """A "Stability atlas" section (findings and plots) if ``validation/atlas.py`` has written
    ``atlas/atlas.json`` beside this report; empty otherwise."""
    path = out_dir / "atlas" / "atlas.json"
    if not path.exists():
        return ""
    atlas = json.loads(path.read_text())
    rows = ["<h2 id='atlas'>Stability atlas</h2>",
            f"<p>{html.escape(atlas['method'])} Full page: <a href='atlas/index.html'>"
            "atlas/index.html</a>.</p><ul>"]
    rows += [f"<li>{html.escape(line)}</li>" for line in atlas["findings"].values()]
    rows.append("</ul>")
    for png in ("sweeps.png", "watertight.png", "fresnel.png"):
        if (out_dir / "atlas" / png).exists():
            rows.append(f"<p><img src='atlas/{png}' style='width:100%;max-width:1200px'></p>")
    return "\n".join(rows)


def mutation_table_html(mutations: dict) -> str:
    rows = ["<h2>Mutations: deliberate errors validation must catch</h2>",
            f"<p>Candidate renderer: {html.escape(mutations['candidate'])}. "
            "'caught' = some scene fails validation. The last column applies Mitsuba's own "
            "render-test rule (99.75 % of pixels pass a Šidák z-test) for comparison.</p>",
            "<table><tr><th>mutation</th><th>how</th><th>caught</th><th>caught by (scene: test)"
            "</th><th>Mitsuba's 99.75 % rule alone</th></tr>"]
    for m in mutations["results"]:
        by = "; ".join(f"{s}: {t}" for s, t in m["caught_by"]) or "-"
        weak = {True: "caught", False: "missed", None: "n/a"}[m["weak_rule_caught"]]
        rows.append(f"<tr><td>{html.escape(m['name'])}</td><td>{html.escape(m['how'])}</td>"
                    f"<td>{_verdict(m['caught']).replace('PASS', 'CAUGHT').replace('FAIL', 'MISSED')}"
                    f"</td><td>{html.escape(by)}</td><td>{weak}</td></tr>")
    rows.append("</table>")
    return "\n".join(rows)


def speed_accuracy_html(out_dir: Path) -> str:
    """The speed-accuracy chart with its findings and table, if ``validation/speed_accuracy.py``
    has written atlas/speed_accuracy.png and .json; otherwise nothing."""
    png, js = out_dir / "atlas" / "speed_accuracy.png", out_dir / "atlas" / "speed_accuracy.json"
    if not (png.exists() and js.exists()):
        return ""
    data = json.loads(js.read_text())
    rows = [f"<h2 id='speed-accuracy'>Speed against accuracy ({html.escape(data['mode'])} run, "
            f"load average {data['load_start']['1min']:.1f})</h2>",
            "<p><a href='atlas/speed_accuracy.png'><img src='atlas/speed_accuracy.png' "
            "style='width: 100%; max-width: 1100px'></a></p>",
            f"<p>{html.escape(data['timing'])} Error: {html.escape(data['error'])}.</p><ul>"]
    rows += [f"<li>{html.escape(line)}</li>" for line in data["findings"]]
    rows.append("</ul><details><summary>every setting (atlas/speed_accuracy.csv)</summary>"
                "<table><tr><th>scene</th><th>renderer</th><th>variant</th><th>accel</th>"
                "<th>N</th><th>spp</th><th>s</th><th>first call s</th><th>RMSE</th>"
                "<th>rel. MSE</th><th>Mrays/s</th></tr>")
    num = lambda v, f: "" if v in ("", None) else format(v, f)  # noqa: E731
    for sc in data["scenes"]:
        for r in sc["runs"]:
            rows.append(f"<tr><td>{sc['name']}</td><td>{r['renderer']}</td><td>{r['variant']}"
                        f"</td><td>{r['accel']}</td><td>{r['n']}</td><td>{r['spp']}</td>"
                        f"<td>{num(r['seconds'], '.3f')}</td>"
                        f"<td>{num(r['first_call_seconds'], '.3f')}</td>"
                        f"<td>{num(r['rmse'], '.3g')}</td><td>{num(r['rel_mse'], '.3g')}</td>"
                        f"<td>{num(r['mrays_per_s'], '.1f')}</td></tr>")
    rows.append("</table></details>")
    return "\n".join(rows)


def write_json(out_dir: Path, summary: dict) -> Path:
    path = out_dir / "summary.json"
    path.write_text(json.dumps(summary, indent=1, default=float))
    return path
