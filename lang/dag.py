"""The typed scalar DAG: interned nodes with structural ids.

A node's id is a hash of its op, attributes and argument ids, so equal subexpressions get
the same id (hash-consing is the common-subexpression elimination), and ids do not change
when whitespace or comments are edited. Spans live in a side table beside the nodes and
never enter an id. Nodes are stored in creation order, which is a topological order:
every node is created after its arguments.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

from .diagnostics import InternalError, SourceMap, Span
from .ops import OPS
from .passes.fold import fold
from .types import Type

NodeId = str


@dataclass(frozen=True)
class Node:
    op: str
    args: tuple[NodeId, ...]
    kind: str  # "f" (float lane) or "b" (bool lane, 0.0/1.0)
    attrs: tuple = ()  # const: (value,); input: (name, lane)

    @property
    def value(self) -> float:
        if self.op != "const":
            raise InternalError(f"value of a non-constant {self.op} node")
        return self.attrs[0]


def node_key(op: str, args: tuple[NodeId, ...], kind: str, attrs: tuple) -> NodeId:
    parts = [op, kind]
    for a in attrs:
        parts.append(a.hex() if isinstance(a, float) else repr(a))
    text = "|".join(parts) + "(" + ",".join(args) + ")"
    return hashlib.blake2b(text.encode(), digest_size=8).hexdigest()


@dataclass(frozen=True)
class InputDecl:
    name: str
    type: Type
    lanes: tuple[NodeId, ...]
    span: Span | None = None


@dataclass
class Dag:
    """A whole program: nodes in topological order, its inputs and its output lanes."""

    nodes: dict[NodeId, Node]
    inputs: tuple[InputDecl, ...]
    outputs: tuple[NodeId, ...]
    out_type: Type
    spans: dict[NodeId, Span] = field(default_factory=dict)
    entry: str = "main"
    sources: SourceMap | None = None
    regions: dict[str, "Dag"] = field(default_factory=dict)  # bodies of mc nodes, by key

    def __len__(self) -> int:
        return len(self.nodes)

    def order(self) -> list[NodeId]:
        return list(self.nodes)

    def input(self, name: str) -> InputDecl:
        for decl in self.inputs:
            if decl.name == name:
                return decl
        raise KeyError(name)


class DagBuilder:
    """Creates interned nodes, folding constants and simplifying as it goes."""

    def __init__(self):
        self.nodes: dict[NodeId, Node] = {}
        self.spans: dict[NodeId, Span] = {}
        self.default_span: Span | None = None  # for nodes built without a span of their own
        # (op, args, kind) -> id of the nodes without attributes built so far: hashing the
        # tuple is much cheaper than node_key's text and digest, and gives the same id (a
        # key with attributes could hold -0.0 or NaN, which tuples compare as 0.0 or never).
        self._ids: dict[tuple, NodeId] = {}

    def add(self, node: Node, span: Span | None = None) -> NodeId:
        """`node` (already built, e.g. copied from another DAG) as this DAG's node: its
        structural id, the existing node's if an equal one is there."""
        if node.attrs:
            nid = node_key(node.op, node.args, node.kind, node.attrs)
        else:
            key = (node.op, node.args, node.kind)
            nid = self._ids.get(key)
            if nid is None:
                nid = self._ids[key] = node_key(node.op, node.args, node.kind, ())
        if nid not in self.nodes:
            self.nodes[nid] = node
            span = span or self.default_span
            if span is not None:
                self.spans[nid] = span
        return nid

    def const(self, value: float | bool, kind: str = "f", span: Span | None = None) -> NodeId:
        return self.add(Node("const", (), kind, (float(value),)), span)

    def input(self, name: str, lane: int, kind: str = "f", span: Span | None = None) -> NodeId:
        return self.add(Node("input", (), kind, (name, lane)), span)

    def node(self, nid: NodeId) -> Node:
        return self.nodes[nid]

    def is_const(self, nid: NodeId) -> bool:
        return self.nodes[nid].op == "const"

    def apply(self, opname: str, args: tuple[NodeId, ...] | list[NodeId],
              span: Span | None = None) -> NodeId:
        args = tuple(args)
        row = OPS[opname]
        if len(args) != row.arity:
            raise InternalError(f"{opname} takes {row.arity} arguments, got {len(args)}")
        folded = fold(self, opname, args, span)
        if folded is not None:
            return folded
        kinds = [self.nodes[a].kind for a in args]
        for want, got in zip(row.args, kinds):
            # A float where a bool is expected means "!= 0": smoothed programs carry bools
            # as probabilities. The type checker never lets a user program do either.
            if want == "f" and got == "b":
                raise InternalError(f"{opname}: argument kind {got}, expected {want}")
        kind = kinds[1] if row.result == "T" else row.result
        return self.add(Node(opname, args, kind), span)

    def finish(self, inputs, outputs, out_type, entry, sources, regions=None) -> Dag:
        """The DAG of `outputs`, pruned (see `prune`)."""
        dag = Dag(dict(self.nodes), tuple(inputs), tuple(outputs), out_type,
                  dict(self.spans), entry, sources, dict(regions or {}))
        return prune(dag)


def prune(dag: Dag) -> Dag:
    """Drop nodes the outputs do not reach. Assumes: `dag.nodes` is in topological order.
    Guarantees: the same outputs and inputs, the same relative order of the kept nodes,
    spans only for kept nodes, regions only of kept groups. Input nodes of declared
    parameters are kept even when unused, so every parameter can be bound."""
    live = set(dag.outputs)
    for decl in dag.inputs:
        live.update(decl.lanes)
    for nid in reversed(list(dag.nodes)):
        if nid in live:
            live.update(dag.nodes[nid].args)
    nodes = {nid: n for nid, n in dag.nodes.items() if nid in live}
    spans = {nid: s for nid, s in dag.spans.items() if nid in live}
    keys = {n.attrs[0] for n in nodes.values() if OPS[n.op].group}
    regions = {k: r for k, r in dag.regions.items() if k in keys}
    return Dag(nodes, dag.inputs, dag.outputs, dag.out_type, spans, dag.entry, dag.sources,
               regions)
