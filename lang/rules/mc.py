"""Monte-Carlo groups: which nodes are sampled together, and the region they become.

A group is a connected set of nodes with the same `mc(n)` choice, grown in topological order
and kept *convex* (no path leaves the group and comes back), so it can be evaluated as one
unit: draw n samples of each input from its mean and variance, run the group's ops on every
sample, and return each needed output's sample mean and variance.
"""
from __future__ import annotations

import hashlib
import math
from typing import Mapping

from ..dag import Dag, DagBuilder, NodeId


def mc_groups(dag: Dag, mc_n: dict[NodeId, int]) -> dict[NodeId, int]:
    """Assign a group index to every node with an mc(n) choice.

    Every node outside the groups is its own unit; the graph of units (each group contracted
    to one unit) must stay acyclic, or the groups could not be evaluated in any order. So
    each unit keeps the set of units it depends on, transitively (a bitset: a Python int), and
    a node joins (or merges) a group only when none of its other inputs depends on that group.
    Convexity of every single group is not enough: two groups can each be convex and still
    depend on each other through different members.
    """
    order = {nid: i for i, nid in enumerate(dag.nodes)}
    unit: dict[NodeId, int] = {}  # node -> unit id (its own index, or a group id)
    reach: dict[int, int] = {}  # unit -> bitset of the units it depends on, transitively
    members: dict[int, list[NodeId]] = {}
    group_n: dict[int, int] = {}
    next_group = len(order)
    for nid, node in dag.nodes.items():
        deps = {unit[a] for a in node.args}
        n = mc_n.get(nid)
        chosen = None
        if n is not None:
            def blocked(g: int) -> bool:  # another input depends on g: joining g makes a cycle
                return any(d != g and (reach[d] >> g) & 1 for d in deps)

            for g in sorted(d for d in deps if group_n.get(d) == n and not blocked(d)):
                if chosen is None:
                    chosen = g
                elif not (reach[g] >> chosen) & 1 and not (reach[chosen] >> g) & 1:
                    _merge(g, chosen, unit, reach, members)
                    deps = {chosen if d == g else d for d in deps}
            if chosen is None:
                chosen, next_group = next_group, next_group + 1
                members[chosen], group_n[chosen], reach[chosen] = [], n, 0
            members[chosen].append(nid)
            u = chosen
        else:
            u = order[nid]
            reach[u] = 0
        unit[nid] = u
        new = 0
        for d in deps:
            if d != u:
                new |= reach[d] | (1 << d)
        if new & ~reach[u]:
            reach[u] |= new
            if u in members:  # everything that depends on the group now depends on more
                for w, r in reach.items():
                    if (r >> u) & 1:
                        reach[w] = r | reach[u]
    group = {nid: unit[nid] for nid in mc_n if nid in unit and unit[nid] in members}
    # Renumber densely in order of first appearance, for deterministic output.
    dense: dict[int, int] = {}
    for nid in dag.nodes:
        if nid in group and group[nid] not in dense:
            dense[group[nid]] = len(dense)
    return {nid: dense[g] for nid, g in group.items()}


def _merge(g: int, into: int, unit: dict, reach: dict, members: dict) -> None:
    """Merge group g into group `into`: one unit, depending on what either depended on."""
    for m in members.pop(g):
        unit[m] = into
        members[into].append(m)
    reach[into] |= reach.pop(g)
    bit, into_bit = 1 << g, 1 << into
    for w, r in reach.items():
        if r & (bit | into_bit):
            reach[w] = (r & ~bit) | into_bit | reach[into]


def build_region(dag: Dag, members: list[NodeId], needed: list[NodeId], random: set[NodeId],
                 ranges: Mapping[NodeId, tuple[float, float]] | None = None):
    """The group's body as a DAG over placeholder inputs: ("#in", j) for the j-th random
    external input (sampled from its mean and variance, then clamped to the node's static
    range in `ranges`: a sample of a square is never negative, so a sqrt of a sum of squares
    is not NaN), ("#det", j) for a deterministic one (used as it is); constants are copied in,
    so they fold.

    Returns (body, external input ids in order, their random flags, region key)."""
    b = DagBuilder()
    local: dict[NodeId, NodeId] = {}
    externals: list[NodeId] = []
    inside = set(members)
    for nid in members:  # members are in topological order
        node = dag.nodes[nid]
        args = []
        for a in node.args:
            if a in inside:
                args.append(local[a])
                continue
            src = dag.nodes[a]
            if src.op == "const":
                args.append(b.const(src.value, src.kind))
                continue
            if a not in externals:
                externals.append(a)
            j = externals.index(a)
            x = b.input("#in" if a in random else "#det", j, src.kind)
            lo, hi = (ranges or {}).get(a, (-math.inf, math.inf))
            if a in random and src.kind == "f":
                if lo > -math.inf:
                    x = b.apply("max", [x, b.const(lo, "f")])
                if hi < math.inf:
                    x = b.apply("min", [x, b.const(hi, "f")])
            args.append(x)
        local[nid] = b.apply(node.op, args, dag.spans.get(nid))  # spans: for --debug-nan
    outs = tuple(local[n] for n in needed)
    body = b.finish([], outs, None, "region", None)
    flags = "".join("r" if a in random else "d" for a in externals)
    key = hashlib.blake2b(("|".join(body.nodes) + "->" + ",".join(outs) + ":" + flags).encode(),
                          digest_size=8).hexdigest()
    return body, externals, flags, key
