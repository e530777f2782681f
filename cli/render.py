"""`shd render`: evaluate a pixel shader over an image and write it with OpenImageIO."""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from shd_lang.compile import compile_file
from shd_lang.diagnostics import InputError
from shd_lang.interp import evaluate
from shd_lang.types import FLOAT, VEC3

from .errors import UsageError


def parse_size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    try:
        width, height = int(w), int(h)
    except ValueError:
        width = height = 0
    if not sep or width <= 0 or height <= 0 or width * height > 64_000_000:
        raise UsageError(f"--size '{text}': expected WxH with positive sizes, e.g. 480x320")
    return width, height


def pixel_inputs(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel centres (i + 1/2, j + 1/2), row-major from the top-left pixel."""
    jj, ii = np.mgrid[0:height, 0:width]
    return (ii.ravel() + 0.5).astype(np.float64), (jj.ravel() + 0.5).astype(np.float64)


def write_image(path: Path, rgb: np.ndarray) -> None:
    """Write an (H, W, 3) float image: PNG as clamped 8-bit, EXR as float. Atomic."""
    try:
        import OpenImageIO as oiio
    except ImportError:
        raise InputError("writing images needs OpenImageIO: pip install 'shd-smooth[images]'") from None
    suffix = path.suffix.lower()
    if suffix not in (".png", ".exr"):
        raise UsageError(f"-o '{path}': the image must end in .png or .exr")
    if suffix == ".png":
        data = np.round(np.clip(np.nan_to_num(rgb, nan=0.0), 0.0, 1.0) * 255.0).astype(np.uint8)
        fmt = oiio.UINT8
    else:
        data = rgb.astype(np.float32)
        fmt = oiio.FLOAT
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".shd-", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        out = oiio.ImageOutput.create(tmp)
        spec = oiio.ImageSpec(data.shape[1], data.shape[0], 3, fmt)
        data = np.ascontiguousarray(data)
        if out is None or not out.open(tmp, spec) or not out.write_image(data) or not out.close():
            raise InputError(f"cannot write '{path}': {oiio.geterror() or 'unknown error'}")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def render_image(dag, width: int, height: int, t: float) -> np.ndarray:
    names = {d.name for d in dag.inputs}
    if not {"x", "y"} <= names or names - {"x", "y", "t"}:
        raise InputError(f"'{dag.entry}' must take float x, float y and optionally float t; "
                         f"it takes {', '.join(sorted(names)) or 'nothing'}")
    for d in dag.inputs:
        if d.type != FLOAT:
            raise InputError(f"parameter '{d.name}' of '{dag.entry}' must be a float, not {d.type}")
    if dag.out_type not in (FLOAT, VEC3):
        raise InputError(f"'{dag.entry}' must return float or vec3 to render, not {dag.out_type}")
    x, y = pixel_inputs(width, height)
    inputs = {"x": x, "y": y}
    if "t" in names:
        inputs["t"] = np.full_like(x, t)
    lanes = evaluate(dag, inputs)
    if lanes.shape[0] == 1:
        lanes = np.repeat(lanes, 3, axis=0)
    return lanes.T.reshape(height, width, 3)


def cmd_render(args) -> int:
    width, height = parse_size(args.size)
    out = Path(args.output)
    if out.suffix.lower() not in (".png", ".exr"):
        raise UsageError(f"-o '{out}': the image must end in .png or .exr")
    dag = compile_file(args.file, args.entry)
    start = time.perf_counter()
    rgb = render_image(dag, width, height, args.time)
    seconds = time.perf_counter() - start
    write_image(out, rgb)
    nan = int(np.isnan(rgb).any(axis=2).sum())
    if nan:
        print(f"warning: {nan} pixels are NaN (written as 0)")
    print(f"wrote {out} ({width}x{height}) in {seconds * 1e3:.1f} ms "
          f"({seconds / (width * height) * 1e9:.1f} ns/pixel, interpreter)")
    return 0
