"""Checks of the `exact`, `dorn` and program-level claims (docs/smoothing.md#exact, #dorn), and the Monte-
Carlo statistics (§8), as functions shared by the tests and worst_errors.py. Each returns
records (label, rule, abs err E, rel err Var, where, ok)."""
from __future__ import annotations

import math

import numpy as np

from quad import gauss_moments, shd1

# ---- exact: E = f(mu), Var = f'(mu)^2 v (docs/smoothing.md#exact) ----------------------------------------
# (expr, f, f', mus) for ops with a derivative; f' = 0 where the op is piecewise constant.
DELTA_OPS = [
    ("sin(x)", np.sin, np.cos, (-2.0, 0.3, 1.2, 12345.6)),
    ("cos(x)", np.cos, lambda x: -np.sin(x), (-2.0, 0.3, 1.2)),
    ("tan(x)", np.tan, lambda x: 1.0 / np.cos(x) ** 2, (-1.0, 0.3, 1.5)),
    ("asin(x)", np.arcsin, lambda x: 1.0 / np.sqrt(1.0 - x * x), (-0.9, 0.0, 0.5)),
    ("acos(x)", np.arccos, lambda x: -1.0 / np.sqrt(1.0 - x * x), (-0.9, 0.0, 0.5)),
    ("atan(x)", np.arctan, lambda x: 1.0 / (1.0 + x * x), (-5.0, 0.0, 0.7)),
    ("exp(x)", np.exp, np.exp, (-3.0, 0.0, 2.0, 300.0)),
    ("exp2(x)", np.exp2, lambda x: np.exp2(x) * math.log(2.0), (-3.0, 0.0, 2.0)),
    ("log(x)", np.log, lambda x: 1.0 / x, (0.01, 1.0, 7.0)),
    ("log2(x)", np.log2, lambda x: 1.0 / (x * math.log(2.0)), (0.01, 1.0, 7.0)),
    ("sqrt(x)", np.sqrt, lambda x: 0.5 / np.sqrt(x), (0.01, 1.0, 7.0)),
    ("inversesqrt(x)", lambda x: 1.0 / np.sqrt(x), lambda x: -0.5 * x ** -1.5, (0.01, 1.0, 7.0)),
    ("pow(x, 3.0)", lambda x: x ** 3, lambda x: 3.0 * x * x, (-2.0, 0.0, 1.5)),
    ("pow(x, 2.5)", lambda x: x ** 2.5, lambda x: 2.5 * x ** 1.5, (0.01, 1.0, 7.0)),
    ("1.0 / x", lambda x: 1.0 / x, lambda x: -1.0 / (x * x), (-2.0, 0.01, 3.0)),
    ("x * x", lambda x: x * x, lambda x: 2.0 * x, (-2.0, 0.0, 1.5)),
    ("abs(x)", np.abs, np.sign, (-2.0, 0.7)),
    ("sign(x)", np.sign, lambda x: 0.0 * x, (-2.0, 0.7)),
    ("floor(x)", np.floor, lambda x: 0.0 * x, (-2.5, 0.7)),
    ("ceil(x)", np.ceil, lambda x: 0.0 * x, (-2.5, 0.7)),
    ("fract(x)", lambda x: x - np.floor(x), lambda x: 1.0 + 0.0 * x, (-2.5, 0.7)),
    ("mod(x, 2.5)", lambda x: x - 2.5 * np.floor(x / 2.5), lambda x: 1.0 + 0.0 * x, (-2.0, 3.7)),
    ("step(0.25, x)", lambda x: np.where(x < 0.25, 0.0, 1.0), lambda x: 0.0 * x, (-2.0, 0.7)),
    ("clamp(x, 0.0, 1.0)", lambda x: np.clip(x, 0.0, 1.0),
     lambda x: np.where((x > 0) & (x < 1), 1.0, 0.0), (-2.0, 0.3, 1.7)),
    ("smoothstep(0.0, 1.0, x)", lambda x: np.clip(x, 0, 1) ** 2 * (3 - 2 * np.clip(x, 0, 1)),
     lambda x: np.where((x > 0) & (x < 1), 6.0 * x * (1.0 - x), 0.0), (-2.0, 0.3, 1.7)),
    ("max(x, 1.5)", lambda x: np.maximum(x, 1.5), lambda x: np.where(x > 1.5, 1.0, 0.0), (0.0, 2.0)),
    ("min(x, 1.5)", lambda x: np.minimum(x, 1.5), lambda x: np.where(x < 1.5, 1.0, 0.0), (0.0, 2.0)),
]


