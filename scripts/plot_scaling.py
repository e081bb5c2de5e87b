"""Draws docs/scaling.png from the CSV of `examples/scaling_bench.rs`.

    cargo run --release --features embree --example scaling_bench -- --csv target/scaling.csv
    .venv/bin/python scripts/plot_scaling.py target/scaling.csv docs/scaling.png

Three panels against the triangle count (log scale): closest-hit Mrays/s on 1 and 2 threads,
build time, and the bytes each structure holds per triangle.
"""

import csv
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLOURS = {"native BVH": "tab:blue", "Embree": "tab:orange"}


def main(src: str, dst: str) -> None:
    series: dict[str, list[dict[str, float]]] = defaultdict(list)
    with open(src, newline="") as f:
        for row in csv.DictReader(f):
            series[row["intersector"]].append(
                {k: float(v) for k, v in row.items() if k != "intersector"}
            )
    if not series:
        sys.exit(f"{src}: no rows")
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for name, rows in series.items():
        rows.sort(key=lambda r: r["triangles"])
        x = [r["triangles"] for r in rows]
        c = COLOURS.get(name)
        axes[0].plot(x, [r["mrays_2t"] for r in rows], "o-", color=c, label=f"{name}, 2 threads")
        axes[0].plot(x, [r["mrays_1t"] for r in rows], "o--", color=c, label=f"{name}, 1 thread")
        axes[1].plot(x, [r["build_s"] for r in rows], "o-", color=c, label=name)
        axes[2].plot(x, [r["bytes_per_triangle"] for r in rows], "o-", color=c, label=name)
    titles = ["closest hit (Mrays/s)", "build time (s)", "bytes held per triangle"]
    for ax, title in zip(axes, titles):
        ax.set_xscale("log")
        ax.set_xlabel("triangles")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[1].set_yscale("log")
    axes[2].set_ylim(bottom=0)
    fig.tight_layout()
    fig.savefig(dst, dpi=110)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: plot_scaling.py SCALING.csv OUT.png")
    main(sys.argv[1], sys.argv[2])
