"""A render beside its decision-margin map, as one PNG (the README's figure).

    .venv/bin/python validation/margin_figure.py IMAGE.exr OUT.png [--trust M]

IMAGE.exr must come from ``refray render --margins``. Left: the image (sRGB, exposure set by
its 97th percentile); right: log10 of each pixel's smallest margin, 1e-9 (dark) to the cap
1e-3 (light), with the pixels below the trust margin M (default 1e-5) in cyan.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import reference  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("exr", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--trust", type=float, default=1e-5)
    args = ap.parse_args()
    ch = reference.read_exr_channels(args.exr)
    rgb = np.stack([ch["R"], ch["G"], ch["B"]], axis=-1)
    margins = reference.read_margins(args.exr)
    scale = np.percentile(rgb.max(axis=2), 97) or 1.0
    shown = np.clip(rgb / scale, 0, 1) ** (1 / 2.2)
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.4), constrained_layout=True)
    ax[0].imshow(shown)
    ax[0].set_title("image")
    v = np.log10(np.maximum(margins, 1e-12))
    im = ax[1].imshow(v, cmap="magma", vmin=-9, vmax=-3)
    low = margins < args.trust
    overlay = np.zeros(margins.shape + (4,))
    overlay[low] = (0.0, 0.9, 0.9, 0.55)
    ax[1].imshow(overlay)
    ax[1].set_title(f"log10 margin; cyan: below {args.trust:g} ({100 * low.mean():.2f} % of pixels)")
    for a in ax:
        a.set_xticks([])
        a.set_yticks([])
    fig.colorbar(im, ax=ax[1], shrink=0.8)
    fig.savefig(args.out, dpi=80)


if __name__ == "__main__":
    main()
