"""Where a NaN or an infinity comes from (`--debug-nan`): the node that produced it.

The DAG is run by the reference interpreter at the points whose output is not finite, and
each such output value is traced back through the arguments that are not finite at that
point until it reaches a node whose arguments are all finite there: that node produced it
(an `origin`). `select` follows only the branch it chose. A Monte-Carlo group is traced into
its body at the same samples the group draws, so an origin is a source operation even in a
supersampled or mc-smoothed program. Points are traced in chunks, so memory stays bounded.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .dag import Dag, NodeId
from .diagnostics import Span
from .binding import bind_values
from .interp import mc_bindings, run_nodes
from .ops import OPS

CHUNK = 4096  # points traced at once (a Monte-Carlo body runs samples x as many)


@dataclass
class Origin:
    node: NodeId
    op: str
    span: Span | None
    points: np.ndarray  # bool (n,): the points whose bad output this node produced
    nan: int = 0  # of those points, how many it made NaN and how many infinite
    inf: int = 0
    in_group: bool = False  # inside a Monte-Carlo group's body

    @property
    def count(self) -> int:
        return int(self.points.sum())

    def describe(self, source: Dag | None = None) -> str:
        """'FILE:LINE:COL: OP produced NaN'; with the program `source` the DAG was smoothed
        from, a smoothed node also names the source operation at its location."""
        where = str(self.span) if self.span else "(no source location)"
        what = "NaN" if self.nan >= self.inf else "infinity"
        if self.nan and self.inf:
            what = "NaN and infinity"
        op = {"input": "an input", "const": "a constant"}.get(self.op, self.op)
        group = " (inside a Monte-Carlo group)" if self.in_group else ""
        made = source_op(source, self.span) if source is not None else None
        if made and made != self.op:
            op = f"{op} (smoothing {made})"
        return f"{where}: {op}{group} produced {what}"


def source_op(source: Dag, span: Span | None) -> str | None:
    """The operation of `source` at `span` (None if there is none)."""
    if span is None:
        return None
    for d in _dags(source):
        for nid, sp in d.spans.items():
            if sp == span and d.nodes[nid].op not in ("const", "input"):
                return d.nodes[nid].op
    return None


@dataclass
class Trace:
    n: int  # points traced
    bad: np.ndarray  # bool (n,): some output lane is NaN or infinite
    origins: list[Origin] = field(default_factory=list)  # first one first (evaluation order)

    @property
    def bad_count(self) -> int:
        return int(self.bad.sum())

    @property
    def unexplained(self) -> int:
        """Bad points no origin accounts for (0 unless the interpreter disagrees)."""
        covered = np.zeros(self.n, bool)
        for o in self.origins:
            covered |= o.points
        return int((self.bad & ~covered).sum())


def trace(dag: Dag, inputs: Mapping[str, object], n: int | None = None,
          point_index: np.ndarray | None = None) -> Trace:
    """Trace the bad outputs of `dag` at the given points. `point_index` gives each point's
    index in the full frame or batch (a Monte-Carlo group's random stream depends on it),
    when the points are a subset; by default 0..n-1."""
    bound, n = bind_values(dag, inputs, n)
    index = np.arange(n, dtype=np.float64) if point_index is None \
        else np.asarray(point_index, dtype=np.float64)
    found: dict[NodeId, Origin] = {}
    rank: dict[NodeId, tuple] = {}
    bad = np.zeros(n, bool)
    for lo in range(0, n, CHUNK):
        hi = min(n, lo + CHUNK)
        part = {k: v[lo:hi] for k, v in bound.items()}
        part[("#point", 0)] = index[lo:hi]
        values = run_nodes(dag, part, hi - lo)
        outs = [_finite(values[o], hi - lo) for o in dag.outputs]
        chunk_bad = ~np.logical_and.reduce(outs) if outs else np.zeros(hi - lo, bool)
        bad[lo:hi] = chunk_bad
        if chunk_bad.any():
            blame = {}
            for o, ok in zip(dag.outputs, outs):
                blame[o] = blame.get(o, np.zeros(hi - lo, bool)) | ~ok
            for nid, pts, nan, inf, where in _blame(dag, values, blame, hi - lo):
                o = found.get(nid)
                if o is None:
                    o = found[nid] = Origin(nid, _node_op(dag, nid), _span(dag, nid),
                                            np.zeros(n, bool), in_group=len(where) > 1)
                    rank[nid] = where
                o.points[lo:hi] |= pts
                o.nan += nan
                o.inf += inf
    origins = sorted(found.values(), key=lambda o: rank[o.node])
    return Trace(n, bad, origins)


def _finite(v, n: int) -> np.ndarray:
    return np.broadcast_to(np.isfinite(v), (n,))


def _node_op(dag: Dag, nid: NodeId) -> str:
    for d in _dags(dag):
        if nid in d.nodes:
            return d.nodes[nid].op
    return "?"


def _span(dag: Dag, nid: NodeId) -> Span | None:
    for d in _dags(dag):
        if nid in d.spans:
            return d.spans[nid]
    return None


def _dags(dag: Dag):
    yield dag
    for body in dag.regions.values():
        yield from _dags(body)


def _blame(dag: Dag, values: dict, blame: dict, n: int, at: tuple = ()):
    """Walk bad values back to the nodes that produced them: yields (node id, points, NaN
    count, infinity count, rank) per origin; the rank orders origins by evaluation (a group's
    body nodes at their group's place)."""
    order = {nid: i for i, nid in enumerate(dag.nodes)}
    for nid in reversed(list(dag.nodes)):
        m = blame.pop(nid, None)
        if m is None or not m.any():
            continue
        node = dag.nodes[nid]
        if OPS[node.op].moment:
            g = node.args[0]
            blame[g] = blame.get(g, np.zeros(n, bool)) | m
            continue
        if node.op == "select":
            c = np.broadcast_to(values[node.args[0]], (n,))
            chosen = [(node.args[1], c != 0), (node.args[2], c == 0)]
            if not np.isfinite(c[m]).all():
                chosen.append((node.args[0], np.ones(n, bool)))
            args = [(a, m & w) for a, w in chosen]
        else:
            args = [(a, m) for a in node.args]
        origin = m.copy()
        for a, within in args:
            bad_a = ~_finite(values[a], n)
            hit = within & bad_a
            if hit.any():
                blame[a] = blame.get(a, np.zeros(n, bool)) | hit
            origin &= ~hit
        if not origin.any():
            continue
        if OPS[node.op].group:
            yield from _blame_group(dag, nid, values, origin, n, at + (order[nid],))
            continue
        nan = int(np.isnan(np.broadcast_to(values[nid], (n,))[origin]).sum())
        yield nid, origin, nan, int(origin.sum()) - nan, at + (order[nid],)


def _blame_group(dag: Dag, nid: NodeId, values: dict, points: np.ndarray, n: int, at: tuple):
    """A group whose inputs are finite but whose statistics are not: trace its body at the
    same draws, for the given points, and map the body's origins back to the points."""
    node = dag.nodes[nid]
    idx = np.flatnonzero(points)
    args = [np.broadcast_to(values[a], (n,))[idx] for a in node.args]
    body, bound, samples = mc_bindings(dag, node, args)
    k = len(idx) * samples
    vals = run_nodes(body, bound, k)
    blame = {}
    for o in body.outputs:
        bad = ~_finite(vals[o], k)
        blame[o] = blame.get(o, np.zeros(k, bool)) | bad
    explained = np.zeros(n, bool)
    for inner, pts, nan, inf, where in _blame(body, vals, blame, k, at):
        per_point = pts.reshape(len(idx), samples).any(axis=1)
        full = np.zeros(n, bool)
        full[idx[per_point]] = True
        explained |= full
        # the counts are of points, like everywhere: a point counts once per origin
        frac_nan = nan / max(1, nan + inf)
        c = int(per_point.sum())
        yield inner, full, round(c * frac_nan), c - round(c * frac_nan), where
    rest = points & ~explained  # e.g. a variance that overflows from finite samples
    if rest.any():
        yield nid, rest, 0, int(rest.sum()), at
