"""`shd render` and `shd compare`."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

from shd_lang.compile import compile_file
from shd_lang.diagnostics import InputError
from shd_lang.scene import Scene, compile_scene
from shd_lang.types import FLOAT, VEC3
from shd_render.errors import heat_map, rmse
from shd_render.frame import (STREAM_SS, Frame, render, smoothed_program, stream_seed,
                              supersampled_program)
from shd_render.images import SUFFIXES, read_image, write_image
from shd_render.truth import ground_truth

from . import denoise_args
from .errors import UsageError
from .outputs import check_output


def parse_size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    try:
        width, height = int(w), int(h)
    except ValueError:
        width = height = 0
    if not sep or width <= 0 or height <= 0 or width * height > 64_000_000:
        raise UsageError(f"--size '{text}': expected WxH with positive sizes, e.g. 480x320")
    return width, height


def _pixel_program(args):
    """A pixel shader without a scene: main(float x, float y[, float t])."""
    dag = compile_file(args.file, args.entry)
    names = {d.name for d in dag.inputs}
    if not {"x", "y"} <= names or names - {"x", "y", "t"}:
        raise InputError(f"'{dag.entry}' must take float x, float y and optionally float t "
                         f"(or use --scene with a shader that defines 'shade'); it takes "
                         f"{', '.join(sorted(names)) or 'nothing'}")
    for d in dag.inputs:
        if d.type != FLOAT:
            raise InputError(f"parameter '{d.name}' of '{dag.entry}' must be a float, not {d.type}")
    if dag.out_type not in (FLOAT, VEC3):
        raise InputError(f"'{dag.entry}' must return float or vec3 to render, not {dag.out_type}")
    return dag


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
    from shd_render.nan_debug import trace_frame

    from shd_lang.nan_report import lines

    ft = trace_frame(program, frame, image)
    for line in lines(ft.trace, ft.total, "pixels", ft.where, ft.backend_only, source):
        print(line, file=sys.stderr)
    if mask is not None:
        write_image(mask, ft.mask())
        print(f"wrote {mask} (white: NaN or infinite)", file=sys.stderr)


def cmd_render(args) -> int:
    from .commands import schedule_from_args

    width, height = parse_size(args.size)
    out = Path(args.output)
    if out.suffix.lower() not in SUFFIXES:
        raise UsageError(f"-o '{out}': the image must end in .png or .exr")
    check_output(out, "-o", [args.file, args.schedule])
    modes = [m for m in ("rule", "schedule", "supersample", "ground_truth") if getattr(args, m)]
    if len(modes) > 1:
        raise UsageError("choose one of --rule, --schedule, --supersample, --ground-truth")
    if args.supersample is not None and not 1 <= args.supersample <= 4096:
        raise UsageError("--supersample needs 1 to 4096 samples")
    if args.samples < 1:
        raise UsageError("--samples must be positive")
    if args.ss_pattern == "sobol" and importlib.util.find_spec("scipy") is None:
        raise UsageError("--ss-pattern sobol needs scipy: pip install 'shd-smooth[qmc]'")
    if args.threads < 1:
        raise UsageError("--threads must be positive")
    denoiser = denoise_args.settings(args.denoise, args.denoise_coarse, args.denoise_levels,
                                     single=True)
    if denoiser:
        from shd_render.denoise import DenoiseUnavailable, _cv2

        if args.ground_truth:
            raise UsageError("--denoise applies to rendered variants, not to --ground-truth")
        try:
            _cv2()
        except DenoiseUnavailable as exc:
            raise UsageError(f"--denoise: {exc}") from None
    mask = _nan_mask_path(args, out)
    if args.scene:
        dag = compile_scene(args.file, Scene(args.scene, args.parallax))
    else:
        if args.parallax != "none":
            raise UsageError("--parallax needs --scene")
        dag = _pixel_program(args)
    frame = Frame(width, height, args.time, args.camera_path)
    what = "plain"
    if args.ground_truth:
        t = ground_truth(dag, frame, args.samples, args.backend, args.threads)
        image, seconds = t.image, t.seconds
        what = (f"ground truth, 2 x {args.samples} samples, its own RMSE {t.own_rmse:.2g}"
                + (" (cached)" if t.cached else ""))
    else:
        program = dag
        schedule = schedule_from_args(args)
        if schedule is not None:
            program = smoothed_program(dag, schedule, args.ss_pattern)
            what = f"smoothed: {args.rule or args.schedule}"
        elif args.supersample:
            program = supersampled_program(dag, args.supersample, stream_seed(STREAM_SS, frame),
                                           args.ss_pattern)
            what = f"supersampled, {args.supersample} samples, {args.ss_pattern} pattern"
        result = render(program, frame, args.backend, args.threads)
        image, seconds = result.image, result.seconds
        if args.debug_nan:
            _debug_nan(program, frame, image, mask, dag)
        if denoiser:
            from shd_render.denoise import timed_denoise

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
