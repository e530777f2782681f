"""Reading the expectations that corpus .shd files carry in their comments.

tests/programs/*.shd:  `// eval: x=1.5 p=1,2 -> 0.25`   (one line per case; the value after
                       `->` is a number, a comma list for a vector, true/false, nan, inf, -inf)
                       `// entry: NAME`                 (optional; default main)
tests/errors/*.shd:    `// error: LINE:COL: message`   (every one must be reported, at that place)
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shd_lang.compile import compile_file

HERE = Path(__file__).parent
PROGRAMS = sorted((HERE / "programs").glob("*.shd"))
ERRORS = sorted((HERE / "errors").glob("*.shd"))

_EVAL = re.compile(r"//\s*eval:\s*(.*?)\s*->\s*(.+?)\s*$")
_ERROR = re.compile(r"//\s*error:\s*(\d+):(\d+):\s*(.+?)\s*$")
_ENTRY = re.compile(r"//\s*entry:\s*(\w+)")


def number(text: str) -> float:
    t = text.strip().lower()
    return {"true": 1.0, "false": 0.0, "nan": math.nan, "inf": math.inf,
            "-inf": -math.inf}.get(t) if t in ("true", "false", "nan", "inf", "-inf") else float(t)


@dataclass
class Case:
    inputs: dict[str, list[float]]
    expected: list[float]
    line: int


def eval_cases(path: Path) -> tuple[str, list[Case]]:
    entry, cases = "main", []
    for i, line in enumerate(path.read_text().splitlines(), 1):
        if m := _ENTRY.search(line):
            entry = m.group(1)
        if m := _EVAL.search(line):
            inputs = {}
            for item in m.group(1).split():
                name, _, value = item.partition("=")
                inputs[name] = [number(v) for v in value.split(",")]
            cases.append(Case(inputs, [number(v) for v in m.group(2).split(",")], i))
    return entry, cases


def corpus_points(path: Path):
    """(the program's DAG, its cases' inputs as arrays of one column per case, the count)."""
    entry, cases = eval_cases(path)
    dag = compile_file(path, entry)
    inputs = {d.name: np.array([c.inputs[d.name] * (d.type.lanes if len(c.inputs[d.name]) == 1 else 1)
                                for c in cases]).T for d in dag.inputs}
    return dag, inputs, len(cases)


def expected_errors(path: Path) -> list[tuple[int, int, str]]:
    out = []
    for line in path.read_text().splitlines():
        if m := _ERROR.search(line):
            out.append((int(m.group(1)), int(m.group(2)), m.group(3)))
    return out
