"""Monte-Carlo groups: which nodes are sampled together, and the region they become.

A group is a connected set of nodes with the same `mc(n)` choice, grown in topological order
and kept *convex* (no path leaves the group and comes back), so it can be evaluated as one
unit: draw n samples of each input from its mean and variance, run the group's ops on every
sample, and return each needed output's sample mean and variance.
"""
from __future__ import annotations

import hashlib

from ..dag import Dag, DagBuilder, NodeId


def mc_groups(dag: Dag, mc_n: dict[NodeId, int]) -> dict[NodeId, int]:
    """Assign a group index to every node with an mc(n) choice."""
    group: dict[NodeId, int] = {}
    members: dict[int, set[NodeId]] = {}
    exited: dict[NodeId, frozenset[int]] = {}  # groups reached through a non-member path
    grp_exited: dict[int, set[int]] = {}
    next_id = 0
    for nid, node in dag.nodes.items():
        through = set()
        for a in node.args:
            through |= exited.get(a, frozenset())
        n = mc_n.get(nid)
        if n is None:
            for a in node.args:
                if a in group:
                    through.add(group[a])
            exited[nid] = frozenset(through)
            continue
        cands = sorted({group[a] for a in node.args if a in group and mc_n.get(a) == n} - through)
        chosen = None
        for g in cands:
            if chosen is None:
                chosen = g
            elif chosen not in grp_exited[g] and g not in grp_exited[chosen]:
                for m in members.pop(g):  # merge g into chosen
                    group[m] = chosen
                    members[chosen].add(m)
                grp_exited[chosen] |= grp_exited.pop(g)
        if chosen is None:
            chosen, next_id = next_id, next_id + 1
            members[chosen] = set()
            grp_exited[chosen] = set()
        group[nid] = chosen
        members[chosen].add(nid)
        grp_exited[chosen] |= through
        outside = {group[a] for a in node.args if a in group and group[a] != chosen}
        exited[nid] = frozenset(through | outside)
    # Renumber densely in order of first appearance, for deterministic output.
    order: dict[int, int] = {}
    for nid in dag.nodes:
        if nid in group and group[nid] not in order:
            order[group[nid]] = len(order)
    return {nid: order[g] for nid, g in group.items()}


def build_region(dag: Dag, members: list[NodeId], needed: list[NodeId], random: set[NodeId]):
    """The group's body as a DAG over placeholder inputs: ("#in", j) for the j-th random
    external input (sampled from its mean and variance), ("#det", j) for a deterministic one
    (used as it is); constants are copied in, so they fold.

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
            args.append(b.input("#in" if a in random else "#det", j, src.kind))
        local[nid] = b.apply(node.op, args)
    outs = tuple(local[n] for n in needed)
    body = b.finish([], outs, None, "region", None)
    flags = "".join("r" if a in random else "d" for a in externals)
    key = hashlib.blake2b(("|".join(body.nodes) + "->" + ",".join(outs) + ":" + flags).encode(),
                          digest_size=8).hexdigest()
    return body, externals, flags, key
