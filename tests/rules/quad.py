"""Numerical-convolution references for the smoothing-rule accuracy tests, and helpers to run
shd on one-op programs.

Nothing here uses shd's rule code: every reference is a numerical integral (scipy's adaptive
quad, split at every breakpoint), an exact discrete sum, or Gauss-Legendre on polynomial
pieces (exact to rounding there).

Gaussian references (X ~ N(mu, sigma^2)):
- `gauss_moments(f, mu, sigma, breaks=...)`: E[f(X)] and the *centred* Var = int (f - E)^2 phi,
  by quad in z = (x - mu)/sigma over [-12, 12] (shifted/widened with `zlo`, `zhi` for exp),
  split at every breakpoint inside the window. `fshift(mu, d)` evaluates f(mu + d) without
  rounding mu + d (sin/cos via the addition formula), for large |mu| with small sigma.
- `periodic_moments(f, period, mu, sigma, breaks_in_period)`: f periodic. Reduces mu exactly
  (math.fmod); direct split quad while sigma/period <= 0.5, else the wrapped-normal density
  (its Fourier series) integrated over one period, split at the breaks.
- `floor_moments`: floor(X) as the exact discrete distribution P(floor X = n).
Compact-kernel references (box half-width h, tent half-width w):
- `kernel_moments(f, mu, half, kernel, breaks)`: the kernel integral itself, by quad over the
  support split at the breaks (and at 0 for the tent), or by Gauss-Legendre per piece when
  there are many pieces (`poly_pieces=True`: f is a polynomial on each piece, so GL is exact).
Two-input references (independent A, B):
- `gauss2_moments(f, ma, sa, mb, sb, kinks)`: nested quad, the inner integral split where a
  kink function of the outer variable says (a = b for min/max/compare).
"""
from __future__ import annotations

import functools
import math
import warnings

import numpy as np
from scipy import integrate, special

SQRT2PI = math.sqrt(2.0 * math.pi)
ZMAX = 12.0
ZFAR = 38.5
EPSREL = 1e-13
LIMIT = 400


def phi(z):
    return math.exp(-0.5 * z * z) / SQRT2PI


def ndtr(z):
    return float(special.ndtr(z))


def _quad(g, a, b, epsabs=0.0, epsrel=EPSREL):
    if not b > a:
        return 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        val, _err = integrate.quad(g, a, b, epsabs=epsabs, epsrel=epsrel, limit=LIMIT)
    return val


def _split_sum(g, points, epsabs=0.0, epsrel=EPSREL):
    return math.fsum(_quad(g, a, b, epsabs, epsrel) for a, b in zip(points[:-1], points[1:]))


def _points(lo, hi, inner):
    pts = sorted({p for p in inner if lo < p < hi})
    return [lo] + pts + [hi]


# ---- Gaussian, one input ----------------------------------------------------------------------
class Moments(tuple):
    """(E, Var, E2)."""

    def __new__(cls, e, var, e2=None):
        if e2 is None:
            e2 = var + e * e
        return super().__new__(cls, (float(e), float(var), float(e2)))

    E = property(lambda s: s[0])
    Var = property(lambda s: s[1])
    E2 = property(lambda s: s[2])

    @property
    def scale(self):
        e2 = self[2] if math.isfinite(self[2]) else self[1] + self[0] * self[0]
        if not math.isfinite(e2):  # E2 past the double range: the scale is |E| (or sd)
            return max(abs(self[0]), math.sqrt(self[1]) if math.isfinite(self[1]) else 0.0)
        return max(abs(self[0]), math.sqrt(max(e2, 0.0)))


