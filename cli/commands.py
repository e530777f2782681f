"""The check, dag and eval sub-commands."""
from __future__ import annotations

import json
import sys
import time
from importlib import metadata

import numpy as np

from shd_lang.compile import check_file, compile_file
from shd_lang.dag import Dag
from shd_lang.interp import evaluate
from shd_lang.types import BOOL

from .inputs import bind, fmt_number, json_number, parse_inputs


def version() -> str:
    try:
        return metadata.version("shd-smooth")
    except metadata.PackageNotFoundError:
        return "unknown"


def signature(dag: Dag) -> str:
    params = ", ".join(f"{d.type} {d.name}" for d in dag.inputs)
    return f"{dag.out_type} {dag.entry}({params})"


def cmd_check(args) -> int:
    start = time.perf_counter()
    dag, modules = check_file(args.file, args.entry)
    ms = (time.perf_counter() - start) * 1e3
    if dag is None:
        count = sum(1 for m in modules for i in m.items if type(i).__name__ == "Function")
        print(f"{args.file}: ok: library, {count} functions checked ({ms:.1f} ms)")
    else:
        print(f"{args.file}: ok: {signature(dag)}: {len(dag)} DAG nodes ({ms:.1f} ms)")
    return 0


def _arg_ref(index: dict[str, int], nid: str) -> str:
    return f"%{index[nid]}"


def cmd_dag(args) -> int:
    dag = compile_file(args.file, args.entry)
    index = {nid: i for i, nid in enumerate(dag.nodes)}
    counts = {"input": 0, "const": 0}
    for n in dag.nodes.values():
        if n.op in counts:
            counts[n.op] += 1
    print(f"# {signature(dag)} in {args.file}")
    print(f"# {len(dag)} nodes: {counts['input']} inputs, {counts['const']} constants, "
          f"{len(dag) - counts['input'] - counts['const']} ops")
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
        print(f"%{index[nid]:<5} {'bool ' if n.kind == 'b' else 'float'} {text:<40} "
              f"{where:<9} {nid}")
    outs = ", ".join(_arg_ref(index, o) for o in dag.outputs)
    print(f"output {dag.out_type}({outs})")
    return 0


def format_value(dag: Dag, lanes: np.ndarray) -> str:
    if dag.out_type == BOOL:
        return "true" if lanes[0] != 0 else "false"
    text = [fmt_number(x) for x in lanes]
    if len(text) == 1:
        return text[0]
    return f"{dag.out_type}({', '.join(text)})"


def cmd_eval(args) -> int:
    dag = compile_file(args.file, args.entry)
    values = bind(dag, parse_inputs(args.input))
    out = evaluate(dag, values)[:, 0]
    for i, x in enumerate(out):
        if np.isnan(x):
            print(f"{args.file}: warning: output lane {i} of '{dag.entry}' is NaN",
                  file=sys.stderr)
    if args.json:
        print(json.dumps({"type": str(dag.out_type), "mean": [json_number(x) for x in out],
                          "variance": [0.0] * len(out)}))
    else:
        print(format_value(dag, out))
    return 0
