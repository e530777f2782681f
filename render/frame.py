"""Rendering one frame of a scene program: pixel centres in, an (H, W, 3) float image out.

A scene program is `main(x, y, t, path)`; x, y are per-pixel, t and path per-frame uniforms.
Modes: the plain program (one sample at the pixel centre), a smoothed program under a
schedule, N-sample Gaussian supersampling (sigma 0.5 px, the program run entirely as one
Monte-Carlo group drawing from a sample pattern), and the ground truth (the same with many
samples, on its own streams).
"""
from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass

import numpy as np

from shd_lang import patterns
from shd_lang.dag import Dag
from shd_lang.rules.lower import LowerConfig, lower
from shd_lang.rules.schedule import RuleChoice, Schedule
from shd_lang.scene import PIXEL_SIGMA, RANDOM_INPUTS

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


def stream_seed(stream: int, frame: Frame, extra: int = 0) -> int:
    """A 63-bit seed per (suite, stream, frame): independent generators per use."""
    text = f"{SUITE_SEED}|{stream}|{frame.path}|{frame.time!r}|{extra}"
    return int.from_bytes(hashlib.blake2b(text.encode(), digest_size=8).digest(), "little") >> 1


def sigmas_of(dag: Dag) -> dict[str, float]:
    return {name: PIXEL_SIGMA for name in RANDOM_INPUTS if any(d.name == name for d in dag.inputs)}


def smoothed_program(dag: Dag, schedule: Schedule, pattern: str = patterns.DEFAULT) -> Dag:
    """`dag` under `schedule`; its Monte-Carlo groups (mc:N) draw from `pattern`."""
    cfg = LowerConfig(want_variance=False, pattern=pattern)
    return lower(dag, schedule, sigmas_of(dag), cfg).dag


def supersampled_program(dag: Dag, samples: int, seed: int,
                         pattern: str = patterns.DEFAULT) -> Dag:
    """The whole program as one Monte-Carlo group: the mean of f over `samples` Gaussian
    jitters of the pixel centre, drawn from `pattern` (lang/patterns.py)."""
    choice = RuleChoice("mc", (("n", str(samples)),))
    cfg = LowerConfig(want_variance=False, seed=seed, any_mc_size=True, pattern=pattern)
    return lower(dag, Schedule(choice), sigmas_of(dag), cfg).dag


def _inputs(dag: Dag, frame: Frame) -> dict:
    x, y = frame.pixels()
    values = {"x": x, "y": y, "t": frame.time, "path": float(frame.path)}
    return {d.name: values[d.name] for d in dag.inputs}


@dataclass
class Rendered:
    image: np.ndarray  # (H, W, 3), raw (unclamped) values
    seconds: float  # evaluation only: excludes compiling and loading


def render(dag: Dag, frame: Frame, backend: str = "c", threads: int = 1,
           warmup: bool = True) -> Rendered:
    """Evaluate a scene program (plain or already smoothed) at every pixel centre. The time
    is of one evaluation after a warm-up run (with warmup=False: of the only run)."""
    inputs = _inputs(dag, frame)
    if backend == "interp":
        start = time.perf_counter()
        lanes = interp_chunked(dag, inputs, frame.width * frame.height)
        seconds = time.perf_counter() - start
    else:
        from shd_backend_c.compile import compile_dag

        varying = [n for n in ("x", "y") if n in inputs]
        prog = compile_dag(dag, varying=varying)
        n = frame.width * frame.height
        var = np.stack([inputs[name] for name, _ in prog.layout.varying]) if prog.layout.varying \
            else np.zeros((0, n))
        uni = np.array([inputs[name] for name, _ in prog.layout.uniform], dtype=np.float64)
        out = np.empty((prog.layout.outputs, n))
        if warmup:
            prog.run(var, uni, 0, threads, out)  # page faults, thread start
            start = time.perf_counter()
            prog.run(var, uni, 0, threads, out)
            seconds = time.perf_counter() - start
        else:  # one long run (a ground truth): in blocks, so Ctrl-C and kill act between them
            start = time.perf_counter()
            samples = max([nd.attrs[1] for nd in dag.nodes.values() if nd.op == "mc"] or [1])
            step = max(1024, C_BLOCK // samples)
            for lo in range(0, n, step):
                hi = min(n, lo + step)
                out[:, lo:hi] = prog.run(var[:, lo:hi], uni, lo, threads)
            seconds = time.perf_counter() - start
        lanes = out
    return Rendered(lanes_to_image(lanes, frame.width, frame.height), seconds)


C_BLOCK = 1 << 24  # sample evaluations per C call when rendering in blocks
INTERP_CHUNK = 1 << 18  # values per node the interpreter holds at once (samples included)


def interp_chunked(dag: Dag, inputs: dict, n: int) -> np.ndarray:
    """The interpreter's output lanes (lanes, n), evaluated a block of points at a time so
    memory stays bounded at any frame size and sample count; each point keeps its index,
    which its Monte-Carlo draws depend on, so the result equals one evaluation of all."""
    from shd_lang.interp import bind_inputs, run_nodes

    bound, n = bind_inputs(dag, inputs, n)
    samples = max([nd.attrs[1] for nd in dag.nodes.values() if nd.op == "mc"] or [1])
    step = max(1, INTERP_CHUNK // samples)
    out = np.empty((len(dag.outputs), n))
    for lo in range(0, n, step):
        hi = min(n, lo + step)
        part = {k: v[lo:hi] for k, v in bound.items()}
        part[("#point", 0)] = np.arange(lo, hi, dtype=np.float64)
        values = run_nodes(dag, part, hi - lo)
        for i, o in enumerate(dag.outputs):
            out[i, lo:hi] = np.broadcast_to(values[o], (hi - lo,))
    return out


def lanes_to_image(lanes: np.ndarray, width: int, height: int) -> np.ndarray:
    """Output lanes (lanes, W*H) as an (H, W, 3) image; a grey program is replicated."""
    lanes = lanes[:3] if lanes.shape[0] >= 3 else np.repeat(lanes[:1], 3, axis=0)
    return lanes.T.reshape(height, width, 3)