def gauss_moments(f, mu, sigma, breaks=(), *, fshift=None, zlo=-ZMAX, zhi=ZMAX,
                  ebreaks_z=()):
    """E, centred Var and E2 of f(X), X ~ N(mu, sigma^2), by split quad in z."""
    mu, sigma = float(mu), float(sigma)
    if fshift is None:
        def val(z):
            return f(mu + sigma * z)
    else:
        def val(z):
            return fshift(mu, sigma * z)
    zs = [(b - mu) / sigma for b in breaks] + list(ebreaks_z)
    # A breakpoint just outside the window still matters where f is ~constant inside it
    # (the tail mass beyond it is the whole variance): widen to it, up to where phi underflows.
    # Where f has breakpoints within reach, a tiny result can be all tail (e.g. max(x, 0) at
    # mu = -10 sigma is the mass beyond z = 10, and the part beyond z = 12 is 5e-8 of it):
    # then integrate out to where phi underflows.
    if any(-ZFAR < z < ZFAR for z in zs):
        zlo, zhi = min(zlo, -ZFAR - 1.0), max(zhi, ZFAR + 1.0)
    pts = _points(zlo, zhi, zs + [0.0])
    e2 = _split_sum(lambda z: val(z) ** 2 * phi(z), pts)
    l1 = _split_sum(lambda z: abs(val(z)) * phi(z), pts)
    e = _split_sum(lambda z: val(z) * phi(z), pts, epsabs=1e-17 * l1)
    var = _split_sum(lambda z: (val(z) - e) ** 2 * phi(z), pts)
    return Moments(e, var, e2)


def gauss_moments_gl(fvec, mu, sigma, breaks=(), panels=40):
    """E and centred Var of f(X) by composite 20-point Gauss-Legendre in z over [-12, 12],
    panels split at the breakpoints inside the window; f vectorised. Accurate to ~1e-12 for
    piecewise-smooth f: a cheap reference where that is plenty (the MC tests)."""
    x, w = np.polynomial.legendre.leggauss(20)
    zs = _points(-ZMAX, ZMAX, [(b - mu) / sigma for b in breaks] + [0.0])
    edges = np.concatenate([np.linspace(a, b, panels + 1)[:-1] for a, b in zip(zs[:-1], zs[1:])]
                           + [np.array([zs[-1]])])
    a, b = edges[:-1, None], edges[1:, None]
    z = (0.5 * (a + b) + 0.5 * (b - a) * x[None, :]).ravel()
    wz = (0.5 * (b - a) * w[None, :]).ravel() * np.exp(-0.5 * z * z) / SQRT2PI
    vals = np.asarray(fvec(mu + sigma * z), float)
    e = math.fsum(vals * wz)
    var = math.fsum((vals - e) ** 2 * wz)
    return Moments(e, var)


def exp_moments(mu, sigma, k=1.0):
    """Moments of exp(k X) by quad, in log space: e^mu is factored out (so mu + sigma z is
    never rounded), each integrand is one exponential scaled by a constant e^-K (K = its peak
    exponent, s^2/2 for E and 2 s^2 for the centred Var), so nothing over- or underflows
    inside the quadrature; E = exp(mu + K + log I) is then inf or 0 only if it really is
    past the double range."""
    mu, s = k * float(mu), abs(k) * float(sigma)
    lo, hi = -ZMAX, 2.0 * s + ZMAX
    pts = _points(lo, hi, [0.0, s, 2.0 * s])
    c = math.log(SQRT2PI)
    k1 = 0.5 * s * s
    i1 = _split_sum(lambda z: math.exp(s * z - 0.5 * z * z - c - k1), pts)  # E e^-(mu + k1)
    li = math.log(i1) + k1  # log(E / e^mu)
    k2 = 2.0 * s * s

    def centred(z):  # (e^(s z) - E/e^mu)^2 phi(z) e^-k2, as one exponential
        x = s * z - li
        if x == 0.0:
            return 0.0
        lad = x + math.log(-math.expm1(-x)) if x > 30.0 else math.log(abs(math.expm1(x)))
        return math.exp(2.0 * lad + 2.0 * li - 0.5 * z * z - c - k2)
    iv = _split_sum(centred, pts)

    def expo(lx):
        return math.inf if lx > 709.78 else (0.0 if lx < -745.2 else math.exp(lx))
    e = expo(mu + li)
    lv = 2.0 * mu + k2 + math.log(iv) if iv > 0 else -math.inf
    var = expo(lv)
    e2 = expo(float(np.logaddexp(lv, 2.0 * (mu + li))))
    return Moments(e, var, e2)


def sin_shift(mu, d):
    return math.sin(mu) * math.cos(d) + math.cos(mu) * math.sin(d)


