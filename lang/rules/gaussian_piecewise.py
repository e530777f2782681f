"""Exact Gaussian rules for piecewise ops: clamp, smoothstep, fract, floor, ceil, mod and
integer powers (docs/smoothing.md#pow, #piecewise-polynomials-clamp-smoothstep, #fract-floor-ceil-mod).

Breakpoints must not be random: deterministic ones may still vary per point (uniforms). A
random bound of clamp goes through Clark's max/min instead; random smoothstep edges and a
random mod divisor are frozen at their means (approximations, as YB18 does for mod).
"""
from __future__ import annotations

import math

from ..frag import F, Phi, clip, cos, exp, fmax, fmin, phi, sin, where
from .moments import (RHO_PARAM, clamped_mean, clark_max, clear_of,
                      power_moments, power_of_known, zero_divisor_limit)
from .pieces import piece_moments
from .registry import rule
from .stat import NodeCtx, Stat

TWO_PI = 2.0 * math.pi
FRACT_TINY = 0.125  # two breakpoints below this sigma, five pieces up to FRACT_SWITCH
FRACT_SWITCH = 0.25  # pieces below this sigma, Fourier above
# With m = mu - floor(mu) in [0, 1) and sigma < 1/4, pieces n = -2..2 reach at least 2 = 8 sd
# beyond m on both sides (the dropped tail is below 1e-15); above 1/4, harmonic k is damped
# by exp(-2 pi^2 k^2 sigma^2) <= exp(-1.23 k^2), so after k = 4 the rest is below 1e-14.
PIECES = range(-2, 3)
HARMONICS = range(1, 5)
INTEGRAL_FROM = 2.0 ** 52  # every double this large is an integer


def _fract_near(m: F, sigma: F, gap: F) -> tuple[F, F, F]:
    """fract's moments from the two breakpoints around m in [0, 1) alone, for sigma < 1/8.

    With t standard normal and X = m + sigma t, the breakpoints -1 and 2 are at least 1 =
    8 sd away (the mass beyond is below 1e-15), so fract(X) = X + J with J = [X < 0] -
    [X >= 1]. For A = -m/sigma and B = (1 - m)/sigma, p0 = Phi(A), p1 = Phi(-B):
    E = m + p0 - p1; Var = Var X + Var J + 2 Cov(X, J) = sigma^2 + p0 + p1 - (p0 - p1)^2
    - 2 sigma (phi(A) + phi(B)) (E[t; t < A] = -phi(A), E[t; t >= B] = phi(B)). Every
    term is computed to full relative precision (Phi by erfc), nothing is E2 - E^2, and it
    takes 2 erfc and 2 exp where the five pieces take 12 of each. D = (phi(A) + phi(B))/sigma.
    gap = 1 - m, computed by the caller from the unreduced mean as (floor(mu) + 1) - mu: for a
    tiny negative mu, m = mu + 1 rounds to 1 and 1 - m would put mu on the jump."""
    inv = 1.0 / fmax(sigma, 1e-300)  # sigma below 1e-300 is a point (fract_moments)
    a, b = -m * inv, gap * inv
    p0, p1 = Phi(a), Phi(-b)
    da, db = phi(a), phi(b)
    jump = p0 - p1
    var = sigma * sigma + (p0 + p1) - jump * jump - 2.0 * sigma * (da + db)
    return m + jump, fmax(var, 0.0), (da + db) * inv


def fract_moments(mu: F, sigma: F) -> tuple[F, F, F]:
    """E and Var of fract(X), and D = sum_n p_X(n) (for floor), X ~ N(mu, sigma^2)."""
    n0 = mu.ap("floor")
    m = mu - n0  # exact reduction, so sin(2 pi k m) keeps its digits
    e_near, var_near, d_near = _fract_near(m, sigma, (n0 + 1.0) - mu)
    v = sigma * sigma
    inv = 1.0 / sigma
    d_p = 0.0
    pieces = [(m.lift(float(n)), m.lift(float(n + 1)), [0.0, 1.0], float(n)) for n in PIECES]
    # Each piece is 1/sigma > 4 standard deviations wide wherever this branch is used.
    e_pieces, var_pieces = piece_moments(m, sigma, pieces, narrow=False)
    for n in PIECES:
        d_p = d_p + phi((float(n) - m) * inv)
    d_pieces = d_p * inv
    e_f, e2_f, d_f = 0.5, 1.0 / 3.0, 1.0
    for k in HARMONICS:
        damp = exp(-2.0 * math.pi ** 2 * k * k * v)
        s_k, c_k = sin(TWO_PI * k * m), cos(TWO_PI * k * m)
        e_f = e_f - s_k * damp * (1.0 / (math.pi * k))
        e2_f = e2_f + damp * (c_k * (1.0 / (math.pi * k) ** 2) - s_k * (1.0 / (math.pi * k)))
        d_f = d_f + 2.0 * c_k * damp
    var_f = fmax(e2_f - e_f * e_f, 0.0)
    tiny, small = sigma < FRACT_TINY, sigma < FRACT_SWITCH
    huge = mu.ap("abs") >= INTEGRAL_FROM
    # sigma below 1e-300 (a ratio sigma / |c| that underflowed, or a deterministic x in
    # mod(x, c)) is a point: 1 / sigma would overflow and the near-breakpoint form would
    # treat it as 1e-300
    point = sigma < 1e-300
    mean = where(huge, 0.0, where(point, m, where(tiny, e_near, where(small, e_pieces, e_f))))
    var = where(huge.ap("or", point), 0.0, where(tiny, var_near, where(small, var_pieces, var_f)))
    return mean, var, where(point, 0.0, where(tiny, d_near, where(small, d_pieces, d_f)))


