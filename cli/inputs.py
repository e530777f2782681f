"""Parsing `--input NAME=VALUE` arguments into values for the entry's parameters."""
from __future__ import annotations

import math

from shd_lang.dag import Dag
from shd_lang.diagnostics import InputError
from shd_lang.types import BOOL

from .errors import UsageError


def _number(text: str, whole: str) -> float:
    t = text.strip().lower()
    if t in ("true", "false"):
        return 1.0 if t == "true" else 0.0
    try:
        return float(t)
    except ValueError:
        raise UsageError(f"--input '{whole}': '{text}' is not a number") from None


def parse_inputs(items: list[str]) -> tuple[dict[str, list[float]], dict[str, list[float]]]:
    """NAME=MEAN or NAME=MEAN:SIGMA (vectors: comma lists for both) → (means, sigmas)."""
    means: dict[str, list[float]] = {}
    sigmas: dict[str, list[float]] = {}
    for item in items:
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq or not name or not value.strip():
            raise UsageError(f"--input '{item}': expected NAME=VALUE or NAME=MEAN:SIGMA, e.g. "
                             "x=0.5, x=0.5:0.1 or p=1,2,3")
        if name in means:
            raise UsageError(f"--input '{name}' is given twice")
        mean, colon, sigma = value.partition(":")
        means[name] = [_number(v, item) for v in mean.split(",")]
        if colon:
            sig = [_number(v, item) for v in sigma.split(",")]
            if any(not math.isfinite(s) or s < 0 for s in sig):
                raise UsageError(f"--input '{item}': sigma must be a finite number >= 0")
            sigmas[name] = sig
    return means, sigmas


def bind(dag: Dag, values: dict[str, list[float]], what: str = "value") -> dict[str, list[float]]:
    """Check names and lane counts against the entry's parameters; broadcast one number."""
    known = {d.name for d in dag.inputs}
    missing = [d.name for d in dag.inputs if d.name not in values]
    if what == "value" and missing:
        raise InputError(f"no value for input(s) {', '.join(missing)} of '{dag.entry}'")
    for name in values:
        if name not in known:
            params = ", ".join(d.name for d in dag.inputs) or "none"
            raise InputError(f"'{dag.entry}' has no parameter named {name} (its parameters: "
                             f"{params})")
    for d in dag.inputs:
        if d.name not in values:
            continue
        v = values[d.name]
        if what == "value" and d.type == BOOL and any(x not in (0.0, 1.0) for x in v):
            raise InputError(f"input '{d.name}' is a bool: give true or false")
        if what == "sigma" and d.type == BOOL and any(x != 0.0 for x in v):
            raise InputError(f"input '{d.name}' is a bool and cannot be random")
        if len(v) == 1 and d.type.lanes > 1:
            values[d.name] = v * d.type.lanes
        elif len(v) != d.type.lanes:
            raise InputError(f"input '{d.name}' is a {d.type} and needs {d.type.lanes} "
                             f"{what}{'s' if d.type.lanes > 1 else ''}, got {len(v)}")
    return values


def fmt_number(x: float) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(float(x))


def json_number(x: float) -> float | str:
    return float(x) if math.isfinite(x) else fmt_number(x)
