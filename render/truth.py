"""Ground truth: the mean of f over many Gaussian jitters of each pixel centre (sigma 0.5 px),
drawn from the default sample pattern (lang/patterns.py) on streams of the ground truth's own
(keyed on suite seed, "gt" stream, path and frame), so independent of every baseline's and
variant's draws and reproducible bit for bit.

A truth is two independent estimates of `samples` each (independent tables and per-pixel
decorrelations), and their mean. Half the RMSE between the two (after clamping) estimates the
RMSE of that mean, the truth's own error (docs/benchmark.md#ground-truth): a reported error
far below it would mean nothing. Cached on disk by (program, frame, size, samples, pattern),
so each is computed once."""
from __future__ import annotations

import hashlib
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from shd_lang import patterns
from shd_lang.dag import Dag
from shd_lang.fileio import atomic_path, cache_root

from .errors import rmse
from .frame import STREAM_GT, Frame, render, stream_seed, supersampled_program

SAMPLES = 1024  # per estimate; a truth is two


@dataclass(frozen=True)
class Truth:
    image: np.ndarray  # the mean of the two estimates: raw values (clamp before comparing)
    own_rmse: float  # estimated RMSE of `image` after clamping: rmse(clamped halves) / 2
    seconds: float  # to compute it (0 when cached)
    cached: bool


def program_key(dag: Dag) -> str:
    text = ",".join(dag.nodes) + "->" + ",".join(dag.outputs)
    return hashlib.blake2b(text.encode(), digest_size=10).hexdigest()


def truth_dir() -> Path:
    return cache_root() / "truth"


def paired(halves: np.ndarray, seconds: float, cached: bool) -> Truth:
    """A truth from its two independent estimates (stacked on axis 0)."""
    own = rmse(halves[0], halves[1]).rmse / 2.0  # clamped, NaN as 0: the error metric's way
    return Truth(0.5 * (halves[0] + halves[1]), own, seconds, cached)


def cached_pair(key: str, compute: Callable[[int], np.ndarray]) -> Truth:
    """The two estimates cached under `key` (one .npy of both; the key is completed with the
    pattern they are drawn from), or computed by compute(0) and compute(1) (independent
    streams) and cached."""
    path = truth_dir() / f"{key}-{patterns.DEFAULT}-pair.npy"
    if path.exists() and not os.environ.get("SHD_NO_CACHE"):
        return paired(np.load(path), 0.0, True)
    start = time.perf_counter()
    halves = np.stack([compute(0), compute(1)])
    seconds = time.perf_counter() - start
    save_npy(path, halves)
    return paired(halves, seconds, False)


def ground_truth(dag: Dag, frame: Frame, samples: int = SAMPLES, backend: str = "c",
                 threads: int = 0) -> Truth:
    """The frame's ground truth, from two estimates of `samples` samples each."""
    key = f"{program_key(dag)}-{frame.width}x{frame.height}-p{frame.path}-t{frame.time!r}-n{samples}"
    threads = threads or os.cpu_count() or 1

    def estimate(half: int) -> np.ndarray:
        prog = supersampled_program(dag, samples, stream_seed(STREAM_GT, frame, half))
        return render(prog, frame, backend, threads, warmup=False).image

    return cached_pair(key, estimate)


def save_npy(path: Path, array: np.ndarray) -> None:
    """Write an .npy file atomically (a temporary name in the same folder, then a rename), so
    concurrent writers and readers of the cache never see half a file."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.save(f, array)
