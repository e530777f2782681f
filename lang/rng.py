"""Counter-based normal random numbers for Monte-Carlo groups.

A normal is a pure function of (seed, stream, point index, sample index): splitmix64
finalisers give two uniforms, Box–Muller turns them into one normal. No state, so results
do not depend on evaluation order or threads, and the C backend computes the same stream.
"""
from __future__ import annotations

import numpy as np

MASK = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15


def mix64(z):
    """splitmix64's finaliser on uint64 arrays (wrapping arithmetic)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


MASK32 = (1 << 32) - 1


def mix32(z):
    """A 32-bit finaliser (xorshift-multiply, the constants of Wellons' "lowbias32") on uint32
    arrays, wrapping: the per-point decorrelation hash of the sample patterns, which every
    backend computes with 32-bit unsigned integers (GLSL ES has no 64-bit ones)."""
    z = np.asarray(z, dtype=np.uint32)
    z = z ^ (z >> np.uint32(16))
    z = z * np.uint32(0x7FEB352D)
    z = z ^ (z >> np.uint32(15))
    z = z * np.uint32(0x846CA68B)
    return z ^ (z >> np.uint32(16))


def fold32(stream: int) -> int:
    """A 64-bit stream id folded to the 32 bits the decorrelation hash takes."""
    return (stream ^ (stream >> 32)) & MASK32


def stream_key(region_key: str, input_index: int, seed: int) -> int:
    """One 64-bit stream id per (region, input, seed)."""
    z = (int(region_key[:16], 16) ^ ((input_index + 1) * GOLDEN) ^ (seed * 0xD1B54A32D192ED03)) & MASK
    with np.errstate(over="ignore"):
        return int(mix64(np.array([z], dtype=np.uint64))[0])


def normals(stream: int, points: np.ndarray, samples: int) -> np.ndarray:
    """Standard normals of shape (len(points), samples) for integer point indices."""
    with np.errstate(over="ignore"):
        p = points.astype(np.uint64)[:, None] * np.uint64(samples)
        idx = p + np.arange(samples, dtype=np.uint64)[None, :]
        h1 = mix64(idx ^ np.uint64(stream))
        h2 = mix64(h1 ^ np.uint64(GOLDEN))
    u1 = ((h1 >> np.uint64(11)).astype(np.float64) + 0.5) * (1.0 / 9007199254740992.0)
    u2 = (h2 >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
