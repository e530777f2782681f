"""Ground truth: the mean of f over many Gaussian draws of its random lanes at each point (for a
frame, of each pixel centre with sigma 0.5 px), drawn from the default sample pattern
(lang/patterns.py) on streams of the ground truth's own (for a frame: keyed on suite seed,
"gt" stream, path and frame), so independent of every baseline's and variant's draws and
reproducible bit for bit.

`truth` is the one computation, a supersampled Variant (shd_lang.variant) run at the points:
frames (`ground_truth`), the tuner's points (shd_tuner.problem), `shd eval --truth` and the
REPL's table (with `spread`: also the variance of f over the footprint) are its callers. (The
REPL has one refinement of its own for a single random lane: a quadrature, more accurate at a
point than any sampling.)

A truth is two independent estimates of `samples` each (independent tables and per-point
decorrelations), and their mean. Half the RMSE between the two (after clamping) estimates the
RMSE of that mean, the truth's own error (docs/benchmark.md#ground-truth): a reported error
far below it would mean nothing. Frames and tuning points are cached on disk by (program,
points, samples, pattern), so each is computed once (SHD_NO_CACHE=1: computed, and neither
read nor written)."""
from __future__ import annotations

import hashlib
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from shd_lang import patterns
from shd_lang.binding import Binding
from shd_lang.dag import Dag
from shd_lang.fileio import atomic_path, cache_root
from shd_lang.variant import Choice, variant

from .image_error import rmse
from .frame import STREAM_GT, Frame, frame_values, lanes_to_image, seed_of, stream_seed
from .points import run

SAMPLES = 1024  # per estimate; a truth is two
STREAM_POINTS = 3  # the streams of truths at given points (shd eval, the REPL)


@dataclass(frozen=True)
class Truth:
    halves: np.ndarray  # the two independent estimates, stacked on axis 0: raw values
    seconds: float  # to compute them (0 when cached)
    cached: bool
    spreads: np.ndarray | None = None  # with spread=True: each estimate's Var f, stacked

    @property
    def image(self) -> np.ndarray:
        """The mean of the two estimates: raw values (clamp before comparing)."""
        return 0.5 * (self.halves[0] + self.halves[1])

    @property
    def own_rmse(self) -> float:
        """The estimated RMSE of `image` after clamping: rmse(clamped halves) / 2."""
        return rmse(self.halves[0], self.halves[1]).rmse / 2.0  # NaN as 0: the metric's way

    @property
    def own_error(self) -> np.ndarray:
        """Per value, the estimated error of `image`: |half 0 - half 1| / 2."""
        return 0.5 * np.abs(self.halves[0] - self.halves[1])

    @property
    def variance(self) -> np.ndarray | None:
        return None if self.spreads is None else 0.5 * (self.spreads[0] + self.spreads[1])


def program_key(dag: Dag) -> str:
    text = ",".join(dag.nodes) + "->" + ",".join(dag.outputs)
    return hashlib.blake2b(text.encode(), digest_size=10).hexdigest()


def truth_dir() -> Path:
    return cache_root() / "truth"


def cached_pair(key: str | None, compute: Callable[[int], np.ndarray]
                ) -> tuple[np.ndarray, float, bool]:
    """The two estimates (stacked) cached under `key` (one .npy of both; the key is
    completed with the pattern they are drawn from), or computed by compute(0) and compute(1)
    (independent streams) and cached; key None or SHD_NO_CACHE set: computed, not cached.
    Returns (halves, seconds, cached)."""
    path = None if key is None else truth_dir() / f"{key}-{patterns.DEFAULT}-pair.npy"
    use_cache = path is not None and not os.environ.get("SHD_NO_CACHE")
    if use_cache and path.exists():
        return np.load(path), 0.0, True
    start = time.perf_counter()
    halves = np.stack([compute(0), compute(1)])
    seconds = time.perf_counter() - start
    if use_cache:
        save_npy(path, halves)
    return halves, seconds, False


def truth(program: Dag, binding: Binding, values: dict, n: int, key: str | None,
          seeds: tuple[int, int], samples: int = SAMPLES, backend: str = "c",
          threads: int = 0, shape: Callable[[np.ndarray], np.ndarray] = lambda a: a,
          spread: bool = False) -> Truth:
    """The ground truth of `program` at n points (`values` by input name): two estimates,
    each the mean over `samples` pattern draws of the binding's random lanes on its own
    seed, each as shape(lanes (lanes, n)); with `spread`, also each estimate of Var f. Cached
    under `key` (which must name the program, the points, `samples` and the shape), or not
    at all for key None."""
    threads = threads or os.cpu_count() or 1

    def estimate(half: int) -> np.ndarray:
        v = variant(program, binding, Choice.supersample(samples), seeds[half], variance=spread)
        out = run(v, values, n, backend, threads)
        if spread:
            return np.stack([shape(out[:v.means]), shape(out[v.means:])])
        return shape(out)

    halves, seconds, cached = cached_pair(key, estimate)
    if spread:
        return Truth(halves[:, 0], seconds, cached, halves[:, 1])
    return Truth(halves, seconds, cached)


def ground_truth(program: Dag, binding: Binding, frame: Frame, samples: int = SAMPLES,
                 backend: str = "c", threads: int = 0) -> Truth:
    """The frame's ground truth as an (H, W, 3) image of raw values."""
    key = (f"{program_key(program)}-{frame.width}x{frame.height}-p{frame.path}-"
           f"t{frame.time!r}-n{samples}")
    seeds = (stream_seed(STREAM_GT, frame, 0), stream_seed(STREAM_GT, frame, 1))
    return truth(program, binding, frame_values(frame), frame.width * frame.height, key, seeds,
                 samples, backend, threads,
                 lambda lanes: lanes_to_image(lanes, frame.width, frame.height))


def save_npy(path: Path, array: np.ndarray) -> None:
    """Write an .npy file atomically (a temporary name in the same folder, then a rename), so
    concurrent writers and readers of the cache never see half a file."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.save(f, array)


def point_truth(program: Dag, binding: Binding, values: dict, n: int, samples: int,
                backend: str = "interp") -> Truth:
    """The truth at n given points (`shd eval --truth`, the REPL), with the spread of f and
    on streams of its own; not cached."""
    seeds = (seed_of(STREAM_POINTS, 0), seed_of(STREAM_POINTS, 1))
    return truth(program, binding, values, n, None, seeds, samples, backend, 1, spread=True)
