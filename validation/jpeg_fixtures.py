"""The JPEG decoder's expected bytes: Mitsuba 3's own decoding of each test JPEG.

``tests/fixtures/jpeg/`` holds small JPEG files of every kind refray's decoder must read as
Mitsuba does (baseline and progressive, Huffman and arithmetic coding, restart intervals,
4:4:4, 4:2:2, 4:2:0, 4:4:0 and 4:1:1 chroma subsampling, sizes that are no multiple of the
MCU, greyscale, RGB without colour transform, an EXIF orientation, which Mitsuba ignores) and
one it refuses (CMYK). Beside each ``NAME.jpg`` this script writes what Mitsuba 3's
``Bitmap`` gives for it:

- ``NAME.mitsuba.bin``: the decoded 8-bit texels, after a header of three little-endian
  u32 (width, height, channels), row-major from the top row;
- ``NAME.mitsuba.err``: Mitsuba's error message, for a file it refuses.

``tests/textures.rs`` checks refray's decoder against these bytes, exactly.

Run ``python validation/jpeg_fixtures.py`` (needs the ``mitsuba`` package) to rewrite the
expected files from the JPEGs; ``--make-jpegs`` first makes the JPEGs again (needs Pillow
and libjpeg-turbo's ``cjpeg``; the pixels are seeded, the encoders' output may change with
their versions), and ``--texture`` makes the validation scene's JPEG texture
(``scenes/textures/portrait-checker-420.jpg``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
FIXTURES = REPO / "tests" / "fixtures" / "jpeg"
TEXTURE = REPO / "scenes" / "textures" / "portrait-checker-420.jpg"


def source_pixels(w: int, h: int, x0: int, y0: int) -> np.ndarray:
    """A crop of a photograph (matplotlib's public-domain sample portrait of Grace Hopper)
    with a fine colour checker over it: smooth tones, whose rounding a decoder must get right,
    and sharp colour edges for chroma subsampling to blur (few values clip to 0 or 255)."""
    from matplotlib import cbook
    from PIL import Image

    with Image.open(cbook.get_sample_data("grace_hopper.jpg")) as photo:
        a = np.asarray(photo.convert("RGB"), dtype=np.float64)[y0:y0 + h, x0:x0 + w]
    y, x = np.mgrid[0:h, 0:w]
    checker = np.where(((x // 2 + y // 3) % 2 == 0)[..., None], [24.0, -18.0, 30.0],
                       [-20.0, 22.0, -26.0])
    return np.clip(a * 0.8 + 25 + checker, 0, 255).astype(np.uint8)


# name -> (Pillow save options) or ("cjpeg", arguments)
PILLOW = {
    "baseline-444": dict(quality=90, subsampling="4:4:4"),
    "baseline-422": dict(quality=90, subsampling="4:2:2"),
    "baseline-420": dict(quality=90, subsampling="4:2:0"),
    "progressive-444": dict(quality=90, subsampling="4:4:4", progressive=True),
    "progressive-420": dict(quality=60, subsampling="4:2:0", progressive=True),
}
CJPEG = {
    "baseline-440": ["-sample", "1x2"],
    "baseline-411": ["-sample", "4x1"],
    "restart-420": ["-sample", "2x2", "-restart", "1B"],
    "arithmetic-420": ["-sample", "2x2", "-arithmetic"],
    "arithmetic-progressive-444": ["-sample", "1x1", "-arithmetic", "-progressive"],
    "rgb-no-transform": ["-rgb"],
    "optimized-q100-420": ["-sample", "2x2", "-optimize", "-quality", "100"],
}


def make_jpegs() -> None:
    from PIL import Image

    FIXTURES.mkdir(parents=True, exist_ok=True)
    w, h = 37, 23  # no multiple of any MCU
    im = Image.fromarray(source_pixels(w, h, 200, 180), "RGB")
    for name, opts in PILLOW.items():
        im.save(FIXTURES / f"{name}.jpg", **opts)
    im.convert("L").save(FIXTURES / "grey.jpg", quality=90)
    im.convert("L").save(FIXTURES / "grey-progressive.jpg", quality=90, progressive=True)
    im.convert("CMYK").save(FIXTURES / "cmyk.jpg", quality=90)
    exif = Image.Exif()
    exif[0x0112] = 6  # "rotate 90° clockwise to display"
    im.save(FIXTURES / "exif-orientation-6.jpg", quality=90, subsampling="4:2:0", exif=exif)
    with tempfile.TemporaryDirectory() as tmp:
        ppm = Path(tmp) / "source.ppm"
        im.save(ppm)
        for name, args in CJPEG.items():
            subprocess.run(["cjpeg", *args, "-outfile", str(FIXTURES / f"{name}.jpg"), str(ppm)],
                           check=True)


def make_texture() -> None:
    from PIL import Image

    im = Image.fromarray(source_pixels(48, 40, 300, 360), "RGB")
    im.save(TEXTURE, quality=85, subsampling="4:2:0")


def write_expected() -> int:
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    jpegs = sorted(FIXTURES.glob("*.jpg"))
    for jpg in jpegs:
        stem = jpg.with_suffix("")
        for old in (Path(f"{stem}.mitsuba.bin"), Path(f"{stem}.mitsuba.err")):
            old.unlink(missing_ok=True)
        try:
            a = np.array(mi.Bitmap(str(jpg)), copy=True)
        except Exception as e:  # Mitsuba refuses the file: keep its message
            Path(f"{stem}.mitsuba.err").write_text(str(e).strip() + "\n")
            print(f"{jpg.name}: refused: {e}")
            continue
        if a.ndim == 2:
            a = a[:, :, None]
        if a.dtype != np.uint8:
            raise SystemExit(f"{jpg.name}: Mitsuba gave {a.dtype}, not 8-bit texels")
        h, w, c = a.shape
        header = np.array([w, h, c], "<u4").tobytes()
        Path(f"{stem}.mitsuba.bin").write_bytes(header + a.tobytes())
        print(f"{jpg.name}: {w}x{h}x{c}")
    return len(jpegs)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--make-jpegs", action="store_true", help="make the test JPEGs again first")
    p.add_argument("--texture", action="store_true", help="make the validation scene's JPEG")
    args = p.parse_args()
    if args.make_jpegs:
        make_jpegs()
    if args.texture:
        make_texture()
    if write_expected() == 0:
        sys.exit(f"no JPEG under {FIXTURES.relative_to(REPO)}")


if __name__ == "__main__":
    main()
