"""Gabor noise (Lagae et al. 2009, isotropic impulses), as docs/benchmark.md#the-seven-shaders specifies:
the exact noise, its partial derivatives, and its per-impulse filtered version.

One routine enumerates the impulses of the 3x3 cells around each point (cell grid, seeds,
LCG and Poisson counts of the exact noise), vectorized over points; the exact value, the
derivatives and the filtered mean all sum over the same impulses, so the filtered noise
tends to the exact one as the variance goes to 0. backend_c/prelude.h has the same routine.
"""
from __future__ import annotations

import math

import numpy as np

K = 1.0
A = 0.05
F0 = 0.05
N_IMPULSES = 64.0
PERIOD = 256
EPS = 0.05
RADIUS = math.sqrt(-math.log(EPS) / math.pi) / A  # kernel radius = cell size
MEAN_COUNT = N_IMPULSES / math.pi
EXP_NEG_MEAN = math.exp(-MEAN_COUNT)
V0 = (N_IMPULSES * A * A / (3.0 * -math.log(EPS))) * (K * K / (4.0 * A * A)) * (
    1.0 + math.exp(-2.0 * math.pi * F0 * F0 / (A * A)))
NORM = 1.0 / (3.0 * math.sqrt(V0))
SIGMA_G2 = 1.0 / (2.0 * math.pi * A * A)
LCG_A = 3039177861
MASK32 = 0xFFFFFFFF


def _next(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    new = (state * np.uint64(LCG_A)) & np.uint64(MASK32)
    new = np.where(new == state, (new + np.uint64(1)) & np.uint64(MASK32), new)
    return new, new.astype(np.float64) / float(MASK32)


def _counts(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each cell's Poisson impulse count from its seeded state (the product of uniform draws
    until it falls below e^-mean), and the state after the draws."""
    state, tau = _next(state)
    count = np.zeros(state.shape, dtype=np.int64)
    active = tau > EXP_NEG_MEAN
    while active.any():
        count += active
        new, draw = _next(state)
        state = np.where(active, new, state)  # a finished cell draws no more
        tau = np.where(active, tau * draw, tau)
        active = active & (tau > EXP_NEG_MEAN)
    return state, count


def impulses(u: np.ndarray, v: np.ndarray):
    """Yield (mask, dx, dy, w, omega) per impulse slot; dx, dy in texture units."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    x, y = u / RADIUS, v / RADIUS
    ci, cj = np.floor(x), np.floor(y)
    fx, fy = x - ci, y - cj
    finite = np.isfinite(fx) & np.isfinite(fy)
    ci, cj = np.where(finite, ci, 0.0), np.where(finite, cj, 0.0)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            sx = np.mod(ci + di, PERIOD)
            sy = np.mod(cj + dj, PERIOD)
            state = (sy * PERIOD + sx).astype(np.uint64)
            state, count = _counts(state)
            # Impulses are drawn after the count, in order: xi_x, xi_y, w, omega.
            for j in range(int(count.max()) if count.size else 0):
                state, xi_x = _next(state)
                state, xi_y = _next(state)
                state, wu = _next(state)
                state, ou = _next(state)
                cx, cy = fx - di - xi_x, fy - dj - xi_y
                mask = (j < count) & (cx * cx + cy * cy < 1.0) & finite
                yield mask, RADIUS * cx, RADIUS * cy, 2.0 * wu - 1.0, 2.0 * math.pi * ou


def gabor(u, v) -> np.ndarray:
    """The normalised exact noise (standard deviation about 1/3)."""
    total = np.zeros(np.broadcast(u, v).shape)
    with np.errstate(all="ignore"):
        for mask, dx, dy, w, om in impulses(*np.broadcast_arrays(u, v)):
            g = K * np.exp(-math.pi * A * A * (dx * dx + dy * dy)) * np.cos(
                2.0 * math.pi * F0 * (dx * np.cos(om) + dy * np.sin(om)))
            total += np.where(mask, w * g, 0.0)
    return total * NORM


def gabor_d(u, v, axis: int) -> np.ndarray:
    """d gabor / du (axis 0) or / dv (axis 1)."""
    total = np.zeros(np.broadcast(u, v).shape)
    with np.errstate(all="ignore"):
        for mask, dx, dy, w, om in impulses(*np.broadcast_arrays(u, v)):
            c, s = np.cos(om), np.sin(om)
            phase = 2.0 * math.pi * F0 * (dx * c + dy * s)
            env = K * np.exp(-math.pi * A * A * (dx * dx + dy * dy))
            d = dx if axis == 0 else dy
            k = c if axis == 0 else s
            dg = env * (-2.0 * math.pi * A * A * d * np.cos(phase)
                        - 2.0 * math.pi * F0 * k * np.sin(phase))
            total += np.where(mask, w * dg, 0.0)
    return total * NORM


def gabor_filtered(mu_u, mu_v, var_u, var_v) -> np.ndarray:
    """The noise convolved with N(0, diag(var_u, var_v)): the same impulses, each kernel
    replaced by its exact Gaussian convolution."""
    mu_u, mu_v, var_u, var_v = np.broadcast_arrays(mu_u, mu_v, var_u, var_v)
    vu, vv = np.maximum(var_u, 0.0), np.maximum(var_v, 0.0)
    ex, ey = SIGMA_G2 + vu, SIGMA_G2 + vv
    scale = K * SIGMA_G2 / np.sqrt(ex * ey)
    total = np.zeros(mu_u.shape)
    with np.errstate(all="ignore"):
        for mask, dx, dy, w, om in impulses(mu_u, mu_v):
            kx = 2.0 * math.pi * F0 * np.cos(om)
            ky = 2.0 * math.pi * F0 * np.sin(om)
            damp = np.exp(-0.5 * (kx * kx * SIGMA_G2 * vu / ex + ky * ky * SIGMA_G2 * vv / ey))
            env = np.exp(-0.5 * (dx * dx / ex + dy * dy / ey))
            wave = np.cos(SIGMA_G2 / ex * kx * dx + SIGMA_G2 / ey * ky * dy)
            total += np.where(mask, w * scale * damp * env * wave, 0.0)
    return total * NORM


_BOUND: list[float] = []


def bound() -> float:
    """A bound on |gabor| (and on its filtered version, an average of the same impulses): each
    impulse adds at most K |w| <= K, and a point sees the impulses of its 3x3 cells, so NORM K
    times the largest 3x3 sum of impulse counts over the period (computed once, ~0.1 s)."""
    if not _BOUND:
        sy, sx = np.meshgrid(np.arange(PERIOD), np.arange(PERIOD), indexing="ij")
        state = (sy * PERIOD + sx).astype(np.uint64).ravel()
        _, count = _counts(state)
        grid = count.reshape(PERIOD, PERIOD)
        around = sum(np.roll(np.roll(grid, di, 0), dj, 1) for di in (-1, 0, 1) for dj in (-1, 0, 1))
        _BOUND.append(float(NORM * K * around.max()) * (1.0 + 1e-12))
    return _BOUND[0]
