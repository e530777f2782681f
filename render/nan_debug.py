"""`--debug-nan` on a rendered frame: which pixels are NaN or infinite, and the node that
made them (lang/nan_trace.py, run by the interpreter at those pixels only)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shd_lang.dag import Dag
from shd_lang.nan_trace import Trace, trace

from .frame import Frame


@dataclass
class FrameTrace:
    trace: Trace  # over the bad pixels only
    pixels: np.ndarray  # their indices in the frame (row-major)
    total: int  # pixels in the frame
    width: int
    height: int

    @property
    def bad_count(self) -> int:
        return len(self.pixels)

    @property
    def backend_only(self) -> int:
        """Bad pixels of the rendered image that the interpreter computes as finite."""
        return len(self.pixels) - self.trace.bad_count

    def mask(self) -> np.ndarray:
        """(H, W, 3) image: 1 where the pixel is NaN or infinite, else 0."""
        m = np.zeros(self.total)
        m[self.pixels] = 1.0
        return np.repeat(m.reshape(self.height, self.width, 1), 3, axis=2)

    def where(self, point: int) -> str:
        p = int(self.pixels[point])
        return f"pixel ({p % self.width}, {p // self.width})"


def bad_pixels(image: np.ndarray) -> np.ndarray:
    """Row-major indices of the pixels with a non-finite channel."""
    return np.flatnonzero(~np.isfinite(image).all(axis=2).ravel())


def trace_frame(program: Dag, frame: Frame, image: np.ndarray) -> FrameTrace:
    """Trace the bad pixels of `image`, rendered from `program` (plain, smoothed or
    supersampled) on `frame`."""
    idx = bad_pixels(image)
    x, y = frame.pixels()
    values = {"x": x[idx], "y": y[idx], "t": frame.time, "path": float(frame.path)}
    inputs = {d.name: values[d.name] for d in program.inputs}
    tr = trace(program, inputs, len(idx), point_index=idx)
    return FrameTrace(tr, idx, frame.width * frame.height, frame.width, frame.height)
