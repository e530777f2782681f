"""Cancellation-free kernel moments of scale-free functions (docs/smoothing.md#box-and-tent).

If f(mu (1 + t U)) = f(mu)-scale * sum_n c_n t^n U^n, with U the normalised box or tent on
[-1, 1] (moments M_2k = 1/(2k+1), or 2/((2k+1)(2k+2))), then
    E   = scale * sum_k  e_k t^(2k),           e_k = c_2k M_2k
    Var = scale^2 * sum_{k>=1} v_k t^(2k),     v_k = sum_{n+m=2k} c_n c_m (M_2k - M_n M_m)
and the k = 0 terms of Var cancel exactly, which is why this Var is stable. With the
adaptive half-width (lambda = 1/2) t <= 1/2, so 28 terms reach about 1e-17.
"""
from __future__ import annotations

from functools import lru_cache

from ..frag import F


def kernel_moment(kernel: str, n: int) -> float:
    if n % 2:
        return 0.0
    if kernel == "box":
        return 1.0 / (n + 1)
    if kernel == "tent":
        return 2.0 / ((n + 1) * (n + 2))
    raise ValueError(kernel)


def scale_free_series(c: list[float], kernel: str, terms: int) -> tuple[list[float], list[float]]:
    """(e_0..e_terms, v_1..v_terms) for coefficients c_0..c_(2 terms)."""
    need = 2 * terms + 1
    c = list(c) + [0.0] * max(0, need - len(c))
    m = [kernel_moment(kernel, n) for n in range(need)]
    e = [c[2 * k] * m[2 * k] for k in range(terms + 1)]
    v = []
    for k in range(1, terms + 1):
        total = 0.0
        for n in range(2 * k + 1):
            total += c[n] * c[2 * k - n] * (m[2 * k] - m[n] * m[2 * k - n])
        v.append(total)
    return e, v


def binomials(p: float, count: int) -> list[float]:
    """Generalised binomial coefficients C(p, n), n = 0..count-1."""
    out, cur = [], 1.0
    for n in range(count):
        out.append(cur)
        cur = cur * (p - n) / (n + 1)
    return out


@lru_cache(maxsize=None)
def power_series(p: float, kernel: str, terms: int = 28) -> tuple[tuple, tuple]:
    e, v = scale_free_series(binomials(p, 2 * terms + 1), kernel, terms)
    return tuple(e), tuple(v)


@lru_cache(maxsize=None)
def log_series(kernel: str, terms: int = 28) -> tuple[tuple, tuple]:
    """log(mu (1 + tU)) = log mu + sum_{n>=1} (-1)^(n+1)/n t^n U^n."""
    c = [0.0] + [(-1.0) ** (n + 1) / n for n in range(1, 2 * terms + 1)]
    e, v = scale_free_series(c, kernel, terms)
    return tuple(e), tuple(v)


def horner_t2(t2: F, coeffs, start_power: int) -> F:
    """sum_j coeffs[j] * t2^(j + start_power)."""
    acc = t2.lift(coeffs[-1])
    for a in reversed(coeffs[:-1]):
        acc = acc * t2 + a
    for _ in range(start_power):
        acc = acc * t2
    return acc
