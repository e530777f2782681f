"""ad: forward-mode automatic differentiation of a DAG w.r.t. its random input lanes.

Assumes: `b` already holds the DAG's nodes (so F(b, nid) is the node's value at the input
means). Guarantees: for each node up to `upto` (in topological order), a tuple with one
entry per random lane: an F node for the partial derivative, or the float 0.0 where it is
structurally zero. Derivatives come from each op's row (`Op.d`); non-differentiable ops
(step, floor, comparisons) have derivative 0 almost everywhere.
"""
from __future__ import annotations

from ..dag import Dag, DagBuilder, NodeId
from ..frag import F, add, mul
from ..ops import OPS




def gradients(dag: Dag, b: DagBuilder, lanes: list[tuple[str, int, float]], upto: NodeId,
              known: dict[NodeId, tuple]) -> dict[NodeId, tuple]:
    index = {(name, lane): k for k, (name, lane, _) in enumerate(lanes)}
    zero = (0.0,) * len(lanes)
    out: dict[NodeId, tuple] = {}

    def grad_of(nid):
        return known[nid] if nid in known else out[nid]

    for nid, node in dag.nodes.items():
        if nid not in known:
            if node.op == "const":
                g = zero
            elif node.op == "input":
                k = index.get(node.attrs)
                g = zero if k is None else tuple(1.0 if i == k else 0.0 for i in range(len(lanes)))
            else:
                arg_grads = [grad_of(a) for a in node.args]
                g = zero
                if any(x != 0.0 or not isinstance(x, float) for ag in arg_grads for x in ag):
                    args = [F(b, a) for a in node.args]
                    result = F(b, nid)
                    acc = list(zero)
                    for i, ag in enumerate(arg_grads):
                        if all(isinstance(x, float) and x == 0.0 for x in ag):
                            continue
                        d = OPS[node.op].d(i, args, result)
                        for k in range(len(lanes)):
                            acc[k] = add(acc[k], mul(d, ag[k]))
                    g = tuple(acc)
            out[nid] = g
        if nid == upto:
            break
    return out
