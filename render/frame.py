"""Rendering one frame of a variant: pixel centres in, an (H, W, 3) float image out.

A scene program is `main(x, y, t, path)` and a pixel shader `main(x, y[, t])`; under the
pixel binding (shd_lang.binding.Binding.pixels) x, y are per pixel and t, path per-frame
uniforms. What is rendered is a Variant (shd_lang.variant): the plain program, a smoothed
one under a schedule, N-sample supersampling, or (render/truth.py) the ground truth.
render/points.py evaluates a variant at any points, on either backend, in blocks.
"""
from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass

import numpy as np

from shd_backend_c.api import load
from shd_backend_glsl.api import render_frame
from shd_lang.variant import Choice, Variant

from .points import interp_chunked, values_for

SUITE_SEED = 2018
STREAM_GT, STREAM_SS = 1, 2


@dataclass(frozen=True)
class Frame:
    width: int = 480
    height: int = 320
    time: float = 0.0
    path: int = 1

    def pixels(self) -> tuple[np.ndarray, np.ndarray]:
        """Pixel centres (i + 1/2, j + 1/2), row-major from the top-left pixel."""
        jj, ii = np.mgrid[0:self.height, 0:self.width]
        return ii.ravel() + 0.5, jj.ravel() + 0.5


def seed_of(*parts) -> int:
    """A 63-bit seed for (the suite seed, *parts): one independent stream per use."""
    text = "|".join(map(str, (SUITE_SEED, *parts)))
    return int.from_bytes(hashlib.blake2b(text.encode(), digest_size=8).digest(), "little") >> 1


def stream_seed(stream: int, frame: Frame, extra: int = 0) -> int:
    """The seed of one stream of one frame (STREAM_GT, STREAM_SS)."""
    return seed_of(stream, frame.path, repr(frame.time), extra)


def variant_seed(choice: Choice, frame: Frame) -> int:
    """The Monte-Carlo seed of a frame's variant: supersampling draws on the frame's own
    supersampling stream; a rule's mc groups on seed 0 (a saved schedule carries its own)."""
    return stream_seed(STREAM_SS, frame) if choice.mode == "supersample" else 0


def sample_values(frame: Frame, names, count: int = 256) -> dict[str, np.ndarray]:
    """Representative values of the inputs `names` over a frame, for rho=sampled choices
    whose schedule carries no correlation table (one saved before tunes recorded it): about
    `count` pixel centres spread evenly over the frame, with its t and path."""
    every = frame_values(frame)
    size = every["x"].size
    idx = np.unique(np.linspace(0, size - 1, min(count, size)).round().astype(int))
    return {n: np.broadcast_to(every[n], (size,))[idx] for n in names if n in every}


def frame_values(frame: Frame) -> dict[str, object]:
    """Every input a frame feeds, by name: the pixel centres, t and the camera path."""
    x, y = frame.pixels()
    return {"x": x, "y": y, "t": frame.time, "path": float(frame.path)}


@dataclass
class Rendered:
    image: np.ndarray  # (H, W, 3), raw (unclamped) values
    seconds: float  # evaluation only: excludes compiling and loading


def render(v: Variant, frame: Frame, backend: str = "c", threads: int = 1) -> Rendered:
    """Evaluate a variant at every pixel centre of `frame`; the time is of one evaluation
    after a warm-up run (the interpreter: of its only run)."""
    values = values_for(v, frame_values(frame))
    n = frame.width * frame.height
    if backend == "interp":
        start = time.perf_counter()
        lanes = interp_chunked(v, values, n)
        seconds = time.perf_counter() - start
    elif backend == "glsl":  # float32, on the OpenGL at hand (shd_backend_glsl)
        render_frame(v, frame)  # compiles (cached) and warms up
        start = time.perf_counter()
        image = render_frame(v, frame)
        return Rendered(image, time.perf_counter() - start)
    else:
        prog = load(v)
        var, uni = v.pack(values, n)
        lanes = np.empty((v.layout.outputs, n))
        prog.run(var, uni, 0, threads, lanes)  # page faults, thread start
        start = time.perf_counter()
        prog.run(var, uni, 0, threads, lanes)
        seconds = time.perf_counter() - start
    return Rendered(lanes_to_image(lanes, frame.width, frame.height), seconds)


def lanes_to_image(lanes: np.ndarray, width: int, height: int) -> np.ndarray:
    """Output lanes (lanes, W*H) as an (H, W, 3) image; a grey program is replicated."""
    lanes = lanes[:3] if lanes.shape[0] >= 3 else np.repeat(lanes[:1], 3, axis=0)
    return lanes.T.reshape(height, width, 3)
