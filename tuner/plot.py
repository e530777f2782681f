"""The time–error plot of a tuning result, after the paper's Figure 6: frame time (ms, log
scale) against the held-out mean error, with our frontier, the Dorn frontier, supersampling
SS_N, the plain shader and the noise floor (docs/benchmark.md#ground-truth)."""
from __future__ import annotations

import math
from pathlib import Path

from shd_lang.diagnostics import InputError
from shd_lang.fileio import atomic_path

NOISE_FLOOR = 0.01


def time_error_point(v: dict | None) -> tuple[float, float] | None:
    """(frame ms, mean error) of a measured variant, or None if it failed or lacks either."""
    if not v or v.get("ok") is False:
        return None
    t, e = v.get("frame_ms"), v.get("error")
    if not (_finite(t) and _finite(e)) or t <= 0:
        return None
    return float(t), float(e)


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _frontier_points(variants: list[dict]) -> list[tuple[float, float, dict]]:
    pts = [(p[0], p[1], v) for v in variants if (p := time_error_point(v)) is not None]
    pts.sort(key=lambda q: (q[0], q[1]))
    return pts


def title_of(frontier: dict) -> str:
    shader = Path(str(frontier.get("shader") or "shader")).stem
    scene = frontier.get("scene") or {}
    return f"{shader} on {scene.get('geometry', '?')}/{scene.get('parallax', '?')}"


def plot_time_error(frontier: dict, path: Path) -> None:
    """Write the time–error plot of `frontier` (the contents of frontier.json) to `path` as a
    PNG, atomically. Failed variants and null values are left out."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # optional (plot extra)
        from matplotlib.figure import Figure
        from matplotlib.ticker import FuncFormatter
    except ImportError:
        raise InputError("the time–error plot needs matplotlib: pip install 'shd-smooth[plot]'") \
            from None

    path = Path(path)
    fig = Figure(figsize=(7.5, 5.0), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)  # no pyplot: no global state, safe off the main thread
    ax = fig.add_subplot()
    headline = frontier.get("headline") or {}
    xs_all: list[float] = []
    ys_all: list[float] = []

    def frontier_line(variants, star_id, colour, marker, name, star_name):
        pts = _frontier_points(variants or [])
        if not pts:
            return
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        xs_all.extend(xs)
        ys_all.extend(ys)
        # A step down at each member: the lowest error attainable within a time budget.
        ax.plot(xs, ys, drawstyle="steps-post", marker=marker, color=colour, markersize=5,
                linewidth=1.4, label=name)
        for x, y, v in pts:
            if star_id is not None and v.get("id") == star_id:
                ax.plot([x], [y], linestyle="none", marker="*", markersize=16, color=colour,
                        markeredgecolor="black", markeredgewidth=0.7, zorder=5)
                ax.annotate(star_name, (x, y), xytext=(6, 6), textcoords="offset points",
                            fontsize=9, color=colour, fontweight="bold")

    frontier_line(frontier.get("ours"), headline.get("ours_star"), "tab:blue", "o",
                  "ours (frontier)", "Ours*")
    frontier_line(frontier.get("dorn"), headline.get("dorn_star"), "tab:orange", "s",
                  "Dorn et al. 2015 (frontier)", "Dorn*")

    paper = sorted((p for p in map(time_error_point, frontier.get("paper_supersampling") or [])
                    if p is not None), key=lambda q: q[0])
    if paper:
        xs_all.extend(p[0] for p in paper)
        ys_all.extend(p[1] for p in paper)
        ax.plot([p[0] for p in paper], [p[1] for p in paper], color="tab:green", alpha=0.45,
                marker="v", markersize=5, linewidth=1.0, linestyle="--",
                label="paper-style SS$_N$ (independent jitter)")
    ss = []
    for v in frontier.get("supersampling") or []:
        p = time_error_point(v)
        if p is not None:
            ss.append((p[0], p[1], v))
    ss.sort(key=lambda q: (q[2].get("samples") or 0, q[0]))
    if ss:
        xs, ys = [p[0] for p in ss], [p[1] for p in ss]
        xs_all.extend(xs)
        ys_all.extend(ys)
        ax.plot(xs, ys, color="tab:green", marker="^", markersize=6, linewidth=1.2,
                label="supersampling SS$_N$ (sample pattern)")
        ss_star = headline.get("ss_star")
        for x, y, v in ss:
            n = v.get("samples")
            text = str(n) if n is not None else str(v.get("label", ""))
            if ss_star is not None and n == ss_star:
                text += " (SS*)"
            ax.annotate(text, (x, y), xytext=(5, -11), textcoords="offset points", fontsize=8,
                        color="tab:green")

    plain = time_error_point(frontier.get("plain"))
    if plain is not None:
        xs_all.append(plain[0])
        ys_all.append(plain[1])
        ax.plot([plain[0]], [plain[1]], linestyle="none", marker="X", markersize=9,
                color="black", label="no AA (plain)")

    ax.axhline(NOISE_FLOOR, color="grey", linestyle=":", linewidth=1.2)
    ax.annotate(f"noise floor {NOISE_FLOOR:g}", xy=(0.01, NOISE_FLOOR),
                xycoords=("axes fraction", "data"), xytext=(0, 3), textcoords="offset points",
                fontsize=8, color="grey", va="bottom")

    ax.set_xscale("log")
    plain_numbers = FuncFormatter(lambda x, _pos: f"{x:g}")
    ax.xaxis.set_major_formatter(plain_numbers)
    ax.xaxis.set_minor_formatter(FuncFormatter(
        lambda x, _pos: f"{x:g}" if f"{x:.0e}"[0] in "25" else ""))
    if xs_all:
        lo, hi = min(xs_all), max(xs_all)
        ax.set_xlim(lo / 1.3, hi * 1.3)
    else:
        ax.set_xlim(1.0, 1000.0)
        ax.text(0.5, 0.5, "no measured variants", transform=ax.transAxes, ha="center",
                va="center", color="grey")
    top = max(ys_all + [NOISE_FLOOR]) * 1.1
    ax.set_ylim(0.0, top)
    ax.set_xlabel("frame time (ms, 1 thread, log scale)")
    ax.set_ylabel("error (mean RMSE over held-out frames)")
    ax.set_title(title_of(frontier))
    ax.grid(True, which="both", alpha=0.25)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=8)

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
