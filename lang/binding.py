"""Binding: how a program's inputs are fed. Which inputs vary per point and which are per-call
uniforms, and the standard deviation of each random lane: the one place that decides what
is random.

Three sources make one: the scene composer and a pixel shader's signature (`pixels()`: x and
y vary per pixel, each Gaussian with sigma 0.5 px; t and path are uniforms), and the
command line (`of_inputs`, from `--input NAME=MEAN:SIGMA` or `--sigma`). Lowering, the
genome, the emitters and every renderer read it; the `Layout` it gives is the order of input
lanes every backend's entry point takes, and `Layout.pack` the one way values are bound to it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, NamedTuple

import numpy as np

from .dag import Dag, NodeId
from .diagnostics import CompileError, Diagnostic, InputError

PIXEL_SIGMA = 0.5  # the pixel filter's standard deviation, in pixels
PIXEL_INPUTS = ("x", "y")  # the inputs a pixel position feeds

Sigmas = Mapping[str, tuple[float, ...]]


@dataclass(frozen=True)
class Binding:
    """`varying`: the inputs fed per point (every other input is a per-call uniform);
    `sigmas`: the random inputs, each with one standard deviation per lane (a lane with
    sigma 0 is not random). Immutable and hashable; `key()` is its text for content keys."""

    varying: tuple[str, ...]
    sigmas: tuple[tuple[str, tuple[float, ...]], ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "varying", tuple(sorted(set(self.varying))))
        object.__setattr__(self, "sigmas", tuple(sorted(
            (name, tuple(float(s) for s in lanes)) for name, lanes in self.sigmas)))

    @staticmethod
    def pixels() -> "Binding":
        """The pixel contract of scenes and pixel shaders: x, y per pixel with sigma 0.5 px."""
        return Binding(PIXEL_INPUTS, tuple((n, (PIXEL_SIGMA,)) for n in PIXEL_INPUTS))

    @staticmethod
    def of_inputs(dag: Dag, sigmas: Mapping[str, object],
                  varying: tuple[str, ...] | None = None) -> "Binding":
        """From the command line: `sigmas` by input name (one number fills a vector's lanes),
        `varying` the per-point inputs (None: every input). Checked against `dag`."""
        names = [d.name for d in dag.inputs]
        return Binding(tuple(names) if varying is None else tuple(varying),
                       tuple(checked_sigmas(dag, sigmas).items())).checked(dag)

    def checked(self, dag: Dag) -> "Binding":
        """This binding, or an InputError naming what `dag` does not have."""
        names = {d.name for d in dag.inputs}
        unknown = sorted({*self.varying, *self.sigma_map()} - names)
        if unknown:
            params = ", ".join(d.name for d in dag.inputs) or "none"
            raise InputError(f"'{dag.entry}' has no parameter named {', '.join(unknown)} "
                             f"(its parameters: {params})")
        checked_sigmas(dag, self.sigma_map())
        return self

    def sigma_map(self) -> dict[str, tuple[float, ...]]:
        return dict(self.sigmas)

    def random_inputs(self) -> tuple[str, ...]:
        return tuple(name for name, lanes in self.sigmas if any(s > 0 for s in lanes))

    def with_varying(self, *names: str) -> "Binding":
        """The same random lanes, with `names` fed per point too (e.g. t, on tuning points)."""
        return Binding((*self.varying, *names), self.sigmas)

    def layout(self, dag: Dag) -> "Layout":
        return Layout.of(dag, self.varying)

    def key(self) -> str:
        sig = ";".join(f"{n}={','.join(map(repr, s))}" for n, s in self.sigmas)
        return f"varying={','.join(self.varying)}|sigma={sig}"


class Bound(NamedTuple):
    """A program with the binding its source gives it (a scene, a pixel shader's signature)."""

    dag: Dag
    binding: Binding


def checked_sigmas(dag: Dag, sigmas: Mapping[str, object]) -> dict[str, tuple[float, ...]]:
    """Sigmas by input name, each broadcast to its input's lanes; a CompileError for a name
    the entry does not have or a sigma that is negative or not finite."""
    out = {}
    params = {d.name: d for d in dag.inputs}
    for name, value in sigmas.items():
        if name not in params:
            raise CompileError([Diagnostic(f"'{dag.entry}' has no parameter '{name}' to give "
                                           "a sigma", None)])
        lanes = params[name].type.lanes
        vals = tuple(float(v) for v in np.broadcast_to(np.asarray(value, float), (lanes,)))
        if any(not math.isfinite(v) or v < 0 for v in vals):
            raise CompileError([Diagnostic(f"sigma of '{name}' must be finite and >= 0, got "
                                           f"{', '.join(map(str, vals))}", None)])
        out[name] = vals
    return out


def random_nodes(dag: Dag, sigmas: Sigmas) -> set[NodeId]:
    """The nodes that depend on a random input lane (sigma > 0), inputs included: what
    lowering smooths and what the genome gives genes to."""
    random: set[NodeId] = set()
    for nid, node in dag.nodes.items():
        if node.op == "input":
            name, lane = node.attrs
            lanes = sigmas.get(name, ())
            if lane < len(lanes) and lanes[lane] > 0:
                random.add(nid)
        elif any(a in random for a in node.args):
            random.add(nid)
    return random


@dataclass(frozen=True)
class Layout:
    """Which input lanes are varying (per point) and which uniform (per call), in order: the
    argument order of every backend's entry point."""

    varying: tuple[tuple[str, int], ...]
    uniform: tuple[tuple[str, int], ...]
    outputs: int

    @staticmethod
    def of(dag: Dag, varying_names) -> "Layout":
        names = set(varying_names)
        var, uni = [], []
        for d in dag.inputs:
            for lane in range(d.type.lanes):
                (var if d.name in names else uni).append((d.name, lane))
        return Layout(tuple(var), tuple(uni), len(dag.outputs))

    def pack(self, dag: Dag, values: Mapping[str, object], n: int | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
        """Values by input name (bind_values' forms) as the entry point's (varying (V, N),
        uniform (U,)) arrays. A uniform lane must hold one value for all points."""
        bound, n = bind_values(dag, values, n)
        var = np.stack([bound[key] for key in self.varying]) if self.varying else np.zeros((0, n))
        uni = np.empty(len(self.uniform))
        for k, key in enumerate(self.uniform):
            v = bound[key]
            if v.size and not np.all(v == v[0]):
                raise InputError(f"input '{key[0]}' is a per-call uniform here and needs one "
                                 "value for every point")
            uni[k] = v[0] if v.size else 0.0
        return var, uni


def bind_values(dag: Dag, values: Mapping[str, object], n: int | None = None
                ) -> tuple[dict[tuple[str, int], np.ndarray], int]:
    """Check and broadcast input values: a number or an array of N values per scalar input,
    a sequence of `lanes` numbers or a (lanes, N) array per vector input. Returns
    ({(name, lane): array (N,)}, N)."""
    missing = [d.name for d in dag.inputs if d.name not in values]
    if missing:
        raise InputError(f"no value for input(s) {', '.join(missing)} of '{dag.entry}'")
    unknown = sorted(set(values) - {d.name for d in dag.inputs})
    if unknown:
        names = ", ".join(d.name for d in dag.inputs) or "none"
        raise InputError(f"'{dag.entry}' has no parameter named {', '.join(unknown)} "
                         f"(its parameters: {names})")
    arrays = {}
    for d in dag.inputs:
        a = np.asarray(values[d.name], dtype=np.float64)
        lanes = d.type.lanes
        if lanes == 1 and a.ndim <= 1:
            a = a.reshape(1, -1)
        elif a.ndim == 1 and a.shape[0] == lanes:
            a = a.reshape(lanes, 1)
        if a.ndim != 2 or a.shape[0] != lanes:
            raise InputError(f"input '{d.name}' is a {d.type} and needs {lanes} value"
                             f"{'s' if lanes > 1 else ''}, got shape {np.shape(values[d.name])}")
        arrays[d.name] = a
    sizes = {a.shape[1] for a in arrays.values()} - {1}
    if len(sizes) > 1:
        raise InputError(f"inputs have different numbers of points: {sorted(sizes)}")
    n = n or (sizes.pop() if sizes else 1)
    out = {}
    for d in dag.inputs:
        a = np.broadcast_to(arrays[d.name], (d.type.lanes, n))
        for i in range(d.type.lanes):
            out[(d.name, i)] = np.ascontiguousarray(a[i])
    return out, n
