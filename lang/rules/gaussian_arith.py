"""Adaptive-Gaussian rules for arithmetic, comparisons, logic, select and min/max.

Inputs are modelled as jointly Gaussian with Cov from the `rho` option (zero, affine,
sampled; the same node on both sides is exactly rho = 1). Formulas: docs/smoothing.md#gaussian.
"""
from __future__ import annotations

import math

from ..frag import F, Phi, cos, exp, expm1, fmax, phi, sin, sqrt, where
from ..frag import mul as fmul
from .registry import RHO, rule
from .stat import NodeCtx, Stat

RHO_PARAM = {"rho": RHO}


def _moments_square(s: Stat) -> Stat:
    """X*X for one Gaussian X: E = mu^2 + v, Var = 4 mu^2 v + 2 v^2 (Hermite form)."""
    m, v = s.mean, s.v
    return Stat(m * m + v, 4.0 * m * m * v + 2.0 * v * v)


def product(a: Stat, c: Stat, cov) -> Stat:
    """A*B of a bivariate Gaussian: E = mu_a mu_b + c,
    Var = mu_a^2 v_b + mu_b^2 v_a + 2 mu_a mu_b c + v_a v_b + c^2."""
    ma, mb = a.mean, c.mean
    mean = ma * mb if _is_zero(cov) else ma * mb + cov
    # m (m v), not m^2 v: a mean near the double range times a variance of 0 must be 0,
    # and m^2 = inf times 0 is NaN
    terms = []
    if c.random:
        terms.append(ma * (ma * c.var))
    if a.random:
        terms.append(mb * (mb * a.var))
    if a.random and c.random:
        terms.append(a.var * c.var)
    if not _is_zero(cov):
        terms += [2.0 * ma * (mb * cov), cov * cov]
    var = terms[0]
    for t in terms[1:]:
        var = var + t
    return Stat(mean, var)


def _is_zero(x) -> bool:
    return isinstance(x, float) and x == 0.0


@rule("gaussian", "neg", guarded=False)
def neg(ctx: NodeCtx) -> Stat:
    """-X: (-mu, v). Exact."""
    s = ctx.args[0]
    return Stat(-s.mean, s.var)


@rule("gaussian", "add", "sub", params=RHO_PARAM, guarded=False)
def add_sub(ctx: NodeCtx) -> Stat:
    """A +- B: (mu_a +- mu_b, v_a + v_b +- 2c). Exact."""
    a, c = ctx.args
    sign = 1.0 if ctx.node.op == "add" else -1.0
    mean = a.mean + c.mean if sign > 0 else a.mean - c.mean
    cov = ctx.cov(0, 1)
    if ctx.node.args[0] == ctx.node.args[1]:
        return Stat(mean, 4.0 * a.var if sign > 0 else ctx.const(0.0))
    var = a.v + c.v
    if not _is_zero(cov):
        var = var + 2.0 * sign * cov
    return Stat(mean, fmax(var if isinstance(var, F) else ctx.const(var), 0.0))


def power_of_known(ctx: NodeCtx, operand: str, n: int) -> Stat | None:
    """Exact moments of f(X)^n for f = exp (any n) and f = sin, cos (n = 2), from X's own
    moments: e^(nX) and the sin^2/cos^2 rows of docs/smoothing.md#sin-cos-exp-exp2. None if not applicable."""
    node = ctx.lower.dag.nodes[operand]
    if node.op not in ("sin", "cos", "exp") or (node.op != "exp" and n != 2):
        return None
    x = ctx.lower.stats.get(node.args[0])
    if x is None or not x.random:
        return None
    mu, v = x.mean, x.var
    if node.op == "exp":
        return Stat(exp(n * mu + 0.5 * n * n * v),
                    exp(2.0 * n * mu + 2.0 * n * n * v) * -expm1(-(n * n) * v))
    sign = -1.0 if node.op == "sin" else 1.0
    q = -expm1(-4.0 * v)
    s2 = sin(2.0 * mu)
    mean = 0.5 + sign * 0.5 * cos(2.0 * mu) * exp(-2.0 * v)
    return Stat(mean, 0.25 * q * (0.5 * q + exp(-4.0 * v) * s2 * s2))


@rule("gaussian", "mul", params=RHO_PARAM)
def mul(ctx: NodeCtx) -> Stat:
    """A*B with Cov c (exact for a bivariate Gaussian); A*A uses the square's moments, and
    the exact sin^2, cos^2 or e^(2X) rows when A is sin, cos or exp of a random X."""
    a, c = ctx.args
    if ctx.node.args[0] == ctx.node.args[1]:
        known = power_of_known(ctx, ctx.node.args[0], 2)
        return known if known is not None else _moments_square(a)
    return product(a, c, ctx.cov(0, 1))


