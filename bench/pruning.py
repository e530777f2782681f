"""Op counts of smoothed programs: what "model only what is needed" saves.

For each program, with every float input random (sigma 0.5; examples/rings.shd: x, y random,
t a uniform), under the `gaussian` rule, prints the typed DAG's size and the smoothed DAG's
op count (nodes other than constants and inputs):
  all-stats  every statistic every rule built (means, variances, gradients) before pruning;
  +var       after pruning, computing each output's mean and variance;
  mean-only  after pruning, means only (what a renderer needs).

    .venv/bin/python bench/pruning.py [--rule RULE]
"""
from __future__ import annotations

import argparse
import platform
import subprocess
from pathlib import Path

from shd_lang.compile import compile_file
from shd_lang.diagnostics import CompileError
from shd_lang.rules.lower import LowerConfig, lower
from shd_lang.rules.schedule import Schedule
from shd_lang.types import BOOL

ROOT = Path(__file__).resolve().parent.parent


def ops(dag) -> int:
    return sum(1 for n in dag.nodes.values() if n.op not in ("const", "input"))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rule", default="gaussian")
    rule = ap.parse_args().rule
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip()
    print(f"# smoothed op counts, rule {rule}; commit {commit}; {platform.machine()}, "
          f"Python {platform.python_version()}")
    print(f"{'program':45s} {'dag ops':>8s} {'all-stats':>10s} {'+var':>8s} {'mean-only':>10s}")
    totals = [0, 0, 0, 0]
    files = [ROOT / "examples" / "rings.shd"] + sorted((ROOT / "tests" / "programs").glob("*.shd"))
    for path in files:
        try:
            dag = compile_file(path)
        except CompileError:
            continue  # no `main`: its corpus entry is another function
        if path.name == "rings.shd":
            sigmas = {"x": 0.5, "y": 0.5}
        else:
            sigmas = {d.name: 0.5 for d in dag.inputs if d.type != BOOL}
        try:
            full = lower(dag, Schedule.uniform(rule), sigmas)
            means = lower(dag, Schedule.uniform(rule), sigmas, LowerConfig(want_variance=False))
        except CompileError as exc:
            print(f"{path.name:45s} skipped: {exc.diagnostics[0].message}")
            continue
        row = [ops(dag), full.unpruned_nodes, ops(full.dag), ops(means.dag)]
        totals = [a + b for a, b in zip(totals, row)]
        print(f"{str(path.relative_to(ROOT)):45s} {row[0]:8d} {row[1]:10d} {row[2]:8d} {row[3]:10d}")
    print(f"{'total':45s} {totals[0]:8d} {totals[1]:10d} {totals[2]:8d} {totals[3]:10d}")


if __name__ == "__main__":
    main()
