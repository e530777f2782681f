"""Adaptive-Gaussian rules for arithmetic, comparisons, logic, select and min/max.

Inputs are modelled as jointly Gaussian with Cov from the `rho` option (zero, affine,
sampled; the same node on both sides is exactly rho = 1). Formulas: docs/smoothing.md#gaussian.
"""
from __future__ import annotations

import math

from ..frag import F, Phi, fmax, phi, sqrt, where
from .moments import (MARGIN_SIGN, MAX_EXACT_POWER, RHO_PARAM, clark_max, half_width,
                      int_power, is_zero, nan_stat, power_of_known, product)
from .registry import rule
from .series import horner_t2, power_series
from .stat import NodeCtx, Stat


def _moments_square(s: Stat) -> Stat:
    """X*X for one Gaussian X: E = mu^2 + v, Var = 4 mu^2 v + 2 v^2 (Hermite form)."""
    m, v = s.mean, s.v
    return Stat(m * m + v, 4.0 * m * m * v + 2.0 * v * v)


@rule("gaussian", "neg", guarded=False)
def neg(ctx: NodeCtx) -> Stat:
    """-X: (-mu, v). Exact."""
    s = ctx.args[0]
    return Stat(-s.mean, s.var)


@rule("gaussian", "add", "sub", params=RHO_PARAM, guarded=False)
def add_sub(ctx: NodeCtx) -> Stat:
    """A +- B: (mu_a +- mu_b, v_a + v_b +- 2c). Exact."""
    lhs, rhs = ctx.args
    sign = 1.0 if ctx.node.op == "add" else -1.0
    mean = lhs.mean + rhs.mean if sign > 0 else lhs.mean - rhs.mean
    cov = ctx.cov(0, 1)
    if ctx.node.args[0] == ctx.node.args[1]:
        return Stat(mean, 4.0 * lhs.var if sign > 0 else ctx.const(0.0))
    var = lhs.v + rhs.v
    if not is_zero(cov):
        var = var + 2.0 * sign * cov
    return Stat(mean, fmax(var if isinstance(var, F) else ctx.const(var), 0.0))


@rule("gaussian", "mul", params=RHO_PARAM)
def mul(ctx: NodeCtx) -> Stat:
    """A*B with Cov c (exact for a bivariate Gaussian); A*A uses the square's moments, and
    the exact sin^2, cos^2 or e^(2X) rows when A is sin, cos or exp of a random X."""
    lhs, rhs = ctx.args
    if ctx.node.args[0] == ctx.node.args[1]:
        known = power_of_known(ctx, ctx.node.args[0], 2)
        return known if known is not None else _moments_square(lhs)
    powers = repeated_factors(ctx) if ctx.param("rho", "zero") == "zero" else None
    if powers is not None:
        return powers
    return product(lhs, rhs, ctx.cov(0, 1))


def repeated_factors(ctx: NodeCtx) -> Stat | None:
    """A product tree in which a random factor repeats (x*x*x, (s*z)*z) is taken as the
    product of integer powers of its distinct factors, x^n with exact Gaussian moments, the
    distinct factors independent (rho=zero, the only option this applies under): node by
    node, x*x*x would multiply x^2 and x as if independent (E = 3.915 for x ~ N(1.5, 0.6^2),
    truth 4.995). None where no random factor repeats."""
    dag, stats = ctx.lower.dag, ctx.lower.stats
    count: dict = {}
    stack = list(ctx.node.args)
    while stack:
        a = stack.pop()
        if a not in stats:  # inside a Monte-Carlo group: its moments are the group's
            return None
        n = dag.nodes[a]
        if n.op == "mul" and stats[a].random and len(count) < 16:
            stack.extend(n.args)
        else:
            count[a] = count.get(a, 0) + 1
    if not any(k > 1 and stats[a].random for a, k in count.items()):
        return None
    out = None
    for a, k in sorted(count.items(), key=lambda item: -item[1]):
        s = ctx.lower._as_float(stats[a])
        if k > 1 and s.random:
            known = power_of_known(ctx, a, k) if k <= MAX_EXACT_POWER else None
            g = known if known is not None else (int_power(s, k) if k <= MAX_EXACT_POWER else None)
            if g is None:
                return None
        elif k > 1:
            g = Stat(s.mean.ap("pow", float(k)), None)
        else:
            g = s
        if out is None:
            out = g
        elif not (out.random or g.random):
            out = Stat(out.mean * g.mean, None)
        else:
            out = product(out, g, 0.0)
    return out


