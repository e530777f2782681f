"""The `gaussian` rule for Gabor noise (docs/benchmark.md#the-seven-shaders, docs/smoothing.md#gabor-noise).

Mean: the same impulses as the exact noise, each kernel replaced by its exact convolution
with N(0, diag(v_u, v_v)) (the internal op gabor_filtered); the u-v correlation is ignored.
Variance (a heuristic ensemble estimate): Var = max(0, (1 - V_S/V0)/9) with V_S the variance
of the filtered process at vbar = sqrt(v_u v_v); it is 0 for a point footprint and tends to
the noise's own variance 1/9 for a wide one.
"""
from __future__ import annotations

import math

from .. import gabor as G
from ..frag import exp, fmax, sqrt
from .registry import rule
from .stat import NodeCtx, Stat


@rule("gaussian", "gabor")
def gabor_rule(ctx: NodeCtx) -> Stat:
    """Per-impulse filtered noise; Var = max(0, (1 - V_S / V0) / 9)."""
    u, v = ctx.args
    vu = u.var if u.random else ctx.const(0.0)
    vv = v.var if v.random else ctx.const(0.0)
    mean = u.mean.ap("gabor_filtered", v.mean, vu, vv)
    vbar = sqrt(vu * vv)
    e = G.SIGMA_G2 + vbar
    k2 = (2.0 * math.pi * G.F0) ** 2
    c = G.N_IMPULSES * G.A * G.A / (3.0 * -math.log(G.EPS))
    v_sigma = c * (G.K * G.K * math.pi * G.SIGMA_G2 ** 2 / 2.0) / e * exp(
        -k2 * G.SIGMA_G2 * vbar / e) * (1.0 + exp(-k2 * G.SIGMA_G2 ** 2 / e))
    return Stat(mean, fmax((1.0 - v_sigma / G.V0) / 9.0, 0.0))
