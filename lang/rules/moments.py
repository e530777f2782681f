"""Moment formulas shared by several rule files (below them: rule files import this module,
never each other). The compact kernels' half-width and their scale-free power and log series
(docs/smoothing.md#box-and-tent), the bivariate Gaussian product and Clark's max
(docs/smoothing.md#gaussian), exact powers of exp, sin and cos, pow, and mod's limits.
"""
from __future__ import annotations

import math

import numpy as np

from ..frag import F, Phi, clip, cos, exp, expm1, fmax, fmin, phi, sin, sqrt, where
from ..frag import mul as fmul
from .registry import RHO
from .series import horner_t2, kernel_moment, log_series, power_series
from .stat import NodeCtx, Stat

LAMBDA = 0.5  # a compact kernel narrows to LAMBDA times the distance to an undefined point
SQRT3, SQRT6 = math.sqrt(3.0), math.sqrt(6.0)  # box and tent half-widths, in sigmas
LN2 = math.log(2.0)
MAX_SERIES_POWER = 64  # |p| above this: x^p is not smoothed (see box_power)
MAX_EXACT_POWER = 64  # the largest integer exponent with exact Gaussian moments
RHO_PARAM = {"rho": RHO}
# A comparison as a margin: A op B holds iff g = MARGIN_SIGN[op] * (A - B) > 0 (up to g = 0).
MARGIN_SIGN = {"lt": -1.0, "le": -1.0, "gt": 1.0, "ge": 1.0}


def half_width(kernel: str, s: Stat, r: F | None) -> F:
    base = (SQRT3 if kernel == "box" else SQRT6) * s.sigma
    return base if r is None else fmin(base, LAMBDA * r)


# ---- a value known to lie in [lo, hi]: the clamped-Gaussian model --------------------------------
CLAMP_POINTS = 12  # Gauss-Legendre points over the part of the footprint inside the range
CLAMP_SIGMAS = 6.0  # ... which is cut at m +- CLAMP_SIGMAS s
CLAMP_NEWTON = 5  # Newton steps that fit (m, s) to X's mean and variance
BHATIA_DAVIS_SHARE = 0.99  # of the largest variance a value in [lo, hi] with that mean can have
CLAMP_CLEAR = 6.0  # a Gaussian this many sigmas inside [lo, hi] keeps its own moments
_GL_X, _GL_W = (tuple(float(v) for v in a) for a in np.polynomial.legendre.leggauss(CLAMP_POINTS))


def clear_of(x: Stat, lo: float, hi: float) -> F:
    """Whether X's Gaussian lies CLAMP_CLEAR sigmas inside [lo, hi] (less than 2e-9 of its
    mass outside); a mean in range with no spread is clear."""
    ok = None
    for gap in ([x.mean - lo] if lo > -math.inf else []) + ([hi - x.mean] if hi < math.inf else []):
        c = gap >= CLAMP_CLEAR * x.sigma
        ok = c if ok is None else ok.ap("and", c)
    return ok


def _clamp_shifted(m: F, s: F, lo: float, hi: float) -> tuple:
    """clamp(Y, lo, hi) for Y ~ N(m, s^2), about m (so that nothing cancels): its mean minus m,
    its variance, their derivatives in m and s, and the point masses (weight, bound)."""
    zero = m.lift(0.0)
    e1, e2, inside, dens, tilt, masses = zero, zero, m.lift(1.0), zero, zero, []
    if lo > -math.inf:
        a = (lo - m) / s
        pa, da, sh = Phi(a), phi(a), lo - m
        e1, e2 = e1 + sh * pa + s * da, e2 + sh * sh * pa + s * sh * da
        inside, dens, tilt = inside - pa, dens + da, tilt + a * da
        masses.append((pa, lo))
    if hi < math.inf:
        b = (hi - m) / s
        pb, db, sh = Phi(-b), phi(b), hi - m
        e1, e2 = e1 + sh * pb - s * db, e2 + sh * sh * pb - s * sh * db
        inside, dens, tilt = inside - pb, dens - db, tilt - b * db
        masses.append((pb, hi))
    e2 = e2 + s * s * inside
    var = fmax(e2 - e1 * e1, 0.0)
    # d/dm and d/ds of E[clamp] and of E[(clamp - m0)^2] at m0 = m (dens = phi(a) - phi(b))
    de_m, de_s = inside, dens
    d2_m, d2_s = 2.0 * s * dens, 2.0 * s * (inside + tilt)
    return e1, var, (de_m, de_s, d2_m - 2.0 * e1 * de_m, d2_s - 2.0 * e1 * de_s), masses