@rule("gaussian", "fract")
def fract_rule(ctx: NodeCtx) -> Stat:
    """Exact: the two nearest breakpoints for sigma < 1/8, 5 pieces of the §1.6 recipe up to
    1/4, 4 Fourier harmonics above."""
    s = ctx.args[0]
    mean, var, _ = fract_moments(s.mean, s.sigma)
    return Stat(mean, var)


@rule("gaussian", "floor", "ceil")
def floor_rule(ctx: NodeCtx) -> Stat:
    """floor = x - fract: E = mu - E_fract, Var = v (2D - 1) + Var_fract (Stein's lemma);
    ceil = floor + 1 almost surely."""
    s = ctx.args[0]
    e_f, var_f, d = fract_moments(s.mean, s.sigma)
    mean = s.mean - e_f + (1.0 if ctx.node.op == "ceil" else 0.0)
    huge = s.mean.ap("abs") >= INTEGRAL_FROM
    plain = s.mean.ap(ctx.node.op)
    return Stat(where(huge, plain, mean), where(huge, s.var, fmax(s.var * (2.0 * d - 1.0) + var_f, 0.0)))


RATIO_PIECES = range(-9, 10)  # covers the reduced ratio +- 8.5 sd for sd <= 1
RATIO_SWITCH = 1.0  # sd of A/B above which the linearised ratio would need more pieces


@rule("gaussian", "mod", params=RHO_PARAM)
def mod_rule(ctx: NodeCtx) -> Stat:
    """mod(x, c) = c fract(x/c). Deterministic c: exact, E = c E_fract(mu/c, sigma/|c|),
    Var = c^2 Var_fract. Random c: the linearised-ratio rule of docs/smoothing.md#gaussian (R = A/B
    linearised, B regressed on R, both moments by the §1.6 recipe; exact for constant B,
    within ~2% for sigma_B/|mu_B| <= 0.033), falling back to the frozen divisor (YB18) when
    sd(R) > 1."""
    x, c = ctx.args
    cm = c.mean
    nonzero = cm.ap("ne", 0.0)
    safe = where(nonzero, cm, 1.0)
    mean, var, _ = fract_moments(x.mean / safe, x.sigma / safe.ap("abs"))
    plain = x.mean.ap("mod", cm)
    frozen = zero_divisor_limit(
        c, nonzero, Stat(where(nonzero, safe * mean, plain), where(nonzero, safe * (safe * var), 0.0)))
    if not c.random or not x.random:
        return frozen
    cov = ctx.cov(0, 1)
    va, vb = x.var, c.var
    mu_r = x.mean / safe
    raw_v_r = (va - 2.0 * mu_r * cov + mu_r * mu_r * vb) / (safe * safe)
    v_r = fmax(raw_v_r, 1e-300)
    c_br = (cov - mu_r * vb) / safe
    beta = c_br / v_r
    v_b_given_r = fmax(vb - c_br * c_br / v_r, 0.0)
    base = mu_r.ap("floor")
    m = mu_r - base  # reduced ratio: R - floor(mu_R) ~ N(m, v_r)
    sd_r = v_r.ap("sqrt")
    p1, p2 = [], []
    for n in RATIO_PIECES:
        c0 = cm + beta * (float(n) - m)
        lo, hi = m.lift(float(n)), m.lift(float(n + 1))
        p1.append((lo, hi, [0.0, c0, beta], float(n)))  # (c0 + beta u) u, u = R' - n
        p2.append((lo, hi, [0.0, 0.0, c0 * c0 + v_b_given_r, 2.0 * c0 * beta, beta * beta], float(n)))
    e1, _ = piece_moments(m, sd_r, p1, narrow=False, want_var=False)
    e2, _ = piece_moments(m, sd_r, p2, narrow=False, want_var=False)
    lin = Stat(e1, fmax(e2 - e1 * e1, 0.0))
    use = (sd_r < RATIO_SWITCH).ap("and", nonzero)
    # A ratio without variance (mod(x, x), or A and B moving together) is deterministic:
    # mod = B fract(mu_R) exactly; the pieces would put it on both sides of an integer
    f_r = m - m.ap("floor")
    det = (raw_v_r <= 1e-300).ap("and", nonzero)
    return Stat(where(det, cm * f_r, where(use, lin.mean, frozen.mean)),
                where(det, vb * (f_r * f_r), where(use, lin.var, frozen.var)))


