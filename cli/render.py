"""`shd render` and `shd compare`."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from shd_lang.diagnostics import InputError
from shd_lang.nan_report import lines as nan_lines
from shd_lang.variant import Choice, variant
from shd_render.denoise import DenoiseUnavailable, require_denoiser, timed_denoise
from shd_render.image_error import heat_map, rmse
from shd_render.frame import Frame, render, sample_values, variant_seed
from shd_render.images import SUFFIXES, read_image, write_image
from shd_render.nan_debug import trace_frame
from shd_render.truth import ground_truth

from . import denoise_args
from .errors import UsageError
from .outputs import check_output
from .variant_args import choice_from_args, describe, pixel_program


def parse_size(text: str, option: str = "--size") -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    try:
        width, height = int(w), int(h)
    except ValueError:
        width = height = 0
    if not sep or width <= 0 or height <= 0 or width * height > 64_000_000:
        raise UsageError(f"{option} '{text}': expected WxH with positive sizes, e.g. 480x320")
    return width, height


def _nan_mask_path(args, out: Path) -> Path | None:
    if args.nan_mask is None:
        if args.debug_nan and args.ground_truth:
            raise UsageError("--debug-nan applies to rendered variants, not to --ground-truth")
        return None
    if not args.debug_nan:
        raise UsageError("--nan-mask needs --debug-nan")
    mask = Path(args.nan_mask)
    if mask.suffix.lower() not in SUFFIXES:
        raise UsageError(f"--nan-mask '{mask}': the image must end in .png or .exr")
    if mask.resolve() == out.resolve():
        raise UsageError("--nan-mask and -o name the same file")
    return check_output(mask, "--nan-mask", [args.file, args.schedule])


def _debug_nan(program, frame: Frame, image: np.ndarray, mask: Path | None, source) -> None:
    ft = trace_frame(program, frame, image)
    for line in nan_lines(ft.trace, ft.total, "pixels", ft.where, ft.backend_only, source):
        print(line, file=sys.stderr)
    if mask is not None:
        write_image(mask, ft.mask())
        print(f"wrote {mask} (white: NaN or infinite)", file=sys.stderr)


def cmd_render(args) -> int:
    width, height = parse_size(args.size)
    out = Path(args.output)
    if out.suffix.lower() not in SUFFIXES:
        raise UsageError(f"-o '{out}': the image must end in .png or .exr")
    check_output(out, "-o", [args.file, args.schedule])
    if args.ground_truth and any(getattr(args, m) is not None
                                 for m in ("rule", "schedule", "supersample")):
        raise UsageError("choose one of --rule, --schedule, --supersample, --ground-truth")
    choice = choice_from_args(args, Choice.plain())
    if args.samples < 1:
        raise UsageError("--samples must be positive")
    if args.threads < 1:
        raise UsageError("--threads must be positive")
    denoiser = denoise_args.settings(args.denoise, args.denoise_coarse, args.denoise_levels,
                                     single=True)
    if denoiser:
        if args.ground_truth:
            raise UsageError("--denoise applies to rendered variants, not to --ground-truth")
        try:
            require_denoiser()
        except DenoiseUnavailable as exc:
            raise UsageError(f"--denoise: {exc}") from None
    mask = _nan_mask_path(args, out)
    dag, binding = pixel_program(args)
    frame = Frame(width, height, args.time, args.camera_path)
    if args.ground_truth:
        t = ground_truth(dag, binding, frame, args.samples, args.backend, args.threads)
        image, seconds = t.image, t.seconds
        what = (f"ground truth, 2 x {args.samples} samples, its own RMSE {t.own_rmse:.2g}"
                + (" (cached)" if t.cached else ""))
    else:
        v = variant(dag, binding, choice, variant_seed(choice, frame),
                    sample_points=sample_values(frame, [d.name for d in dag.inputs]))
        what = describe(args, choice)
        result = render(v, frame, args.backend, args.threads)
        image, seconds = result.image, result.seconds
        if args.debug_nan:
            _debug_nan(v.dag, frame, image, mask, dag)
        if denoiser:
            st = denoiser[0]
            image, dn_seconds = timed_denoise(image, st.h, 1, st.h_coarse, st.levels)
            what += f", denoised ({st.label()}; {dn_seconds * 1e3:.1f} ms of the time)"
            seconds += dn_seconds
    write_image(out, image)
    nan = int((~np.isfinite(image)).any(axis=2).sum())
    if nan:
        print(f"warning: {nan} pixels are NaN or infinite (NaN written as 0)"
              + ("" if args.debug_nan else "; --debug-nan finds where they come from"))
    print(f"wrote {out} ({width}x{height}, {what}) in {seconds * 1e3:.1f} ms "
          f"({args.backend}, {args.threads} thread{'s' if args.threads > 1 else ''})")
    return 0


def cmd_compare(args) -> int:
    a, b = read_image(Path(args.image)), read_image(Path(args.reference))
    if a.shape != b.shape:
        raise InputError(f"image sizes differ: {args.image} is {a.shape[1]}x{a.shape[0]}, "
                         f"{args.reference} is {b.shape[1]}x{b.shape[0]}")
    err = rmse(a, b)
    print(f"RMSE {err.rmse:.6f}" + (f" ({err.nan_count} NaN values counted as 0)" if err.nan_count else ""))
    if args.heatmap:
        path = check_output(Path(args.heatmap), "--heatmap", [args.image, args.reference])
        write_image(path, heat_map(a, b))
        print(f"wrote {path}")
    return 0