def _fit_clamp(x: Stat, lo: float, hi: float) -> tuple[F, F, list]:
    """(m, s) of the Gaussian Y whose clamp to [lo, hi] has X's mean and variance: CLAMP_NEWTON
    Newton steps from (mu, sigma) of X (s never below sigma: a clamp only shrinks variance)."""
    mx = x.mean
    vx = fmax(x.v if isinstance(x.v, F) else mx.lift(x.v), 0.0)
    if lo > -math.inf and hi < math.inf:
        # a value in [lo, hi] with mean mx has Var <= (mx - lo)(hi - mx) (Bhatia-Davis); a
        # rule's moments past that have no clamped Gaussian: take the nearest one that is
        inner = clip(mx, lo, hi)
        vx = fmin(vx, BHATIA_DAVIS_SHARE * (inner - lo) * (hi - inner))
    sx = fmax(sqrt(vx), 1e-300)
    m, s = mx, sx
    for _ in range(CLAMP_NEWTON):
        e1, v, (a, b, c, d), _ = _clamp_shifted(m, s, lo, hi)
        r1, r2 = mx - (m + e1), vx - v
        det = a * d - b * c
        ok = det.ap("abs") > 1e-300
        safe = where(ok, det, 1.0)
        dm = where(ok, (d * r1 - b * r2) / safe, 0.0)
        ds = where(ok, (a * r2 - c * r1) / safe, 0.0)
        m, s = m + dm, fmax(s + ds, sx)
    return m, s, _clamp_shifted(m, s, lo, hi)[3]


def clamped_mean(x: Stat, lo: float, hi: float, f) -> F:
    """E[f(X)] for X in [lo, hi] modelled as clamp(Y, lo, hi), Y ~ N(m, s^2), with (m, s)
    fitted so that the clamp has X's mean and variance (_fit_clamp): the point masses at the
    bounds plus Gauss-Legendre over the footprint's part inside the range (docs/smoothing.md#pow).
    `f` maps an F to an F; the sum is taken about f at the clamped centre."""
    m, s, masses = _fit_clamp(x, lo, hi)
    u = clip(m - CLAMP_SIGMAS * s, lo, math.inf)
    w = clip(m + CLAMP_SIGMAS * s, -math.inf, hi)
    half = fmax(0.5 * (w - u), 0.0)
    mid = 0.5 * (w + u)
    centre = f(clip(m, lo, hi))  # f at the footprint's centre, inside [lo, hi]
    d1 = m.lift(0.0)
    for wt, bound in masses:
        d1 = d1 + wt * (f(m.lift(bound)) - centre)
    for xi, wi in zip(_GL_X, _GL_W):
        y = mid + half * xi
        d1 = d1 + half * wi * phi((y - m) / s) / s * (f(y) - centre)
    return centre + d1


# ---- powers and log: the scale-free series ---------------------------------------------------
def box_power(ctx: NodeCtx, s: Stat, p: float, kernel: str) -> Stat:
    """x^p: E = mu^p sum e_k t^2k, Var = mu^2p sum v_k t^2k with t = h/mu (docs/smoothing.md#box-and-tent)."""
    mu = s.mean
    if not s.random:
        return Stat(mu.ap("pow", float(p)), None)
    if not (abs(p) <= MAX_SERIES_POWER):  # also NaN and +-inf
        # Past this the series' coefficients (binomials of p) overflow and the polynomial
        # would need p + 1 terms: degrade to the plain power with Var 0 (the tuner sees the
        # error), rather than build NaN or an unbounded expansion.
        return Stat(mu.ap("pow", float(p)), mu.lift(0.0))
    integer = p == int(p)
    if integer and p >= 0:
        r = None  # defined everywhere
    elif integer:
        r = mu.ap("abs")
    else:
        r = fmax(mu, 0.0)
    h = half_width(kernel, s, r)
    ok = h > 0.0 if r is not None else mu.lift(1.0) > 0.0
    if integer and p >= 0:  # a polynomial: expand around mu (which may be 0)
        return poly_power(s, int(p), h, kernel)
    t = h / where(mu.ap("ne", 0.0), mu, 1.0)
    t2 = t * t
    e_c, v_c = power_series(float(p), kernel)
    scale = mu.ap("pow", float(p))
    mean = scale * horner_t2(t2, list(e_c), 0)
    var = scale * horner_t2(t2, list(v_c), 1) * scale  # mu^2p alone overflows float32 first
    plain = mu.ap("pow", float(p))
    return Stat(where(ok, mean, plain), where(ok, var, 0.0))


