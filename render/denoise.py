"""Non-local-means denoising on a three-level Laplacian pyramid (the paper's §6), for
Monte-Carlo variants: an optional post-process (OpenCV, the `denoise` extra).

The image (clamped to [0, 1]) is split into two Laplacian bands and a low-pass residual at
a quarter of the resolution (OpenCV's 5-tap pyrDown / pyrUp). Each level is denoised with
OpenCV's fast non-local means on 8-bit values, as the paper worked on 8-bit images: patch
5x5, search radius 10 (a 21x21 window), h = `h_coarse` (default 10) on the two coarser
levels and `h` on the finest, which the tuner searches. Only the filter's *change* is taken
from the 8-bit pass and added to the float band, so a level the filter leaves alone keeps
its full precision, and the pyramid alone reconstructs the image to rounding error.
"""
from __future__ import annotations

import time

import numpy as np

LEVELS = 3
PATCH = 5
SEARCH_RADIUS = 10
H_COARSE = 10.0
EXTRA_HINT = "pip install 'shd-smooth[denoise]' (OpenCV)"


class DenoiseUnavailable(RuntimeError):
    """OpenCV is not installed."""


def _cv2():
    try:
        import cv2
    except ImportError:
        raise DenoiseUnavailable(f"denoising needs OpenCV: {EXTRA_HINT}") from None
    return cv2


def available() -> bool:
    try:
        _cv2()
    except DenoiseUnavailable:
        return False
    return True


def pyramid(image: np.ndarray, levels: int = LEVELS) -> list[np.ndarray]:
    """Laplacian bands, finest first; the last entry is the low-pass residual."""
    cv2 = _cv2()
    g = np.ascontiguousarray(image, dtype=np.float64)
    bands = []
    for _ in range(levels - 1):
        low = cv2.pyrDown(g)
        bands.append(g - cv2.pyrUp(low, dstsize=(g.shape[1], g.shape[0])))
        g = low
    bands.append(g)
    return bands


def reconstruct(bands: list[np.ndarray]) -> np.ndarray:
    cv2 = _cv2()
    g = bands[-1]
    for band in reversed(bands[:-1]):
        g = cv2.pyrUp(g, dstsize=(band.shape[1], band.shape[0])) + band
    return g


def _nlm(level: np.ndarray, h: float, offset: float) -> np.ndarray:
    cv2 = _cv2()
    q = np.clip(np.rint(level * 255.0 + offset), 0, 255).astype(np.uint8)
    d = cv2.fastNlMeansDenoising(q, None, h=float(h), templateWindowSize=PATCH,
                                 searchWindowSize=2 * SEARCH_RADIUS + 1)
    return level + (d.astype(np.float64) - q) / 255.0


def denoise(image: np.ndarray, h: float, h_coarse: float = H_COARSE,
            levels: int = LEVELS) -> np.ndarray:
    """The denoised (H, W, 3) image, in [0, 1]. A grey image (equal channels) is denoised
    once and replicated."""
    if not (np.isfinite(h) and h > 0 and np.isfinite(h_coarse) and h_coarse > 0):
        raise ValueError(f"denoising strengths must be finite and > 0, got h={h}, "
                         f"h_coarse={h_coarse}")
    img = np.clip(np.nan_to_num(np.asarray(image, dtype=np.float64)), 0.0, 1.0)
    grey = img.ndim == 3 and np.array_equal(img[..., 0], img[..., 1]) and \
        np.array_equal(img[..., 0], img[..., 2])
    work = img[..., 0] if grey else img
    bands = pyramid(work, levels)
    out = [_nlm(b, h if i == 0 else h_coarse, 0.0 if i == len(bands) - 1 else 128.0)
           for i, b in enumerate(bands)]
    result = np.clip(reconstruct(out), 0.0, 1.0)
    if grey:
        result = np.repeat(result[..., None], 3, axis=2)
    return result


def timed_denoise(image: np.ndarray, h: float, repeats: int = 3,
                  h_coarse: float = H_COARSE) -> tuple[np.ndarray, float]:
    """(denoised image, seconds): single-threaded, the minimum of `repeats` runs, like the
    frame times it is added to."""
    cv2 = _cv2()
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        best = float("inf")
        for _ in range(max(1, repeats)):
            start = time.perf_counter()
            out = denoise(image, h, h_coarse)
            best = min(best, time.perf_counter() - start)
    finally:
        cv2.setNumThreads(threads)
    return out, best
