"""Compact-kernel rules: `box` (half-width h = sqrt(3) sigma) and `tent` (w = sqrt(6) sigma),
both matching the Gaussian's variance, narrowed to lambda * r (lambda = 1/2) where r is the
distance from the mean to the op's nearest undefined point, so the kernel never leaves the
domain (docs/smoothing.md#box-and-tent). At r = 0 (mean on or past the edge) the plain value is returned.

- powers (sqrt, inversesqrt, pow with a constant exponent, 1/x) and log: the scale-free
  series of lang/rules/series.py: cancellation-free E and Var;
- tan, asin, acos, atan: Gauss-Legendre quadrature over the kernel (12 nodes for the box,
  8 per half for the tent), centred Var; exact to ~1e-13 since the nearest singularity is at
  least two half-widths away;
- fract, floor, ceil, mod: antiderivatives in reduced coordinates (docs/smoothing.md#box-and-tent);
- `truncated` (fract, mod): the paper's truncated tent near a jump (docs/smoothing.md#truncated).
"""
from __future__ import annotations

import math

import numpy as np

from ..frag import F, fmax, fmin, where
from .moments import (SQRT3, SQRT6, box_log, box_power, half_width, power_moments, same_ratio,
                      zero_divisor_limit)
from .registry import rule
from .stat import NodeCtx, Stat


_POWERS = {"sqrt": 0.5, "inversesqrt": -0.5}


def _make(kernel: str):
    @rule(kernel, "sqrt", "inversesqrt")
    def powers(ctx: NodeCtx) -> Stat:
        """sqrt = x^(1/2), inversesqrt = x^(-1/2) by the power series; r = max(mu, 0)."""
        return box_power(ctx, ctx.args[0], _POWERS[ctx.node.op], kernel)

    @rule(kernel, "log", "log2")
    def logs(ctx: NodeCtx) -> Stat:
        """log by the scale-free series; log2 = log / ln 2; r = max(mu, 0)."""
        return box_log(ctx, ctx.args[0], kernel, ctx.node.op == "log")

    @rule(kernel, "pow")
    def pow_(ctx: NodeCtx) -> Stat:
        """x^p for a constant p by the power series; otherwise exp(y log x) with a smoothed log
        (see the gaussian pow rule)."""
        p = ctx.arg_const(1)
        if p is not None:
            return box_power(ctx, ctx.args[0], p, kernel)
        return power_moments(ctx)

    @rule(kernel, "tan", "asin", "acos", "atan")
    def quadrature(ctx: NodeCtx) -> Stat:
        """Gauss-Legendre over the (narrowed) kernel; r: distance to the nearest pole of tan,
        1 - |mu| for asin/acos, none for atan."""
        return kernel_quadrature(ctx, kernel)

    @rule(kernel, "fract", "floor", "ceil")
    def periodic(ctx: NodeCtx) -> Stat:
        """fract/floor by antiderivatives of the reduced argument (docs/smoothing.md#box-and-tent)."""
        s = ctx.args[0]
        return periodic_kernel(ctx.node.op, s.mean, s.sigma, kernel)

    @rule(kernel, "mod")
    def mod_(ctx: NodeCtx) -> Stat:
        """mod(x, c) = c fract(x/c); a random divisor is frozen at its mean."""
        x, c = ctx.args
        safe = where(c.mean.ap("ne", 0.0), c.mean, 1.0)
        st = periodic_kernel("fract", x.mean / safe, x.sigma / safe.ap("abs"), kernel)
        nonzero = c.mean.ap("ne", 0.0)
        return same_ratio(ctx, nonzero, zero_divisor_limit(c, nonzero, Stat(
            where(nonzero, safe * st.mean, x.mean.ap("mod", c.mean)),
            where(nonzero, safe * (safe * st.var), 0.0))))

    return powers, logs, pow_, quadrature, periodic, mod_


