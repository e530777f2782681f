"""How often each rule family appears on a frontier, in the shape of the paper's Table 2
(docs/benchmark.md#where-the-numbers-are): shares of the approximable nodes per family, pooled over the whole
frontier and for its fastest, median and slowest variants, and the pooled ρ-mode shares at
the nodes where ρ matters (binary + − × ÷).

A variant is a dict with "genes" {"exact", "dorn", "gaussian", "mc"} and "rho" {"zero",
"affine", "sampled"} (node counts) and "frame_ms" (the reported frame time, used only to order
the variants; one without a finite time takes part in the pooled rows only)."""
from __future__ import annotations

import html
import math

# Gene keys, and the column order and headings of the paper's Table 2.
FAMILIES = ("dorn", "gaussian", "mc", "exact")
FAMILY_HEADINGS = {"dorn": "Dorn", "gaussian": "adaptive Gaussian", "mc": "Monte Carlo",
                   "exact": "none"}
RHO_MODES = ("zero", "affine", "sampled")
RHO_HEADINGS = {"zero": "ρ = 0", "sampled": "constant ρ (sampled)", "affine": "affine ρ"}
RHO_ORDER = ("zero", "sampled", "affine")  # the order of the paper's claim: 87% / 4% / 6%

PICKED = ("fastest", "median", "slowest")
ROW_HEADINGS = {"star": None, "whole": "whole frontier (pooled)", "fastest": "fastest variant",
                "median": "median variant", "slowest": "slowest variant"}
ROWS = ("star", "whole", "fastest", "median", "slowest")


def shares(counts: dict | None, keys: tuple[str, ...]) -> dict[str, float]:
    """Fractions of `counts` over `keys`, summing to 1; all 0 when the counts are (all) zero.
    A missing or null count is 0."""
    counts = counts or {}
    values = {k: _count(counts.get(k)) for k in keys}
    total = sum(values.values())
    if total == 0:
        return {k: 0.0 for k in keys}
    return {k: values[k] / total for k in keys}


def gene_shares(variant: dict) -> dict[str, float]:
    """The rule-family shares of one variant."""
    return shares(variant.get("genes"), FAMILIES)


def rule_usage(variants: list[dict]) -> dict:
    """Table 2 for one frontier.

    Returns {"whole", "fastest", "median", "slowest": family shares; "rho": pooled ρ shares;
    "count": the number of variants; "picked": the labels of the fastest, median and slowest
    variants (None when no variant has a finite frame time)}. The median is the lower median
    for an even count; ties in frame time keep the given order."""
    pooled = {k: 0 for k in FAMILIES}
    rho = {k: 0 for k in RHO_MODES}
    for v in variants:
        genes = v.get("genes") or {}
        for k in FAMILIES:
            pooled[k] += _count(genes.get(k))
        modes = v.get("rho") or {}
        for k in RHO_MODES:
            rho[k] += _count(modes.get(k))

    timed = sorted((v for v in variants if _finite(v.get("frame_ms"))),
                   key=lambda v: float(v["frame_ms"]))  # sorted() is stable: ties keep order
    chosen: dict[str, dict | None] = {"fastest": None, "median": None, "slowest": None}
    if timed:
        chosen = {"fastest": timed[0], "median": timed[(len(timed) - 1) // 2],
                  "slowest": timed[-1]}

    usage: dict = {"whole": shares(pooled, FAMILIES)}
    for name in PICKED:
        v = chosen[name]
        usage[name] = gene_shares(v) if v is not None else shares({}, FAMILIES)
    usage["rho"] = shares(rho, RHO_MODES)
    usage["count"] = len(variants)
    usage["picked"] = {name: chosen[name].get("label") if chosen[name] is not None else None
                       for name in PICKED}
    return usage


def percent(share: float) -> str:
    """A share as a whole-number percentage, halves rounded up: 0.125 → '13%'."""
    return f"{math.floor(share * 100.0 + 0.5):d}%"


def _row_heading(usage: dict, row: str) -> str:
    picked = usage.get("picked") or {}
    if row == "star":
        return str(usage.get("star_heading") or "headline variant")
    heading = ROW_HEADINGS[row]
    if row in PICKED and picked.get(row) is not None:
        heading += f" ({picked[row]})"
    return heading


def _cells(values: dict | None, keys: tuple[str, ...]) -> list[str]:
    """Percentages, or dashes for a row with nothing in it (no genes, no variant)."""
    values = values or {}
    if not any(_finite(values.get(k)) and values.get(k) > 0 for k in keys):
        return ["—"] * len(keys)
    return [percent(float(values.get(k) or 0.0)) for k in keys]


def _rows(usage: dict) -> list[tuple[str, list[str]]]:
    return [(_row_heading(usage, row), _cells(usage[row], FAMILIES))
            for row in ROWS if row in usage]


def usage_table_html(usage: dict, caption: str | None = None) -> str:
    """Two HTML tables: the rule-family shares in Table 2's column order (Dorn, adaptive
    Gaussian, Monte Carlo, none), and the pooled ρ shares. An optional "star" entry in `usage`
    (shares of a headline variant, heading in "star_heading") becomes the first row."""
    esc = html.escape
    out = ['<table class="usage">']
    if caption:
        out.append(f"<caption>{esc(caption)}</caption>")
    out.append("<thead><tr><th></th>"
               + "".join(f"<th>{esc(FAMILY_HEADINGS[k])}</th>" for k in FAMILIES)
               + "</tr></thead><tbody>")
    for heading, cells in _rows(usage):
        out.append(f"<tr><th>{esc(heading)}</th>"
                   + "".join(f"<td>{esc(c)}</td>" for c in cells) + "</tr>")
    out.append("</tbody></table>")
    out.append('<table class="usage rho"><thead><tr><th></th>'
               + "".join(f"<th>{esc(RHO_HEADINGS[k])}</th>" for k in RHO_ORDER)
               + "</tr></thead><tbody>")
    out.append("<tr><th>nodes where ρ matters (pooled)</th>"
               + "".join(f"<td>{esc(c)}</td>" for c in _cells(usage.get("rho"), RHO_ORDER))
               + "</tr></tbody></table>")
    return "\n".join(out)


def usage_table_markdown(usage: dict) -> str:
    """The same two tables as Markdown."""
    lines = ["| | " + " | ".join(FAMILY_HEADINGS[k] for k in FAMILIES) + " |",
             "|---" * (len(FAMILIES) + 1) + "|"]
    for heading, cells in _rows(usage):
        lines.append(f"| {_md(heading)} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("| | " + " | ".join(RHO_HEADINGS[k] for k in RHO_ORDER) + " |")
    lines.append("|---" * (len(RHO_ORDER) + 1) + "|")
    lines.append("| nodes where ρ matters (pooled) | "
                 + " | ".join(_cells(usage.get("rho"), RHO_ORDER)) + " |")
    return "\n".join(lines) + "\n"


def _md(text: str) -> str:
    return text.replace("|", "\\|")


def _count(x) -> int:
    if x is None:
        return 0
    n = int(x)
    if n < 0:
        raise ValueError(f"a rule count cannot be negative: {x}")
    return n


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
