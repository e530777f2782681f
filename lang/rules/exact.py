"""The `exact` rule: no smoothing of the mean; variance by the delta method.

E = f(mu) (the op at its inputs' means). Var = sum_i f_i^2 v_i + 2 sum_{i<j} f_i f_j Cov_ij,
with the partial derivatives f_i of the op's row at the means and Cov from the `rho` option
(affine by default, so a chain of exact nodes propagates sigma exactly like the Jacobian of
the whole subgraph). Source: docs/smoothing.md#exact. Ops that take bools (select, and, or, not) use
their multilinear extension, which equals the op on {0, 1} and accepts probabilities.
"""
from __future__ import annotations

import math

from ..frag import F, fmax, where
from ..ops import OPS
from .moments import nan_stat
from .registry import LANGUAGE_OPS, RHO, rule
from .stat import NodeCtx, Stat

_RHO_AFFINE_FIRST = ("affine", "zero", "sampled")
_BOOL_OPS = ("select", "and", "or", "not")


def delta_variance(ctx: NodeCtx, partials: list) -> F:
    """sum_i d_i^2 v_i + 2 sum_{i<j} d_i d_j Cov_ij over the random arguments.

    A term whose variance (covariance) is 0 is 0, as a real branch: the partial may be
    infinite there (sqrt, log, asin at the edge of the domain, 1/x^2 past the double range)
    and inf * 0 is NaN; d (d v) rather than (d d) v keeps d^2 v finite while it is."""
    terms = []
    crossed = False  # a covariance term was added
    args = ctx.args
    for i, d in enumerate(partials):
        if args[i].random and not (isinstance(d, float) and d == 0.0):
            v = args[i].var
            if isinstance(d, float):  # a finite constant partial: nothing to guard
                terms.append(d * d * v)
            else:
                terms.append(where(v > 0.0, d * (d * v), 0.0))
    for i in range(len(args)):
        for j in range(i + 1, len(args)):
            if not (args[i].random and args[j].random):
                continue
            di, dj = partials[i], partials[j]
            if any(isinstance(d, float) and d == 0.0 for d in (di, dj)):
                continue
            c = ctx.cov(i, j)
            if not (isinstance(c, float) and c == 0.0):
                crossed = True
                if isinstance(di, float) and isinstance(dj, float):
                    terms.append(2.0 * di * dj * c)
                else:
                    terms.append(where(c.ap("ne", 0.0), 2.0 * di * (dj * c), 0.0))
    total = ctx.const(0.0)
    for t in terms:
        total = total + t
    # with a covariance term, a variance that cancels to 0 (rho = -1) can round below it, and
    # the next rule's sqrt of it is NaN (a quadratic_sine/bumps variant: 740 NaN tuning points)
    return fmax(total, 0.0) if crossed else total


_UNARY = [op for op in LANGUAGE_OPS if OPS[op].arity == 1 and op not in _BOOL_OPS]
_MULTI = [op for op in LANGUAGE_OPS if OPS[op].arity > 1 and op not in _BOOL_OPS]


@rule("exact", *_UNARY, guarded=False)
@rule("exact", *_MULTI, params={"rho": _RHO_AFFINE_FIRST}, guarded=False)
def exact(ctx: NodeCtx) -> Stat:
    """E = f(mu); Var by the delta method (first-order linearisation). Where f(mu) is NaN at
    a removable singularity, or the delta variance is NaN or infinite (an infinite partial),
    the secant rule over mu +- sigma takes over (see `secant_fallback`)."""
    means = [s.mean for s in ctx.args]
    out = means[0].ap(ctx.node.op, *means[1:])
    row = OPS[ctx.node.op]
    partials = [row.d(i, means, out) if ctx.args[i].random else 0.0 for i in range(len(means))]
    var = delta_variance(ctx, partials)
    if ctx.node.op in SINGULAR:
        return secant_fallback(ctx, means, out, var, mean_too=not ctx.plain_args())
    return Stat(out, var)


# Ops whose value or partial derivatives can be NaN or infinite at finite means: 0/0 and
# mod(x, 0) (0 / X with X near 0 is 0 almost everywhere), the derivatives of sqrt, log,
# asin, acos and pow at the edge of their domain, atan2 at the origin, smoothstep with equal
# edges. The other ops have finite values and partials wherever their inputs are finite.
SINGULAR = ("div", "mod", "atan2", "pow", "smoothstep", "sqrt", "inversesqrt", "log", "log2",
            "asin", "acos")


def _finite(x: F) -> F:
    return x.ap("abs") < math.inf


