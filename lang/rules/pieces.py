"""Moments of piecewise polynomials of a Gaussian, as DAG fragments
(docs/smoothing.md#piecewise-polynomials-clamp-smoothstep).

`partial_moments` gives I_k(a, b) = int_a^b t^k phi(t) dt without cancellation: upper tails
for a >= 0, mirrored lower tails for b <= 0, an erf difference when the piece straddles 0.
`piece_moments` standardises each piece's polynomial, sums E, then makes a second, centred
pass for the variance (subtract E before squaring), so Var never comes from E2 - E^2.
"""
from __future__ import annotations

from math import comb

import numpy as np

from ..frag import F, Phi, add, fmax, fmin, mul, phi, where




def _power_times_phi(x: F, k: int) -> F:
    """x^k phi(x), taken as 0 where phi underflows (so inf * 0 never happens)."""
    d = phi(x)
    term = d
    for _ in range(k):
        term = term * x
    return where(d > 0.0, term, 0.0)


def _upper_tails(x: F | None, kmax: int) -> list:
    """U_k(x) = int_x^inf t^k phi; x None means +inf (all zero)."""
    if x is None:
        return [0.0] * (kmax + 1)
    u = [Phi(-x), phi(x)]
    for k in range(2, kmax + 1):
        u.append((k - 1) * u[k - 2] + _power_times_phi(x, k - 1))
    return u[: kmax + 1]


def partial_moments(a: F | None, b: F | None, kmax: int) -> list:
    """I_k(a, b) for k = 0..kmax; a None is -inf, b None is +inf."""
    if a is None and b is None:
        out = [1.0, 0.0]
        for k in range(2, kmax + 1):
            out.append((k - 1) * out[k - 2])
        return out[: kmax + 1]
    if b is None:  # upper tail
        return _upper_tails(a, kmax)
    if a is None:  # lower tail: (-1)^k U_k(-b)
        return [mul((-1.0) ** k, u) for k, u in enumerate(_upper_tails(-b, kmax))]
    ua, ub = _upper_tails(a, kmax), _upper_tails(b, kmax)
    right = [add(x, mul(-1.0, y)) for x, y in zip(ua, ub)]  # for a >= 0
    va, vb = _upper_tails(-b, kmax), _upper_tails(-a, kmax)
    left = [mul((-1.0) ** k, add(x, mul(-1.0, y))) for k, (x, y) in enumerate(zip(va, vb))]
    mid = [1.0 - Phi(-b) - Phi(a), phi(a) - phi(b)]  # a < 0 < b: nothing cancels
    for k in range(2, kmax + 1):
        mid.append((k - 1) * mid[k - 2] + _power_times_phi(a, k - 1)
                   - _power_times_phi(b, k - 1))
    mid = mid[: kmax + 1]
    return [where(a >= 0.0, r, where(b <= 0.0, lft, m)) for r, lft, m in zip(right, left, mid)]


def shift_poly(coeffs: list, d, sigma) -> list:
    """Coefficients in t of sum_j a_j (d + sigma t)^j."""
    out = [0.0] * len(coeffs)
    for j, a in enumerate(coeffs):
        if isinstance(a, float) and a == 0.0:
            continue
        for k in range(j + 1):
            term = mul(float(comb(j, k)), a)
            for _ in range(j - k):
                term = mul(term, d)
            for _ in range(k):
                term = mul(term, sigma)
            out[k] = add(out[k], term)
    return out


def poly_square(q: list) -> list:
    out = [0.0] * (2 * len(q) - 1)
    for i, a in enumerate(q):
        for j, b in enumerate(q):
            out[i + j] = add(out[i + j], mul(a, b))
    return out


GL_NODES = 24
TAIL = 4.0  # standard deviations


def _poly_at(coeffs: list, anchor, x: F) -> F:
    """sum_j coeffs[j] (x - anchor)^j by Horner, evaluated directly (no shifted expansion)."""
    d = add(x, mul(-1.0, anchor))
    acc = coeffs[-1]
    for a in reversed(coeffs[:-1]):
        acc = add(mul(acc, d), a)
    return acc if isinstance(acc, F) else x.lift(acc)


def _legendre():
    u, w = np.polynomial.legendre.leggauss(GL_NODES)
    return [float(x) for x in u], [float(x) for x in w]


