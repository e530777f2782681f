"""The lines `--debug-nan` prints: how many points are NaN or infinite and the nodes that
produced them, first one first (eval, render and tune share them)."""
from __future__ import annotations

from typing import Callable

from .dag import Dag
from .nan_trace import Trace, source_op

SHOWN = 5  # origins listed; the rest are counted


def lines(tr: Trace, total: int, unit: str, where: Callable[[int], str] | None = None,
          backend_only: int = 0, source: Dag | None = None) -> list[str]:
    """`tr` traces the bad points (or all points); `total` points were evaluated. `where(i)`
    names the i-th traced point; `backend_only`: bad points the interpreter finds finite;
    `source`: the program a smoothed DAG came from (to name the source operation)."""
    bad = tr.bad_count + backend_only
    if not bad:
        return [f"debug-nan: no NaN or infinity in the output ({total} {unit})"]
    out = [f"debug-nan: {bad} of {total} {unit} ({100.0 * bad / total:.3g}%) are NaN or "
           f"infinite"]
    for i, o in enumerate(tr.origins[:SHOWN]):
        first = int(o.points.argmax())
        at = f"; first at {where(first)}" if where else ""
        lead = "first produced at" if i == 0 else "also at"
        out.append(f"debug-nan: {lead} {o.describe(source)}, at {o.count} {unit}{at}")
    if len(tr.origins) > SHOWN:
        out.append(f"debug-nan: and {len(tr.origins) - SHOWN} more nodes")
    if tr.unexplained:
        out.append(f"debug-nan: {tr.unexplained} {unit} have no single origin")
    if backend_only:
        out.append(f"debug-nan: {backend_only} {unit} are not finite in the C output but are "
                   f"in the interpreter: a bug in shd's C backend, please report it")
    return out


def summary(tr: Trace, unit: str, backend_only: int = 0, source: Dag | None = None) -> dict:
    """The same as JSON (tune writes it beside a variant's measurements)."""
    return {"bad": tr.bad_count + backend_only, "backend_only": backend_only,
            "origins": [{"node": o.node, "op": o.op, "at": str(o.span) if o.span else None,
                         "source_op": source_op(source, o.span) if source is not None else None,
                         "in_group": o.in_group, unit: o.count, "nan": o.nan, "inf": o.inf}
                        for o in tr.origins]}