def delta_records(sigma=0.01):
    """exact rule: E must be f(mu) and Var f'(mu)^2 sigma^2, to rounding."""
    out = []
    for expr, f, d, mus in DELTA_OPS:
        mus = np.asarray(mus, float)
        m, v = shd1(expr, "exact", sigma, mus)
        with np.errstate(all="ignore"):
            e_ref, v_ref = f(mus), d(mus) ** 2 * sigma * sigma
        for mu, a, b, er, vr in zip(mus, m, v, e_ref, v_ref):
            de = abs(a - er)
            rv = abs(b - vr) / vr if vr else abs(b)
            ok = de <= 1e-14 * max(1.0, abs(er)) and (abs(b - vr) <= 1e-12 * vr if vr else b == 0.0)
            out.append((expr, "exact", de, rv, f"mu={float(mu)!r} sigma={sigma!r} shd=({float(a)!r}, "
                        f"{float(b)!r}) want=({float(er)!r}, {float(vr)!r})", ok))
    return out


# (expr, f, f', f'', f''', mus): smooth ops for the O(v^2) bound of the delta-method variance
SMOOTH_OPS = [
    ("sin(x)", math.sin, math.cos, lambda x: -math.sin(x), lambda x: -math.cos(x), (-2.0, 0.4, 1.2)),
    ("exp(x)", math.exp, math.exp, math.exp, math.exp, (-1.0, 0.0, 2.0)),
    ("pow(x, 3.0)", lambda x: x ** 3, lambda x: 3 * x * x, lambda x: 6 * x, lambda x: 6.0, (-2.0, 0.5, 2.0)),
    ("atan(x)", math.atan, lambda x: 1 / (1 + x * x), lambda x: -2 * x / (1 + x * x) ** 2,
     lambda x: (6 * x * x - 2) / (1 + x * x) ** 3, (-3.0, 0.0, 0.7)),
    ("log(x)", math.log, lambda x: 1 / x, lambda x: -1 / x ** 2, lambda x: 2 / x ** 3, (0.5, 1.0, 7.0)),
    ("sqrt(x)", math.sqrt, lambda x: 0.5 * x ** -0.5, lambda x: -0.25 * x ** -1.5,
     lambda x: 0.375 * x ** -2.5, (0.5, 1.0, 7.0)),
]
DELTA_SIGMAS = (1e-2, 1e-3, 1e-4)


def delta_bound_records(sigmas=DELTA_SIGMAS):
    """|Var_exact - Var_true| <= K v^2 with K = 2 |f' f''' + f''^2 / 2| (the v^2 term of the
    Hermite expansion Var = v f'^2 + v^2 (f' f''' + f''^2/2) + O(v^3)), plus v^3 and rounding
    slack (docs/smoothing.md#exact: 'bounded by K v^2 with K set by f''')."""
    out = []
    for expr, f, d1, d2, d3, mus in SMOOTH_OPS:
        for s in sigmas:
            m, v = shd1(expr, "exact", s, list(mus))
            for mu, a, b in zip(mus, m, v):
                ref = gauss_moments(f, mu, s)
                vv = s * s
                k = abs(d1(mu) * d3(mu) + 0.5 * d2(mu) ** 2)
                bound = 2.0 * k * vv * vv + 1e3 * vv ** 3 * max(1.0, ref.scale) ** 2 + 1e-13 * ref.scale ** 2
                err = abs(b - ref.Var)
                out.append((f"{expr} |dVar|<=Kv^2", "exact", abs(a - ref.E), err / ref.Var,
                            f"mu={mu!r} sigma={s!r} err={err:.3g} bound={bound:.3g}", err <= bound))
    return out