def cos_shift(mu, d):
    return math.cos(mu) * math.cos(d) - math.sin(mu) * math.sin(d)


def wrapped_density(u, m, sigma, period, kmax=80):
    """Density of (X mod period) at u in [0, period), X ~ N(m, sigma^2) (Fourier form)."""
    total = 1.0
    s = sigma / period
    for k in range(1, kmax + 1):
        damp = math.exp(-2.0 * math.pi ** 2 * k * k * s * s)
        if damp < 1e-300:
            break
        total += 2.0 * math.cos(2.0 * math.pi * k * (u - m) / period) * damp
    return total / period


def periodic_moments(f, period, mu, sigma, breaks_in_period=(0.0,), *, fshift=None):
    """Moments of a `period`-periodic f (f given on all reals; evaluated at reduced points)."""
    period = abs(float(period))
    m = math.fmod(float(mu), period)  # exact
    if m < 0:
        m += period  # one rounding at most; only the phase, not the function's value
    if sigma / period <= 0.5:
        nlo = math.floor((m - ZMAX * sigma) / period) - 1
        nhi = math.floor((m + ZMAX * sigma) / period) + 1
        brk = [b + k * period for k in range(nlo, nhi + 1) for b in breaks_in_period]
        return gauss_moments(f, m, sigma, brk, fshift=fshift)
    pts = _points(0.0, period, list(breaks_in_period))
    w = functools.partial(wrapped_density, m=m, sigma=sigma, period=period)
    # evaluate f strictly inside each piece: f(u) on [0, period)
    e2 = _split_sum(lambda u: f(u) ** 2 * w(u), pts)
    l1 = _split_sum(lambda u: abs(f(u)) * w(u), pts)
    e = _split_sum(lambda u: f(u) * w(u), pts, epsabs=1e-17 * l1)
    var = _split_sum(lambda u: (f(u) - e) ** 2 * w(u), pts)
    return Moments(e, var, e2)


def _interval_probs(m, sigma, ks):
    """P(k <= m + sigma Z < k + 1) for integer offsets ks, without cancellation."""
    a = (ks - m) / sigma
    b = (ks + 1.0 - m) / sigma
    right = special.ndtr(-a) - special.ndtr(-b)  # good for a >= 0
    left = special.ndtr(b) - special.ndtr(a)  # good for b <= 0
    mid = 1.0 - special.ndtr(-b) - special.ndtr(a)
    return np.where(a >= 0, right, np.where(b <= 0, left, mid))


def floor_moments(mu, sigma, ceil=False):
    """floor(X) (or ceil(X) = floor(X) + 1 a.s.) by the exact discrete distribution."""
    n0 = math.floor(mu)
    m = mu - n0  # exact
    lo = math.floor(m - 13 * sigma) - 1
    hi = math.floor(m + 13 * sigma) + 1
    ks = np.arange(lo, hi + 1, dtype=np.float64)
    p = _interval_probs(m, sigma, ks)
    ek = math.fsum(ks * p)
    var = math.fsum((ks - ek) ** 2 * p)
    e = n0 + ek + (1.0 if ceil else 0.0)
    return Moments(e, var)


# ---- compact kernels --------------------------------------------------------------------------
SQRT3, SQRT6 = math.sqrt(3.0), math.sqrt(6.0)
_GL = {n: np.polynomial.legendre.leggauss(n) for n in (12, 24)}


def kernel_half_width(kernel, sigma, r=math.inf):
    base = (SQRT3 if kernel == "box" else SQRT6) * sigma
    return min(base, 0.5 * r)


def _kernel_weight(kernel, s):
    return 0.5 if kernel == "box" else 1.0 - abs(s)


