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

from dataclasses import dataclass

import numpy as np

from shd_lang.binding import Binding
from shd_lang.dag import Dag
from shd_lang.rules.lower import LowerConfig
from shd_lang.rules.sampled import estimate_correlations
from shd_lang.rules.schedule import Schedule
from shd_lang.variant import Choice, Variant, variant
from shd_render.frame import seed_of
from shd_render.truth import SAMPLES, Truth, program_key, truth

from .genome import GeneSpace, Genome

STREAM_TUNE_POINTS, STREAM_TUNE_GT, STREAM_TUNE_MC = 11, 12, 13


def tuning_binding(frames: Binding) -> Binding:
    """The binding of the tuning points: the frames' random lanes, with t varying per point
    too (each tuning point has its own time)."""
    return frames.with_varying("t")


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
        rng = np.random.default_rng(seed_of(STREAM_TUNE_POINTS, self.width, self.height,
                                          self.points, self.path))
        x = rng.uniform(0.0, self.width, self.points)
        y = rng.uniform(0.0, self.height, self.points)
        t = rng.uniform(0.0, 1.0, self.points)
        return np.stack([x, y, t])

    def values(self, points: np.ndarray) -> dict[str, object]:
        """The program's inputs at the tuning points, by name: x, y, t per point, the path."""
        return {"x": points[0], "y": points[1], "t": points[2], "path": float(self.path)}


@dataclass
class Problem:
    dag: Dag
    binding: Binding  # of the frames; the tuning points add t (tuning_binding)
    space: GeneSpace
    tuning: TuningSet
    points: np.ndarray  # (3, n)
    truth: np.ndarray  # (lanes, n), clamped to [0, 1]
    rho_table: dict
    truth_seconds: float = 0.0
    truth_cached: bool = False
    truth_rmse: float = 0.0  # the truth's own error, estimated from its two halves

    @property
    def seed(self) -> int:
        """The Monte-Carlo seed of every variant the tune evaluates and reports."""
        return seed_of(STREAM_TUNE_MC)

    def schedule(self, genome: Genome) -> Schedule:
        """A genome's schedule, carrying the constants its lowering reads (the Monte-Carlo
        seed, the sampled correlations): saved, it rebuilds the same variant."""
        return self.space.schedule(genome).with_constants(self.seed, self.rho_table)

    def variant(self, genome: Genome) -> Variant:
        """The genome's variant on the tuning points (x, y and t per point)."""
        return variant(self.dag, tuning_binding(self.binding), Choice.smooth(self.schedule(genome)))

    def values(self) -> dict[str, object]:
        return self.tuning.values(self.points)

    @staticmethod
    def build(dag: Dag, binding: Binding, tuning: TuningSet, threads: int = 0) -> "Problem":
        names = {d.name for d in dag.inputs}
        if not {"x", "y", "t", "path"} <= names:
            raise ValueError("the tuner needs a scene program main(x, y, t, path)")
        space = GeneSpace.of(dag, binding)
        points = tuning.sample()
        truth = points_truth(dag, binding, tuning, points, threads)
        k = min(tuning.rho_points, tuning.points)
        sample = {n: np.broadcast_to(v, (k,)) if np.ndim(v) == 0 else v[:k]
                  for n, v in tuning.values(points).items()}
        cfg = LowerConfig(sample_points=sample, samples_per_point=tuning.rho_samples,
                          seed=seed_of("rho"))
        rho = estimate_correlations(dag, binding.sigma_map(), cfg)
        return Problem(dag, binding, space, tuning, points, np.clip(truth.image, 0.0, 1.0),
                       rho, truth.seconds, truth.cached, truth.own_rmse)


def tuning_error(values: np.ndarray, truth: np.ndarray) -> tuple[float, int]:
    """§9.3's clamped RMSE, except that a NaN or infinite value counts as maximally wrong
    (max(GT, 1 - GT), at least 1/2) instead of as 0 or its clamp: near a truth of 0 or 1 those
    would cost almost nothing, and the search would keep a variant that breaks. Returns
    (error, how many values were not finite)."""
    values = np.asarray(values, dtype=np.float64)
    t = np.clip(np.nan_to_num(np.asarray(truth, dtype=np.float64)), 0.0, 1.0)
    bad = ~np.isfinite(values)
    d = np.where(bad, np.maximum(t, 1.0 - t), np.clip(np.where(bad, 0.0, values), 0.0, 1.0) - t)
    return float(np.sqrt(np.mean(d * d))), int(bad.sum())


def points_truth(dag: Dag, binding: Binding, tuning: TuningSet, points: np.ndarray,
                 threads: int = 0) -> Truth:
    """The ground truth (lanes, n) of the tuning points, from two independent estimates of
    `truth_samples` each (shd_render.truth.truth): raw values, clamp before comparing."""
    key = (f"{program_key(dag)}-tune-{tuning.width}x{tuning.height}-p{tuning.path}-"
           f"n{tuning.points}-s{tuning.truth_samples}")
    seeds = (seed_of(STREAM_TUNE_GT, tuning.path, 0), seed_of(STREAM_TUNE_GT, tuning.path, 1))
    return truth(dag, tuning_binding(binding), tuning.values(points), tuning.points, key, seeds,
                 tuning.truth_samples, "c", threads)
