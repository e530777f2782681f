"""Adaptive-Gaussian rules for smooth and step-like unary ops (docs/smoothing.md#sin-cos-exp-exp2,
#abs-sign-step-and-comparisons, #atan-atan2).

Each is exact for a Gaussian input except atan and atan2, which have no closed form and use
Gauss-Hermite quadrature (documented accuracy: about 4e-10 for sigma <= 0.3, degrading for
large sigma, where MC is the better choice).
"""
from __future__ import annotations

import math

import numpy as np

from ..frag import F, Phi, cos, exp, expm1, fmax, phi, sin, sqrt, where
from .moments import RHO_PARAM
from .registry import rule
from .stat import NodeCtx, Stat


@rule("gaussian", "sin", "cos")
def sin_cos(ctx: NodeCtx) -> Stat:
    """E[sin X] = sin(mu) e^(-v/2); stable Var = q (q/2 + e^(-v) cos^2 mu), q = -expm1(-v)
    (cos: sin and cos swap in both)."""
    s = ctx.args[0]
    mu, v = s.mean, s.var
    damp = exp(-0.5 * v)
    q = -expm1(-v)
    if ctx.node.op == "sin":
        mean, other = sin(mu) * damp, cos(mu)
    else:
        mean, other = cos(mu) * damp, sin(mu)
    return Stat(mean, q * (0.5 * q + exp(-v) * other * other))


@rule("gaussian", "exp", "exp2")
def exp_rule(ctx: NodeCtx) -> Stat:
    """E[e^X] = e^(mu + v/2), stable Var = e^(2 mu + v) expm1(v), written
    e^(2 mu + 2 v) (-expm1(-v)) so that an underflow never meets an overflow (0 * inf).
    exp2(x) = exp(x ln 2)."""
    s = ctx.args[0]
    k = 1.0 if ctx.node.op == "exp" else math.log(2.0)
    mu, v = k * s.mean, (k * k) * s.var
    return Stat(exp(mu + 0.5 * v), exp(2.0 * mu + 2.0 * v) * -expm1(-v))


@rule("gaussian", "abs")
def abs_rule(ctx: NodeCtx) -> Stat:
    """E|X| = |mu| + delta, delta = 2 sigma (phi(z) - z Phi(-z)), z = |mu|/sigma;
    Var = v - 2|mu| delta - delta^2 (no cancellation in delta's form)."""
    s = ctx.args[0]
    sigma = s.sigma
    m = s.mean.ap("abs")
    z = m / sigma
    delta = 2.0 * sigma * (phi(z) - z * Phi(-z))
    return Stat(m + delta, fmax(s.var - 2.0 * m * delta - delta * delta, 0.0))


@rule("gaussian", "sign")
def sign_rule(ctx: NodeCtx) -> Stat:
    """E sign X = Phi(z) - Phi(-z), Var = 4 Phi(z) Phi(-z), z = mu/sigma."""
    s = ctx.args[0]
    z = s.mean / s.sigma
    p, q = Phi(z), Phi(-z)
    return Stat(p - q, 4.0 * p * q)


@rule("gaussian", "step", params=RHO_PARAM)
def step_rule(ctx: NodeCtx) -> Stat:
    """step(e, x) = [x >= e]: E = Phi(d), d = (mu_x - mu_e)/sd(x - e), Var = Phi(d) Phi(-d)."""
    e, x = ctx.args
    var = e.v + x.v
    cov = ctx.cov(0, 1)
    if not (isinstance(cov, float) and cov == 0.0):
        var = var - 2.0 * cov
    theta = sqrt(fmax(var if isinstance(var, F) else ctx.const(var), 0.0))
    d = (x.mean - e.mean) / where(theta > 0.0, theta, 1.0)
    plain = e.mean.ap("step", x.mean)
    p = where(theta > 0.0, Phi(d), plain)
    q = where(theta > 0.0, Phi(-d), 1.0 - plain)
    return Stat(p, p * q)


def _hermite(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Probabilists' Gauss-Hermite nodes and weights normalised to sum to 1."""
    x, w = np.polynomial.hermite_e.hermegauss(n)
    return x, w / w.sum()


GH_NODES = 16


@rule("gaussian", "atan")
def atan_rule(ctx: NodeCtx) -> Stat:
    """E ~ sum_i w_i atan(mu + sigma x_i) by 16-node Gauss-Hermite; Var centred the same way.
    Approximate: <= 4e-10 for sigma <= 0.3, fails for large sigma (poles at +-i)."""
    s = ctx.args[0]
    xs, ws = _hermite(GH_NODES)
    vals = [(s.mean + s.sigma * float(x)).ap("atan") for x in xs]
    mean = _weighted(vals, ws)
    var = _weighted([(v - mean) * (v - mean) for v in vals], ws)
    return Stat(mean, var)


@rule("gaussian", "atan2", params=RHO_PARAM)
def atan2_rule(ctx: NodeCtx) -> Stat:
    """atan(y, x) by 8x8 Gauss-Hermite on the correlated pair (y, x). Approximate, like atan:
    good while the footprint stays away from the origin's branch cut."""
    y, x = ctx.args
    xs, ws = _hermite(8)
    sy, sx = y.sigma, x.sigma
    cov = ctx.cov(0, 1)
    if isinstance(cov, float) and cov == 0.0:
        rho = 0.0
        rest = 1.0
    else:
        denom = sy * sx
        rho = where(denom > 0.0, cov / where(denom > 0.0, denom, 1.0), 0.0)
        rest = sqrt(fmax(1.0 - rho * rho, 0.0))
    vals, wts = [], []
    for i, zi in enumerate(xs):
        yi = y.mean + sy * float(zi)
        for j, zj in enumerate(xs):
            xj = x.mean + sx * (rho * float(zi) + rest * float(zj))
            vals.append(yi.ap("atan2", xj) if isinstance(yi, F) else ctx.const(yi).ap("atan2", xj))
            wts.append(ws[i] * ws[j])
    mean = _weighted(vals, wts)
    return Stat(mean, _weighted([(v - mean) * (v - mean) for v in vals], wts))


def _weighted(vals: list[F], ws) -> F:
    total = vals[0] * float(ws[0])
    for v, w in zip(vals[1:], ws[1:]):
        total = total + v * float(w)
    return total