def kernel_moments(f, mu, half, kernel, breaks=(), *, poly_pieces=False, max_quad_pieces=64):
    """E, centred Var, E2 of f(mu + half*U), U with density 1/2 (box) or 1 - |u| (tent)."""
    mu, half = float(mu), float(half)
    inner = [(b - mu) / half for b in breaks]
    if kernel == "tent":
        inner.append(0.0)
    pts = _points(-1.0, 1.0, inner)
    if poly_pieces and len(pts) > max_quad_pieces:
        return _kernel_gl(f, mu, half, kernel, pts)

    def val(s):
        return f(mu + half * s)

    def wt(s):
        return _kernel_weight(kernel, s)
    e2 = _split_sum(lambda s: val(s) ** 2 * wt(s), pts)
    l1 = _split_sum(lambda s: abs(val(s)) * wt(s), pts)
    e = _split_sum(lambda s: val(s) * wt(s), pts, epsabs=1e-17 * l1)
    var = _split_sum(lambda s: (val(s) - e) ** 2 * wt(s), pts)
    return Moments(e, var, e2)


def _kernel_gl(f, mu, half, kernel, pts):
    """Gauss-Legendre (24 nodes) per piece: exact for polynomial pieces times the linear
    kernel weight; vectorised, for supports spanning thousands of pieces."""
    x, w = _GL[24]
    a = np.asarray(pts[:-1])[:, None]
    b = np.asarray(pts[1:])[:, None]
    s = 0.5 * (a + b) + 0.5 * (b - a) * x[None, :]
    ws = 0.5 * (b - a) * w[None, :]
    kw = 0.5 if kernel == "box" else 1.0 - np.abs(s)
    vals = f(mu + half * s)
    e = math.fsum((vals * kw * ws).ravel())
    var = math.fsum(((vals - e) ** 2 * kw * ws).ravel())
    return Moments(e, var)


# ---- two independent inputs -------------------------------------------------------------------
def gauss2_moments(f, ma, sa, mb, sb, kinks=None, *, outer_breaks=(), epsrel=1e-11):
    """E, centred Var of f(A, B) for independent A ~ N(ma, sa^2), B ~ N(mb, sb^2), by nested
    quad in (za, zb) over [-12, 12]^2; `kinks(a)` lists b-values where f(a, .) breaks, and
    `outer_breaks` the a-values where f(., b) breaks for every b."""
    def inner(g, za):
        a = ma + sa * za
        brk = [] if kinks is None else [(k - mb) / sb for k in kinks(a)]
        pts = _points(-ZMAX, ZMAX, brk)
        return _split_sum(lambda zb: g(a, mb + sb * zb) * phi(zb), pts, epsrel=epsrel)

    outer_pts = _points(-ZMAX, ZMAX, [0.0] + [(b - ma) / sa for b in outer_breaks])

    def outer(g):
        return _split_sum(lambda za: inner(g, za) * phi(za), outer_pts, epsrel=epsrel)
    e = outer(f)
    var = outer(lambda a, b: (f(a, b) - e) ** 2)
    return Moments(e, var)


def gauss2_hermite(f, ma, sa, mb, sb, rho=0.0, n=80):
    """E, centred Var of a smooth f(A, B) for a bivariate Gaussian, n x n Gauss-Hermite."""
    x, w = np.polynomial.hermite_e.hermegauss(n)
    w = w / w.sum()
    za, zb = np.meshgrid(x, x, indexing="ij")
    ww = np.outer(w, w)
    a = ma + sa * za
    b = mb + sb * (rho * za + math.sqrt(max(1.0 - rho * rho, 0.0)) * zb)
    v = f(a, b)
    e = math.fsum((v * ww).ravel())
    var = math.fsum(((v - e) ** 2 * ww).ravel())
    return Moments(e, var)


# ---- running shd ------------------------------------------------------------------------------
@functools.lru_cache(maxsize=4096)
def _lowered(src, rule, sigmas, pattern=None):
    from shd_lang.compile import compile_source
    from shd_lang.rules.lower import LowerConfig, lower
    from shd_lang.rules.schedule import Schedule

    dag = compile_source(src)
    cfg = LowerConfig() if pattern is None else LowerConfig(pattern=pattern)
    return lower(dag, Schedule.uniform(rule), dict(sigmas), cfg).dag


def shd_moments(src, rule, sigmas, points, pattern=None):
    """(mean, var) arrays of shd's smoothed program at the given points.

    sigmas: {input: sigma}; points: {input: array of means}; pattern: how mc groups draw
    (lang/patterns.py; None: the default)."""
    from shd_lang.interp import evaluate

    dag = _lowered(src, rule, tuple(sorted((k, float(v)) for k, v in sigmas.items())), pattern)
    out = evaluate(dag, {k: np.atleast_1d(np.asarray(v, float)) for k, v in points.items()})
    return out[0], out[1]