def piece_moments(mu: F, sigma: F, pieces: list, narrow: bool = True,
                  want_var: bool = True) -> tuple[F, F | None]:
    """E and centred Var of f(X), X ~ N(mu, sigma^2), f a polynomial on each piece.

    pieces: (lo, hi, coeffs, anchor): on [lo, hi) (None = infinite),
    f(x) = sum_j coeffs[j] (x - anchor)^j. A finite piece narrower than sigma is integrated
    with 24-point Gauss-Legendre instead (the shifted expansion cancels there, docs/smoothing.md
    §1.6); the density is smooth across it, so that is exact to rounding. Callers whose
    pieces are never narrower than sigma pass narrow=False and build no quadrature."""
    prepared = []
    for lo, hi, coeffs, anchor in pieces:
        a = None if lo is None else (lo - mu) / sigma
        b = None if hi is None else (hi - mu) / sigma
        q = shift_poly(coeffs, add(mu, mul(-1.0, anchor)), sigma)
        prepared.append((a, b, q))
    kmax = max((2 if want_var else 1) * (len(q) - 1) for _, _, q in prepared)
    moments = [partial_moments(a, b, kmax) for a, b, _ in prepared]
    terms = []
    for (a, b, q), im in zip(prepared, moments):
        terms.append(sum_poly(q, im))
    gl = _legendre()
    narrow_ok, narrow = narrow, []
    for (lo, hi, coeffs, anchor), (a, b, _) in zip(pieces, prepared):
        if not narrow_ok or lo is None or hi is None or len(coeffs) < 2:
            narrow.append(None)
            continue
        # Narrow pieces, and pieces entirely in a far tail (where the expansion about mu
        # cancels relative to the tiny result), are integrated by Gauss-Legendre over the
        # part of the piece that carries mass: 30/|t| past the near end covers e^-30 of it.
        upper, lower = a >= TAIL, b <= -TAIL
        t0 = where(upper, a, where(lower, fmax(a, b + 30.0 / b), a))
        t1 = where(upper, fmin(b, a + 30.0 / a), b)
        glo, ghi = mu + sigma * t0, mu + sigma * t1
        use = (b - a < 1.0).ap("or", upper.ap("or", lower))
        narrow.append((use, glo, ghi, coeffs, anchor))
    mean = 0.0
    for term, nar, im in zip(terms, narrow, moments):
        if nar is not None:
            is_narrow, lo, hi, coeffs, anchor = nar
            term = where(is_narrow, _gl_piece(mu, sigma, lo, hi, coeffs, anchor, None, gl), term)
        mean = add(mean, _if_mass(im[0], term))
    if not want_var:
        return mean, None
    var = 0.0
    for (a, b, q), im, nar in zip(prepared, moments, narrow):
        centred = [add(q[0], mul(-1.0, mean))] + q[1:]
        term = sum_poly(poly_square(centred), im)
        if nar is not None:
            is_narrow, lo, hi, coeffs, anchor = nar
            term = where(is_narrow, _gl_piece(mu, sigma, lo, hi, coeffs, anchor, mean, gl), term)
        var = add(var, _if_mass(im[0], term))
    return mean, var


def _if_mass(mass, term):
    """A piece's term where it carries probability mass, else 0, as a real branch: far from
    mu the shifted coefficients (mu - anchor)^j can overflow while the piece's moments
    underflow to 0, and inf * 0 is NaN (docs/smoothing.md#numerical-hazards-and-how-the-rules-avoid-them).
    A piece whose mass underflows contributes below 1e-300 times its values."""
    if not isinstance(mass, F):
        return term
    return where(mass > 0.0, term, 0.0)


def sum_poly(q: list, im: list):
    total = 0.0
    for k, qk in enumerate(q):
        total = add(total, mul(qk, im[k]))
    return total


def _gl_piece(mu: F, sigma: F, lo: F, hi: F, coeffs, anchor, centre, gl) -> F:
    """int_lo^hi f(x) phi((x - mu)/sigma)/sigma dx, or of (f - centre)^2 if centre is given."""
    us, ws = gl
    half = 0.5 * (hi - lo)
    mid = 0.5 * (hi + lo)
    total = None
    for u, w in zip(us, ws):
        x = mid + half * u
        fx = _poly_at(coeffs, anchor, x)
        if centre is not None:
            fx = (fx - centre) * (fx - centre)
        term = fx * phi((x - mu) / sigma) * w
        total = term if total is None else total + term
    return total * half / sigma
