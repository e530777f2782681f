"""Presampling against supersampling and plain smoothing, at the tuner's tuning points.

    .venv/bin/python bench/presample.py --combo zigzag_none@plane -o results/presample

For each combination: the tuner's 5000 tuning points and ground truth (shd tune's defaults),
and, through the C backend on one thread, the plain shader, supersampling with 4 to 64
pattern samples, `--rule R` (default gaussian) and R presampled with n = 2, 4, 8, 16 samples
at each share 0.25, 0.5, 0.75 of the footprint's variance (lang/presample.py). Each variant
is timed `--rounds` times, the variants taking turns in every round (so a slow spell hits them
alike); the table gives the median and the spread (min to max) in ms, the error the tuner's
(clamped RMSE against the truth), the nodes those of the program and its Monte-Carlo bodies. Writes OUT/README.md and OUT/presample.json.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

SS = (4, 8, 16, 32, 64)
PRE_N = (2, 4, 8, 16)
SHARES = (0.25, 0.5, 0.75)


def _nodes(dag) -> int:
    """Nodes of the program and of its Monte-Carlo bodies (nested ones too)."""
    return len(dag.nodes) + sum(_nodes(body) for body in dag.regions.values())


def measure(shader: str, geometry: str, parallax: str, rule: str, rounds: int) -> list[dict]:
    import numpy as np

    from shd_backend_c import api
    from shd_lang.rules.schedule import Schedule
    from shd_lang.scene import Scene, compile_scene
    from shd_lang.variant import Choice, variant
    from shd_tuner.problem import Problem, TuningSet, tuning_binding, tuning_error

    root = Path(__file__).resolve().parent.parent
    dag, binding = compile_scene(root / "examples" / f"{shader}.shd", Scene(geometry, parallax))
    problem = Problem.build(dag, binding, TuningSet())
    tb = tuning_binding(binding)
    values, n = problem.values(), problem.points.shape[1]
    choices = [("plain", Choice.plain())] + [(f"SS{k}", Choice.supersample(k)) for k in SS]
    choices.append((rule, Choice.smooth(rule)))
    for k in PRE_N:
        for share in SHARES:
            s = Schedule.uniform(rule).with_presample((k, share))
            choices.append((f"{rule} presampled {k}@{share}", Choice.smooth(s)))
    runs = []
    for name, choice in choices:
        v = variant(dag, tb, choice, problem.seed)
        prog = api.load(v)
        packed = v.pack(values, n)
        out = prog.run(*packed)
        err, bad = tuning_error(np.asarray(out)[: v.means], problem.truth)
        runs.append({"variant": name, "error": err, "nonfinite": bad, "nodes": _nodes(v.dag),
                     "ms": [], "_run": (prog, packed)})
    for _ in range(rounds):
        for r in runs:
            prog, packed = r["_run"]
            t = time.perf_counter()
            prog.run(*packed)
            r["ms"].append(1e3 * (time.perf_counter() - t))
    for r in runs:
        del r["_run"]
    return runs


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--combo", action="append", required=True, metavar="SHADER_PARALLAX@GEOMETRY")
    p.add_argument("--rule", default="gaussian")
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("-o", "--out", type=Path, required=True)
    args = p.parse_args()
    from statistics import median

    from shd_tuner.machine import commit, cpu_model

    result = {"command": "python bench/presample.py " + " ".join(sys.argv[1:]),
              "commit": commit(), "machine": cpu_model(), "combos": {}}
    lines = ["# Presampling against supersampling and smoothing", "",
             f"`{result['command']}` at commit {result['commit']}, {result['machine']}, "
             "one thread, 5000 tuning points (the tuner's), times in ms: median [min, max] of "
             f"{args.rounds} rounds.", ""]
    for combo in args.combo:
        name, _, geometry = combo.partition("@")
        shader, _, parallax = name.rpartition("_")
        print(f"{combo} ...", file=sys.stderr, flush=True)
        runs = measure(shader, geometry, parallax, args.rule, args.rounds)
        result["combos"][combo] = runs
        lines += [f"## {combo}", "", "| variant | error | ms | nodes |", "|---|---:|---:|---:|"]
        for r in runs:
            ms = r["ms"]
            lines.append(f"| {r['variant']} | {r['error']:.4f}"
                         + (f" ({r['nonfinite']} non-finite)" if r["nonfinite"] else "")
                         + f" | {median(ms):.2f} [{min(ms):.2f}, {max(ms):.2f}] | {r['nodes']} |")
        lines.append("")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "presample.json").write_text(json.dumps(result, indent=1) + "\n")
    (args.out / "README.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}/README.md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