def unary_src(expr):
    """A one-input program `float main(float x) { return EXPR; }`."""
    return "float main(float x) { return %s; }" % expr


def shd1(expr, rule, sigma, mus, pattern=None):
    return shd_moments(unary_src(expr), rule, {"x": sigma}, {"x": mus}, pattern)


# ---- tolerances -------------------------------------------------------------------------------
class Tol:
    """|E - E_ref| <= e_atol + e_rtol * scale, scale = max(|E|, sqrt(E2));
    |Var - Var_ref| <= v_rtol * |Var_ref| + v_afloor * scale^2 + v_atol."""

    def __init__(self, e_atol=1e-11, e_rtol=1e-9, v_rtol=1e-8, v_afloor=1e-13, v_atol=1e-300,
                 why="exact"):
        self.e_atol, self.e_rtol = e_atol, e_rtol
        self.v_rtol, self.v_afloor, self.v_atol = v_rtol, v_afloor, v_atol
        self.why = why

    def e_tol(self, ref):
        return self.e_atol + self.e_rtol * ref.scale

    def v_tol(self, ref):
        return self.v_rtol * abs(ref.Var) + self.v_afloor * ref.scale ** 2 + self.v_atol


EXACT = Tol()


def errors(mean, var, ref):
    """(abs err E, abs err Var, rel err Var)."""
    de = abs(float(mean) - ref.E)
    dv = abs(float(var) - ref.Var)
    rv = dv / abs(ref.Var) if ref.Var != 0 else (0.0 if dv == 0 else math.inf)
    return de, dv, rv


def check(mean, var, ref, tol=EXACT, where="", extra=(0.0, 0.0)):
    """None if within tolerance, else a message. `extra` adds (E, Var) absolute tolerance
    (the input-precision term, see `input_conditioning`)."""
    de, dv, _ = errors(mean, var, ref)
    msgs = []
    te, tv = tol.e_tol(ref) + extra[0], tol.v_tol(ref) + extra[1]
    if not (de <= te):
        msgs.append(f"E: shd {float(mean)!r} ref {ref.E!r} |err| {de:.3g} > tol {te:.3g}")
    if not (dv <= tv):
        msgs.append(f"Var: shd {float(var)!r} ref {ref.Var!r} |err| {dv:.3g} > tol {tv:.3g}")
    return f"{where}: " + "; ".join(msgs) if msgs else None


def input_conditioning(ref_fn, mu, sigma):
    """(2 ulp(mu) |dE/dmu|, 2 ulp(mu) |dVar/dmu|): what rounding mu by one ulp (as any rule
    must, e.g. forming mu/c) can change. Central differences of the reference, step sigma/64;
    only computed where ulp(mu)/sigma is large enough to matter (large |mu|:
    docs/smoothing.md#numerical-hazards-and-how-the-rules-avoid-them)."""
    u = math.ulp(mu) if mu != 0 else 0.0
    if u / sigma <= 1e-11:
        return 0.0, 0.0
    d = max(sigma / 64.0, 8.0 * u)
    hi, lo = ref_fn(mu + d), ref_fn(mu - d)
    de = 2.0 * u * abs(hi.E - lo.E) / (2.0 * d)
    dv = 2.0 * u * abs(hi.Var - lo.Var) / (2.0 * d)
    return (de if math.isfinite(de) else 0.0), (dv if math.isfinite(dv) else 0.0)


# ---- vectorised Gauss-Legendre references (the stability sweep, tests/rules/hardcases.py) -----
# E, centred Var and E2 of f(X) by composite 16-point Gauss-Legendre in z = (x - mu)/sigma,
# with panels of width <= 1/2 split at every breakpoint (and at any extra panel edges a
# caller gives to resolve fast transitions, e.g. geometric edges toward a pole). One
# variable: the values are computed in long double (x87, 64-bit mantissa: mu + sigma z keeps
# 11 more bits) and summed there, so E2 past the double range is still a finite long double
# that converts to inf. "Defined" means f is finite at every node with |z| <= ZDOM (8.5
# standard deviations: the mass beyond is 2e-17, below double precision); nodes beyond that
# where f is not finite are dropped (their mass is negligible), and a pole within ZDOM
# (given explicitly: quadrature nodes need not land on it) makes the moments undefined.
ZDOM = 8.5
_GL16 = np.polynomial.legendre.leggauss(16)
_LD = np.longdouble


