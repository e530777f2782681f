"""ad: forward-mode automatic differentiation of a DAG w.r.t. its random input lanes.

Assumes: `b` already holds the DAG's nodes (so F(b, nid) is the node's value at the input
means). Guarantees: for `upto` and every node it depends on that `known` does not have, a
tuple with one entry per random lane: an F node for the partial derivative, or the float
0.0 where it is structurally zero. Only that cone is visited, so asking for the gradients of
every node of a DAG in turn costs time linear in its size (walking the whole topological
prefix each time made `exact` and `rho=affine` quadratic: 12 s on a 10,000-node DAG).
Derivatives come from each op's row (`Op.d`); non-differentiable ops (step, floor,
comparisons) have derivative 0 almost everywhere.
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

    stack: list[tuple[NodeId, bool]] = [(upto, False)]  # iterative post-order
    while stack:
        nid, args_done = stack.pop()
        if nid in known or nid in out:
            continue
        node = dag.nodes[nid]
        if not args_done:
            stack.append((nid, True))
            stack.extend((a, False) for a in reversed(node.args) if a not in known and a not in out)
            continue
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
    return out
