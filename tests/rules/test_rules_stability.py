"""Numerical stability of every rule of every op (the hard cases of hardcases.py; the full
sweep is bench/stability.py, its results in results/stability/).

Default run: every signature of every op that has rules, under every rule, in the
interpreter (run-time sigma, and constant sigma for the one-variable shapes), on the hardest
points (sigma in {0, 1e-8, 1, 1e4}, a stratified subset): no NaN or infinity where the true
smoothed value is finite, no NaN where it is infinite. Marked gcc: the same in C, and C
agrees with the interpreter. Each check is shown to fail on a deliberately broken rule.
"""
from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

import hardcases as H
import sweep as S
from shd_lang.rules import registry
from shd_lang.rules.lower import Lowerer

HARD_SIGMAS = (0.0, 1e-8, 1.0, 1e4)
PER_SIG_1D, PER_SIG_2D = 40, 12

gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


def two_d(sig: H.Sig) -> bool:
    return any(c["ys"] or c["yc"] for c in sig.cases)


def hardest(sig: H.Sig, per_1d=PER_SIG_1D, per_2d=PER_SIG_2D) -> list[dict]:
    """The points of `sig` whose sigmas are all in HARD_SIGMAS, thinned evenly to at most
    per_1d (per_2d for two random inputs) points, keeping the first and the last."""
    pts = [c for c in sig.cases if c["xs"] in HARD_SIGMAS and c["ys"] in HARD_SIGMAS + (0.0,)
           and c["zs"] in HARD_SIGMAS]
    cap = per_2d if two_d(sig) else per_1d
    if len(pts) > cap:
        idx = np.unique(np.linspace(0, len(pts) - 1, cap).round().astype(int))
        pts = [pts[i] for i in idx]
    return pts


SIGS = H.all_sigs()
_CACHE = S.TruthCache(None)


def problems(res: S.SigResult, c_outs=None) -> list[str]:
    tallies, findings = {}, []
    S.tally_sig(res, c_outs, tallies, findings)
    return [f.line() for f in findings if f.kind != "disagree" or not f.rule.startswith("mc")]


def check_sig(sig: H.Sig, rules=None, with_const=None) -> list[str]:
    cases = hardest(sig)
    res = S.run_sig(sig, _CACHE, rules=rules, cases=cases,
                    with_const=(not two_d(sig)) if with_const is None else with_const)
    return problems(res)


def test_every_op_with_rules_has_hard_cases():
    """The sweep takes the ops from the registry: an op with a smoothing rule (beyond exact
    and mc) and no signature here would go untested."""
    tried = {s.op for s in SIGS}
    missing = [op for op in registry.LANGUAGE_OPS
               if op not in tried and set(registry.rules_for(op)) - {"mc"}]
    assert not missing, f"ops with rules but no hard cases: {missing}"


def test_every_rule_of_an_op_is_swept():
    sig = next(s for s in SIGS if s.op == "mod")
    rules = S.rules_of(sig)
    for name in registry.rules_for("mod"):
        assert any(r == name or r.startswith(name + ":") for r in rules), name
    assert "gaussian:rho=affine" in rules and "mc:2" in rules and "mc:32" in rules


@pytest.mark.parametrize("sig", SIGS, ids=lambda s: f"{s.op}:{s.expr}")
def test_no_nan_or_inf_where_the_truth_is_finite(sig):
    bad = check_sig(sig)
    assert not bad, f"{len(bad)} problems:\n" + "\n".join(bad[:20])


# ---- the checks can fail ---------------------------------------------------------------------
@pytest.fixture
def broken_fract_rule(monkeypatch):
    """The gaussian fract rule, broken the way the sweep found real rules broken: a huge
    coefficient times a vanishing probability (inf * 0) at large |mu|."""
    from shd_lang.frag import Phi
    from shd_lang.rules.stat import Stat

    rdef = registry.get("fract", "gaussian")
    original = rdef.fn

    def broken(ctx):
        good = original(ctx)
        s = ctx.args[0]
        z = s.mean / s.sigma
        return Stat(good.mean + (s.mean * s.mean) * Phi(-z), good.var)

    monkeypatch.setitem(registry.RULES, ("fract", "gaussian"),
                        registry.RuleDef(rdef.name, rdef.op, broken, rdef.doc, rdef.params, rdef.guarded))
    # the range projection would pull the broken mean back into [0, 1]: the check under test
    # is the sweep's, so the rule's own value must reach it
    monkeypatch.setattr(Lowerer, "_in_range", lambda self, nid, st, *_: st)
    S._DAGS.clear()
    yield
    S._DAGS.clear()


