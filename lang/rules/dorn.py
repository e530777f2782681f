"""`dorn`: Dorn et al. 2015 as improved by Yang & Barnes 2018 — the baseline we compare
against, implemented as specified (docs/smoothing.md#dorn), not better.

Mean: the op's Gaussian-table mean (the `gaussian` rule, or the `box` rule for ops without
one) at the inputs' means and *propagated* sigmas, with rho = 0 (E[AB] = mu_a mu_b).
Sigma, on standard deviations: A +- B: s_a + s_b; A*B, both random: s_a s_b; A/B, both
random: s_a / s_b (s_a if s_b = 0); a constant factor or divisor (YB18's fix): |a| s_x,
s_x / |a|; unary minus: s_x; every other op: the average of the non-zero input sigmas.
"Constant" means depending on no random input, decided by value-dependence.
"""
from __future__ import annotations

from ..frag import F, fmax, fmin, where
from . import registry
from .registry import LANGUAGE_OPS, rule
from .schedule import RuleChoice
from .stat import NodeCtx, Stat

_NO_DORN = {"eq", "ne"}  # exact only: == on continuous values has probability 0 or 1


def dorn_sigma(ctx: NodeCtx) -> F | float:
    op, args = ctx.node.op, ctx.args
    sig = [s.sigma if s.random else None for s in args]
    if op == "neg":
        return sig[0]
    if op in ("add", "sub"):
        return sum(s for s in sig if s is not None)
    if op in ("mul", "div"):
        lhs, rhs = args
        if lhs.random and rhs.random:
            if op == "mul":
                return sig[0] * sig[1]
            return where(sig[1] > 0.0, sig[0] / where(sig[1] > 0.0, sig[1], 1.0), sig[0])
        if lhs.random:
            k = rhs.mean.ap("abs")
            return sig[0] * k if op == "mul" else sig[0] / k
        return sig[1] * lhs.mean.ap("abs") if op == "mul" else sig[1]
    nonzero = [s for s in sig if s is not None]
    total = nonzero[0]
    for s in nonzero[1:]:
        total = total + s
    return total * (1.0 / len(nonzero)) if len(nonzero) > 1 else total


DOUBLE_MAX = 1.7976931348623157e308  # the largest double


@rule("dorn", *[op for op in LANGUAGE_OPS if op not in _NO_DORN])
def dorn(ctx: NodeCtx) -> Stat:
    """Gaussian-table mean with rho = 0 and propagated sigmas; sigma by Dorn's table.

    Dorn's sigma of A/B (s_a / s_b) makes sigmas explode through ray normalisation on curved
    geometry, and the moments of high powers then overflow. Results saturate deliberately
    at the largest double (docs/smoothing.md#sin-cos-exp-exp2), so that an overflow stays a huge value and
    never becomes inf - inf or 0 * inf = NaN further down; a mean that is already NaN from
    such an overflow inside the rule saturates the same way (it is meaningless either way,
    and a NaN would poison every pixel it reaches)."""
    base = registry.get(ctx.node.op, "gaussian") or registry.get(ctx.node.op, "box")
    inner = NodeCtx(ctx.lower, ctx.nid, ctx.node, ctx.args, RuleChoice(base.name, ()))
    raw = base.fn(inner).mean
    # A NaN here is inf - inf or 0 * inf from an overflow upstream: saturate it too.
    mean = where(raw.ap("eq", raw), fmin(fmax(raw, -DOUBLE_MAX), DOUBLE_MAX), DOUBLE_MAX)
    sigma = dorn_sigma(ctx)
    var = sigma * sigma
    var = var if isinstance(var, F) else ctx.const(var)
    return Stat(mean, where(var >= 0.0, fmin(var, DOUBLE_MAX), DOUBLE_MAX))
