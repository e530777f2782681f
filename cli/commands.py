"""The check, dag, eval, emit-c, emit-glsl and rules sub-commands."""
from __future__ import annotations

import json
import sys
import time
from importlib import metadata

import numpy as np

from pathlib import Path

from shd_backend_c.api import BuildError, source as c_source, standalone
from shd_backend_glsl.api import source as glsl_source
from shd_lang.binding import Binding
from shd_lang.compile import check_file
from shd_lang.dag import Dag
from shd_lang.diagnostics import InputError, InternalError
from shd_lang.fileio import atomic_write
from shd_lang.nan_report import lines as nan_lines
from shd_lang.nan_trace import trace
from shd_lang.rules.table import rules_table
from shd_lang.types import BOOL
from shd_lang.variant import Choice, Variant, variant
from shd_render.frame import Frame, sample_values, variant_seed
from shd_render.points import run
from shd_render.truth import point_truth

from .dag_listing import dag_lines, signature
from .errors import UsageError
from .inputs import bind, fmt_number, json_number, parse_inputs
from .outputs import check_output, program_files
from .render import parse_size
from .variant_args import bound_program, choice_from_args, describe, pixel_program


def version() -> str:
    try:
        return metadata.version("shd-smooth")
    except metadata.PackageNotFoundError:
        return "unknown"


def cmd_check(args) -> int:
    start = time.perf_counter()
    choice = choice_from_args(args)
    if args.scene or choice is not None:
        bound = bound_program(args)
        v = variant(bound.dag, bound.binding, choice or Choice.plain())
        ms = (time.perf_counter() - start) * 1e3
        what = "" if choice is None else f"; {describe(args, choice)}: {len(v.dag)} nodes"
        print(f"{args.file}: ok: {signature(bound.dag)}: {len(bound.dag)} DAG nodes{what} "
              f"({ms:.1f} ms)")
        return 0
    dag, modules = check_file(args.file, args.entry)
    ms = (time.perf_counter() - start) * 1e3
    if dag is None:
        count = sum(1 for m in modules for i in m.items if type(i).__name__ == "Function")
        print(f"{args.file}: ok: library, {count} functions checked ({ms:.1f} ms)")
    else:
        print(f"{args.file}: ok: {signature(dag)}: {len(dag)} DAG nodes ({ms:.1f} ms)")
    return 0


def cmd_dag(args) -> int:
    bound = bound_program(args)
    choice = choice_from_args(args)
    title = f"{signature(bound.dag)} in {args.file}"
    dag = bound.dag
    if choice is not None:
        dag = variant(bound.dag, bound.binding, choice, variance=True).dag
        title += f", {describe(args, choice)}"
    print("\n".join(dag_lines(dag, title)))
    return 0


def format_value(dag: Dag, lanes: np.ndarray, smoothed: bool = False) -> str:
    if dag.out_type == BOOL and not smoothed:
        return "true" if lanes[0] != 0 else "false"
    text = [fmt_number(x) for x in lanes]
    if len(text) == 1:
        return text[0]
    return f"{dag.out_type}({', '.join(text)})"


def cmd_eval(args) -> int:
    bound = bound_program(args)
    dag = bound.dag
    means, sigmas = parse_inputs(args.input)
    means = bind(dag, means)
    sigmas = bind(dag, sigmas, "sigma")
    for name, values in means.items():
        if not np.isfinite(np.asarray(values, dtype=float)).all():
            print(f"{args.file}: warning: input '{name}' is not finite "
                  f"({', '.join(fmt_number(v) for v in np.ravel(values))})", file=sys.stderr)
    # the random lanes: --input NAME=MEAN:SIGMA's, else the scene's (x, y per pixel)
    binding = Binding.of_inputs(dag, sigmas) if sigmas or not args.scene else bound.binding
    choice = choice_from_args(args)
    if args.truth is not None and args.truth < 1:
        raise UsageError("--truth needs a positive number of samples")
    smoothing = choice is not None or bool(binding.random_inputs())
    if smoothing:
        choice = choice or Choice.smooth("gaussian")
        v = variant(dag, binding, choice, variance=choice.mode == "smooth",
                    sample_points={k: np.asarray(x, float) for k, x in means.items()})
    else:
        v = variant(dag, binding)
    out = run_backend(v, means, args.backend)
    mean, var = out[:v.means], out[v.means:]
    if not len(var):
        var = np.zeros_like(mean)
    if args.debug_nan:
        debug_nan(v.dag, means, np.concatenate([mean, var]), dag)
    for i, x in enumerate(mean):
        if np.isnan(x):
            print(f"{args.file}: warning: output lane {i} of '{dag.entry}' is NaN",
                  file=sys.stderr)
    result = {"type": str(dag.out_type), "mean": [json_number(x) for x in mean],
              "variance": [json_number(x) for x in var]}
    lines = []
    if smoothing:
        lines += [f"mean      {format_value(dag, mean, smoothed=True)}",
                  f"variance  {format_value(dag, var, smoothed=True)}"]
    else:
        lines.append(format_value(dag, mean))
    if args.truth:
        t = point_truth(dag, binding, means, 1, args.truth, args.backend)
        t_mean, t_var, t_err = t.image[:, 0], t.variance[:, 0], t.own_error[:, 0]
        result["truth"] = {"samples": args.truth, "mean": [json_number(x) for x in t_mean],
                           "variance": [json_number(x) for x in t_var],
                           "own_error": [json_number(x) for x in t_err]}
        result["error"] = [json_number(x) for x in mean - t_mean]
        lines += [f"truth     {format_value(dag, t_mean, smoothed=True)}  (2 x {args.truth} "
                  f"samples, its own error {format_value(dag, t_err, smoothed=True)})",
                  f"  variance {format_value(dag, t_var, smoothed=True)}",
                  f"error     {format_value(dag, mean - t_mean, smoothed=True)}"]
    print(json.dumps(result) if args.json else "\n".join(lines))
    return 0


