"""The stability hard cases (hardcases.py) through the GLSL backend, in float32: every rule of
every op, on the hardest points that float32 can hold, against the interpreter (double) at
the same float32-rounded inputs.

- No NaN or infinity where the interpreter's value is finite and inside float's range.
- Accuracy: where the true smoothed value is defined and float32 resolves the point (see
  `_resolved`), float32 is as near the truth as double, within FLOAT_TOL (relative to the
  value's size, at least 1).

The default run takes one signature of each op (its first); `-m slow` all of them. Mesa's
llvmpipe runs them here (tests/test_backend_glsl.py).
"""
from __future__ import annotations

import numpy as np
import pytest

moderngl = pytest.importorskip("moderngl")

import hardcases as H  # noqa: E402
import sweep as S  # noqa: E402
from shd_backend_glsl.api import run_points  # noqa: E402
from shd_lang.binding import Binding  # noqa: E402
from shd_lang.variant import variant  # noqa: E402
from test_rules_stability import hardest  # noqa: E402

FLOAT_TOL = 1e-3
# Accuracy not held in float32 (the NaN/inf check still is), with what was found:
KNOWN = {
    # Y ~ N(3, 1e4^2): the sampled correlation's gradient sums terms of +-1e13 to about 27,
    # which float32 cancels to 0 (mean off by 1.5 more than double's, variance 0)
    ("mod(X, Y)", "gaussian:rho=sampled"),
}
BIG = 1e30  # beyond this a double value has no float32 counterpart worth comparing
RESOLVED = 2.0 ** -20
_CACHE = S.TruthCache(None)
SIGS = H.all_sigs()
FIRST = {}
for _s in SIGS:
    FIRST.setdefault(_s.op, _s)


def _params():
    firsts = {id(s) for s in FIRST.values()}
    return [pytest.param(s, id=f"{s.op}:{s.expr}",
                         marks=[] if id(s) in firsts else [pytest.mark.slow]) for s in SIGS]


def _float_case(c: dict) -> dict | None:
    """The case rounded to float32, or None when a value is outside float's normal range."""
    out = {}
    for k, v in c.items():
        if v != 0.0 and not (1e-30 <= abs(v) <= BIG):
            return None
        out[k] = float(np.float32(v))
    return out


def _resolved(c: dict) -> bool:
    """Whether float32 resolves the point: each sigma 0 or at least 2^-20 of its mean, and
    each mean and uniform below 2^13 in size (above, float32's spacing is 2^-10 or more, as
    coarse as FLOAT_TOL: a periodic op's phase, or a sample's position, is not resolved)."""
    for m, s in (("xm", "xs"), ("ym", "ys"), ("zm", "zs")):
        sd = abs(c[s]) + abs(c["yc"]) * (m == "ym")
        if sd > 0 and sd < RESOLVED * abs(c[m]):
            return False
    return all(abs(c[k]) < 2.0 ** 13 for k in ("xm", "ym", "zm", "u", "w"))


def float32_problems(sig: H.Sig) -> list[str]:
    cases = [fc for c in hardest(sig) if (fc := _float_case(c)) is not None]
    if not cases:
        return []
    res = S.run_sig(sig, _CACHE, cases=cases, with_const=False)
    if res.dag is None:
        return []
    inputs = S.runtime_inputs(cases)
    every = Binding(tuple(d.name for d in res.dag.inputs))
    got = run_points(variant(res.dag, every), inputs, len(cases))
    resolved = np.array([_resolved(c) for c in cases])
    truth = np.array([(t.E, t.Var) if t is not None and t.defined else (np.nan, np.nan)
                      for t in res.truths]).T.reshape(2, len(cases))
    out = []
    for k, rule in enumerate(res.rules):
        mean = res.interp[rule][0]
        mean_ok = np.isfinite(mean) & (np.abs(mean) < BIG)
        for lane, what in ((0, "mean"), (1, "var")):
            want, g = res.interp[rule][lane], got[2 * k + lane]
            # a variance is compared where its mean is in float's range too (its square is)
            ok_ref = np.isfinite(want) & (np.abs(want) < BIG) & (mean_ok | (lane == 0))
            for i in np.flatnonzero(ok_ref & ~np.isfinite(g)):
                out.append(f"{sig.expr} [{rule}] {what}: {g[i]} where double gives {want[i]:.6g} "
                           f"at {cases[i]}")
            # accuracy: float32 as near the true smoothed value as double, within FLOAT_TOL
            scale = np.abs(want)
            if what == "var":  # a variance's scale is the square of the mean's
                scale = scale + np.where(mean_ok, mean, 0.0) ** 2
            tol = FLOAT_TOL * np.maximum(1.0, scale)
            t = truth[lane]
            worse = np.abs(g - t) > np.abs(want - t) + tol
            bad = ok_ref & np.isfinite(g) & np.isfinite(t) & resolved & worse
            if (sig.expr, rule) in KNOWN:
                continue
            for i in np.flatnonzero(bad)[:3]:
                out.append(f"{sig.expr} [{rule}] {what}: {g[i]:.6g}, double {want[i]:.6g}, "
                           f"truth {t[i]:.6g} at {cases[i]}")
    return out


@pytest.mark.parametrize("sig", _params())
def test_hard_cases_in_float32_on_glsl(glctx, sig):
    bad = float32_problems(sig)
    assert not bad, f"{len(bad)} problems:\n" + "\n".join(bad[:20])