class GLRef(tuple):
    """(E, Var, E2, fmin, fmax, defined): the moments, the range of f over the window
    (|z| <= ZDOM), and whether f is defined (finite) there."""

    def __new__(cls, e, var, e2, lo, hi, defined):
        return super().__new__(cls, (float(e), float(var), float(e2), float(lo), float(hi),
                                     bool(defined)))

    def __getnewargs__(self):
        return tuple(self)

    E = property(lambda s: s[0])
    Var = property(lambda s: s[1])
    E2 = property(lambda s: s[2])
    lo = property(lambda s: s[3])
    hi = property(lambda s: s[4])
    defined = property(lambda s: s[5])

    @property
    def scale(self):
        """max(|E|, sqrt(E2)) (the RMS size of f), finite where E2 overflows."""
        return Moments(self.E, self.Var, self.E2).scale if self.defined else math.nan


UNDEFINED = GLRef(math.nan, math.nan, math.nan, math.nan, math.nan, False)


def _edges(zlo, zhi, inner, panel):
    n = max(1, int(math.ceil((zhi - zlo) / panel)))
    pts = np.concatenate([np.linspace(zlo, zhi, n + 1),
                          np.asarray([z for z in inner if zlo < z < zhi], dtype=np.float64)])
    return np.unique(pts)


def _nodes(edges):
    x, w = _GL16
    a, b = edges[:-1, None], edges[1:, None]
    z = (0.5 * (a + b) + 0.5 * (b - a) * x[None, :]).ravel()
    wz = (0.5 * (b - a) * w[None, :]).ravel()
    return z, wz


def _sums(vals, w, core, check=None):
    """(E, Var, E2, lo, hi, defined) from node values and weights (long double sums, the
    weights normalised so that a constant has its exact moments). `check`: the values in the
    program's own double arithmetic, which decide whether f is defined (finite) there."""
    finite = np.isfinite(vals)
    if not finite[core].all() or (check is not None and not np.isfinite(check[core]).all()):
        return UNDEFINED
    vals, w = vals[finite], w[finite]
    w = w / np.sum(w)
    e = np.sum(w * vals)
    e2 = np.sum(w * vals * vals)
    var = np.sum(w * (vals - e) ** 2)
    cv = vals[core[finite]]
    return GLRef(e, var, e2, cv.min(), cv.max(), True)


def gl_moments_1d(f, mu, sigma, breaks=(), poles=(), extra=(), zmax=ZMAX, panel=0.5,
                  fshift=None, ld=True, zextra=()):
    """Moments of f(X), X ~ N(mu, sigma^2). f takes a long-double array of x values.
    breaks: x where f or a derivative jumps; poles: x where f is singular; extra: more panel
    edges in x. The window is [-zmax, zmax] in z, widened to any break within ZFAR.
    fshift(mu, d): f(mu + d) without rounding mu + d (sin and cos by the addition formula);
    ld=False evaluates f on double x (the program's own arithmetic); zextra: panel edges
    given in z directly (where mu + sigma z would round them away)."""
    mu, sigma = float(mu), float(sigma)
    if sigma == 0.0:
        with np.errstate(all="ignore"):
            v = np.asarray(f(np.asarray([mu], dtype=_LD if ld else np.float64)), dtype=_LD)
        ok = bool(np.isfinite(np.asarray(f(np.asarray([mu])), dtype=np.float64)[0]))
        return GLRef(v[0], 0.0, v[0] * v[0], v[0], v[0], ok and bool(np.isfinite(v[0])))
    with np.errstate(all="ignore"):
        if any(abs((p - mu) / sigma) <= ZDOM for p in poles):
            return UNDEFINED
        zb = [(b - mu) / sigma for b in breaks]
        zlo, zhi = -zmax, zmax
        for z in zb:
            if -ZFAR < z < zlo:
                zlo = z - 1.0
            if zhi < z < ZFAR:
                zhi = z + 1.0
        inner = zb + [(b - mu) / sigma for b in extra] + list(zextra) + [-ZDOM, ZDOM]
        z, wz = _nodes(_edges(zlo, zhi, [t for t in inner if math.isfinite(t)], panel))
        zl = z.astype(_LD)
        check = np.broadcast_to(np.asarray(f(mu + sigma * z), dtype=np.float64), z.shape)
        if fshift is not None:
            vals = np.asarray(fshift(mu, _LD(sigma) * zl), dtype=_LD)
        elif ld:
            vals = np.asarray(f(_LD(mu) + _LD(sigma) * zl), dtype=_LD)
        else:
            vals = check.astype(_LD)
        w = wz.astype(_LD) * np.exp(-0.5 * zl * zl) / _LD(SQRT2PI)
        return _sums(np.broadcast_to(vals, z.shape), w, np.abs(z) <= ZDOM, check)