def debug_nan(dag: Dag, inputs: dict, outputs: np.ndarray, source: Dag) -> None:
    """--debug-nan at one point: the interpreter traces the output lanes back."""
    tr = trace(dag, inputs)
    backend_only = int(not np.isfinite(outputs).all() and tr.bad_count == 0)
    for line in nan_lines(tr, 1, "point", backend_only=backend_only, source=source):
        print(line, file=sys.stderr)


def run_backend(v: Variant, inputs: dict, backend: str) -> np.ndarray:
    """The variant's output lanes at the one point `inputs` gives."""
    try:
        return run(v, inputs, 1, backend)[:, 0]
    except BuildError as exc:
        raise InternalError(f"the generated C did not build: {exc}") from None


def cmd_emit_c(args) -> int:
    bound = bound_program(args)
    dag = bound.dag
    if args.scene and (args.sigma or args.varying is not None):
        raise UsageError("--sigma and --varying are for a program without --scene: a scene "
                         "binds x, y per pixel (sigma 0.5 px) and t, path per frame")
    binding = bound.binding
    if not args.scene:
        sigmas: dict[str, list[float]] = {}
        for item in args.sigma:
            name, eq, value = item.partition("=")
            if not eq or not name.strip():
                raise UsageError(f"--sigma '{item}': expected NAME=SIGMA")
            try:
                sigmas[name.strip()] = [float(x) for x in value.split(",")]
            except ValueError:
                raise UsageError(f"--sigma '{item}': '{value}' is not a number") from None
        sigmas = bind(dag, sigmas, "sigma")
        varying = None
        if args.varying is not None:
            varying = tuple(x.strip() for x in args.varying.split(",") if x.strip())
            unknown = sorted(set(varying) - {d.name for d in dag.inputs})
            if unknown:
                raise InputError(f"--varying names no parameter of '{dag.entry}': "
                                 f"{', '.join(unknown)}")
        binding = Binding.of_inputs(dag, sigmas, varying)
    choice = choice_from_args(args)
    if choice is None and binding.random_inputs():
        choice = Choice.smooth("gaussian")
    choice = choice or Choice.plain()
    # the seed `shd render` draws with at its default frame, so the two give the same image
    v = variant(dag, binding, choice, variant_seed(choice, Frame()), variance=not args.no_variance,
                sample_points=sample_values(Frame(), [d.name for d in dag.inputs]) if args.scene
                else None)
    out = check_output(Path(args.output), "-o", [args.file, args.schedule, *program_files(dag)])
    text = c_source(v)
    if args.standalone:
        text = standalone(text)
    atomic_write(out, text)
    print(f"wrote {args.output}: {len(text.splitlines())} lines, {len(v.dag)} nodes, "
          f"{len(v.layout.varying)} varying + {len(v.layout.uniform)} uniform input lanes, "
          f"{v.layout.outputs} outputs" + (", prelude included" if args.standalone else ""))
    return 0


def cmd_emit_glsl(args) -> int:
    bound = pixel_program(args)
    choice = choice_from_args(args)
    if choice is None:  # the pixel's footprint is random: smoothed, as emit-c does
        args.rule = "gaussian"
        choice = Choice.smooth(args.rule, args.ss_pattern)
    fit = None
    if args.fit:
        fit = parse_size(args.fit, "--fit")
    elif args.scene and args.flavor == "shadertoy":
        fit = (Frame().width, Frame().height)  # a scene's view, on whatever canvas Shadertoy has
    v = variant(bound.dag, bound.binding, choice, variant_seed(choice, Frame()),
                sample_points=sample_values(Frame(), [d.name for d in bound.dag.inputs]))
    out = check_output(Path(args.output), "-o",
                       [args.file, args.schedule, *program_files(bound.dag)])
    text = glsl_source(v, args.flavor, fit, path=float(args.camera_path))
    atomic_write(out, text)
    view = f", the canvas scaled to a {fit[0]:g}x{fit[1]:g} frame" if fit else ""
    print(f"wrote {args.output}: {args.flavor}, {len(text.splitlines())} lines, {len(v.dag)} "
          f"nodes, {describe(args, choice)}{view}")
    return 0


def cmd_rules(args) -> int:
    print(rules_table())
    return 0
