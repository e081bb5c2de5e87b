"""Generate the environment map of refray's validation scenes (scenes/textures/sky.exr).

A 64 x 32 latitude-longitude image of linear RGB radiance (float32 OpenEXR): a sky gradient
from a pale zenith (top row) to a darker horizon, a brown ground, a bright warm "sun" blob and
four coloured vertical stripes around the horizon, so that reflections show where each
direction lands and a wrong mapping (rows flipped, u shifted, texel centres) is visible. The
values are a closed form of the texel index, so re-running reproduces the same pixels.

Usage: ``.venv/bin/python validation/make_envmap.py``
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent.parent / "scenes" / "textures" / "sky.exr"
WIDTH, HEIGHT = 64, 32


def sky() -> np.ndarray:
    img = np.zeros((HEIGHT, WIDTH, 3), dtype=np.float32)
    for y in range(HEIGHT):
        theta = y / (HEIGHT - 1)  # 0 at the zenith, 1 at the nadir (Mitsuba's align-corners rows)
        for x in range(WIDTH):
            u = (x + 0.5) / WIDTH
            if theta < 0.5:
                t = theta / 0.5
                c = np.array([0.55, 0.7, 1.0]) * (1.0 - t) + np.array([0.9, 0.85, 0.75]) * t
            else:
                c = np.array([0.25, 0.18, 0.1]) * (1.2 - (theta - 0.5))
            stripe = int(u * 8) % 4
            if abs(theta - 0.5) < 0.15 and int(u * 8) % 2 == 0:
                c = c * 0.4 + 0.6 * np.array([[1, 0.2, 0.1], [0.1, 0.9, 0.2],
                                               [0.2, 0.3, 1.0], [1.0, 0.9, 0.1]][stripe])
            sun = np.exp(-(((u - 0.3) * 8) ** 2 + ((theta - 0.25) * 8) ** 2))
            img[y, x] = c + 6.0 * sun * np.array([1.0, 0.9, 0.7])
    return img


def main() -> None:
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    mi.Bitmap(sky(), mi.Bitmap.PixelFormat.RGB).write(str(OUT))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