def reciprocal(ctx: NodeCtx, s: Stat, kernel: str = "box") -> Stat:
    """1/B by the adaptive compact kernel (half-width min(sqrt(3) sigma, |mu|/2) for the box,
    min(sqrt(6) sigma, |mu|/2) for the tent): E = (1/mu) sum e_k t^2k, Var = mu^-2 sum
    v_k t^2k with t = h/mu, the cancellation-free series of docs/smoothing.md#box-and-tent."""
    from .compact import half_width
    from .series import horner_t2, power_series

    mu = s.mean
    h = half_width(kernel, s, mu.ap("abs"))
    ok = h > 0.0
    t = where(ok, h / where(mu.ap("ne", 0.0), mu, 1.0), 0.0)
    t2 = t * t
    e_c, v_c = power_series(-1.0, kernel)
    inv = 1.0 / mu
    mean = inv * horner_t2(t2, list(e_c), 0)
    var = inv * inv * horner_t2(t2, list(v_c), 1)
    return Stat(where(ok, mean, inv), where(ok, var, 0.0))


def _division(kernel: str):
    def div(ctx: NodeCtx) -> Stat:
        a, c = ctx.args
        if not c.random:  # (v / b) / b: b^2 may underflow to 0 while v / b^2 is finite
            return Stat(a.mean / c.mean, (a.v / c.mean) / c.mean)
        r = reciprocal(ctx, c, kernel)
        if not a.random:  # 0 / B is 0 wherever B != 0, also where 1/B has no smoothing (inf)
            zero = a.mean.ap("eq", 0.0)
            return Stat(where(zero, 0.0, a.mean * r.mean), where(zero, 0.0, a.mean * (a.mean * r.var)))
        cov_ab = ctx.cov(0, 1)
        cov_ar = 0.0 if _is_zero(cov_ab) else -cov_ab * sqrt(r.var) / c.sigma
        return product(a, r, cov_ar)
    div.__doc__ = (f"""A/B: a deterministic B scales (mu_a/b, v_a/b^2), exactly; otherwise A * R
    with R = 1/B by the adaptive {kernel} and rho(A, R) = -rho(A, B) (docs/smoothing.md#gaussian).""")
    return div


for _name, _kernel in (("gaussian", "box"), ("box", "box"), ("tent", "tent")):
    rule(_name, "div", params=RHO_PARAM)(_division(_kernel))


def _theta(ctx: NodeCtx) -> F:
    """sd of B - A: sqrt(v_a + v_b - 2c)."""
    a, c = ctx.args[0], ctx.args[1]
    var = a.v + c.v
    cov = ctx.cov(0, 1)
    if not _is_zero(cov):
        var = var - 2.0 * cov
    var = var if isinstance(var, F) else ctx.const(var)
    return sqrt(fmax(var, 0.0))


def bernoulli(p: F) -> Stat:
    """A 0/1 value with P(1) = p: E = p, Var = p(1 - p)."""
    return Stat(p, p * (1.0 - p))


@rule("gaussian", "lt", "le", "gt", "ge", params=RHO_PARAM)
def compare(ctx: NodeCtx) -> Stat:
    """P(A < B) = Phi((mu_b - mu_a)/theta), theta = sd(B - A); Var = P(1 - P), written
    Phi(d) Phi(-d) so neither tail loses precision. theta = 0 is the plain comparison."""
    a, c = ctx.args
    theta = _theta(ctx)
    diff = c.mean - a.mean if ctx.node.op in ("lt", "le") else a.mean - c.mean
    plain = a.mean.ap(ctx.node.op, c.mean)
    d = diff / where(theta > 0.0, theta, 1.0)
    p = where(theta > 0.0, Phi(d), where(plain, 1.0, 0.0))
    q = where(theta > 0.0, Phi(-d), where(plain, 0.0, 1.0))
    return Stat(p, p * q)


@rule("gaussian", "and", "or", "not")
def logic(ctx: NodeCtx) -> Stat:
    """Independent events: and = pq, or = 1 - (1-p)(1-q), not = 1 - p; x op x = x.
    Var = E(1 - E) (a Bernoulli value)."""
    p = [s.mean for s in ctx.args]
    op = ctx.node.op
    if op == "not":
        return bernoulli(1.0 - p[0])
    if ctx.node.args[0] == ctx.node.args[1]:
        return bernoulli(p[0])
    if op == "and":
        return bernoulli(p[0] * p[1])
    return bernoulli(1.0 - (1.0 - p[0]) * (1.0 - p[1]))


