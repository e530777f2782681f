"""Accuracy of every (op, rule) pair on the grid of grid.py / grid2.py against numerical
convolution (quad.py).

- `gaussian` (and `exact`/`dorn` on affine ops) must match the Gaussian convolution tightly:
  |E - E_ref| <= 1e-11 + 1e-9 max(|E|, sqrt(E2)); |Var - Var_ref| <= 1e-8 |Var| + 1e-13 scale^2
  (quad.Tol), plus the input-precision term 2 ulp(mu) |dE/dmu| (quad.input_conditioning).
- `box`/`tent`/`truncated` must match their own kernel integrals as tightly.
- Approximate rules (atan/atan2 Gauss-Hermite, a/b vs the Gaussian, mod with a random
  divisor, clamp with random bounds, select with a Gaussian condition) have the looser,
  documented tolerances named in their Case (`tol.why`, `extra`).
One test per (op, rule, sigma), vectorised over the case's means; the failure message lists
every failing point with shd's value and the reference. The full sigma grid is marked slow.
"""
import pytest

from grid import CASES, run_case
from grid2 import CASES2, run_case2


def _unary_params():
    out, seen = [], set()
    for c in CASES:
        for r in c.rules:
            kern = "" if not c.note.endswith("kernel integral") else "-" + c.note.split()[0]
            for s in sorted(set(c.sigmas) | set(c.sigmas_full)):
                pid = f"{c.op}-{r}{kern if kern[1:] != r else ''}-s{s:g}"
                assert pid not in seen, pid
                seen.add(pid)
                marks = () if s in c.sigmas else (pytest.mark.slow,)
                out.append(pytest.param(c, r, s, id=pid, marks=marks))
    return out


def assert_points_pass(case, points):
    fails = [p.msg for p in points if p.msg]
    assert not fails, f"{len(fails)}/{len(points)} points fail ({case.tol.why}; {case.note}):\n" + \
        "\n".join(fails)


@pytest.mark.parametrize("case,rule,sigma", _unary_params())
def test_unary(case, rule, sigma):
    assert_points_pass(case, run_case(case, rule, sigma))


def _binary_params():
    out = []
    for c in CASES2:
        for r in c.rules:
            for i, sig in enumerate(c.sigmas):
                sid = ",".join(f"{k}={v:g}" for k, v in sig.items())
                marks = () if i < c.quick else (pytest.mark.slow,)
                out.append(pytest.param(c, r, sig, id=f"{c.op}-{r}-{sid}", marks=marks))
    return out


@pytest.mark.parametrize("case,rule,sig", _binary_params())
def test_binary(case, rule, sig):
    assert_points_pass(case, run_case2(case, rule, sig))
