"""Crops of a tune's images where aliasing shows: the square window in which the plain
shader differs most from the ground truth, cut from the ground truth, the plain shader,
Ours* and the supersampling of about Ours*'s time (SS*), for the report to show at pixel
zoom."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from shd_render.images import read_image, write_image

CROP = 48  # pixels on a side (at most a third of the frame's smaller side)


def aliasing_box(plain: np.ndarray, truth: np.ndarray, size: int) -> tuple[int, int]:
    """(x, y) of the size x size window with the largest squared difference (H, W, 3)."""
    d = np.nan_to_num(np.square(np.clip(plain, 0, 1) - np.clip(truth, 0, 1)).sum(axis=2),
                      nan=1.0)
    c = np.zeros((d.shape[0] + 1, d.shape[1] + 1))
    c[1:, 1:] = d.cumsum(0).cumsum(1)
    box = c[size:, size:] - c[:-size, size:] - c[size:, :-size] + c[:-size, :-size]
    y, x = np.unravel_index(int(np.argmax(box)), box.shape)
    return int(x), int(y)


def write_crops(out: Path, truth_image: str, shown: dict[str, dict]) -> dict | None:
    """Crop the truth and each shown row's image (name -> frontier.json row) into
    out/images/crop-NAME.png; returns frontier.json's "crops" entry, or None without a
    plain image to find the aliasing in."""
    paths = {"truth": truth_image, **{k: r.get("image") for k, r in shown.items() if r}}
    full = {k: read_image(out / p) for k, p in paths.items() if p and (out / p).is_file()}
    if "plain" not in full or "truth" not in full:
        return None
    size = max(8, min(CROP, min(full["truth"].shape[:2]) // 3))
    x, y = aliasing_box(full["plain"], full["truth"], size)
    images = {}
    for name, image in full.items():
        rel = f"images/crop-{name}.png"
        write_image(out / rel, image[y:y + size, x:x + size])
        images[name] = rel
    return {"box": [x, y, size, size], "images": images,
            "labels": {k: r.get("label") for k, r in shown.items() if r}}