def _distance_to_edge(op: str, mu: F) -> F | None:
    if op == "tan":
        u = (mu - 0.5 * math.pi).ap("mod", math.pi)
        return fmin(u, math.pi - u)
    if op in ("asin", "acos"):
        return fmax(1.0 - mu.ap("abs"), 0.0)
    return None


def _legendre(n: int, lo: float, hi: float):
    x, w = np.polynomial.legendre.leggauss(n)
    return (lo + hi) / 2 + (hi - lo) / 2 * x, w * (hi - lo) / 2


ATAN_BREAKS = [0.0] + [sgn * 2.0 ** k for k in range(-1, 13) for sgn in (-1.0, 1.0)]
ATAN_NODES = 10


def _atan_wide(s: Stat, h: F, kernel: str) -> tuple[F, F]:
    """atan under a kernel wider than 1/2: its poles at +-i are then close to the support
    relative to its size, so plain Gauss-Legendre converges slowly. E is exact from the
    antiderivatives of docs/smoothing.md#box-and-tent; Var is centred composite Gauss-Legendre on panels
    split where mu + h u crosses 0, +-1/2, +-1, +-2, ..., +-4096 (geometric in |x|, so each
    panel sees the poles at a fixed relative distance)."""
    mu = s.mean
    lo, hi = mu - h, mu + h
    if kernel == "box":
        f1 = lambda x: x * x.ap("atan") - 0.5 * (x * x).ap("log1p")  # noqa: E731
        mean = (f1(hi) - f1(lo)) / (2.0 * h)
    else:
        f2 = lambda x: (0.5 * (x * x - 1.0)) * x.ap("atan") + 0.5 * x - 0.5 * x * (x * x).ap("log1p")  # noqa: E731,E501
        mean = (f2(hi) - 2.0 * f2(mu) + f2(lo)) / (h * h)
    inv = 1.0 / h
    cuts = sorted(ATAN_BREAKS)
    halves = [(-1.0, 1.0)] if kernel == "box" else [(-1.0, 0.0), (0.0, 1.0)]
    us, ws = np.polynomial.legendre.leggauss(ATAN_NODES)
    var = None
    for a_end, b_end in halves:
        edges = [mu.lift(a_end)] + [fmax(fmin((c - mu) * inv, b_end), a_end) for c in cuts] + [mu.lift(b_end)]
        for e0, e1 in zip(edges[:-1], edges[1:]):
            half = 0.5 * (e1 - e0)
            mid = 0.5 * (e1 + e0)
            for u, w in zip(us, ws):
                t = mid + half * float(u)
                val = (mu + h * t).ap("atan") - mean
                weight = half * (0.5 * float(w) if kernel == "box" else float(w) * (1.0 - t.ap("abs")))
                term = val * val * weight
                var = term if var is None else var + term
    return mean, var


def kernel_quadrature(ctx: NodeCtx, kernel: str) -> Stat:
    s, op = ctx.args[0], ctx.node.op
    r = _distance_to_edge(op, s.mean)
    h = half_width(kernel, s, r)
    if op == "atan":
        # Plain Gauss-Legendre converges fast while the poles at +-i are far from the support
        # relative to its half-width; otherwise |mu| <~ 2h and the antiderivatives are safe.
        small = h * h <= 0.25 * (1.0 + s.mean * s.mean)
        narrow = _kernel_gl(s, h, op, kernel)
        wide = _atan_wide(s, where(small, 1.0, h), kernel)
        return Stat(where(small, narrow.mean, wide[0]), where(small, narrow.var, wide[1]))
    return _kernel_gl(s, h, op, kernel, r)


