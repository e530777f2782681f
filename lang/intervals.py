"""Interval arithmetic over the reals: the range every value of an op can take, given ranges of
its arguments. Each op's row (lang/ops.py, its `rng` column) names one of these.

An interval is a pair (lo, hi) of floats with lo <= hi, possibly infinite: every real value
the op can produce (NaN aside) lies in it. Endpoint products take 0 * inf = 0 (a real
argument in [0, 0] times any real is 0). Where an op can produce values that are not
bounded by its arguments' ranges (a division by a range holding 0), the result is the whole
line. Sound, not tight: a wider interval is always correct, a narrower one never.
"""
from __future__ import annotations

import math

Interval = tuple[float, float]
ALL: Interval = (-math.inf, math.inf)
UNIT: Interval = (0.0, 1.0)  # bools, steps, probabilities
INF = math.inf


def point(v: float) -> Interval:
    return (v, v) if v == v else ALL


def hull(*ivs: Interval) -> Interval:
    return (min(i[0] for i in ivs), max(i[1] for i in ivs))


def finite(iv: Interval) -> bool:
    return -INF < iv[0] and iv[1] < INF


def _m(a: float, b: float) -> float:
    return 0.0 if a == 0.0 or b == 0.0 else a * b


def _ok(lo: float, hi: float) -> Interval:
    """(lo, hi), or the whole line where rounding or inf - inf made it meaningless."""
    if lo != lo or hi != hi or lo > hi:
        return ALL
    return (lo, hi)


def _down(x: float) -> float:
    """One ulp outward, so a rounded endpoint stays sound. A sum is 0 only when exact, and a
    product that rounds to 0 keeps the sign it had: 0 is never moved."""
    return math.nextafter(x, -INF) if math.isfinite(x) and x != 0.0 else x


def _up(x: float) -> float:
    return math.nextafter(x, INF) if math.isfinite(x) and x != 0.0 else x


def neg(a: Interval) -> Interval:
    return (-a[1], -a[0])


def add(a: Interval, b: Interval) -> Interval:
    return _ok(_down(a[0] + b[0]), _up(a[1] + b[1]))


def sub(a: Interval, b: Interval) -> Interval:
    return add(a, neg(b))


def mul(a: Interval, b: Interval) -> Interval:
    ps = [_m(x, y) for x in a for y in b]
    return _ok(_down(min(ps)), _up(max(ps)))


def div(a: Interval, b: Interval) -> Interval:
    if b[0] <= 0.0 <= b[1]:
        return (0.0, 0.0) if a == (0.0, 0.0) else ALL
    qs = [x / y if not (math.isinf(x) and math.isinf(y)) else math.nan for x in a for y in b]
    if any(q != q for q in qs):
        return ALL  # inf / inf at a corner: the quotient's limit there is anything
    return _ok(_down(min(qs)), _up(max(qs)))


def monotone(f, lo_clip: float = -INF, hi_clip: float = INF, pad: float = 0.0):
    """The range of an increasing f on [lo, hi]: [f(lo), f(hi)], widened by `pad` (absolute) for
    the library's rounding, clipped to the op's own range."""
    def rng(a: Interval) -> Interval:
        try:
            lo = f(a[0]) if a[0] > -INF else lo_clip
        except (ValueError, OverflowError):
            lo = lo_clip
        try:
            hi = f(a[1]) if a[1] < INF else hi_clip
        except (ValueError, OverflowError):
            hi = hi_clip
        lo, hi = max(lo - pad * max(1.0, abs(lo)), lo_clip), min(hi + pad * max(1.0, abs(hi)), hi_clip)
        return _ok(lo, hi)
    return rng


def decreasing(f, lo_clip: float = -INF, hi_clip: float = INF, pad: float = 0.0):
    inc = monotone(lambda x: -f(-x), -hi_clip, -lo_clip, pad)
    return lambda a: neg(inc(neg(a)))


def const_range(lo: float, hi: float):
    return lambda *args: (lo, hi)


def periodic(a: Interval, amp: float = 1.0) -> Interval:
    return (-amp, amp)