def gl_periodic_1d(f, period, mu, sigma, breaks_in_period=(0.0,), extra_in_period=(),
                   phase=None, direct=None):
    """Moments of a `period`-periodic f: the direct window while sigma <= period/2 (mu
    reduced exactly with fmod first, so large |mu| keeps its phase), else one period against
    the wrapped-normal density (its Fourier series, which converges fast there).
    phase: mu reduced to [0, period) by the caller (for an irrational period, where fmod by
    the double period would not be exact); direct(): the moments for sigma <= period/2 then."""
    period = abs(float(period))
    if phase is not None:
        m = float(phase)
    else:
        m = math.fmod(float(mu), period)
        if m < 0 and m + period < period:  # (a tiny negative m + period rounds to period)
            m += period
    if sigma <= 0.5 * period and direct is not None:
        return direct()
    if sigma <= 0.5 * period:
        lo = math.floor((m - (ZFAR + 1) * sigma) / period) - 1
        hi = math.floor((m + (ZFAR + 1) * sigma) / period) + 1
        count = (hi - lo + 1) * (len(breaks_in_period) + len(extra_in_period))
        if count > 20000:
            return None
        ks = range(lo, hi + 1)
        return gl_moments_1d(f, m, sigma, [b + k * period for k in ks for b in breaks_in_period],
                             extra=[b + k * period for k in ks for b in extra_in_period])
    # one period in t = x / period (so that a denormal period still has panels)
    inner = [b / period for b in list(breaks_in_period) + list(extra_in_period)]
    t, wt = _nodes(_edges(0.0, 1.0, inner, 1.0 / 64.0))
    tl = t.astype(_LD)
    dens = np.ones_like(tl)
    s = sigma / period
    for k in range(1, 60):
        damp = math.exp(-2.0 * math.pi ** 2 * k * k * s * s)
        if damp < 1e-40:
            break
        dens = dens + 2.0 * damp * np.cos(2.0 * np.pi * k * (tl - _LD(m / period)))
    with np.errstate(all="ignore"):
        vals = np.asarray(f(tl * _LD(period)), dtype=_LD)
    return _sums(np.broadcast_to(vals, t.shape), wt.astype(_LD) * dens,
                 np.ones(t.shape, dtype=bool))


def gl_moments_2d_joint(f, ma, sa, mb, sb, cov, swap=False, **kw):
    """gl_moments_2d for (A, B) jointly Gaussian with Cov(A, B) = cov; f takes (a, b).
    swap=True integrates B in the outer loop: the break and pole functions then take B
    values and give A values."""
    if swap:
        bs, bc = _cond(sa, sb, cov)
        return gl_moments_2d(lambda bv, av: f(av, bv), (mb, sb), (ma, bs, bc), **kw)
    bs, bc = _cond(sb, sa, cov)
    return gl_moments_2d(f, (ma, sa), (mb, bs, bc), **kw)


def _cond(s_in, s_out, cov):
    """The inner variable as c Z1 + s Z2 (Z1 the outer one's normal): c = cov / s_out,
    s = sqrt(s_in^2 - c^2)."""
    if s_out == 0.0:
        return s_in, 0.0
    c = cov / s_out
    return math.sqrt(max(s_in * s_in - c * c, 0.0)), c