@rule("gaussian", "select", guarded=False)
def select(ctx: NodeCtx) -> Stat:
    """Mixture with p = E[c], c independent of a and b (docs/smoothing.md#gaussian):
    E = p mu_a + (1-p) mu_b, Var = p v_a + (1-p) v_b + p(1-p)(mu_a - mu_b)^2.
    p in {0, 1} takes one side for real, so an inf or NaN on the other cannot leak."""
    c, a, b = ctx.args
    p = c.mean
    mean = b.mean + p * (a.mean - b.mean)
    gap = a.mean - b.mean
    var = p * a.v + (1.0 - p) * b.v + p * (1.0 - p) * gap * gap
    av = a.var if a.random else ctx.const(0.0)
    bv = b.var if b.random else ctx.const(0.0)
    # A side whose moments are not finite (undefined at its mean: sqrt or log of a mean at or
    # just past 0 under `x < 0 ? 0 : sqrt(x)`) is dropped for the other: a graceful
    # degradation, since the mixture cannot know that the side is only taken where it is
    # defined. (Where the side's true value is infinite, this underestimates.)
    # (Checked inside the mixing branch only, so that p in {0, 1} still needs one side alone
    # and the C backend can keep the sides in lazy branches.)
    bad_a, bad_b = nan_stat(a, av), nan_stat(b, bv)
    mean = where(bad_a, b.mean, where(bad_b, a.mean, mean))
    var = where(bad_a, bv, where(bad_b, av, var))
    one, zero = p >= 1.0, p <= 0.0
    return Stat(where(one, a.mean, where(zero, b.mean, mean)),
                where(one, av, where(zero, bv, var)))


def nan_stat(s: Stat, var: F) -> F:
    """Whether a side's mean or variance is not finite (NaN or +-inf)."""
    return (s.mean.ap("abs") < math.inf).ap("and", var < math.inf).ap("not")


def clark_max(ctx: NodeCtx, a: Stat, c: Stat, theta: F) -> Stat:
    """E and Var of max(A, B) for a bivariate Gaussian (Clark 1961), computed about the
    larger mean so that E2 - E^2 does not cancel far from the kink."""
    a_larger = c.mean <= a.mean
    shift = where(a_larger, a.mean, c.mean)
    ma, mb = a.mean - shift, c.mean - shift
    alpha = (a.mean - c.mean) / where(theta > 0.0, theta, 1.0)
    pa, pb, dens = Phi(alpha), Phi(-alpha), phi(alpha)
    e = ma * pa + mb * pb + theta * dens
    # (m p) m, not m^2 p: the smaller mean's offset can be ~1e300 with probability 0, and
    # m^2 = inf times 0 is NaN
    e2 = ((ma * pa) * ma + fmul(a.v, pa)) + ((mb * pb) * mb + fmul(c.v, pb)) + (ma + mb) * theta * dens
    larger_var = where(a_larger, a.v if a.random else ctx.const(0.0),
                       c.v if c.random else ctx.const(0.0))
    # E max(A, B) >= max(mu_a, mu_b) (max is convex): enforcing it keeps a rounding error
    # from taking the mean of, say, max(x, 0) below 0, where a sqrt downstream gives NaN.
    mean = where(theta > 0.0, fmax(e, 0.0) + shift, shift)
    var = where(theta > 0.0, fmax(e2 - e * e, 0.0), larger_var)
    return Stat(mean, var)


@rule("gaussian", "max", "min", params=RHO_PARAM)
def minmax(ctx: NodeCtx) -> Stat:
    """Clark's exact first two moments of max of two correlated Gaussians; min(A, B) =
    -max(-A, -B). A constant operand is the sigma_B = 0 case."""
    a, c = ctx.args
    theta = _theta(ctx)
    if ctx.node.op == "max":
        return clark_max(ctx, a, c, theta)
    m = clark_max(ctx, Stat(-a.mean, a.var), Stat(-c.mean, c.var), theta)
    return Stat(-m.mean, m.var)


@rule("gaussian", "hmax", "hmin", guarded=False)
def hard_minmax(ctx: NodeCtx) -> Stat:
    """Never blended: the moments of the operand whose mean wins (hmax: larger mean)."""
    a, c = ctx.args
    first = (c.mean <= a.mean) if ctx.node.op == "hmax" else (a.mean <= c.mean)
    av = a.var if a.random else ctx.const(0.0)
    cv = c.var if c.random else ctx.const(0.0)
    return Stat(where(first, a.mean, c.mean), where(first, av, cv))