def abs_(a: Interval) -> Interval:
    if a[0] >= 0.0:
        return a
    if a[1] <= 0.0:
        return neg(a)
    return (0.0, max(-a[0], a[1]))


def square(a: Interval) -> Interval:
    """x * x for one x: never below 0 (rounding cannot make a square negative)."""
    m = abs_(a)
    lo, hi = mul(m, m)
    return (max(lo, 0.0), hi)


def sign(a: Interval) -> Interval:
    return (-1.0 if a[0] < 0.0 else 0.0 if a[0] == 0.0 else 1.0,
            1.0 if a[1] > 0.0 else 0.0 if a[1] == 0.0 else -1.0)


def floor(a: Interval) -> Interval:
    return (math.floor(a[0]) if math.isfinite(a[0]) else a[0],
            math.floor(a[1]) if math.isfinite(a[1]) else a[1])


def ceil(a: Interval) -> Interval:
    return neg(floor(neg(a)))


def fract(a: Interval) -> Interval:
    return (0.0, 1.0)


def mod(a: Interval, b: Interval) -> Interval:
    """x - y floor(x/y) lies between 0 and y, up to the rounding of x - y floor(x/y), a few
    ulps of the largest of |x| and |y| (large x/y can even give a small negative value)."""
    big = max(abs(a[0]), abs(a[1]), abs(b[0]), abs(b[1]))
    small = min(abs(b[0]), abs(b[1]))
    if big == INF or (small > 0.0 and max(abs(a[0]), abs(a[1])) / small > 1e300) or small == 0.0:
        return ALL  # x / y can overflow (then x - y floor(x / y) is +-inf or NaN)
    pad = 4.0 * math.ulp(big)
    if b[0] > 0.0:
        if 0.0 <= a[0] and a[1] < b[0]:
            return a  # x is its own remainder
        return (-pad, b[1] + pad)
    if b[1] < 0.0:
        return (b[0] - pad, pad)
    return ALL  # y may be 0 (NaN) or change sign


def fmin(a: Interval, b: Interval) -> Interval:
    return (min(a[0], b[0]), min(a[1], b[1]))


def fmax(a: Interval, b: Interval) -> Interval:
    return (max(a[0], b[0]), max(a[1], b[1]))


def clamp(x: Interval, lo: Interval, hi: Interval) -> Interval:
    return fmin(fmax(x, lo), hi)


def sqrt(a: Interval) -> Interval:
    if a[1] < 0.0:
        return ALL  # NaN only
    return (_down(math.sqrt(max(a[0], 0.0))), _up(math.sqrt(a[1])) if a[1] < INF else INF)


def inversesqrt(a: Interval) -> Interval:
    if a[0] > 0.0:
        return (_down(1.0 / math.sqrt(a[1])) if a[1] < INF else 0.0, _up(1.0 / math.sqrt(a[0])))
    return ALL


def _pow(x: float, p: float) -> float:
    try:
        return math.pow(x, p)
    except OverflowError:
        return INF


def pow_(a: Interval, b: Interval) -> Interval:
    """Bounded only for a base in [0, inf) and a constant exponent (monotone in the base),
    or a base in [0, 1] with a non-negative exponent range."""
    if a[0] < 0.0:
        return ALL
    if b[0] == b[1] and math.isfinite(b[0]):
        p = b[0]
        if p == 0.0:
            return (1.0, 1.0)
        if p > 0.0:
            hi = _up(_pow(a[1], p)) if a[1] < INF else INF
            return _ok(_down(_pow(a[0], p)), hi if hi == hi else INF)
        if a[0] > 0.0:
            lo = _down(_pow(a[1], p)) if a[1] < INF else 0.0
            return _ok(lo, _up(_pow(a[0], p)))
        return ALL
    if a[1] <= 1.0 and b[0] >= 0.0:
        return (0.0, 1.0)
    return ALL


def smoothstep(e0: Interval, e1: Interval, x: Interval) -> Interval:
    return (0.0, 1.0)


def select(c: Interval, a: Interval, b: Interval) -> Interval:
    if c == (1.0, 1.0):
        return a
    if c == (0.0, 0.0):
        return b
    return hull(a, b)


__all__ = ["ALL", "UNIT", "Interval", "hull", "point", "finite"]