def _kernel_gl(s: Stat, h: F, op: str, kernel: str, r=None) -> Stat:
    if kernel == "box":
        us, ws = _legendre(12, -1.0, 1.0)
        ws = ws / 2.0
    else:
        left, wl = _legendre(8, -1.0, 0.0)
        right, wr = _legendre(8, 0.0, 1.0)
        us = np.concatenate([left, right])
        ws = np.concatenate([wl, wr]) * (1.0 - np.abs(np.concatenate([left, right])))
    vals = [(s.mean + h * float(u)).ap(op) for u in us]
    mean = vals[0] * float(ws[0])
    for v, w in zip(vals[1:], ws[1:]):
        mean = mean + v * float(w)
    var = (vals[0] - mean) * (vals[0] - mean) * float(ws[0])
    for v, w in zip(vals[1:], ws[1:]):
        var = var + (v - mean) * (v - mean) * float(w)
    if r is None:
        return Stat(mean, var)
    ok = h > 0.0
    return Stat(where(ok, mean, s.mean.ap(op)), where(ok, var, 0.0))


# ---- fract and floor by antiderivatives ---------------------------------------------------------
def _nf(x: F) -> tuple[F, F]:
    n = x.ap("floor")
    return n, x - n


def _fract_f1(x):  # int fract
    n, f = _nf(x)
    return 0.5 * (n + f * f)


def _fract_g1(x):  # int fract^2
    n, f = _nf(x)
    return (n + f * f * f) * (1.0 / 3.0)


def _fract_f2(x):  # double integral of fract
    n, f = _nf(x)
    return n * (n - 1.0) * 0.25 + n * f * 0.5 + n * (1.0 / 6.0) + f * f * f * (1.0 / 6.0)


def _fract2_f2(x):  # double integral of fract^2
    n, f = _nf(x)
    return (n * (n - 1.0) * (1.0 / 6.0) + n * f * (1.0 / 3.0) + n * (1.0 / 12.0)
            + f * f * f * f * (1.0 / 12.0))


def _floor_f1(x):
    n, f = _nf(x)
    return n * (n - 1.0) * 0.5 + n * f


def _floor_g1(x):
    n, f = _nf(x)
    big_s = (n - 1.0) * n * (2.0 * n - 1.0) * (1.0 / 6.0)
    return big_s + n * n * f


def _floor_f2(x):
    return x * x * x * (1.0 / 6.0) - _fract_f2(x)


def _floor2_f2(x):
    n, f = _nf(x)
    big_s = (n - 1.0) * n * (2.0 * n - 1.0) * (1.0 / 6.0)
    return (n * (n - 1.0) * (n - 1.0) * (n - 2.0) * (1.0 / 12.0) + 0.5 * big_s + big_s * f
            + 0.5 * n * n * f * f)


def tent_moments_between(l: F, r: F, f2, f2sq) -> tuple[F, F]:
    """Tent moments over [l, r] from double antiderivatives: centre (l+r)/2, half-width (r-l)/2.
    Loses about 2 log10(1/w) digits: used only where the half-width is large."""
    c, w = 0.5 * (l + r), 0.5 * (r - l)
    w2 = w * w
    e = (f2(r) - 2.0 * f2(c) + f2(l)) / w2
    e2 = (f2sq(r) - 2.0 * f2sq(c) + f2sq(l)) / w2
    return e, fmax(e2 - e * e, 0.0)


def _powers(x: F, kmax: int) -> list:
    out = [x.lift(1.0), x]
    for _ in range(2, kmax + 1):
        out.append(out[-1] * x)
    return out


def kernel_moments(kernel: str, s0: F, s1: F, kmax: int) -> list[F]:
    """J_k = int_{s0}^{s1} s^k K(s) ds, k = 0..kmax, for -1 <= s0 <= s1 <= 1, K the unit box
    (1/2) or tent (1 - |s|)."""
    if kernel == "box":
        p0, p1 = _powers(s0, kmax + 1), _powers(s1, kmax + 1)
        return [(p1[k + 1] - p0[k + 1]) * (0.5 / (k + 1)) for k in range(kmax + 1)]
    a0, a1 = fmin(s0, 0.0), fmin(s1, 0.0)  # the part in [-1, 0]: weight 1 + s
    b0, b1 = fmax(s0, 0.0), fmax(s1, 0.0)  # the part in [0, 1]: weight 1 - s
    pa0, pa1 = _powers(a0, kmax + 2), _powers(a1, kmax + 2)
    pb0, pb1 = _powers(b0, kmax + 2), _powers(b1, kmax + 2)
    out = []
    for k in range(kmax + 1):
        neg = (pa1[k + 1] - pa0[k + 1]) * (1.0 / (k + 1)) + (pa1[k + 2] - pa0[k + 2]) * (1.0 / (k + 2))
        pos = (pb1[k + 1] - pb0[k + 1]) * (1.0 / (k + 1)) - (pb1[k + 2] - pb0[k + 2]) * (1.0 / (k + 2))
        out.append(neg + pos)
    return out