def secant_fallback(ctx: NodeCtx, means: list, out: F, var: F, mean_too: bool = True) -> Stat:
    """The graceful degradation of the delta method at a singular point (docs/smoothing.md#exact has
    no answer there). Mean: where f(mu) is NaN, the average of f(mu + sigma) and f(mu - sigma)
    (all random arguments moved together), or the one of them that is finite, or 0 for
    opposite infinities (the principal value). Variance: where the delta variance is not
    finite, sum_i d_i^2 + 2 sum_{i<j} rho_ij d_i d_j with d_i the central secant
    (f(.. mu_i + sigma_i ..) - f(.. mu_i - sigma_i ..)) / 2, one-sided from the value at the
    mean where one side is not finite; kept as it is where the secant is not finite either
    (an infinite variance past the double range stays infinite). Real branches only, so the
    C backend computes the fallback only where it is used.

    With `mean_too` False (every argument is the plain program's own value) the mean is the
    plain op at the point, NaN where the plain shader is NaN: an `exact` node over plain values
    is the plain program's node and reads no variance, so an all-exact schedule lowers to the
    plain program. The variance's fallback stays (it exists only where a rule reads it)."""
    op = ctx.node.op
    args = ctx.args
    rnd = [i for i, s in enumerate(args) if s.random]
    sig = {i: args[i].sigma for i in rnd}

    def at(sign: float, only: int | None = None) -> F:
        pts = [means[i] + sign * sig[i] if (i in sig and only in (None, i)) else means[i]
               for i in range(len(means))]
        return pts[0].ap(op, *pts[1:])

    plus, minus = at(1.0), at(-1.0)
    fp, fm = _finite(plus), _finite(minus)
    pv = plus.ap("eq", -minus)  # opposite infinities
    mean_fb = where(fp.ap("and", fm), 0.5 * (plus + minus),
                    where(fp, plus, where(fm, minus, where(pv, 0.0, out))))
    centre = where(_finite(out), out, mean_fb)
    ds = {}
    for i in rnd:
        p_i, m_i = (plus, minus) if len(rnd) == 1 else (at(1.0, i), at(-1.0, i))
        c = 0.5 * (p_i - m_i)
        up, down = p_i - centre, centre - m_i
        ds[i] = where(_finite(c), c, where(_finite(up), up, down))
    var_fb = None
    for i in rnd:
        t = ds[i] * ds[i]
        var_fb = t if var_fb is None else var_fb + t
    for x in range(len(rnd)):
        for y in range(x + 1, len(rnd)):
            i, j = rnd[x], rnd[y]
            c = ctx.cov(i, j)
            if isinstance(c, float) and c == 0.0:
                continue
            ss = sig[i] * sig[j]
            var_fb = var_fb + where(ss > 0.0, 2.0 * ds[i] * ds[j] * (c / where(ss > 0.0, ss, 1.0)), 0.0)
    if len(rnd) > 1:  # a per-argument secant can stay singular (mod(x, y) at y = 0): joint
        joint = 0.5 * (plus - minus)
        var_fb = where(_finite(var_fb), var_fb, joint * joint)
    # the fallback only inside the branches that use it (lazy in C)
    return Stat(where(out.ap("ne", out), mean_fb, out) if mean_too else out,
                where(_finite(var), var, where(_finite(var_fb), fmax(var_fb, 0.0), var)))


@rule("exact", "not", guarded=False)
@rule("exact", "select", "and", "or", params={"rho": _RHO_AFFINE_FIRST}, guarded=False)
def exact_bool(ctx: NodeCtx) -> Stat:
    """Multilinear extension: select(cond, then, other) = other + cond (then - other),
    and = pq, or = p + q - pq, not = 1 - p; exactly the op on {0, 1} inputs. Var by the delta
    method."""
    m = [s.mean for s in ctx.args]
    op = ctx.node.op
    if op == "select" and ctx.plain_arg(0):
        # The condition is the plain program's bool, 0 or 1 at every point: the blend is the
        # plain select, and so is its variance (the condition's own delta variance is 0).
        sides = [ctx.lower.stats[a] for a in ctx.node.args[1:]]
        cond = ctx.lower.stats[ctx.node.args[0]].mean
        mean = where(cond, sides[0].mean, sides[1].mean)
        if not (sides[0].random or sides[1].random):
            return Stat(mean, ctx.const(0.0))
        return Stat(mean, where(cond, sides[0].var if sides[0].random else 0.0,
                                sides[1].var if sides[1].random else 0.0))
    if op != "select" and ctx.plain_args():  # and, or, not of plain bools: the plain op
        return Stat(F(ctx.b, ctx.nid), ctx.const(0.0))
    if op == "select":
        cond, then, other = m
        blend = other + cond * (then - other)
        # Real branches at cond in {0, 1}, so an inf or NaN in the unused side cannot leak; a
        # side that is not finite at its mean is dropped for the other (as in the gaussian rule).
        st_then, st_other = ctx.args[1], ctx.args[2]
        then_var = st_then.var if st_then.random else ctx.const(0.0)
        other_var = st_other.var if st_other.random else ctx.const(0.0)
        # checked in the blending branch
        bad_then, bad_other = nan_stat(st_then, then_var), nan_stat(st_other, other_var)
        one, zero = cond >= 1.0, cond <= 0.0
        mean = where(one, then, where(zero, other, where(bad_then, other,
                                                         where(bad_other, then, blend))))
        partials = [then - other, cond, 1.0 - cond]
        var = delta_variance(ctx, [p if ctx.args[i].random else 0.0 for i, p in enumerate(partials)])
        return Stat(mean, where(one.ap("or", zero), var,
                                where(bad_then, other_var, where(bad_other, then_var, var))))
    elif op == "and":
        mean = m[0] * m[1]
        partials = [m[1], m[0]]
    elif op == "or":
        mean = m[0] + m[1] - m[0] * m[1]
        partials = [1.0 - m[1], 1.0 - m[0]]
    else:
        mean = 1.0 - m[0]
        partials = [-1.0]
    partials = [p if ctx.args[i].random else 0.0 for i, p in enumerate(partials)]
    return Stat(mean, delta_variance(ctx, partials))


__all__ = ["delta_variance", "RHO"]
