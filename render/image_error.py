"""The paper's error: RMSE of clamp01(image) against clamp01(reference), on floats. A NaN
in the image counts as 0 and is reported as a failure count
(docs/benchmark.md#the-tuning-set-and-the-tuning-error)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ImageError:
    rmse: float
    nan_count: int


def rmse(image: np.ndarray, reference: np.ndarray) -> ImageError:
    if image.shape != reference.shape:
        raise ValueError(f"image sizes differ: {image.shape[:2]} and {reference.shape[:2]}")
    nan = int(np.isnan(image).sum())
    a = np.clip(np.nan_to_num(image, nan=0.0), 0.0, 1.0)
    b = np.clip(np.nan_to_num(reference, nan=0.0), 0.0, 1.0)
    return ImageError(float(np.sqrt(np.mean((a - b) ** 2))), nan)


def heat_map(image: np.ndarray, reference: np.ndarray, scale: float | None = None) -> np.ndarray:
    """Per-pixel RMS error over channels as a black-red-yellow-white ramp in [0, 1]."""
    a = np.clip(np.nan_to_num(image, nan=0.0), 0.0, 1.0)
    b = np.clip(np.nan_to_num(reference, nan=0.0), 0.0, 1.0)
    err = np.sqrt(np.mean((a - b) ** 2, axis=2))
    top = scale if scale else max(float(err.max()), 1e-12)
    e = np.clip(err / top, 0.0, 1.0)[:, :, None]
    return np.concatenate([np.clip(3 * e, 0, 1), np.clip(3 * e - 1, 0, 1), np.clip(3 * e - 2, 0, 1)],
                          axis=2)