LOCAL_PIECES = (-2, -1, 0, 1, 2)


def local_periodic(centre: F, h: F, kernel: str, is_floor: bool, exact=None) -> tuple[F, F]:
    """Kernel moments of fract (or floor) around a centre within about [-1, 2), half-width
    h <= 1, by the local form of docs/smoothing.md#box-and-tent: per unit piece, exact polynomial kernel
    moments in s = (x - centre)/h, with no 1/h^2 anywhere (exact down to sigma = 1e-200).
    exact = (mu, n0): the centre is mu - n0, and the breakpoints' offsets from it are taken
    as (n0 + n) - mu, so that a tiny negative mu (whose reduced centre rounds to 1) keeps its
    distance to the breakpoint at 0."""
    pieces = []
    inv = 1.0 / h
    if exact is None:
        off = {n: float(n) - centre for n in range(LOCAL_PIECES[0], LOCAL_PIECES[-1] + 2)}
    else:
        mu, n0 = exact
        off = {n: (n0 + float(n)) - mu for n in range(LOCAL_PIECES[0], LOCAL_PIECES[-1] + 2)}
    for n in LOCAL_PIECES:
        s0 = fmax(fmin(off[n] * inv, 1.0), -1.0)
        s1 = fmax(fmin(off[n + 1] * inv, 1.0), -1.0)
        pieces.append((n, kernel_moments(kernel, s0, s1, 2)))
    if is_floor:  # f = n on the piece
        mean = sum_terms([j[0] * float(n) for n, j in pieces])
        var = sum_terms([j[0] * ((float(n) - mean) * (float(n) - mean)) for n, j in pieces])
        return mean, var
    # fract = x - n on piece n: -off[n] + h s in kernel coordinates
    mean = sum_terms([(-off[n]) * j[0] + h * j[1] for n, j in pieces])
    var = sum_terms([(-off[n] - mean) * (-off[n] - mean) * j[0]
                     + 2.0 * (-off[n] - mean) * h * j[1] + h * h * j[2]
                     for n, j in pieces])
    return mean, var


def sum_terms(terms: list[F]) -> F:
    total = terms[0]
    for t in terms[1:]:
        total = total + t
    return total


HUGE_KERNEL = 2.0 ** 52  # half-widths past this cover > 2^52 periods: the periodic limit


