"""The --denoise, --denoise-coarse and --denoise-levels options of `shd render` and `shd tune`,
read into denoiser settings (render/denoise.Setting) with usage errors for bad values."""
from __future__ import annotations

from shd_render.denoise import H_COARSE, LEVELS, MAX_LEVELS, grid

from .errors import UsageError


def _numbers(option: str, text: str, kind, example: str) -> list:
    try:
        values = [kind(v) for v in str(text).split(",")]
    except ValueError:
        raise UsageError(f"{option} '{text}': expected {example}") from None
    if not values:
        raise UsageError(f"{option} '{text}': expected {example}")
    return values


def settings(hs: str | None, coarse: str | None, levels: str | None, single: bool = False) -> list:
    """The settings for the given strengths (every combination); [] when --denoise is not
    given. `single`: each option takes one value (shd render)."""
    if hs is None:
        for option, value in (("--denoise-coarse", coarse), ("--denoise-levels", levels)):
            if value is not None:
                raise UsageError(f"{option} needs --denoise")
        return []
    h_list = _numbers("--denoise", hs, float, "strengths like 5,10,15")
    c_list = _numbers("--denoise-coarse", coarse, float, "strengths like 3,10") \
        if coarse is not None else [H_COARSE]
    l_list = _numbers("--denoise-levels", levels, int, f"whole numbers from 1 to {MAX_LEVELS}") \
        if levels is not None else [LEVELS]
    for option, values in (("--denoise", h_list), ("--denoise-coarse", c_list)):
        if single and len(values) > 1:
            raise UsageError(f"{option} takes one strength here")
        bad = [v for v in values if not (0 < v < 1e6)]
        if bad:
            raise UsageError(f"{option} strengths must be > 0 (and below 1e6), got {bad[0]:g}")
    if single and len(l_list) > 1:
        raise UsageError("--denoise-levels takes one value here")
    bad_levels = [v for v in l_list if not 1 <= v <= MAX_LEVELS]
    if bad_levels:
        raise UsageError(f"--denoise-levels must be from 1 to {MAX_LEVELS}, got {bad_levels[0]}")
    return grid(h_list, c_list, l_list)
