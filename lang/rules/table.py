"""The per-op rule table, generated from the registry (README and `shd rules` show it)."""
from __future__ import annotations

from . import registry

COLUMNS = ["exact", "gaussian", "dorn", "box", "tent", "truncated", registry.MC]  # README order


def rules_table() -> str:
    lines = ["| op | " + " | ".join(COLUMNS) + " |", "|---|" + "---|" * len(COLUMNS)]
    for op in registry.LANGUAGE_OPS:
        cells = []
        for name in COLUMNS:
            rdef = registry.get(op, name)
            if rdef is None:
                cells.append("")
            elif name != registry.MC and rdef.params:
                cells.append("yes (" + ", ".join(rdef.params) + ")")
            else:
                cells.append("yes")
        lines.append(f"| {op} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(f"Parameters: rho = {' | '.join(registry.RHO)} (the correlation of two random "
                 "operands; exact defaults to affine, the others to zero); mc:N with N in "
                 + ", ".join(registry.MC_SIZES) + ".")
    return "\n".join(lines)