def poly_power(s: Stat, n: int, h: F, kernel: str) -> Stat:
    """x^n, n >= 0, under a kernel: E = sum_k C(n, 2k) mu^(n-2k) h^2k M_2k; Var centred via
    E[(x^n)^2] - E^2 would cancel, so expand (mu + hU)^n - E and square in U."""
    mu = s.mean
    coeffs = [math.comb(n, k) * mu.ap("pow", float(n - k)) * (h.ap("pow", float(k)))
              for k in range(n + 1)]  # in powers of U
    mean = coeffs[0]
    for k in range(2, n + 1, 2):
        mean = mean + coeffs[k] * kernel_moment(kernel, k)
    centred = [coeffs[0] - mean] + coeffs[1:]
    var = mu.lift(0.0)
    for i, a in enumerate(centred):
        for j, b in enumerate(centred):
            m = kernel_moment(kernel, i + j)
            if m:
                var = var + a * b * m
    return Stat(mean, fmax(var, 0.0))


def box_log(ctx: NodeCtx, s: Stat, kernel: str, natural: bool = True) -> Stat:
    """log x: E = log mu + sum e_k t^2k, Var = sum v_k t^2k (scale-free), t = h/mu <= 1/2."""
    mu = s.mean
    if not s.random:
        return Stat(mu.ap("log") * (1.0 if natural else 1.0 / LN2), None)
    h = half_width(kernel, s, fmax(mu, 0.0))
    ok = h > 0.0
    t = h / where(mu > 0.0, mu, 1.0)
    t2 = t * t
    e_c, v_c = log_series(kernel)
    k = 1.0 if natural else 1.0 / LN2
    mean = k * (mu.ap("log") + horner_t2(t2, list(e_c), 0))
    var = (k * k) * horner_t2(t2, list(v_c), 1)
    plain = mu.ap("log") * k
    return Stat(where(ok, mean, plain), where(ok, var, 0.0))


def product(lhs: Stat, rhs: Stat, cov) -> Stat:
    """A*B of a bivariate Gaussian: E = mu_a mu_b + c,
    Var = mu_a^2 v_b + mu_b^2 v_a + 2 mu_a mu_b c + v_a v_b + c^2."""
    ma, mb = lhs.mean, rhs.mean
    mean = ma * mb if is_zero(cov) else ma * mb + cov
    # m (m v), not m^2 v: a mean near the double range times a variance of 0 must be 0,
    # and m^2 = inf times 0 is NaN
    terms = []
    if rhs.random:
        terms.append(ma * (ma * rhs.var))
    if lhs.random:
        terms.append(mb * (mb * lhs.var))
    if lhs.random and rhs.random:
        terms.append(lhs.var * rhs.var)
    if not is_zero(cov):
        terms += [2.0 * ma * (mb * cov), cov * cov]
    var = terms[0]
    for t in terms[1:]:
        var = var + t
    return Stat(mean, var)


def is_zero(x) -> bool:
    return isinstance(x, float) and x == 0.0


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


def nan_stat(s: Stat, var: F) -> F:
    """Whether a side's mean or variance is not finite (NaN or +-inf)."""
    return s.mean.ap("finite").ap("and", var.ap("finite")).ap("not")


def clark_max(ctx: NodeCtx, lhs: Stat, rhs: Stat, theta: F) -> Stat:
    """E and Var of max(A, B) for a bivariate Gaussian (Clark 1961), computed about the
    larger mean so that E2 - E^2 does not cancel far from the kink."""
    a_larger = rhs.mean <= lhs.mean
    shift = where(a_larger, lhs.mean, rhs.mean)
    ma, mb = lhs.mean - shift, rhs.mean - shift
    alpha = (lhs.mean - rhs.mean) / where(theta > 0.0, theta, 1.0)
    pa, pb, dens = Phi(alpha), Phi(-alpha), phi(alpha)
    e = ma * pa + mb * pb + theta * dens
    # (m p) m, not m^2 p: the smaller mean's offset can be ~1e300 with probability 0, and
    # m^2 = inf times 0 is NaN
    e2 = ((ma * pa) * ma + fmul(lhs.v, pa)) + ((mb * pb) * mb + fmul(rhs.v, pb)) + (ma + mb) * theta * dens
    larger_var = where(a_larger, lhs.v if lhs.random else ctx.const(0.0),
                       rhs.v if rhs.random else ctx.const(0.0))
    # E max(A, B) >= max(mu_a, mu_b) (max is convex): enforcing it keeps a rounding error
    # from taking the mean of, say, max(x, 0) below 0, where a sqrt downstream gives NaN.
    mean = where(theta > 0.0, fmax(e, 0.0) + shift, shift)
    var = where(theta > 0.0, fmax(e2 - e * e, 0.0), larger_var)
    return Stat(mean, var)