def reciprocal(ctx: NodeCtx, s: Stat, kernel: str = "box") -> Stat:
    """1/B by the adaptive compact kernel (half-width min(sqrt(3) sigma, |mu|/2) for the box,
    min(sqrt(6) sigma, |mu|/2) for the tent): E = (1/mu) sum e_k t^2k, Var = mu^-2 sum
    v_k t^2k with t = h/mu, the cancellation-free series of docs/smoothing.md#box-and-tent."""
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
        lhs, rhs = ctx.args
        if not rhs.random:  # (v / b) / b: b^2 may underflow to 0 while v / b^2 is finite
            return Stat(lhs.mean / rhs.mean, (lhs.v / rhs.mean) / rhs.mean)
        r = reciprocal(ctx, rhs, kernel)
        if not lhs.random:  # 0 / B is 0 wherever B != 0, also where 1/B has no smoothing (inf)
            zero = lhs.mean.ap("eq", 0.0)
            return Stat(where(zero, 0.0, lhs.mean * r.mean), where(zero, 0.0, lhs.mean * (lhs.mean * r.var)))
        cov_ab = ctx.cov(0, 1)
        # rho(A, R) = -rho(A, B): Cov(A, R) = -Cov(A, B) sd(R) / sd(B); where B's variance is 0
        # at a point, so is Cov(A, B), and 0 / 0 is NaN: the covariance is 0 there
        sd_b = rhs.sigma
        cov_ar = 0.0 if is_zero(cov_ab) else where(sd_b > 0.0, -cov_ab * sqrt(r.var) / sd_b, 0.0)
        return product(lhs, r, cov_ar)
    div.__doc__ = (f"""A/B: a deterministic B scales (mu_a/b, v_a/b^2), exactly; otherwise A * R
    with R = 1/B by the adaptive {kernel} and rho(A, R) = -rho(A, B) (docs/smoothing.md#gaussian).""")
    return div


for _name, _kernel in (("gaussian", "box"), ("box", "box"), ("tent", "tent")):
    rule(_name, "div", params=RHO_PARAM)(_division(_kernel))


def _theta(ctx: NodeCtx, lhs: Stat, rhs: Stat, cov) -> F:
    """sd of B - A: sqrt(v_a + v_b - 2c)."""
    var = lhs.v + rhs.v
    if not is_zero(cov):
        var = var - 2.0 * cov
    var = var if isinstance(var, F) else ctx.const(var)
    return sqrt(fmax(var, 0.0))


def _margin(ctx: NodeCtx, op: str, lhs: Stat, rhs: Stat, cov) -> tuple[F, F, F, F, F]:
    """`lhs op rhs` as a Gaussian margin g = MARGIN_SIGN[op] (lhs - rhs), true where g > 0:
    (theta = sd(g), theta made safe to divide by, z = mu_g / theta, P(g > 0), P(g < 0), the
    last two as Phi(z) and Phi(-z) so neither tail loses precision). theta = 0 is the plain
    comparison (ties included)."""
    theta = _theta(ctx, lhs, rhs, cov)
    diff = lhs.mean - rhs.mean if MARGIN_SIGN[op] > 0 else rhs.mean - lhs.mean
    plain = lhs.mean.ap(op, rhs.mean)
    live = theta > 0.0
    safe = where(live, theta, 1.0)
    z = diff / safe
    p = where(live, Phi(z), where(plain, 1.0, 0.0))
    q = where(live, Phi(-z), where(plain, 0.0, 1.0))
    return theta, safe, z, p, q


def bernoulli(p: F) -> Stat:
    """A 0/1 value with P(1) = p: E = p, Var = p(1 - p)."""
    return Stat(p, p * (1.0 - p))


@rule("gaussian", "lt", "le", "gt", "ge", params=RHO_PARAM)
def compare(ctx: NodeCtx) -> Stat:
    """P(A < B) = Phi((mu_b - mu_a)/theta), theta = sd(B - A); Var = P(1 - P), written
    Phi(d) Phi(-d) so neither tail loses precision. theta = 0 is the plain comparison."""
    lhs, rhs = ctx.args
    _, _, _, p, q = _margin(ctx, ctx.node.op, lhs, rhs, ctx.cov(0, 1))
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


@rule("gaussian", "select", params=RHO_PARAM, guarded=False)
def select(ctx: NodeCtx) -> Stat:
    """rho=zero: a mixture with p = E[cond], cond independent of the sides a (then) and b
    (other): E = p mu_a + (1-p) mu_b, Var = p v_a + (1-p) v_b + p(1-p)(mu_a - mu_b)^2.
    rho=affine|sampled and a comparison as the condition: its margin g (cond = g > 0) and the
    sides jointly Gaussian, exact by Stein's lemma (docs/smoothing.md#gaussian, `stein_select`).
    p in {0, 1} takes one side for real, so an inf or NaN on the other cannot leak."""
    cond, then, other = ctx.args
    p, mean, var = cond.mean, None, None
    stein = stein_select(ctx) if ctx.param("rho", "zero") != "zero" else None
    if stein is not None:
        p, mean, var = stein
    else:
        gap = then.mean - other.mean
        mean = other.mean + p * gap
        var = p * then.v + (1.0 - p) * other.v + p * (1.0 - p) * gap * gap
    then_var = then.var if then.random else ctx.const(0.0)
    other_var = other.var if other.random else ctx.const(0.0)
    # A side whose moments are not finite (undefined at its mean: sqrt or log of a mean at or
    # just past 0 under `x < 0 ? 0 : sqrt(x)`) is dropped for the other: a graceful
    # degradation, since the mixture cannot know that the side is only taken where it is
    # defined. (Where the side's true value is infinite, this underestimates.)
    # (Checked inside the mixing branch only, so that p in {0, 1} still needs one side alone
    # and the C backend can keep the sides in lazy branches.)
    bad_then, bad_other = nan_stat(then, then_var), nan_stat(other, other_var)
    mean = where(bad_then, other.mean, where(bad_other, then.mean, mean))
    var = where(bad_then, other_var, where(bad_other, then_var, var))
    one, zero = p >= 1.0, p <= 0.0
    return Stat(where(one, then.mean, where(zero, other.mean, mean)),
                where(one, then_var, where(zero, other_var, var)))