def test_a_broken_rule_is_caught(broken_fract_rule):
    sig = next(s for s in SIGS if s.expr == "fract(X)")
    bad = check_sig(sig, rules=["gaussian"])
    assert any("fract(X) [gaussian]" in b and "1e+300" in b for b in bad), bad


def test_nan_where_the_truth_is_infinite_is_caught():
    """exp2 at 1025 overflows; a NaN there (inf - inf) must be reported, inf must not."""
    sig = next(s for s in SIGS if s.expr == "exp2(X)")
    c = H.case(xm=1025.0, xs=1e-8)
    res = S.run_sig(sig, _CACHE, rules=["gaussian"], cases=[c], with_const=False)
    assert res.interp["gaussian"][0, 0] == math.inf and not problems(res)
    res.interp["gaussian"][0, 0] = math.nan
    assert any(p.startswith("nan_at_inf") for p in problems(res))


# ---- the degradations, by value ------------------------------------------------------------------
def one(expr: str, rule: str, **case) -> tuple[float, float]:
    sig = next(s for s in SIGS if s.expr == expr)
    res = S.run_sig(sig, _CACHE, rules=[rule], cases=[H.case(**case)], with_const=False)
    return tuple(float(x) for x in res.interp[rule][:, 0])


@pytest.mark.parametrize("expr,rule,case,want", [
    # Monte Carlo about the first sample: values near the double range keep a finite variance
    ("-X", "mc:32", dict(xm=1e300, xs=0.0), (-1e300, 0.0)),
    # the delta method with sigma = 0 at run time: an infinite partial times 0 is 0
    ("exp(X)", "exact", dict(xm=710.0, xs=0.0), (math.inf, 0.0)),
    ("sqrt(X)", "exact", dict(xm=0.0, xs=0.0), (0.0, 0.0)),
    # 0 / X is 0 (exact over the plain X is the plain 0 / 0, NaN like the plain shader; its
    # secant fallback over a smoothed X is in tests/test_lower.py)
    ("(u / X)", "gaussian", dict(xm=0.0, xs=1e-8), (0.0, 0.0)),
    # Clark's max far from the kink, and clamp far outside its bounds
    ("max(X, u)", "gaussian", dict(xm=-1e300, xs=1e-8), (0.0, 0.0)),
    ("clamp(X, u, w)", "gaussian", dict(xm=1e300, xs=1e-6, w=1.0), (1.0, 0.0)),
    # mod: a deterministic ratio (x mod x), a random divisor with mean 0, a huge kernel
    ("mod(X, X)", "gaussian", dict(xm=1e300, xs=1e-8), (0.0, 0.0)),
    ("mod(X, X)", "box", dict(xm=1e300, xs=1.0), (0.0, 0.0)),
    ("mod(u, X)", "gaussian", dict(xm=0.0, xs=3.0, u=2.5), (0.0, 3.0)),
    ("mod(X, u)", "box", dict(xm=0.0, xs=1e-8, u=1e-300), (5e-301, 0.0)),
    # a tiny negative mean: its reduced value rounds to 1, the breakpoint at 0 is 1e8 sd away
    ("mod(X, u)", "gaussian", dict(xm=-1e-8, xs=1e-17, u=1e9), (1e9, 1e-34)),
    ("mod(X, u)", "tent", dict(xm=-1e-8, xs=1e-17, u=1e9), (1e9, None)),
    # pow with a run-time exponent: x^1000 near 0 is bounded by the kernel's end value
    ("pow(X, u)", "gaussian", dict(xm=1e-5, xs=1e-4, u=1000.0), (0.0, 0.0)),
])
def test_degradations(expr, rule, case, want):
    m, v = one(expr, rule, **case)
    assert math.isfinite(m) or math.isinf(want[0]), (m, v)
    assert m == pytest.approx(want[0], rel=1e-6, abs=1e-300), (m, v)
    if want[1] is not None:
        assert v == pytest.approx(want[1], rel=1e-6, abs=1e-300), (m, v)