def same_ratio(ctx: NodeCtx, nonzero: F, st: Stat) -> Stat:
    """mod(x, x) (the same node twice) is 0 (x - x floor(1)); a frozen divisor would put the
    ratio, exactly 1, on both sides of the jump (E = c / 2, Var ~ c^2 / 4)."""
    if ctx.node.args[0] != ctx.node.args[1]:
        return st
    return Stat(where(nonzero, 0.0, st.mean), where(nonzero, 0.0, st.var))


def zero_divisor_limit(c: Stat, nonzero: F, st: Stat) -> Stat:
    """mod(x, c) for a random divisor whose mean is 0: the moments are those of c U with U
    uniform on [0, 1) (x / c spans every period as mu_c -> 0): E = mu_c / 2 = 0,
    Var = E[c^2] / 3 = v_c / 3; the frozen divisor there would be mod(x, 0) = NaN. A
    deterministic divisor 0 keeps the op's NaN (its true smoothed value does not exist)."""
    if not c.random:
        return st
    return Stat(where(nonzero, st.mean, 0.0), where(nonzero, st.var, c.var * (1.0 / 3.0)))


def int_power(x: Stat, n: int) -> Stat:
    mu, v = x.mean, x.var
    moments = [mu.lift(1.0), mu]
    for j in range(2, n + 1):
        moments.append(mu * moments[j - 1] + (j - 1) * v * moments[j - 2])
    if n == 0:
        return Stat(mu.lift(1.0), mu.lift(0.0))
    var = mu.lift(0.0)
    vk = mu.lift(1.0)
    for k in range(1, n + 1):
        vk = vk * v
        coef = (math.factorial(n) / math.factorial(n - k)) ** 2 / math.factorial(k)
        var = var + coef * vk * moments[n - k] * moments[n - k]
    return Stat(moments[n], var)


def power_moments(ctx: NodeCtx) -> Stat:
    """A constant integer exponent 0 <= n <= 64: exact Gaussian moments, with the stable
    Hermite-chaos Var = sum_k v^k/k! (n!/(n-k)!)^2 E[X^(n-k)]^2 (docs/smoothing.md#pow); exact
    rows for exp(X)^n and sin/cos(X)^2. Any other constant exponent has no Gaussian
    smoothing: the adaptive box power. A random exponent: pow(x, y) = exp(y log x), with log
    by the adaptive box and exp's Gaussian moments (an approximation)."""
    x, y = ctx.args
    p = ctx.arg_const(1)
    if p is not None and 0 <= p <= MAX_EXACT_POWER and p == int(p):  # false for inf, NaN
        known = power_of_known(ctx, ctx.node.args[0], int(p))
        return known if known is not None else int_power(x, int(p))
    # no Gaussian smoothing exists: the adaptive box (docs/smoothing.md#what-has-no-gaussian-rule)
    if p is not None:
        return box_power(ctx, x, p, "box")
    lg = box_log(ctx, x, "box", natural=True)
    t = product(lg, y, 0.0)
    tv = t.var if isinstance(t.var, F) else ctx.const(0.0)
    # e^(2m + 2v) (-expm1(-v)), not e^(2m + v) expm1(v): an underflow never meets an
    # overflow (0 * inf) where v is large and m very negative (the exp rule's form)
    mean = exp(t.mean + 0.5 * tv)
    var = exp(2.0 * t.mean + 2.0 * tv) * -(-tv).ap("expm1")
    # Where log x has no smoothing (the base's mean at or below 0, or a base of 0 with a
    # random exponent) the moments are NaN: degrade to the plain x^y with Var 0, which is
    # finite for the integer exponents whose true smoothed value exists there.
    plain = x.mean.ap("pow", y.mean)
    if x.random and not y.random:
        # A deterministic exponent: x^y over the box's support [mu - h, mu + h] is at most
        # the larger end value, which bounds E and Var; the lognormal model of e^(y log x)
        # is far off where y^2 Var(log x) is large (x^1000 near 0 overflowed to inf).
        h = half_width("box", x, fmax(x.mean, 0.0))
        top = fmax((x.mean - h).ap("pow", y.mean), (x.mean + h).ap("pow", y.mean))
        mean, var = fmin(mean, top), fmin(var, top * top)
    bad = mean.ap("ne", mean)
    return Stat(where(bad, plain, mean), where(bad.ap("or", var.ap("ne", var)), 0.0, var))
