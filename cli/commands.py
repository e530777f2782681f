"""The check, dag, eval, emit-c and rules sub-commands."""
from __future__ import annotations

import json
import sys
import time
from importlib import metadata

import numpy as np

from pathlib import Path

from shd_lang.compile import check_file, compile_file
from shd_lang.dag import Dag
from shd_lang.diagnostics import InputError, InternalError
from shd_lang.fileio import atomic_write
from shd_lang.interp import evaluate
from shd_lang.rules.lower import LowerConfig, lower
from shd_lang.rules import registry
from shd_lang.rules.schedule import ChoiceError, Schedule
from shd_lang.types import BOOL

from .errors import UsageError
from .outputs import check_output, program_files
from .inputs import bind, fmt_number, json_number, parse_inputs


def version() -> str:
    try:
        return metadata.version("shd-smooth")
    except metadata.PackageNotFoundError:
        return "unknown"


def signature(dag: Dag) -> str:
    params = ", ".join(f"{d.type} {d.name}" for d in dag.inputs)
    return f"{dag.out_type} {dag.entry}({params})"


def cmd_check(args) -> int:
    start = time.perf_counter()
    dag, modules = check_file(args.file, args.entry)
    ms = (time.perf_counter() - start) * 1e3
    if dag is None:
        count = sum(1 for m in modules for i in m.items if type(i).__name__ == "Function")
        print(f"{args.file}: ok: library, {count} functions checked ({ms:.1f} ms)")
    else:
        print(f"{args.file}: ok: {signature(dag)}: {len(dag)} DAG nodes ({ms:.1f} ms)")
    return 0


def _arg_ref(index: dict[str, int], nid: str) -> str:
    return f"%{index[nid]}"


def cmd_dag(args) -> int:
    dag = compile_file(args.file, args.entry)
    print("\n".join(dag_lines(dag, f"{signature(dag)} in {args.file}")))
    return 0


def dag_lines(dag: Dag, title: str) -> list[str]:
    """A DAG listing: one numbered node a line, its op, arguments and source position."""
    index = {nid: i for i, nid in enumerate(dag.nodes)}
    counts = {"input": 0, "const": 0}
    for n in dag.nodes.values():
        if n.op in counts:
            counts[n.op] += 1
    lines = [f"# {title}",
             f"# {len(dag)} nodes: {counts['input']} inputs, {counts['const']} constants, "
             f"{len(dag) - counts['input'] - counts['const']} ops"]
    for nid, n in dag.nodes.items():
        if n.op == "const":
            v = n.value
            text = f"const {('true' if v else 'false') if n.kind == 'b' else fmt_number(v)}"
        elif n.op == "input":
            text = f"input {n.attrs[0]}[{n.attrs[1]}]"
        else:
            text = n.op + " " + ", ".join(_arg_ref(index, a) for a in n.args)
        span = dag.spans.get(nid)
        where = f"{span.line}:{span.col}" if span else ""
        lines.append(f"%{index[nid]:<5} {'bool ' if n.kind == 'b' else 'float'} {text:<40} "
                     f"{where:<9} {nid}")
    outs = ", ".join(_arg_ref(index, o) for o in dag.outputs)
    lines.append(f"output {dag.out_type}({outs})")
    return lines


def format_value(dag: Dag, lanes: np.ndarray, smoothed: bool = False) -> str:
    if dag.out_type == BOOL and not smoothed:
        return "true" if lanes[0] != 0 else "false"
    text = [fmt_number(x) for x in lanes]
    if len(text) == 1:
        return text[0]
    return f"{dag.out_type}({', '.join(text)})"


def load_schedule(path: str) -> Schedule:
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise InputError(f"cannot read schedule '{path}': {exc.strerror or exc}") from None
    try:
        schedule = Schedule.from_json(json.loads(text))
        registry.check_choice(schedule.default)
        return schedule
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}:{exc.lineno}:{exc.colno}: schedule is not valid JSON: "
                         f"{exc.msg}") from None
    except ChoiceError as exc:
        raise InputError(f"{path}: {exc}") from None


def schedule_from_args(args) -> Schedule | None:
    if getattr(args, "schedule", None):
        return load_schedule(args.schedule)
    if getattr(args, "rule", None):
        try:
            schedule = Schedule.uniform(args.rule)
            registry.check_choice(schedule.default)
            return schedule
        except ChoiceError as exc:
            raise UsageError(f"--rule: {exc}") from None
    return None


def truth(dag: Dag, means: dict, sigmas: dict, samples: int, seed: int = 0):
    """Seeded N-sample Monte-Carlo estimate of the convolution: mean, variance, std. error."""
    rng = np.random.default_rng(seed)
    inputs = {}
    for d in dag.inputs:
        m = np.asarray(means[d.name], dtype=np.float64).reshape(d.type.lanes, 1)
        s = np.asarray(sigmas.get(d.name, [0.0] * d.type.lanes), dtype=np.float64)
        inputs[d.name] = m + s.reshape(-1, 1) * rng.standard_normal((d.type.lanes, samples))
    vals = evaluate(dag, inputs, samples)
    mean, var = vals.mean(axis=1), vals.var(axis=1)
    return mean, var, np.sqrt(var / samples)


