"""The tuner must see a variant's error: a variant that produces NaN, an infinity or a badly
inaccurate value on some tuning points must get a large error from the tuning evaluation (not
a hidden one, and not NaN), in the interpreter-based path and (marked gcc) the C path.

The program is a one-node scene, fract(x / 10), whose smoothed value is the fract rule's;
the variants break that rule (monkeypatched in the registry) on part of the tuning points:
NaN where the true value is near 0, +inf where it is near 1, and a finite mean 0.45 too
high. "Large" is what counting each broken point as maximally wrong in the clamped metric
gives at least: every such point is off by max(t, 1 - t) >= 1/2, so the RMSE is at least
sqrt(fraction) / 2 (for the finite bias: 0.45 sqrt(fraction), less a 10% margin).

The interpreter-based path is the tuner's own CEvaluator.evaluate with the interpreter in
place of the compiled library (its per-variant output task is replaced by one that evaluates
the lowered DAG), so its error and NaN bookkeeping are the ones under test.
"""
from __future__ import annotations

import math
import shutil
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from shd_lang.compile import compile_source
from shd_lang.frag import where
from shd_lang.interp import evaluate
from shd_lang.rules import registry
from shd_lang.binding import Binding
from shd_lang.rules.lower import Lowerer
from shd_lang.rules.stat import Stat
from shd_tuner import evaluate as tuner_evaluate
from shd_tuner.evaluate import CEvaluator
from shd_tuner.genome import Gene, GeneSpace
from shd_tuner.problem import Problem, TuningSet

SRC = "float main(float x, float y, float t, float path) { return fract(x * 0.1); }"
N = 400
K = 0.1


def truth_of(x: np.ndarray, sigma: float) -> np.ndarray:
    """E fract(K X), X ~ N(x, sigma^2), by a midpoint rule over +-9 sd (60,001 nodes)."""
    z = np.linspace(-9.0, 9.0, 60001)
    w = np.exp(-0.5 * z * z)
    w /= w.sum()
    v = K * (x[:, None] + sigma * z[None, :])
    return ((v - np.floor(v)) * w).sum(axis=1)


@pytest.fixture(scope="module")
def problem() -> Problem:
    dag = compile_source(SRC)
    binding = Binding.pixels()
    space = GeneSpace.of(dag, binding)
    x = np.linspace(0.0, 100.0, N, endpoint=False) + 0.37
    points = np.stack([x, np.full(N, 5.0), np.full(N, 0.5)])
    truth = np.clip(truth_of(x, binding.sigma_map()["x"][0]), 0.0, 1.0)[None, :]
    return Problem(dag, binding, space, TuningSet(points=N), points, truth, {})


def phase(problem) -> np.ndarray:
    v = K * problem.points[0]
    return v - np.floor(v)


BREAKS = {
    # name: (where the rule is broken, as a function of the reduced mean m, what it returns)
    "nan_near_0": (lambda m: m < 0.15, "nan"),
    "inf_near_1": (lambda m: m > 0.85, "inf"),
    "finite_bias": (lambda m: m < 0.5, "bias"),
}


@pytest.fixture
def broken(request, monkeypatch):
    """The gaussian fract rule, broken as request.param says."""
    name = request.param
    rdef = registry.get("fract", "gaussian")
    original = rdef.fn
    test, kind = BREAKS[name]

    def rule(ctx):
        good = original(ctx)
        mu = ctx.args[0].mean
        m = mu - mu.ap("floor")
        cond = {"nan_near_0": m < 0.15, "inf_near_1": m > 0.85, "finite_bias": m < 0.5}[name]
        bad = {"nan": ctx.const(math.nan), "inf": ctx.const(math.inf), "bias": good.mean + 0.45}[kind]
        return Stat(where(cond, bad, good.mean), good.var)

    monkeypatch.setitem(registry.RULES, ("fract", "gaussian"),
                        registry.RuleDef(rdef.name, rdef.op, rule, rdef.doc, rdef.params, rdef.guarded))
    # lower() projects a rule's mean onto its node's range ([0, 1] for fract), which would
    # turn the inf into 1: what is under test is that the tuner sees what a rule produces
    monkeypatch.setattr(Lowerer, "_in_range", lambda self, nid, st, *_: st)
    return name


def large_error(problem, name) -> float:
    """A NaN or inf point is maximally wrong (off by >= 1/2); the biased points are off by
    0.45 (the biased means stay inside [0, 1], so clamping takes nothing off)."""
    test, kind = BREAKS[name]
    frac = float(np.mean(test(phase(problem))))
    assert 0.1 < frac < 0.6
    return (0.9 * 0.45 if kind == "bias" else 0.5) * math.sqrt(frac)


class InterpEvaluator(CEvaluator):
    """CEvaluator with the interpreter computing each variant's outputs: `program` keeps the
    lowered DAG of each C source, and the output and timing tasks read it back."""

    def __init__(self, problem):
        super().__init__(problem, ThreadPoolExecutor(max_workers=1))
        self.dags = {}

    def program(self, genome):
        source, layout, packed = super().program(genome)
        self.dags[source] = self.problem.variant(genome).dag
        return source, layout, packed


@pytest.fixture
def interp_path(monkeypatch):
    holder = {}

    def run_outputs(source, layout, varying, uniform, timeout, *rest):
        dag = holder["ev"].dags[source]
        inputs = {name: varying[k] for k, (name, _) in enumerate(layout.varying)}
        inputs.update({name: uniform[k] for k, (name, _) in enumerate(layout.uniform)})
        return True, evaluate(dag, inputs, varying.shape[1])

    def run_timing(*args, **kw):
        return True, 1e-6

    monkeypatch.setattr(tuner_evaluate.worker, "run_outputs", run_outputs)
    monkeypatch.setattr(tuner_evaluate.worker, "run_timing", run_timing)
    return holder


def fitness_interp(problem, holder):
    ev = InterpEvaluator(problem)
    holder["ev"] = ev
    (fit,) = ev.evaluate([problem.space.uniform(Gene("gaussian"))])
    return fit


def fitness_c(problem):
    with ThreadPoolExecutor(max_workers=1) as ex:
        (fit,) = CEvaluator(problem, ex, timeout=120.0, repeats=1).evaluate(
            [problem.space.uniform(Gene("gaussian"))])
    return fit


def test_the_good_variant_is_accurate(problem, interp_path):
    fit = fitness_interp(problem, interp_path)
    assert fit.ok and fit.nan == 0 and fit.error < 1e-3, fit


@pytest.mark.parametrize("broken", BREAKS, indirect=True)
def test_interpreter_path_reports_a_large_error(problem, interp_path, broken):
    fit = fitness_interp(problem, interp_path)
    assert fit.ok and not math.isnan(fit.error), fit
    if broken == "nan_near_0":
        assert fit.nan > 0  # the NaN is counted...
    assert fit.error >= large_error(problem, broken), fit  # ...and must cost


@pytest.mark.gcc
@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
@pytest.mark.parametrize("broken", BREAKS, indirect=True)
def test_c_path_reports_a_large_error(problem, broken):
    fit = fitness_c(problem)
    assert fit.ok and not math.isnan(fit.error), fit
    assert fit.error >= large_error(problem, broken), fit


@pytest.mark.gcc
@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_c_path_good_variant(problem):
    fit = fitness_c(problem)
    assert fit.ok and fit.nan == 0 and fit.error < 1e-3, fit
