"""prune: drop nodes the outputs do not reach.

Assumes: `dag.nodes` is in topological order. Guarantees: the same outputs and inputs, the
same relative order of the kept nodes, spans only for kept nodes. Input nodes of declared
parameters are kept even when unused, so every parameter can be bound.
"""
from __future__ import annotations

from ..dag import Dag


def prune(dag: Dag) -> Dag:
    live = set(dag.outputs)
    for decl in dag.inputs:
        live.update(decl.lanes)
    for nid in reversed(list(dag.nodes)):
        if nid in live:
            live.update(dag.nodes[nid].args)
    nodes = {nid: n for nid, n in dag.nodes.items() if nid in live}
    spans = {nid: s for nid, s in dag.spans.items() if nid in live}
    keys = {n.attrs[0] for n in nodes.values() if n.op == "mc"}
    regions = {k: r for k, r in dag.regions.items() if k in keys}
    return Dag(nodes, dag.inputs, dag.outputs, dag.out_type, spans, dag.entry, dag.sources,
               regions)
