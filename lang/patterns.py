"""Sample patterns: N-point estimates of a Gaussian footprint, as a renderer draws them.

A Monte-Carlo group (supersampling is the whole program as one group) averages its body over
N draws of its random inputs, each input a lane with its own mean and sigma. A pattern gives
those draws as standard normals z (N points x L lanes); lane j's value is mean_j + sigma_j z_j.

    random      independent normals per sample from a counter-based hash (lang/rng.py): four
                64-bit mixes, a log, a sqrt and a cos per sample and lane; the paper's kind
                of supersampling, kept as a baseline (--ss-pattern random)
    lattice     a lattice in the unit cube (first lane (i + 1/2)/N, the others i * alpha_j
                mod 1 with the generalised golden ratios), through Box–Muller per lane pair
    sobol       scrambled Sobol points (scipy.stats.qmc), through the inverse normal CDF
    stratified  Latin hypercube jitter (each lane in N strata), through the inverse normal CDF

The table patterns are computed when the program is compiled: tables(N) randomised copies of
the N points (each copy a Cranley–Patterson shift of the lattice, or an independent scramble,
or independent jitter), from the program's Monte-Carlo seed. So every point of every copy is uniform
on the unit cube and every draw is exactly N(0, 1) over the seed: the estimate is unbiased.
At run time each point (pixel) costs one 32-bit hash, which picks the copy, one of ROTATIONS angles
and a sign, and two table loads (the angle's cosine and sine, also computed at compile time,
from a random offset): lane pairs are rotated by the angle (an isotropic Gaussian stays one),
an odd last lane is flipped by the sign, so that neighbouring pixels do not repeat one
pattern's error (16 copies x 256 angles x 2 signs).
The C backend emits the copies as a constant table and does the same arithmetic as
`draws` below, which is the reference.
"""
from __future__ import annotations

import math
import warnings
from functools import lru_cache
from statistics import NormalDist

import numpy as np

from .diagnostics import InternalError
from .rng import MASK, MASK32, fold32, mix32, normals, stream_key

PATTERNS = ("lattice", "sobol", "stratified", "random")
DEFAULT = "lattice"  # the smallest error at equal N: results/sampling/README.md
ROTATIONS = 256  # angles a point's lane pairs may be rotated by (a power of two)


def tables(n: int) -> int:
    """How many randomised copies a pattern of n points keeps (a power of two): 16 for up
    to 64 points, fewer for more, so a table stays within 16 KB a lane pair."""
    k = 16
    while k > 1 and k * n > 1024:
        k //= 2
    return k


def _golden(dims: int) -> np.ndarray:
    """alpha_j = phi_d^-(j+1), phi_d the positive root of x^(d+1) = x + 1 (for d = 1 the
    golden ratio): the steps of a Kronecker sequence with low discrepancy in d dimensions."""
    phi = 2.0
    for _ in range(60):
        phi = (1.0 + phi) ** (1.0 / (dims + 1))
    return phi ** -np.arange(1, dims + 1, dtype=np.float64)


def _unit_points(pattern: str, n: int, lanes: int, rng: np.random.Generator) -> np.ndarray:
    """One randomised copy: n points uniform on [0, 1)^lanes, each exactly uniform."""
    if pattern == "lattice":
        i = np.arange(n, dtype=np.float64)[:, None]
        steps = np.concatenate([[1.0 / n], _golden(lanes - 1)]) if lanes > 1 else np.array([1.0 / n])
        base = (i * steps[None, :] + np.r_[0.5 / n, np.zeros(lanes - 1)][None, :]) % 1.0
        return (base + rng.random(lanes)[None, :]) % 1.0
    if pattern == "sobol":
        from scipy.stats import qmc  # an optional dependency: only this pattern needs it

        with warnings.catch_warnings():  # balance needs n a power of 2; any n is still uniform
            warnings.simplefilter("ignore", UserWarning)
            return qmc.Sobol(lanes, scramble=True, seed=rng).random(n)
    if pattern == "stratified":
        strata = np.stack([rng.permutation(n) for _ in range(lanes)], axis=1)
        return (strata + rng.random((n, lanes))) / n
    raise InternalError(f"no table pattern '{pattern}'")


_INV_CDF = np.vectorize(NormalDist().inv_cdf, otypes=[np.float64])
_SMALLEST = 2.0 ** -60  # a uniform of exactly 0 (probability 0) maps to a finite normal


