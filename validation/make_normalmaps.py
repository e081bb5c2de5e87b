"""Writes the normal map and the height map the normal- and bump-mapped validation scenes
read (scenes/textures/).

Run from the repository root with the validation venv: ``.venv/bin/python
validation/make_normalmaps.py``. The image is committed; this script says how it was made.

- ``bumps.png``: 16 x 12 texels, 8-bit RGB meant to be read ``raw``: each texel encodes the
  unit normal n as round(255 (n + 1) / 2). The normals tilt by up to about 50 degrees, in
  directions that differ between the two axes (so that s and t swapped, the 2c - 1 remap left
  out or the rows flipped all show), and a few texels lean past 80 degrees, so that the map's
  normal faces away from many viewers (Mitsuba's ``flip_invalid_normals``) and the shadowing
  term is far from 1.
- ``heights.png``: 16 x 12 texels, 8-bit grey meant to be read ``raw``: smooth hills and
  dents along both axes (so that u and v swapped, or a gradient of the wrong sign, show),
  and one step of a whole unit, where the bump map's normal tilts far enough for the flip
  and the shadowing term to matter.
"""

from pathlib import Path

import numpy as np

import mitsuba as mi

OUT = Path(__file__).resolve().parent.parent / "scenes" / "textures"


def main() -> None:
    mi.set_variant("scalar_rgb")
    OUT.mkdir(parents=True, exist_ok=True)
    h, w = 12, 16
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    nx = 0.9 * np.sin(2 * np.pi * x / w) + 0.25 * np.cos(2 * np.pi * y / h)
    ny = 0.6 * np.sin(2 * np.pi * (y / h + x / (2 * w)))
    nz = np.ones_like(nx)
    nz[3, 5] = nz[8, 12] = 0.15  # steep texels
    nx[3, 5], ny[8, 12] = 1.0, -1.0
    n = np.stack([nx, ny, nz], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    texels = np.round(255 * (n + 1) / 2).astype(np.uint8)
    mi.Bitmap(texels, mi.Bitmap.PixelFormat.RGB).write(str(OUT / "bumps.png"))
    hgt = (0.5 + 0.3 * np.sin(2 * np.pi * x / w) * np.cos(2 * np.pi * y / h)
           + 0.15 * np.sin(2 * np.pi * 2 * y / h))
    hgt[5:7, 9:12] = 1.0  # a step
    hgt = np.clip(np.round(255 * hgt), 0, 255).astype(np.uint8)
    mi.Bitmap(hgt[..., None], mi.Bitmap.PixelFormat.Y).write(str(OUT / "heights.png"))


if __name__ == "__main__":
    main()
