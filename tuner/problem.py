"""The tuning problem: a scene program, its gene space and its fixed tuning set
(docs/benchmark.md#the-tuning-set-and-the-tuning-error).

The tuning set is a seeded set of points (x, y, t) — x ~ U[0, W), y ~ U[0, H), t ~ U[0, 1] on
one camera path — the same for every variant of a program. Its ground truth is the clamped
mean of f over many Gaussian jitters of (x, y) (sigma 0.5 px, t held), drawn from the sample
pattern as two independent estimates (whose difference estimates the truth's own error),
computed once and cached on disk like the frame ground truth. The `sampled` rho
constants are estimated once from Gaussian neighbourhoods of the first tuning points.
"""
from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass

import numpy as np

from shd_lang.dag import Dag
from shd_lang.rules.lower import LowerConfig
from shd_lang.rules.sampled import estimate_correlations
from shd_render.frame import SUITE_SEED, sigmas_of, supersampled_program
from shd_render.truth import SAMPLES, Truth, cached_pair, program_key

from .genome import GeneSpace

STREAM_TUNE_POINTS, STREAM_TUNE_GT, STREAM_TUNE_MC = 11, 12, 13
TUNE_VARYING = ("x", "y", "t")


def _seed(*parts) -> int:
    text = "|".join(map(str, (SUITE_SEED, *parts)))
    return int.from_bytes(hashlib.blake2b(text.encode(), digest_size=8).digest(), "little") >> 1


@dataclass(frozen=True)
class TuningSet:
    width: int = 480
    height: int = 320
    points: int = 5000
    truth_samples: int = SAMPLES
    path: int = 1
    rho_points: int = 100
    rho_samples: int = 256

    def sample(self) -> np.ndarray:
        """(3, points): rows x, y, t."""
        rng = np.random.default_rng(_seed(STREAM_TUNE_POINTS, self.width, self.height,
                                          self.points, self.path))
        x = rng.uniform(0.0, self.width, self.points)
        y = rng.uniform(0.0, self.height, self.points)
        t = rng.uniform(0.0, 1.0, self.points)
        return np.stack([x, y, t])


@dataclass
class Problem:
    dag: Dag
    space: GeneSpace
    tuning: TuningSet
    points: np.ndarray  # (3, n)
    truth: np.ndarray  # (lanes, n), clamped to [0, 1]
    rho_table: dict
    truth_seconds: float = 0.0
    truth_cached: bool = False
    truth_rmse: float = 0.0  # the truth's own error, estimated from its two halves

    @property
    def sigmas(self) -> dict:
        return sigmas_of(self.dag)

    def lower_config(self) -> LowerConfig:
        return LowerConfig(want_variance=False, rho_table=self.rho_table,
                           seed=_seed(STREAM_TUNE_MC))

    def bind(self, layout) -> tuple[np.ndarray, np.ndarray]:
        return bind_points(self.points, self.tuning.path, layout)

    @staticmethod
    def build(dag: Dag, tuning: TuningSet, threads: int = 0) -> "Problem":
        names = {d.name for d in dag.inputs}
        if not set(TUNE_VARYING) <= names:
            raise ValueError("the tuner needs a scene program main(x, y, t, path)")
        space = GeneSpace.of(dag, set(sigmas_of(dag)))
        points = tuning.sample()
        truth = points_truth(dag, tuning, points, threads)
        k = min(tuning.rho_points, tuning.points)
        sample = {"x": points[0, :k], "y": points[1, :k], "t": points[2, :k],
                  "path": np.full(k, float(tuning.path))}
        cfg = LowerConfig(sample_points={n: sample[n] for n in names},
                          samples_per_point=tuning.rho_samples, seed=_seed("rho"))
        lanes = {d.name: d.type.lanes for d in dag.inputs}
        sig = {n: (float(v),) * lanes[n] for n, v in sigmas_of(dag).items()}
        rho = estimate_correlations(dag, sig, cfg)
        return Problem(dag, space, tuning, points, truth.image, rho, truth.seconds,
                       truth.cached, truth.own_rmse)


def points_truth(dag: Dag, tuning: TuningSet, points: np.ndarray,
                 threads: int = 0) -> Truth:
    """The clamped ground truth (lanes, n) of the tuning points, from two independent
    estimates of `truth_samples` each (shd_render.truth.cached_pair)."""
    from shd_backend_c.compile import compile_dag

    key = (f"{program_key(dag)}-tune-{tuning.width}x{tuning.height}-p{tuning.path}-"
           f"n{tuning.points}-s{tuning.truth_samples}")

    def estimate(half: int) -> np.ndarray:
        ss = supersampled_program(dag, tuning.truth_samples,
                                  _seed(STREAM_TUNE_GT, tuning.path, half))
        prog = compile_dag(ss, varying=list(TUNE_VARYING))
        var, uni = bind_points(points, tuning.path, prog.layout)
        return prog.run(var, uni, 0, threads or os.cpu_count() or 1)

    t = cached_pair(key, estimate)
    return Truth(np.clip(t.image, 0.0, 1.0), t.own_rmse, t.seconds, t.cached)


def bind_points(points: np.ndarray, path: int, layout) -> tuple[np.ndarray, np.ndarray]:
    """The (varying, uniform) arrays of a compiled program's layout for the tuning points:
    x, y, t vary per point; the camera path is the one uniform."""
    rows = {name: points[i] for i, name in enumerate(TUNE_VARYING)}
    var = np.stack([rows[name] for name, _ in layout.varying])
    uni = np.array([{"path": float(path)}[name] for name, _ in layout.uniform], dtype=np.float64)
    return var, uni
