"""Non-local-means denoising on a three-level Laplacian pyramid (the paper's §6), for
Monte-Carlo variants: an optional post-process (OpenCV, the `denoise` extra).

The image (clamped to [0, 1]) is split into two Laplacian bands and a low-pass residual at
a quarter of the resolution (OpenCV's 5-tap pyrDown / pyrUp). Each level is denoised with
OpenCV's fast non-local means on 8-bit values, as the paper worked on 8-bit images: patch
5x5, search radius 10 (a 21x21 window), h = `h_coarse` (default 10) on the two coarser
levels and `h` on the finest, which the tuner searches. Only the filter's *change* is taken
from the 8-bit pass and added to the float band, so a level the filter leaves alone keeps
its full precision, and the pyramid alone reconstructs the image to rounding error.

The coarse strength and the number of levels are settings too (`Setting`), so the tuner can
search them: on our colour shaders the paper's fixed h = 10 on the coarse levels removes
real detail, and one level (non-local means on the image itself) often does better.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

LEVELS = 3
PATCH = 5
SEARCH_RADIUS = 10
H_COARSE = 10.0
EXTRA_HINT = "pip install 'shd-smooth[denoise]' (OpenCV)"


MAX_LEVELS = 6


class DenoiseUnavailable(RuntimeError):
    """OpenCV is not installed."""


@dataclass(frozen=True)
class Setting:
    """One denoiser setting: finest-level strength h, coarse-level strength, pyramid levels
    (1 = non-local means on the image itself; the coarse strength is then unused)."""
    h: float
    h_coarse: float = H_COARSE
    levels: int = LEVELS

    def __post_init__(self):
        check(self.h, self.h_coarse, self.levels)

    def label(self) -> str:
        if self.levels == 1:
            return f"h={self.h:g}, 1 level"
        return f"h={self.h:g}, coarse {self.h_coarse:g}, {self.levels} levels"

    def slug(self) -> str:
        """Short and stable, for ids and file names; the paper's setting keeps 'dnH'."""
        if self.levels == LEVELS and self.h_coarse == H_COARSE:
            return f"dn{self.h:g}"
        if self.levels == 1:
            return f"dn{self.h:g}L1"
        return f"dn{self.h:g}c{self.h_coarse:g}L{self.levels}"

    def key(self) -> str:
        coarse = self.h_coarse if self.levels > 1 else H_COARSE
        return f"denoise h={self.h!r} coarse={coarse!r} levels={self.levels}"

    def to_json(self) -> dict:
        return {"h": self.h, "h_coarse": self.h_coarse if self.levels > 1 else None,
                "levels": self.levels}


def grid(hs, coarse=(H_COARSE,), levels=(LEVELS,)) -> list[Setting]:
    """Every combination, without repeats (one setting per h at 1 level)."""
    out: list[Setting] = []
    for lv in levels:
        for hc in (coarse if lv > 1 else (H_COARSE,)):
            for h in hs:
                st = Setting(float(h), float(hc), int(lv))
                if st not in out:
                    out.append(st)
    return out


def check(h: float, h_coarse: float = H_COARSE, levels: int = LEVELS) -> None:
    if not (np.isfinite(h) and h > 0 and np.isfinite(h_coarse) and h_coarse > 0):
        raise ValueError(f"denoising strengths must be finite and > 0, got h={h:g}, "
                         f"coarse={h_coarse:g}")
    if not (isinstance(levels, (int, np.integer)) and 1 <= levels <= MAX_LEVELS):
        raise ValueError(f"pyramid levels must be a whole number from 1 to {MAX_LEVELS}, "
                         f"got {levels}")


def _cv2():
    try:
        import cv2  # an optional dependency (the denoise extra)
    except ImportError:
        raise DenoiseUnavailable(f"denoising needs OpenCV: {EXTRA_HINT}") from None
    return cv2


def require_denoiser() -> None:
    """DenoiseUnavailable (saying what to install) unless OpenCV can be imported."""
    _cv2()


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
        if min(g.shape[:2]) < 2:  # nothing left to halve: the rest of the pyramid is g
            break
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
    once and replicated. With one level the image itself is filtered (strength h)."""
    check(h, h_coarse, levels)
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
                  h_coarse: float = H_COARSE, levels: int = LEVELS) -> tuple[np.ndarray, float]:
    """(denoised image, seconds): single-threaded, the minimum of `repeats` runs, like the
    frame times it is added to."""
    cv2 = _cv2()
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        best = float("inf")
        for _ in range(max(1, repeats)):
            start = time.perf_counter()
            out = denoise(image, h, h_coarse, levels)
            best = min(best, time.perf_counter() - start)
    finally:
        cv2.setNumThreads(threads)
    return out, best