def _to_normals(pattern: str, u: np.ndarray) -> np.ndarray:
    """Uniform points to standard normals: Box–Muller on lane pairs for the lattice (radius
    from the stratified first lane, angle from the second), the inverse CDF otherwise."""
    u = np.clip(u, _SMALLEST, 1.0 - 2.0 ** -53)
    if pattern != "lattice":
        return _INV_CDF(u)
    z = np.empty_like(u)
    lanes = u.shape[1]
    for j in range(0, lanes - 1, 2):
        r = np.sqrt(-2.0 * np.log(u[:, j]))
        z[:, j] = r * np.cos(2.0 * np.pi * u[:, j + 1])
        z[:, j + 1] = r * np.sin(2.0 * np.pi * u[:, j + 1])
    if lanes % 2:
        z[:, -1] = _INV_CDF(u[:, -1])
    return z


@lru_cache(maxsize=256)
def table(pattern: str, n: int, lanes: int, seed: int) -> np.ndarray:
    """The copies of a pattern: standard normals, shape (tables(n), n, lanes), read-only."""
    if not (n >= 1 and lanes >= 1):
        raise InternalError(f"a pattern needs n >= 1 and lanes >= 1, got {n}, {lanes}")
    rng = np.random.default_rng(seed & MASK)
    out = np.stack([_to_normals(pattern, _unit_points(pattern, n, lanes, rng))
                    for _ in range(tables(n))])
    out.setflags(write=False)
    return out


@lru_cache(maxsize=256)
def rotations(seed: int) -> np.ndarray:
    """(ROTATIONS, 2): cos and sin of the angles 2 pi (j + offset) / ROTATIONS, the offset
    uniform from `seed`; read-only."""
    offset = np.random.default_rng(seed & MASK).random()
    angle = 2.0 * math.pi * (np.arange(ROTATIONS) + offset) / ROTATIONS
    out = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    out.setflags(write=False)
    return out


def group_streams(key: str, seed: int) -> tuple[int, int]:
    """(the per-point decorrelation stream, 32 bits; the tables' seed) of one Monte-Carlo
    group. The stream is the group's own; the tables depend on the seed only, so the groups
    of one program with the same N and lanes share one table (and the source stays small)."""
    return fold32(stream_key(key, -1, seed)), stream_key(_TABLE_KEY, -2, seed)


_TABLE_KEY = "7a61b1e57a61b1e5"  # any fixed 16 hex digits: the tables' stream


def decorrelation(stream: int, points: np.ndarray, k: int, rot: np.ndarray):
    """Per point, from one 32-bit hash h of (point, stream): the copy (h mod k), the sign
    (bit 4 of h) and the cos and sin of the angle (bits 5 to 12 of h index `rot`). Point
    indices are taken modulo 2^32."""
    p = (points.astype(np.int64).astype(np.uint64) & np.uint64(MASK32)).astype(np.uint32)
    h = mix32(p ^ np.uint32(stream))
    sign = np.where(h & np.uint32(16), -1.0, 1.0)
    j = ((h >> np.uint32(5)) & np.uint32(ROTATIONS - 1)).astype(np.int64)
    return (h & np.uint32(k - 1)).astype(np.int64), rot[j, 0], rot[j, 1], sign


def draws(pattern: str, key: str, seed: int, points: np.ndarray, n: int,
          inputs: tuple[int, ...]) -> np.ndarray:
    """Standard normals for n samples at each point of the group's random inputs (their
    indices among the group's inputs): shape (len(points), n, len(inputs)). The C backend's
    emitted groups compute the same numbers (backend_c/emit.py)."""
    if pattern == "random":  # one stream per input, as the paper-style baseline always had
        return np.stack([normals(stream_key(key, j, seed), points, n) for j in inputs], axis=2)
    lanes = len(inputs)
    stream, tseed = group_streams(key, seed)
    t = table(pattern, n, lanes, tseed)
    which, c, s, sign = decorrelation(stream, points, t.shape[0], rotations(tseed))
    z = t[which]  # (points, n, lanes)
    out = np.empty_like(z)
    c, s = c[:, None], s[:, None]
    for j in range(0, lanes - 1, 2):
        out[:, :, j] = c * z[:, :, j] - s * z[:, :, j + 1]
        out[:, :, j + 1] = s * z[:, :, j] + c * z[:, :, j + 1]
    if lanes % 2:
        out[:, :, -1] = sign[:, None] * z[:, :, -1]
    return out


