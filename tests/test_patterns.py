"""Sample patterns (lang/patterns.py): every draw exactly N(0, 1), the N-point estimate
unbiased, and the C backend's emitted tables and decorrelation the interpreter's numbers."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from shd_lang import patterns
from shd_lang.patterns import PATTERNS, draws, table

stats = pytest.importorskip("scipy.stats")

TABLE_PATTERNS = [p for p in PATTERNS if p != "random"]


def _estimates(pattern: str, n: int, lanes: int, fs, seeds: int, points: int = 64):
    """Per integrand of `fs`, one estimate per (seed, point): the mean of f over the n draws
    of that point; (seeds, points) arrays."""
    pts = np.arange(points, dtype=np.float64)
    out = [[] for _ in fs]
    for seed in range(seeds):
        z = draws(pattern, "0123456789abcdef", seed, pts, n, tuple(range(lanes)))
        for k, f in enumerate(fs):
            out[k].append(f(z).mean(axis=1))
    return [np.stack(o) for o in out]


def _unbiased(est: np.ndarray, exact: float) -> None:
    """The mean over seeds (independent patterns) against the exact value, within 4.5
    standard errors of the per-seed means (which are independent)."""
    per_seed = est.mean(axis=1)
    se = per_seed.std(ddof=1) / math.sqrt(len(per_seed))
    assert abs(per_seed.mean() - exact) <= 4.5 * se + 1e-12, (per_seed.mean(), exact, se)


@pytest.mark.parametrize("pattern", PATTERNS)
@pytest.mark.parametrize("n,lanes", [(1, 2), (8, 2), (5, 3), (16, 1)])
def test_the_estimate_is_unbiased_for_a_radial_and_a_smooth_integrand(pattern, n, lanes):
    """E[exp(-|z|^2)] = 3^(-L/2) is the integrand that catches a pattern whose radii are
    fixed (a rotation alone decorrelates angles only); E[cos(a.z)] = exp(-|a|^2 / 2)."""
    a = np.array([0.9, -1.7, 0.4][:lanes])
    radial, smooth = _estimates(pattern, n, lanes, [lambda z: np.exp(-(z * z).sum(axis=2)),
                                                    lambda z: np.cos(z @ a)], 200)
    _unbiased(radial, 3.0 ** (-lanes / 2))
    _unbiased(smooth, math.exp(-0.5 * float(a @ a)))


@pytest.mark.parametrize("pattern", TABLE_PATTERNS)
def test_each_draw_is_marginally_exactly_normal(pattern):
    """Draw 0 and draw n-1 of one point, over 600 seeds: a standard normal (KS test), in
    every lane."""
    n, lanes = 8, 3
    z = np.stack([draws(pattern, "fedcba9876543210", seed, np.array([3.0]), n, (0, 1, 2))[0]
                  for seed in range(600)])  # (seeds, n, lanes)
    for i in (0, n - 1):
        for j in range(lanes):
            assert stats.kstest(z[:, i, j], "norm").pvalue > 1e-3, (i, j)


def test_a_rotated_fixed_pattern_would_be_biased():
    """The unbiasedness check above can fail: the same lattice without its random shift
    (one fixed radius set, rotated per point) misses E[exp(-|z|^2)] = 1/3 at N = 2 by 0.02,
    where the shifted lattice, at the same N, meets it."""
    u = (np.arange(2) + 0.5) / 2  # the lattice's radial lane, unshifted
    r2 = -2.0 * np.log(u)  # a rotation does not change |z|
    fixed = np.exp(-r2).mean()
    assert abs(fixed - 1 / 3) > 0.02
    (radial,) = _estimates("lattice", 2, 2, [lambda z: np.exp(-(z * z).sum(axis=2))], 200)
    _unbiased(radial, 1 / 3)


@pytest.mark.parametrize("pattern", TABLE_PATTERNS)
def test_a_pattern_beats_independent_draws_at_equal_n(pattern):
    """The point of a pattern: at N = 16 the estimate of a smooth integrand varies much less
    than with independent draws (variance ratio > 2; Latin hypercube's is the smallest)."""
    f = lambda z: np.cos(z @ np.array([1.3, 0.7]))  # noqa: E731
    var = {p: _estimates(p, 16, 2, [f], 40)[0].var() for p in ("random", pattern)}
    assert var["random"] > 2 * var[pattern], var


def test_tables_are_read_only_copies_of_exact_size():
    t = table("lattice", 8, 2, 123)
    assert t.shape == (patterns.tables(8), 8, 2) and not t.flags.writeable
    assert patterns.tables(1024) == 1 and patterns.tables(64) == 16
    assert all(patterns.tables(n) * n <= 1024 or patterns.tables(n) == 1 for n in range(1, 2000, 37))


@pytest.mark.gcc
def test_the_emitted_table_holds_the_patterns_numbers_and_c_agrees_with_the_interpreter():
    """The C source carries the table as exact hex literals; C and the interpreter draw the
    same samples for every pattern, for 1, 2 and 3 random inputs of a group."""
    from helpers import evaluate_c
    from shd_backend_c.emit import emit
    from shd_lang.compile import compile_source
    from shd_lang.interp import evaluate
    from shd_lang.rules.lower import LowerConfig, lower
    from shd_lang.rules.schedule import RuleChoice, Schedule

    src = ("float f(float a, float b, float c) { return step(0.3, sin(3.0 * a) * b) + "
           "fract(c * 1.7) * a; }")
    dag = compile_source(src, "<test>", "f")
    pts = {"a": np.linspace(-2, 2, 40), "b": np.linspace(1, 3, 40), "c": np.linspace(0, 5, 40)}
    for pattern in PATTERNS:
        for sig in ({"a": 0.3}, {"a": 0.3, "b": 0.2}, {"a": 0.3, "b": 0.2, "c": 0.5}):
            cfg = LowerConfig(seed=5, pattern=pattern, any_mc_size=True)
            low = lower(dag, Schedule(RuleChoice("mc", (("n", "6"),))), sig, cfg).dag
            (group,) = [nd for nd in low.nodes.values() if nd.op == "mc"]
            source, _ = emit(low, varying=list(pts))
            if pattern != "random":
                key, n, seed, flags, _ = group.attrs
                t = table(pattern, n, flags.count("r"), patterns.group_streams(key, seed)[1])
                body = re.search(r"static const double shd_pattern_\w+\[(\d+)\] = \{(.*?)\};",
                                 source, re.S)
                assert int(body[1]) == t.size
                got = [float.fromhex(x) for x in body[2].replace(",", " ").split()]
                assert got == list(t.ravel())
            else:
                assert "shd_pattern_" not in source
            np.testing.assert_allclose(evaluate_c(low, pts), evaluate(low, pts), rtol=1e-13,
                                       atol=1e-13, err_msg=f"{pattern} {sorted(sig)}")