def stein_select(ctx: NodeCtx) -> tuple[F, F, F] | None:
    """(P, E, Var) of select(g > 0, a, b) for a comparison's margin g = s (A - B), jointly
    Gaussian with a and b (Stein's lemma), or None when the condition is not a comparison of
    random values. With z = mu_g / sigma_g, k = phi(z) / sigma_g, c_x = Cov(x, g), gap = mu_a - mu_b:
    E = mu_b + P gap + (c_a - c_b) k, and Var, written about the mixture's mean so that it
    does not cancel, = the mixture's Var + 2 gap ((1-P) c_a + P c_b) k
    - (c_a^2 - c_b^2) z k / sigma_g - (c_a - c_b)^2 k^2 (at least 0)."""
    low, rho = ctx.lower, ctx.param("rho", "zero")
    cid = ctx.node.args[0]
    cnode = low.dag.nodes[cid]
    if cnode.op not in MARGIN_SIGN:
        return None
    ia, ib = cnode.args
    sa, sb = low.stats[ia], low.stats[ib]
    if not (sa.random or sb.random):
        return None
    sign = MARGIN_SIGN[cnode.op]
    s_g, safe, z, p, q = _margin(ctx, cnode.op, sa, sb, low.node_cov(ia, sa, ib, sb, rho,
                                                                       (cid, 0, 1)))
    covs = []
    for k in (1, 2):
        side_id, side = ctx.node.args[k], ctx.args[k]
        if not side.random:
            c = 0.0
        elif rho == "sampled":
            c = low.sampled_rho((ctx.nid, 0, k)) * side.sigma * s_g
        else:  # affine: Cov(x, g) = s (Cov(x, A) - Cov(x, B))
            c = (low.node_cov(side_id, side, ia, sa, rho, None)
                 - low.node_cov(side_id, side, ib, sb, rho, None))
            c = sign * c if not is_zero(c) else 0.0
        if isinstance(c, F):  # a side with an infinite slope (sqrt at 0): the mixture's 0
            c = where(c.ap("abs") < math.inf, c, 0.0)
        covs.append(c)
    c_a, c_b = covs
    then, other = ctx.args[1], ctx.args[2]
    k = where(s_g > 0.0, phi(z) / safe, 0.0)
    gap = then.mean - other.mean
    mean = other.mean + p * gap
    var = p * then.v + q * other.v + p * q * gap * gap
    dc = c_a - c_b
    if not is_zero(dc):
        mean = mean + dc * k
        var = var - dc * dc * k * k
    lin = q * c_a + p * c_b
    if not is_zero(lin):
        var = var + 2.0 * gap * lin * k
    sq = c_a * c_a - c_b * c_b
    if not is_zero(sq):
        var = var - sq * z * k / safe
    var = fmax(var if isinstance(var, F) else ctx.const(var), 0.0)
    return p, mean, var


@rule("gaussian", "max", "min", params=RHO_PARAM)
def minmax(ctx: NodeCtx) -> Stat:
    """Clark's exact first two moments of max of two correlated Gaussians; min(A, B) =
    -max(-A, -B). A constant operand is the sigma_B = 0 case."""
    lhs, rhs = ctx.args
    theta = _theta(ctx, lhs, rhs, ctx.cov(0, 1))
    if ctx.node.op == "max":
        return clark_max(ctx, lhs, rhs, theta)
    m = clark_max(ctx, Stat(-lhs.mean, lhs.var), Stat(-rhs.mean, rhs.var), theta)
    return Stat(-m.mean, m.var)


@rule("gaussian", "hmax", "hmin", guarded=False)
def hard_minmax(ctx: NodeCtx) -> Stat:
    """Never blended: the moments of the operand whose mean wins (hmax: larger mean)."""
    lhs, rhs = ctx.args
    first = (rhs.mean <= lhs.mean) if ctx.node.op == "hmax" else (lhs.mean <= rhs.mean)
    av = lhs.var if lhs.random else ctx.const(0.0)
    cv = rhs.var if rhs.random else ctx.const(0.0)
    return Stat(where(first, lhs.mean, rhs.mean), where(first, av, cv))
