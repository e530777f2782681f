"""The variant options every command that makes a program shares: which program (a file's
entry, or a shader bound to a scene), and which variant of it (plain, a rule, a schedule,
N-sample supersampling). One helper adds them to a parser; the others turn the parsed
arguments into a Bound program and a Choice (shd_lang.binding, shd_lang.variant)."""
from __future__ import annotations

import argparse
import importlib.util
import json
from pathlib import Path

from shd_lang.binding import Binding, Bound
from shd_lang.compile import compile_file
from shd_lang.diagnostics import InputError
from shd_lang.patterns import DEFAULT as DEFAULT_PATTERN
from shd_lang.patterns import PATTERNS
from shd_lang.rules import registry
from shd_lang.rules.schedule import ChoiceError, Schedule
from shd_lang.scene import GEOMETRIES, PARALLAX, Scene, compile_scene
from shd_lang.types import FLOAT, VEC3
from shd_lang.variant import Choice

from .errors import UsageError

SCHEDULE_HELP = ("a saved schedule (e.g. one of shd tune's DIR/schedules/*.json): per-node "
                 "rule choices by node id ('shd dag' shows ids), and the constants they were "
                 "measured with")
MAX_SUPERSAMPLE = 4096


def rule_help() -> str:
    """--rule's help, from the registry: the rules, their parameters, the fallbacks."""
    parts = []
    for name in registry.UNIFORM_RULES:
        params = registry.params_of(name)
        if name == registry.MC:
            parts.append(f"mc:N (N in {','.join(sorted(params['n'], key=int))})")
            continue
        extra = [f"{k}={'|'.join(sorted(v))}" for k, v in sorted(params.items())]
        parts.append(name + (":" + ",".join(extra) if extra else ""))
    falls = "; ".join(f"{n} falls back to {', then '.join(chain[1:])}"
                      for n, chain in registry.FALLBACK.items() if len(chain) > 1)
    return (f"one rule for every node: {', '.join(parts)}. Where an op has no such rule: {falls} "
            "('shd rules' lists every op's rules)")


def add_program_options(p: argparse.ArgumentParser, scene_default: str | None = None,
                        entry_help: str = "entry function without --scene (default: main)",
                        entry_default: str | None = "main") -> None:
    """FILE's entry, or with --scene a shader bound to a geometry and a parallax mapping (a
    command that always takes a scene gives `scene_default` and has no --entry)."""
    p.add_argument("--scene", choices=GEOMETRIES, default=scene_default,
                   help="geometry to put the shader on: FILE then defines 'shade' "
                   "(docs/scenes.md)" + (f" (default: {scene_default})" if scene_default
                                         else ""))
    p.add_argument("--parallax", default="none", choices=PARALLAX,
                   help="parallax mapping (default: none; needs --scene)")
    if scene_default is None:
        p.add_argument("--entry", metavar="NAME", default=entry_default, help=entry_help)


def add_choice_options(p: argparse.ArgumentParser, supersample: bool = True) -> None:
    """--rule, --schedule and (if `supersample`) --supersample N, and the sample pattern."""
    p.add_argument("--rule", metavar="RULE", help=rule_help())
    p.add_argument("--schedule", metavar="FILE.json", help=SCHEDULE_HELP)
    if supersample:
        p.add_argument("--supersample", type=int, metavar="N",
                       help="N-sample Gaussian supersampling of the pixel (sigma 0.5 px): the "
                       "whole program as one Monte-Carlo group")
    p.add_argument("--presample", metavar="N:SHARE",
                   help="with --rule or --schedule: smooth at the footprint's variance times "
                   "1 - SHARE and average that over N pattern samples at the variance times "
                   "SHARE (0 < SHARE < 1), e.g. 4:0.5 (docs/smoothing.md#presampling)")
    p.add_argument("--ss-pattern", choices=PATTERNS, default=DEFAULT_PATTERN,
                   help="how --supersample and mc:N rules draw their samples: a fixed pattern "
                   "computed at compile time and decorrelated per point (lattice, the default; "
                   "sobol, which needs scipy; stratified), or random, independent draws per "
                   "sample as the paper's baseline (docs/smoothing.md#sample-patterns)")


def bound_program(args) -> Bound:
    """The program the arguments name, with the binding its source gives it: a scene's
    (x, y per pixel with sigma 0.5; t, path per call), else none random and every input per
    point (a pixel shader gets the pixel binding from `pixel_program`)."""
    if getattr(args, "scene", None):
        return compile_scene(args.file, Scene(args.scene, args.parallax))
    if getattr(args, "parallax", "none") != "none":
        raise UsageError("--parallax needs --scene")
    dag = compile_file(args.file, getattr(args, "entry", None) or "main")
    return Bound(dag, Binding(tuple(d.name for d in dag.inputs)))


def pixel_program(args) -> Bound:
    """A scene program, or a pixel shader main(float x, float y[, float t]) with the pixel
    binding; an InputError for any other program."""
    bound = bound_program(args)
    if args.scene:
        return bound
    dag = bound.dag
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
    return Bound(dag, Binding.pixels())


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


def choice_from_args(args, default: Choice | None = None) -> Choice | None:
    """The variant choice of --rule, --schedule or --supersample (at most one), else
    `default`. Usage errors for a malformed rule or an impossible sample count."""
    given = [o for o in ("rule", "schedule", "supersample") if getattr(args, o, None) is not None]
    if len(given) > 1:
        raise UsageError("choose one of " + ", ".join(f"--{o}" for o in given))
    pattern = getattr(args, "ss_pattern", DEFAULT_PATTERN)
    if pattern == "sobol" and importlib.util.find_spec("scipy") is None:
        raise UsageError("--ss-pattern sobol needs scipy: pip install 'shd-smooth[qmc]'")
    pre = _presample(getattr(args, "presample", None))
    if pre is not None and not (getattr(args, "schedule", None) or getattr(args, "rule", None)):
        raise UsageError("--presample needs --rule or --schedule")
    if getattr(args, "schedule", None):
        schedule = load_schedule(args.schedule)
        return Choice.smooth(schedule if pre is None else schedule.with_presample(pre), pattern)
    if getattr(args, "rule", None):
        try:
            schedule = Schedule.uniform(args.rule)
            registry.check_choice(schedule.default)
        except ChoiceError as exc:
            raise UsageError(f"--rule: {exc}") from None
        return Choice.smooth(schedule if pre is None else schedule.with_presample(pre), pattern)
    if getattr(args, "supersample", None) is not None:
        if not 1 <= args.supersample <= MAX_SUPERSAMPLE:
            raise UsageError(f"--supersample needs 1 to {MAX_SUPERSAMPLE} samples")
        return Choice.supersample(args.supersample, pattern)
    return default


def _presample(text: str | None) -> tuple[int, float] | None:
    if text is None:
        return None
    n, colon, share = text.partition(":")
    try:
        pre = (int(n), float(share)) if colon else None
    except ValueError:
        pre = None
    if pre is None or not (1 <= pre[0] <= MAX_SUPERSAMPLE and 0.0 < pre[1] < 1.0):
        raise UsageError(f"--presample: expected N:SHARE with N from 1 to {MAX_SUPERSAMPLE} and "
                         f"0 < SHARE < 1, got '{text}'")
    return pre


def describe(args, choice: Choice) -> str:
    """How a command's output names the variant it made."""
    if choice.mode == "smooth":
        pre = choice.schedule.presample
        return f"smoothed: {args.rule or args.schedule}" + (
            f", presampled ({pre[0]} samples, share {pre[1]:g})" if pre else "")
    return choice.label()
