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

from .. import intervals as I
from ..dag import Dag, DagBuilder, Node, NodeId
from ..frag import F, clip
from ..ops import OPS
from ..passes.ranges import arithmetic_range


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


def _keep_range(b: DagBuilder, x: NodeId, want: I.Interval, have: I.Interval) -> NodeId:
    """x clamped to the bounds of `want` that are tighter than `have`."""
    lo, hi = want
    return clip(F(b, x), lo if lo > have[0] else -math.inf, hi if hi < have[1] else math.inf).id


def build_region(dag: Dag, members: list[NodeId], needed: list[NodeId], random: set[NodeId],
                 ranges: Mapping[NodeId, tuple[float, float]] | None = None):
    """The group's body as a DAG over placeholder inputs: ("#in", j) for the j-th random
    external input (sampled from its mean and variance), ("#det", j) for a deterministic one
    (used as it is); constants are copied in, so they fold.

    The inputs are sampled each from its own marginal, so jointly they can be what the
    program never computes (a dot product of a reflected vector's sampled components far above
    the vector's length; a sampled square below 0). With `ranges` (each node's static
    interval), a sampled input is clamped to its node's range, and so is a member whose range
    is tighter than interval arithmetic gives from its arguments' ranges (what normalize,
    Cauchy-Schwarz, reflection and rotation imply, lang/passes/ranges.py): the body's values
    stay where the program's can be, and a pow(max(R.V, 0), 50) of them stays finite. A group
    whose random inputs are all the program's own inputs (supersampling) samples them
    jointly: its members need no clamp and get none.

    Returns (body, external input ids in order, their random flags, region key)."""
    b = DagBuilder()
    local: dict[NodeId, NodeId] = {}
    externals: list[NodeId] = []
    inside = set(members)
    # samples of the program's own inputs are jointly what the program sees: nothing to keep
    joint = all(dag.nodes[a].op == "input" for m in members for a in dag.nodes[m].args
                if a not in inside and a in random)
    for nid in members:  # members are in topological order (see the doc on ranges)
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
            if a in random and src.kind == "f" and ranges:
                x = _keep_range(b, x, ranges[a], I.ALL)
            args.append(x)
        if node.attrs:  # a Monte-Carlo group or its moment (a presampled body: lang/presample.py)
            x = b.add(Node(node.op, tuple(args), node.kind, node.attrs), dag.spans.get(nid))
        else:
            x = b.apply(node.op, args, dag.spans.get(nid))  # spans: for --debug-nan
        if ranges and not joint and node.kind == "f":
            x = _keep_range(b, x, ranges[nid], arithmetic_range(node, ranges))
        local[nid] = x
    outs = tuple(local[n] for n in needed)
    nested = {node.attrs[0]: dag.regions[node.attrs[0]] for node in (dag.nodes[m] for m in members)
              if OPS[node.op].group}
    body = b.finish([], outs, None, "region", None, nested)
    flags = "".join("r" if a in random else "d" for a in externals)
    key = hashlib.blake2b(("|".join(body.nodes) + "->" + ",".join(outs) + ":" + flags).encode(),
                          digest_size=8).hexdigest()
    return body, externals, flags, key
