"""Reading and writing images with OpenImageIO: 8-bit PNG (values clamped to [0, 1], as
they stand: they are already display-encoded) and float EXR. Writes are atomic
(shd_lang.fileio)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from shd_lang.diagnostics import InputError
from shd_lang.fileio import atomic_path

SUFFIXES = (".png", ".exr")


def _oiio():
    try:
        import OpenImageIO as oiio  # an optional dependency (the images extra)
    except ImportError:
        raise InputError("images need OpenImageIO: pip install 'shd-smooth[images]'") from None
    return oiio


def write_image(path: Path, rgb: np.ndarray) -> None:
    oiio = _oiio()
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(f"'{path}': an image must end in .png or .exr")
    if suffix == ".png":
        data = np.round(np.clip(np.nan_to_num(rgb, nan=0.0), 0.0, 1.0) * 255.0).astype(np.uint8)
        fmt = oiio.UINT8
    else:
        data = rgb.astype(np.float32)
        fmt = oiio.FLOAT
    data = np.ascontiguousarray(data)
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        spec = oiio.ImageSpec(data.shape[1], data.shape[0], data.shape[2], fmt)
        if out is None or not out.open(str(tmp), spec) or not out.write_image(data) \
                or not out.close():
            raise InputError(f"cannot write '{path}': {oiio.geterror() or 'unknown error'}")


def read_image(path: Path) -> np.ndarray:
    """An (H, W, 3) float image; 8-bit files are scaled to [0, 1], grey is replicated."""
    oiio = _oiio()
    path = Path(path)
    if path.is_dir():
        raise InputError(f"cannot read '{path}': it is a directory")
    if not path.is_file():
        raise InputError(f"cannot read '{path}': no such file")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise InputError(f"cannot read '{path}': {oiio.geterror() or 'not an image'}")
    try:
        data = inp.read_image(oiio.FLOAT)
    finally:
        inp.close()
    if data is None:
        raise InputError(f"cannot read '{path}': {oiio.geterror() or 'bad image data'}")
    data = np.asarray(data, dtype=np.float64)
    if data.ndim == 2:
        data = data[:, :, None]
    if data.shape[2] == 1:
        data = np.repeat(data, 3, axis=2)
    return data[:, :, :3]