def gl_moments_2d(f, a, b, inner_breaks=None, outer_breaks=(), n_panels=32, zmax=ZMAX,
                  inner_poles=None):
    """Moments of f(A, B) for A = ma + sa Z1, B = mb + bc Z1 + bs Z2 (Z1, Z2 independent
    standard normals; a = (ma, sa), b = (mb, bs, bc)), by Gauss-Legendre in z1 (panels split at
    `outer_breaks`, values of A) and, per z1 node, in z2 (panels split at
    `inner_breaks(A values) -> (n1, K) array of B values`, NaN for none). Double precision.
    inner_poles(A values) -> (n1, K) B values where f is singular: a pole within ZDOM of
    any outer node inside the window makes the moments undefined."""
    ma, sa = map(float, a)
    mb, bs, bc = map(float, b)
    if sa == 0.0 and bc == 0.0 and bs == 0.0:
        with np.errstate(all="ignore"):
            v = float(np.asarray(f(np.array([ma]), np.array([mb])))[0])
        return GLRef(v, 0.0, v * v, v, v, math.isfinite(v))
    if sa == 0.0:  # A is constant: one variable, B = mb + sqrt(bs^2 + bc^2) Z
        one = np.array([ma])
        with np.errstate(all="ignore"):
            brk = [] if inner_breaks is None else np.ravel(inner_breaks(one)).tolist()
            poles = [] if inner_poles is None else np.ravel(inner_poles(one)).tolist()
        return gl_moments_1d(lambda x: f(np.full(x.shape, ma), x), mb, math.hypot(bs, bc),
                             [t for t in brk if math.isfinite(t)],
                             [t for t in poles if math.isfinite(t)], zmax=zmax)
    if bs == 0.0:  # B is a function of A: not a case the sweep uses (x op x is its own)
        return None
    with np.errstate(all="ignore"):
        ob = [(x - ma) / sa for x in outer_breaks]
        z1, w1 = _nodes(_edges(-zmax, zmax, ob + [-ZDOM, ZDOM], 2 * zmax / n_panels))
        av = ma + sa * z1
        base = np.linspace(-zmax, zmax, n_panels + 1)
        if inner_breaks is not None:
            bb = np.atleast_2d(np.asarray(inner_breaks(av), dtype=np.float64))
            bz = (bb - (mb + bc * z1)[:, None]) / bs
            bz = np.where(np.isfinite(bz), np.clip(bz, -zmax, zmax), -zmax)
            edges = np.sort(np.concatenate([np.broadcast_to(base, (z1.size, base.size)), bz,
                                            np.broadcast_to([-ZDOM, ZDOM], (z1.size, 2))],
                                           axis=1), axis=1)
        else:
            edges = np.broadcast_to(np.sort(np.concatenate([base, [-ZDOM, ZDOM]])),
                                    (z1.size, base.size + 2))
        x, w = _GL16
        lo, hi = edges[:, :-1, None], edges[:, 1:, None]
        z2 = 0.5 * (lo + hi) + 0.5 * (hi - lo) * x[None, None, :]
        w2 = 0.5 * (hi - lo) * w[None, None, :]
        bv = (mb + bc * z1)[:, None, None] + bs * z2
        vals = np.asarray(f(np.broadcast_to(av[:, None, None], bv.shape), bv), dtype=np.float64)
        vals = np.broadcast_to(vals, bv.shape)
        wt = (w1 * np.exp(-0.5 * z1 * z1))[:, None, None] * w2 * np.exp(-0.5 * z2 * z2) / (2 * math.pi)
        core = (np.abs(z1) <= ZDOM)[:, None, None] & (np.abs(z2) <= ZDOM)
        if inner_poles is not None:
            pz = (np.atleast_2d(np.asarray(inner_poles(av), dtype=np.float64))
                  - (mb + bc * z1)[:, None]) / bs
            if np.any((np.abs(pz) <= ZDOM) & (np.abs(z1) <= ZDOM)[:, None]):
                return UNDEFINED
        return _sums(vals.ravel().astype(_LD), wt.ravel().astype(_LD), core.ravel())
