"""The GLSL backend's entry points: a variant's shader text, and running it on OpenGL.

    source(v, flavor)          the fragment shader of a Variant (shd_lang.variant), as text
    run_points(v, values, n)   its output lanes at n points (the `points` flavor), like the C
                               backend's entry point: what the tests compare with the
                               interpreter
    render_frame(v, frame)     a frame (H, W, 3) drawn by a frame flavor: what `shd render
                               --backend glsl` and the report's comparisons use
    time_points, time_frames   draws timed with glFinish: `shd tune --time-on glsl`
Everything runs in float32 on the GL implementation at hand (gl.py); results come back as
float64 arrays for comparison with the other backends.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from shd_lang.diagnostics import InputError
from shd_lang.variant import Variant

from . import gl
from .emit import Shader, emit

MAX_WIDTH = 4096  # points per texture row in the points flavor


def _name(v: Variant) -> str:
    for span in v.program.spans.values():
        return span.file
    return v.program.entry


def shader(v: Variant, flavor: str, fit=None, path: float = 1.0) -> Shader:
    return emit(v.dag, v.layout, flavor, _name(v), fit, path=path)


def source(v: Variant, flavor: str, fit=None, path: float = 1.0) -> str:
    return shader(v, flavor, fit, path).source


@lru_cache(maxsize=64)
def _compiled(text: str, flavor: str, name: str, layout) -> gl.Compiled:
    return gl.compile_shader(Shader(text, flavor, layout, {}), name)


def compiled(s: Shader, name: str) -> gl.Compiled:
    c = _compiled(s.source, s.flavor, name, s.layout)
    return gl.Compiled(s, c.program, c.vao)


class _Points:
    """A variant's points flavor set up for n points: compiled, inputs in a texture."""

    def __init__(self, v: Variant, values, n: int, point0: int = 0):
        var, uni = v.pack({d.name: values[d.name] for d in v.dag.inputs}, n)
        self.c = compiled(shader(v, "points"), _name(v))
        self.n = n
        self.width = max(1, min(n, MAX_WIDTH))
        self.rows = -(-n // self.width)
        grid = np.zeros((max(1, var.shape[0]) * self.rows, self.width), dtype=np.float32)
        for k in range(var.shape[0]):
            padded = np.zeros(self.rows * self.width)
            padded[:n] = var[k]
            grid[k * self.rows:(k + 1) * self.rows] = padded.reshape(self.rows, self.width)
        self.tex = gl.input_texture(grid)
        for name, value in (("shd_inputs", 0), ("shd_width", self.width), ("shd_rows", self.rows),
                            ("shd_point0", float(point0)), ("shd_uniforms", list(uni) or [0.0]),
                            ("shd_lane0", 0)):
            self.c.set(name, value)

    def lanes(self, lane0: int) -> np.ndarray:
        self.c.set("shd_lane0", lane0)
        img = gl.draw(self.c, self.width, self.rows, textures=[(0, self.tex)])
        return img.reshape(self.rows * self.width, 4)[:self.n].astype(np.float64)

    def close(self) -> None:
        self.tex.release()


def run_points(v: Variant, values, n: int, point0: int = 0) -> np.ndarray:
    """The variant's output lanes (lanes, n) at n points, evaluated in float32 on GL."""
    pts = _Points(v, values, n, point0)
    try:
        out = np.empty((v.layout.outputs, n))
        for lane0 in range(0, v.layout.outputs, 4):
            top = min(4, v.layout.outputs - lane0)
            out[lane0:lane0 + top] = pts.lanes(lane0)[:, :top].T
        return out
    finally:
        pts.close()


def time_points(v: Variant, values, n: int, repeats: int) -> list[float]:
    """Seconds of each of `repeats` draws of the variant's first four lanes at n points (after
    a warm-up), each ended by glFinish: the search's timing under `shd tune --time-on glsl`."""
    pts = _Points(v, values, n)
    try:
        return gl.timed_draws(pts.c, pts.width, pts.rows, repeats, textures=[(0, pts.tex)])
    finally:
        pts.close()


def frame_uniforms(s: Shader, frame) -> dict[str, float]:
    """The uniform values of a frame flavor's shader for `frame` (t, path, resolution)."""
    values = {"t": frame.time, "path": float(frame.path)}
    out = {}
    for (name, lane), uniform in s.uniforms.items():
        if name not in values:
            raise InputError(f"a frame has no value for the per-call input '{name}'")
        out[uniform] = values[name]
    return out


def _frame_program(v: Variant, frame, flavor: str) -> gl.Compiled:
    s = shader(v, flavor, path=float(frame.path))
    c = compiled(s, _name(v))
    if flavor == "shadertoy":  # t is iTime; the path is the source's #define
        c.set("iResolution", (float(frame.width), float(frame.height), 1.0))
        c.set("iTime", float(frame.time))
        return c
    for uniform, value in frame_uniforms(s, frame).items():
        c.set(uniform, value)
    c.set("shd_resolution", (float(frame.width), float(frame.height)))
    return c


def render_frame(v: Variant, frame, flavor: str = "glsl330") -> np.ndarray:
    """The variant's means drawn as a frame: (H, W, 3) float64, row 0 the top row."""
    img = gl.draw(_frame_program(v, frame, flavor), frame.width, frame.height)
    return img[::-1, :, :3].astype(np.float64)


def time_frames(variants: list[Variant], frame, repeats: int) -> list[list[float] | str]:
    """Milliseconds of each variant's frame draws, `repeats` rounds taking turns (A B C A B
    C ...), each draw after an untimed one and ended by glFinish: the re-measurement's
    timing under `shd tune --time-on glsl`. A variant with no GLSL form (the paper-style
    baseline) gets the reason instead of its runs."""
    programs: list[gl.Compiled | None] = []
    out: list[list[float] | str] = []
    for v in variants:
        try:
            programs.append(_frame_program(v, frame, "glsl330"))
            out.append([])
        except InputError as e:
            programs.append(None)
            out.append(f"not timed on GLSL: {e}")
    for _ in range(repeats):
        for k, c in enumerate(programs):
            if c is not None:
                out[k].append(gl.timed_draws(c, frame.width, frame.height, 1)[0] * 1e3)
    return out
