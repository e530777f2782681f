"""Listing a DAG as `shd dag` and the REPL's :dag print it: one numbered node a line."""
from __future__ import annotations

from shd_lang.dag import Dag

from .inputs import fmt_number


def signature(dag: Dag) -> str:
    params = ", ".join(f"{d.type} {d.name}" for d in dag.inputs)
    return f"{dag.out_type} {dag.entry}({params})"


def _arg_ref(index: dict[str, int], nid: str) -> str:
    return f"%{index[nid]}"


def dag_lines(dag: Dag, title: str) -> list[str]:
    """A DAG listing: one numbered node a line, its op, arguments and source position."""
    index = {nid: i for i, nid in enumerate(dag.nodes)}
    counts = {"input": 0, "const": 0}
    for n in dag.nodes.values():
        if n.op in counts:
            counts[n.op] += 1
    lines = [f"# {title}",
             f"# {len(dag)} nodes: {counts['input']} inputs, {counts['const']} constants, "
             f"{len(dag) - counts['input'] - counts['const']} ops"]
    for nid, n in dag.nodes.items():
        if n.op == "const":
            v = n.value
            text = f"const {('true' if v else 'false') if n.kind == 'b' else fmt_number(v)}"
        elif n.op == "input":
            text = f"input {n.attrs[0]}[{n.attrs[1]}]"
        else:
            text = n.op + " " + ", ".join(_arg_ref(index, a) for a in n.args)
        span = dag.spans.get(nid)
        where = f"{span.line}:{span.col}" if span else ""
        lines.append(f"%{index[nid]:<5} {'bool ' if n.kind == 'b' else 'float'} {text:<40} "
                     f"{where:<9} {nid}")
    outs = ", ".join(_arg_ref(index, o) for o in dag.outputs)
    lines.append(f"output {dag.out_type}({outs})")
    return lines
