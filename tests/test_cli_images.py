"""`shd render` to PNG and EXR, read back with OpenImageIO (the images extra)."""
from pathlib import Path

import numpy as np
import pytest

oiio = pytest.importorskip("OpenImageIO")

from helpers import shd  # noqa: E402

RINGS = Path(__file__).resolve().parent.parent / "examples" / "rings.shd"


def read(path):
    inp = oiio.ImageInput.open(str(path))
    data = inp.read_image()
    inp.close()
    return data


def test_render_png_and_exr(capsys, tmp_path):
    png, exr = tmp_path / "r.png", tmp_path / "r.exr"
    code, out, _ = shd(capsys, "render", RINGS, "--size", "48x32", "-o", png)
    assert code == 0 and "wrote" in out and " ms " in out
    code, _, _ = shd(capsys, "render", RINGS, "--size", "48x32", "-o", exr)
    a, b = read(png), read(exr)
    assert a.shape == (32, 48, 3) and b.shape == (32, 48, 3)
    assert np.allclose(a, np.clip(b, 0, 1), atol=1 / 255 + 1e-6)