def periodic_kernel(op: str, mu: F, sigma: F, kernel: str) -> Stat:
    """Box or tent moments of fract, floor or ceil: the local form of docs/smoothing.md#box-and-tent for
    half-widths up to 1, the antiderivatives of the reduced argument above. Degrades
    deliberately at the ends of the double range: a half-width below 1e-300 (1/h would
    overflow) is a point, the plain value with Var 0; past 2^52 the kernel covers so many
    periods that fract has its limit moments 1/2 and 1/12 (floor: mu - 1/2 and the kernel's
    variance plus 1/12), which the antiderivatives (~h^2) cannot give once h^2 overflows."""
    n0 = mu.ap("floor")
    m = mu - n0  # reduced: the antiderivatives grow like |x|^3
    # from sigma directly: sigma^2 may overflow or underflow where h does not
    h = (SQRT3 if kernel == "box" else SQRT6) * sigma
    is_floor = op in ("floor", "ceil")
    if kernel == "box":
        f1, g1 = (_floor_f1, _floor_g1) if is_floor else (_fract_f1, _fract_g1)
        e = (f1(m + h) - f1(m - h)) / (2.0 * h)
        e2 = (g1(m + h) - g1(m - h)) / (2.0 * h)
        var = fmax(e2 - e * e, 0.0)
    else:
        f2, f2sq = (_floor_f2, _floor2_f2) if is_floor else (_fract_f2, _fract2_f2)
        e, var = tent_moments_between(m - h, m + h, f2, f2sq)
    small = h <= 1.0
    point = h < 1e-300
    safe_h = where(small.ap("and", point.ap("not")), h, 1.0)
    e_local, var_local = local_periodic(m, safe_h, kernel, is_floor, exact=(mu, n0))
    e, var = where(small, e_local, e), where(small, fmax(var_local, 0.0), var)
    huge = h > HUGE_KERNEL
    if is_floor:
        spread = h * h * (1.0 / 3.0 if kernel == "box" else 1.0 / 6.0) + 1.0 / 12.0
        e = where(huge, m - 0.5, where(point, m.ap("floor"), e))
        var = where(huge, spread, where(point, 0.0, var))
        e = e + n0 + (1.0 if op == "ceil" else 0.0)
    else:
        e = where(huge, 0.5, where(point, m - m.ap("floor"), e))
        var = where(huge, 1.0 / 12.0, where(point, 0.0, var))
    return Stat(e, var)


for _kernel in ("box", "tent"):
    _make(_kernel)


# ---- the paper's truncated tent for fract ------------------------------------------------------
T1, T2 = 0.25, 0.5


def truncated_fract(mu: F, sigma: F) -> Stat:
    """YB18's de-biasing heuristic (docs/smoothing.md#truncated): near a jump, keep one side of the tent."""
    m = mu - mu.ap("floor")
    w = SQRT6 * sigma
    width = 2.0 * w
    a, b = m - w, m + w
    fa, fb = a.ap("floor"), b.ap("floor")
    plain = periodic_kernel("fract", mu, sigma, "tent")  # unreduced: it reduces exactly
    plain = (plain.mean, plain.var)
    p = (fb - a) / width
    alpha = fmax(fmin((width - T1) / (T2 - T1), 1.0), 0.0)
    left_r = alpha * b + (1.0 - alpha) * fb
    right_l = alpha * a + (1.0 - alpha) * fb
    keep_left = p >= 0.5
    lo = where(keep_left, a, right_l)
    hi = where(keep_left, left_r, b)
    half = fmax(0.5 * (hi - lo), 1e-300)
    cut = local_periodic(0.5 * (lo + hi), fmin(half, 1.0), "tent", False)
    use_plain = (width >= T2).ap("or", fa.ap("eq", fb))
    return Stat(where(use_plain, plain[0], cut[0]), where(use_plain, plain[1], cut[1]))


@rule("truncated", "fract")
def truncated_fract_rule(ctx: NodeCtx) -> Stat:
    """The paper's truncated tent: W = 2 sqrt(6) sigma; W >= 1/2 or no jump inside: the
    plain tent; else keep the side with more mass, blending toward the full tent for
    1/4 <= W < 1/2. A heuristic with a built-in discontinuity in mu (it keeps a hard edge)."""
    s = ctx.args[0]
    return truncated_fract(s.mean, s.sigma)


@rule("truncated", "mod")
def truncated_mod_rule(ctx: NodeCtx) -> Stat:
    """mod(x, c) = c fract(x/c) through the truncated tent; a random c is frozen at its mean."""
    x, c = ctx.args
    safe = where(c.mean.ap("ne", 0.0), c.mean, 1.0)
    st = truncated_fract(x.mean / safe, x.sigma / safe.ap("abs"))
    nonzero = c.mean.ap("ne", 0.0)
    return same_ratio(ctx, nonzero, zero_divisor_limit(c, nonzero, Stat(
        where(nonzero, safe * st.mean, x.mean.ap("mod", c.mean)),
        where(nonzero, safe * (safe * st.var), 0.0))))
