"""Screening (tuner/evaluate.py, tuner/cost.py) must not change what the tune finds: a
variant it builds gets exactly the error the full evaluation gives it, a variant it does not
build gets the interpreter's error (equal to the compiled one to rounding), and the frontier
of a screened search is the frontier the full evaluation gives the same variants.

Times are made deterministic (proportional to the static work), so that a frontier depends
only on the errors and the screening logic, not on the machine's noise; the error runs and
the interpreter are the real ones.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from shd_lang.scene import Scene, compile_scene
from shd_tuner import evaluate as tuner_evaluate
from shd_tuner.archive import Archive
from shd_tuner.cost import CALIBRATION, FIT_MIN, MIN_SLACK, CostModel, work
from shd_tuner.evaluate import CEvaluator
from shd_tuner.genome import parse_genome
from shd_tuner.pareto import frontier
from shd_tuner.problem import Problem, TuningSet
from shd_tuner.search import Search, SearchConfig

CHECKER = Path(__file__).resolve().parent.parent / "examples" / "checkerboard.shd"
SECONDS_PER_WORK = 1e-9


@pytest.fixture(scope="module")
def problem():
    dag, binding = compile_scene(str(CHECKER), Scene("plane", "none"))
    return Problem.build(dag, binding, TuningSet(40, 24, 300, 48))


@pytest.fixture
def work_timing(monkeypatch, problem):
    """run_timing returns the variant's static work times a constant."""
    works = {}

    def program(self, genome):
        source, layout, packed = CEvaluator.program(self, genome)
        works[source] = work(self.problem.variant(genome).dag)
        return source, layout, packed

    def run_timing(source, *args, **kw):
        return True, works[source] * SECONDS_PER_WORK

    monkeypatch.setattr(tuner_evaluate.worker, "run_timing", run_timing)
    return program


def evaluator(problem, ex, program, screen):
    cls = type("Timed", (CEvaluator,), {"program": program})
    return cls(problem, ex, repeats=1, screen=screen)


def test_the_cost_model_fits_and_bounds_its_ratios():
    m = CostModel()
    for w, t in [(100, 1e-7), (200, 2e-7), (100, 3e-7)] * 4:
        m.observe(w, t)
    assert m.ready and len(m.ratios) >= CALIBRATION
    assert m.scale == pytest.approx(1e-9)
    assert m.predict(50) == pytest.approx(5e-8)
    assert m.slack == pytest.approx(3.0)  # the 3x outlier is a third of the ratios


def test_the_per_op_fit_takes_over_when_it_predicts_better():
    """Times made of per-op weights far from the cost column (sin 5x its column, add a
    fifth): the scalar fit is off by up to 2x, the per-op fit learns the weights, is chosen
    once it has been closer on the same variants, and its slack is the floor."""
    import numpy as np
    rng = np.random.default_rng(0)
    true = {"add": 0.2e-9, "mul": 1e-9, "sin": 40e-9, "draw": 16e-9}
    m = CostModel()
    for i in range(FIT_MIN + 3 * CALIBRATION):
        prof = {k: float(rng.integers(0, 50)) for k in true}
        prof["add"] += 1.0
        m.observe(prof, sum(true[k] * n for k, n in prof.items()))
        if i < FIT_MIN:
            assert m.method == "scale"
    assert m.method == "ops" and m.slack == pytest.approx(MIN_SLACK)
    prof = {"add": 100.0, "sin": 3.0}
    assert m.predict(prof) == pytest.approx(140e-9, rel=0.02)
    assert m.scale * work(prof) / 140e-9 > 1.3 or m.scale * work(prof) / 140e-9 < 0.77


@pytest.mark.gcc
def test_a_screened_search_finds_the_full_evaluations_frontier(problem, work_timing):
    config = SearchConfig("ours", population=10, generations=5, seed=3)
    with ThreadPoolExecutor(max_workers=2) as ex:
        screened = evaluator(problem, ex, work_timing, screen=True)
        archive = Archive()
        Search(problem.space, config, screened, archive).run()
        records = archive.of("ours")
        genomes = [parse_genome(r.genome) for r in records]
        full = evaluator(problem, ex, work_timing, screen=False).evaluate(genomes)
    assert screened.screened > 0 and screened.measured >= CALIBRATION, screened.stats()
    for r, f in zip(records, full):
        assert r.fitness.ok == f.ok
        if not f.ok:
            continue
        if r.fitness.estimated:
            assert r.fitness.error == pytest.approx(f.error, rel=1e-9, abs=1e-12)
            assert r.fitness.time == pytest.approx(f.time)  # the model is exact here
        else:
            assert r.fitness.error == f.error and r.fitness.time == f.time
    want = frontier([(f.time, f.error, r.id) for r, f in zip(records, full) if f.ok])
    assert [r.id for r in archive.frontier("ours")] == want