@rule("gaussian", "clamp", params=RHO_PARAM)
def clamp_rule(ctx: NodeCtx) -> Stat:
    """Deterministic bounds: exact three-piece moments (lo | x | hi), centred Var; lo > hi is hi.
    Random bounds: Clark's max(x, lo) then min(., hi), treating the max and hi as independent."""
    x, lo, hi = ctx.args
    if lo.random or hi.random:
        theta = _sd_diff(ctx, x, lo, ctx.cov(0, 1))
        m = clark_max(ctx, x, lo, theta)
        theta2 = _sd_diff(ctx, m, hi, 0.0)
        neg = clark_max(ctx, Stat(-m.mean, m.var), Stat(-hi.mean, hi.var), theta2)
        return Stat(-neg.mean, neg.var)
    mean, var = piece_moments(x.mean, x.sigma, [
        (None, lo.mean, [lo.mean], 0.0), (lo.mean, hi.mean, [0.0, 1.0], 0.0),
        (hi.mean, None, [hi.mean], 0.0)])
    ordered = lo.mean <= hi.mean
    mean = fmin(fmax(mean, lo.mean), hi.mean)  # exact in [lo, hi]; rounding must not leave it
    return Stat(where(ordered, mean, hi.mean), where(ordered, var, 0.0))


def _sd_diff(ctx, a: Stat, b: Stat, cov) -> F:
    var = a.v + b.v
    if not (isinstance(cov, float) and cov == 0.0):
        var = var - 2.0 * cov
    var = var if isinstance(var, F) else ctx.const(var)
    return fmax(var, 0.0).ap("sqrt")


@rule("gaussian", "smoothstep")
def smoothstep_rule(ctx: NodeCtx) -> Stat:
    """T = (X - e0)/(e1 - e0) ~ N(m, s^2); pieces 0 | 3t^2 - 2t^3 on [0, 1] | 1 (exact for
    deterministic edges); e0 == e1 is step(e0, x). Random edges are frozen at their means."""
    e0, e1, x = (s.mean for s in ctx.args)
    xs = ctx.args[2]
    width = e1 - e0
    degenerate = width.ap("eq", 0.0)
    safe = where(degenerate, 1.0, width)
    m = (x - e0) / safe
    s = xs.sigma / safe.ap("abs")
    mean, var = piece_moments(m, s, [(None, m.lift(0.0), [0.0], 0.0),
                                     (m.lift(0.0), m.lift(1.0), [0.0, 0.0, 3.0, -2.0], 0.0),
                                     (m.lift(1.0), None, [1.0], 0.0)])
    d = (x - e0) / xs.sigma
    p, q = Phi(d), Phi(-d)
    return Stat(where(degenerate, p, mean), where(degenerate, p * q, var))


@rule("gaussian", "pow", params=RHO_PARAM)
def pow_rule(ctx: NodeCtx) -> Stat:
    """A constant integer exponent 0 <= n <= 64: exact Gaussian moments, with the stable
    Hermite-chaos Var = sum_k v^k/k! (n!/(n-k)!)^2 E[X^(n-k)]^2 (docs/smoothing.md#pow); exact
    rows for exp(X)^n and sin/cos(X)^2. Any other constant exponent has no Gaussian
    smoothing: the adaptive box power. A random exponent: pow(x, y) = exp(y log x), with log
    by the adaptive box and exp's Gaussian moments (an approximation).
    A constant exponent p > 2 over a base whose static range is bounded (a specular's
    max(R.V, 0) in [0, 1]) and whose Gaussian reaches past it: the clamped-Gaussian model
    (moments.clamped_mean), where the unbounded Gaussian's tail would make x^p explode."""
    st = power_moments(ctx)
    x, p = ctx.args[0], ctx.arg_const(1)
    lo, hi = ctx.lower.ranges[ctx.node.args[0]]
    if (p is None or not x.random or p <= 2.0 or not math.isfinite(p)
            or (lo == -math.inf and hi == math.inf) or (p != int(p) and lo < 0.0)
            or (p == int(p) and power_of_known(ctx, ctx.node.args[0], int(p)) is not None)):
        return st  # (x^2 needs only X's mean and variance, which it has; known rows are exact)
    cl = clamped_mean(x, lo, hi, lambda y: y.ap("pow", p))
    # The unbounded Gaussian where it is CLAMP_CLEAR sigmas clear of both ends (no erfc to
    # test that), or where the fit failed.
    # Everything of the model feeds one select, on a condition tested first, so that the C
    # backend computes it only where it is used; the variance is the Gaussian one capped by
    # what a value in pow's range with that mean can have (Bhatia-Davis), which reads the
    # model through that select only.
    inside = clear_of(x, lo, hi)
    mean = where(inside, st.mean, where(cl.ap("ne", cl), st.mean, cl))
    rlo, rhi = ctx.lower.ranges[ctx.nid]
    var = st.v if isinstance(st.v, F) else ctx.const(st.v)
    if math.isfinite(rlo) and math.isfinite(rhi):
        inner = clip(mean, rlo, rhi)
        var = where(inside, var, fmin(var, (inner - rlo) * (rhi - inner)))
    return Stat(mean, var)


