"""Writes the small images the textured validation scenes read (scenes/textures/).

Run from the repository root with the validation venv: ``.venv/bin/python
validation/make_textures.py``. The images are committed; this script says how they were made.

- ``tiles.png``: 8 x 6 texels, 8-bit sRGB, a smooth gradient with a few saturated texels, so
  that decoding before or after the bilinear blend, rows flipped or columns swapped all show.
- ``ramp.exr``: 5 x 4 texels, float32 linear RGB with values above 1, for the linear path.
- ``grey16.png``: 4 x 4 texels, 16-bit grey, for 16-bit decoding at load.
"""

from pathlib import Path

import numpy as np

import mitsuba as mi

OUT = Path(__file__).resolve().parent.parent / "scenes" / "textures"


def main() -> None:
    mi.set_variant("scalar_rgb")
    OUT.mkdir(parents=True, exist_ok=True)
    h, w = 6, 8
    y, x = np.mgrid[0:h, 0:w]
    tiles = np.stack([(x * 255) // (w - 1), (y * 255) // (h - 1), ((x + y) % 3) * 100],
                     axis=-1).astype(np.uint8)
    tiles[0, 0] = (255, 255, 255)
    tiles[h - 1, 0] = (200, 30, 30)
    mi.Bitmap(tiles, mi.Bitmap.PixelFormat.RGB).write(str(OUT / "tiles.png"))

    h, w = 4, 5
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    ramp = np.stack([0.1 + 0.3 * x, 0.9 - 0.2 * y, 0.05 + 0.5 * ((x + 2 * y) % 2)], axis=-1)
    mi.Bitmap(ramp.astype(np.float32), mi.Bitmap.PixelFormat.RGB).write(str(OUT / "ramp.exr"))

    grey = (np.arange(16).reshape(4, 4) * 4369).astype(np.uint16)
    mi.Bitmap(grey, mi.Bitmap.PixelFormat.Y).write(str(OUT / "grey16.png"))


if __name__ == "__main__":
    main()
