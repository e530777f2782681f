"""Ground truth: the clamped mean of f over `samples` Gaussian jitters (sigma 0.5 px) per
pixel, from a counter-based generator keyed on (suite seed, "gt" stream, program, path,
frame, pixel) — independent per pixel, reproducible bit for bit. Cached on disk by
(program, frame, size, samples), so each is computed once."""
from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

import numpy as np

from shd_lang.dag import Dag
from shd_lang.fileio import atomic_path, cache_root

from .frame import STREAM_GT, Frame, render, stream_seed, supersampled_program


def program_key(dag: Dag) -> str:
    text = ",".join(dag.nodes) + "->" + ",".join(dag.outputs)
    return hashlib.blake2b(text.encode(), digest_size=10).hexdigest()


def truth_dir() -> Path:
    return cache_root() / "truth"


def ground_truth(dag: Dag, frame: Frame, samples: int = 1000, backend: str = "c",
                 threads: int = 0) -> tuple[np.ndarray, float, bool]:
    """(image, seconds to compute it, whether it came from the cache)."""
    key = f"{program_key(dag)}-{frame.width}x{frame.height}-p{frame.path}-t{frame.time!r}-n{samples}"
    path = truth_dir() / f"{key}.npy"
    if path.exists() and not os.environ.get("SHD_NO_CACHE"):
        return np.load(path), 0.0, True
    threads = threads or os.cpu_count() or 1
    start = time.perf_counter()
    prog = supersampled_program(dag, samples, stream_seed(STREAM_GT, frame))
    image = render(prog, frame, backend, threads, warmup=False).image
    seconds = time.perf_counter() - start
    save_npy(path, image)
    return image, seconds, False


def save_npy(path: Path, array: np.ndarray) -> None:
    """Write an .npy file atomically (a temporary name in the same folder, then a rename), so
    concurrent writers and readers of the cache never see half a file."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.save(f, array)