def cmd_eval(args) -> int:
    dag = compile_file(args.file, args.entry)
    means, sigmas = parse_inputs(args.input)
    means = bind(dag, means)
    sigmas = bind(dag, sigmas, "sigma")
    for name, values in means.items():
        if not np.isfinite(np.asarray(values, dtype=float)).all():
            print(f"{args.file}: warning: input '{name}' is not finite "
                  f"({', '.join(fmt_number(v) for v in np.ravel(values))})", file=sys.stderr)
    schedule = schedule_from_args(args)
    if args.truth is not None and args.truth < 1:
        raise UsageError("--truth needs a positive number of samples")
    smoothing = schedule is not None or any(x > 0 for v in sigmas.values() for x in v)
    if smoothing:
        schedule = schedule or Schedule.uniform("gaussian")
        config = LowerConfig(sample_points={k: np.asarray(v, float) for k, v in means.items()})
        sm = lower(dag, schedule, sigmas, config)
        out = run_backend(sm.dag, means, args.backend)
        mean, var = out[: len(sm.means)], out[len(sm.means):]
    else:
        mean = run_backend(dag, means, args.backend)
        var = np.zeros_like(mean)
    if args.debug_nan:
        debug_nan(sm.dag if smoothing else dag, means, np.concatenate([mean, var]), dag)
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
        t_mean, t_var, t_err = truth(dag, means, sigmas, args.truth)
        result["truth"] = {"samples": args.truth, "mean": [json_number(x) for x in t_mean],
                           "variance": [json_number(x) for x in t_var],
                           "stderr": [json_number(x) for x in t_err]}
        result["error"] = [json_number(x) for x in mean - t_mean]
        lines += [f"truth     {format_value(dag, t_mean, smoothed=True)}  ({args.truth} "
                  f"samples, std. error {format_value(dag, t_err, smoothed=True)})",
                  f"  variance {format_value(dag, t_var, smoothed=True)}",
                  f"error     {format_value(dag, mean - t_mean, smoothed=True)}"]
    print(json.dumps(result) if args.json else "\n".join(lines))
    return 0


def debug_nan(dag: Dag, inputs: dict, outputs: np.ndarray, source: Dag) -> None:
    """--debug-nan at one point: the interpreter traces the output lanes back."""
    from shd_lang.nan_trace import trace

    from shd_lang.nan_report import lines

    tr = trace(dag, inputs)
    backend_only = int(not np.isfinite(outputs).all() and tr.bad_count == 0)
    for line in lines(tr, 1, "point", backend_only=backend_only, source=source):
        print(line, file=sys.stderr)


def run_backend(dag: Dag, inputs: dict, backend: str) -> np.ndarray:
    if backend == "interp":
        return evaluate(dag, inputs)[:, 0]
    from shd_backend_c.build import BuildError
    from shd_backend_c.compile import evaluate_c

    try:
        return evaluate_c(dag, inputs)[:, 0]
    except BuildError as exc:
        raise InternalError(f"the generated C did not build: {exc}") from None


def cmd_emit_c(args) -> int:
    from shd_backend_c.emit import emit

    dag = compile_file(args.file, args.entry)
    sigmas: dict[str, list[float]] = {}
    for item in args.sigma:
        name, eq, value = item.partition("=")
        if not eq or not name.strip():
            raise UsageError(f"--sigma '{item}': expected NAME=SIGMA")
        try:
            sigmas[name.strip()] = [float(v) for v in value.split(",")]
        except ValueError:
            raise UsageError(f"--sigma '{item}': '{value}' is not a number") from None
    sigmas = bind(dag, sigmas, "sigma")
    schedule = schedule_from_args(args)
    if schedule is not None or sigmas:
        config = LowerConfig(want_variance=not args.no_variance)
        dag = lower(dag, schedule or Schedule.uniform("gaussian"), sigmas, config).dag
    varying = None
    if args.varying is not None:
        varying = [v.strip() for v in args.varying.split(",") if v.strip()]
        unknown = sorted(set(varying) - {d.name for d in dag.inputs})
        if unknown:
            raise InputError(f"--varying names no parameter of '{dag.entry}': {', '.join(unknown)}")
    out = check_output(Path(args.output), "-o", [args.file, args.schedule, *program_files(dag)])
    source, layout = emit(dag, varying)
    atomic_write(out, source)
    print(f"wrote {args.output}: {len(source.splitlines())} lines, {len(dag)} nodes, "
          f"{len(layout.varying)} varying + {len(layout.uniform)} uniform input lanes, "
          f"{layout.outputs} outputs")
    return 0


def cmd_rules(args) -> int:
    from shd_lang.rules.table import rules_table

    print(rules_table())
    return 0
