"""The `exact` rule: no smoothing of the mean; variance by the delta method.

E = f(mu) (the op at its inputs' means). Var = sum_i f_i^2 v_i + 2 sum_{i<j} f_i f_j Cov_ij,
with the partial derivatives f_i of the op's row at the means and Cov from the `rho` option
(affine by default, so a chain of exact nodes propagates sigma exactly like the Jacobian of
the whole subgraph). Source: SMOOTHING.md §7. Ops that take bools (select, and, or, not) use
their multilinear extension, which equals the op on {0, 1} and accepts probabilities.
"""
from __future__ import annotations

from ..frag import F, where
from ..ops import OPS
from .registry import LANGUAGE_OPS, RHO, rule
from .stat import NodeCtx, Stat

_RHO_AFFINE_FIRST = ("affine", "zero", "sampled")
_BOOL_OPS = ("select", "and", "or", "not")


def delta_variance(ctx: NodeCtx, partials: list) -> F:
    """sum_i d_i^2 v_i + 2 sum_{i<j} d_i d_j Cov_ij over the random arguments."""
    terms = []
    args = ctx.args
    for i, d in enumerate(partials):
        if args[i].random and not (isinstance(d, float) and d == 0.0):
            terms.append(d * d * args[i].var)
    for i in range(len(args)):
        for j in range(i + 1, len(args)):
            if not (args[i].random and args[j].random):
                continue
            di, dj = partials[i], partials[j]
            if any(isinstance(d, float) and d == 0.0 for d in (di, dj)):
                continue
            c = ctx.cov(i, j)
            if not (isinstance(c, float) and c == 0.0):
                terms.append(2.0 * di * dj * c)
    total = ctx.const(0.0)
    for t in terms:
        total = total + t
    return total


_UNARY = [op for op in LANGUAGE_OPS if OPS[op].arity == 1 and op not in _BOOL_OPS]
_MULTI = [op for op in LANGUAGE_OPS if OPS[op].arity > 1 and op not in _BOOL_OPS]


@rule("exact", *_UNARY, guarded=False)
@rule("exact", *_MULTI, params={"rho": _RHO_AFFINE_FIRST}, guarded=False)
def exact(ctx: NodeCtx) -> Stat:
    """E = f(mu); Var by the delta method (first-order linearisation)."""
    means = [s.mean for s in ctx.args]
    out = means[0].ap(ctx.node.op, *means[1:])
    row = OPS[ctx.node.op]
    partials = [row.d(i, means, out) if ctx.args[i].random else 0.0 for i in range(len(means))]
    return Stat(out, delta_variance(ctx, partials))


@rule("exact", "not", guarded=False)
@rule("exact", "select", "and", "or", params={"rho": _RHO_AFFINE_FIRST}, guarded=False)
def exact_bool(ctx: NodeCtx) -> Stat:
    """Multilinear extension: select = b + c(a - b), and = pq, or = p + q - pq, not = 1 - p;
    exactly the op on {0, 1} inputs. Var by the delta method."""
    m = [s.mean for s in ctx.args]
    op = ctx.node.op
    if op == "select":
        c, a, b = m
        blend = b + c * (a - b)
        # Real branches at c in {0, 1}, so an inf or NaN in the unused side cannot leak.
        mean = where(c >= 1.0, a, where(c <= 0.0, b, blend))
        partials = [a - b, c, 1.0 - c]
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