def test_select_drops_an_undefined_side():
    """`x < 0 ? 0 : sqrt(x)` with the mean just below 0: the sqrt side is NaN at its mean (its
    true smoothed value does not exist); the mixture keeps the defined side."""
    m, v = one("X < 0.0 ? 0.0 : sqrt(X)", "gaussian", xm=-5e-324, xs=1e-8)
    assert m == 0.0 and v == 0.0


# ---- C ---------------------------------------------------------------------------------------------
C_SIGS = ["-X", "exp(X)", "fract(X)", "floor(X)", "(u / X)", "(X / Y)", "(X * Y)", "max(X, Y)",
          "mod(X, u)", "mod(X, Y)", "mod(X, X)", "pow(X, u)", "pow(X, 0.5)", "clamp(X, u, w)",
          "clamp(X, Y, w)", "smoothstep(u, w, X)", "select(X < u, Y, Z)", "atan(X, Y)",
          "X < 0.0 ? 0.0 : sqrt(X)", "normalize(vec2(X, Y)).x"]


def c_check(sigs: list[H.Sig], per_1d=PER_SIG_1D, per_2d=PER_SIG_2D, rules=None) -> list[str]:
    """Problems of `sigs` in C; `rules`: sig -> its rules to run (default: all of them)."""
    results = [S.run_sig(s, _CACHE, rules=rules and rules[s.expr],
                         cases=hardest(s, per_1d, per_2d), with_const=False) for s in sigs]
    bad = []
    for batch in S.c_batches(results):
        for r, o in zip(batch, S.run_c_batch(batch)):
            bad += [p for p in problems(r, o) if not p.startswith("nan_interp")]
    return bad


C_STRIDE = 3  # the default run takes every third rule of each of C_SIGS, in turn


def c_slice(sigs: list[H.Sig]) -> dict[str, list[str]]:
    """Rule j of sig i when (i + j) % C_STRIDE == 0 (a third of the pairs), and a rule that
    this leaves out everywhere on the first sig that has it."""
    out = {s.expr: [r for j, r in enumerate(S.rules_of(s)) if (i + j) % C_STRIDE == 0]
           for i, s in enumerate(sigs)}
    for s in sigs:
        for r in S.rules_of(s):
            if not any(r in rs for rs in out.values()):
                out[s.expr].append(r)
    return out


@pytest.mark.gcc
@gcc
def test_c_no_nan_or_inf_and_agrees_with_the_interpreter():
    """A slice of C_SIGS x their rules in which every rule occurs; the whole product and
    every signature are test_c_every_signature (slow)."""
    sigs = [s for s in SIGS if s.expr in C_SIGS]
    assert len(sigs) == len(C_SIGS)
    rules = c_slice(sigs)
    every = {r for s in sigs for r in S.rules_of(s)}
    assert set().union(*rules.values()) == every, every - set().union(*rules.values())
    bad = c_check(sigs, rules=rules)
    # normalize of a zero vector under exact: the documented exception (its variance stays
    # inf: the delta method at a pole, results/stability/README.md)
    bad = [b for b in bad if not ("normalize" in b and "[exact]" in b)]
    assert not bad, "\n".join(bad[:20])


@pytest.mark.gcc
@gcc
def test_c_check_catches_a_broken_rule(broken_fract_rule):
    sig = next(s for s in SIGS if s.expr == "fract(X)")
    res = S.run_sig(sig, _CACHE, rules=["gaussian"], cases=hardest(sig), with_const=False)
    (out,) = S.run_c_batch([res])
    assert any(p.startswith("nan_c") for p in problems(res, out))
    out[0, :] += 1.0  # and a C result that differs from the interpreter is a disagreement
    tallies, findings = {}, []
    S.tally_sig(res, out, tallies, findings)
    assert any(f.kind == "disagree" for f in findings)


@pytest.mark.gcc
@pytest.mark.slow
@gcc
def test_c_every_signature():
    bad = c_check(SIGS)
    bad = [b for b in bad if not ("normalize" in b and "[exact]" in b)]
    assert not bad, f"{len(bad)} problems:\n" + "\n".join(bad[:30])
