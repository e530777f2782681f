"""The benchmark suite's figures, drawn from finished `shd tune` result directories.

    python bench/suite_figures.py OUT [OUT ...] -o results/suite

Each OUT holds one result directory per combination (what bench/suite.py wrote); several OUTs
are merged (a combination found in more than one comes from the last OUT that has it). Under
the -o directory this writes:

- `strips/<slug>.jpg` (JPEG: a PNG of these noisy images is ~0.8 MB), one per combination, like the paper's Figures 1 and 5: the top row shows
  the t = 0.4 frame of plain (no anti-aliasing), the ground truth, Ours*, Dorn* and SS* (the
  headline picks of bench/suite_metrics.py), each titled with its frame time, its ratio to
  plain and its RMSE at t = 0.4; the bottom row shows per-pixel error heat maps
  |image - truth| (mean over channels, computed from the 8-bit PNGs, not the float renders)
  on one shared colour scale. A missing variant or image becomes a grey "not available" cell.
- `overview.png`: one small time-error panel per combination (x: frame time / plain, y: error,
  both log): our frontier and Dorn's as step lines, the supersampling points labelled with
  their sample count, the plain point, and markers on Ours* and Dorn*.
- `speedups.png`: per combination, the speed-up over the supersampling frontier at the errors
  of SS4, SS8 and SS16 (suite_metrics.ssf_speedup, the summary's SSF_N), log scale, reference
  lines at 1x, 5x and 10x.
- `plots/<slug>.png`: a copy of each combination's time_error.png.

Every file is written under a temporary name and moved into place, so a figure that already
exists is never left half-written. Errors (an OUT that is not a directory, no finished
combination) are reported on stderr with exit code 2.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.colors import Normalize  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.image import imread  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import FuncFormatter, NullFormatter  # noqa: E402

from shd_lang.fileio import atomic_path, atomic_write  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import suite_common  # noqa: E402
import suite_metrics  # noqa: E402
from suite_common import Combo  # noqa: E402

JPEG_QUALITY = 80
DPI = 100
STRIP_WIDTH_IN = 15.0          # 1500 px at DPI
HEAT_CMAP = "inferno"
HEAT_PERCENTILE = 99.0         # the shared heat-map scale tops out at this percentile
OURS_COLOUR, DORN_COLOUR, SS_COLOUR, PLAIN_COLOUR = "tab:blue", "tab:orange", "tab:green", "k"
SS_BAR_COLOURS = {4: "#9ecae1", 8: "#4292c6", 16: "#08519c"}
NA_GREY = "0.85"


class FigureError(Exception):
    """A problem with the input that is reported on stderr (exit 2), not as a traceback."""


@dataclass(frozen=True)
class Result:
    """One finished combination: its frontier.json and the directory holding its images."""
    combo: Combo
    data: dict
    path: Path


@dataclass(frozen=True)
class Variant:
    """One column of a strip: a title, the frontier row (None for the truth) and its image."""
    key: str
    title: str
    row: dict | None
    image: Path | None
    missing: str = ""          # why the variant is not available, if it is not


# ---------------------------------------------------------------------------------------------
# input

def result_dir(out: Path, combo: Combo) -> Path:
    """The directory under OUT that holds `combo` (normally OUT/<slug>)."""
    slug = out / combo.slug
    if (slug / "frontier.json").is_file():
        return slug
    for d in sorted(out.iterdir()):
        try:
            data = json.loads((d / "frontier.json").read_text())
            found = Combo(Path(data["shader"]).stem, data["scene"]["parallax"],
                          data["scene"]["geometry"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if found == combo:
            return d
    return slug


def load_results(outs: list[Path]) -> list[Result]:
    """Every finished combination under the OUTs, merged (the last OUT wins), in suite order."""
    merged: dict[Combo, Result] = {}
    for out in outs:
        if not out.exists():
            raise FigureError(f"OUT '{out}' does not exist")
        if not out.is_dir():
            raise FigureError(f"OUT '{out}' is not a directory")
        try:
            rows = suite_common.finished(out)
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise FigureError(f"'{out}': cannot read a frontier.json ({e})") from None
        for combo, data in rows:
            if combo in merged:
                print(f"note: {combo.name} from {out} replaces the one in "
                      f"{merged[combo].path.parent}", file=sys.stderr)
            merged[combo] = Result(combo, data, result_dir(out, combo))
    if not merged:
        raise FigureError("no finished combination (no */frontier.json) under "
                          + ", ".join(f"'{o}'" for o in outs))
    order = {c: i for i, c in enumerate(suite_common.named_set("all"))}
    return sorted(merged.values(), key=lambda r: (order.get(r.combo, len(order)), r.combo))


def usable(rows: list[dict] | None) -> list[dict]:
    """The rows that were measured (ok, with a time and an error), by frame time."""
    ok = [r for r in rows or [] if r.get("ok") and r.get("frame_ms") and r.get("error") is not None]
    return sorted(ok, key=lambda r: r["frame_ms"])


def plain_ms(data: dict) -> float | None:
    plain = data.get("plain") or {}
    return plain.get("frame_ms") if plain.get("ok", True) else None


def ratio(row: dict, data: dict) -> float | None:
    """The row's frame time over plain's (falling back on the row's own ratio)."""
    base = plain_ms(data)
    if base and row.get("frame_ms"):
        return row["frame_ms"] / base
    return row.get("ratio")


def frame_key(data: dict) -> float:
    return float((data.get("frame") or {}).get("time_frame", 0.4))


def at_frame(values: dict | None, t: float):
    """values[key] for the key that spells the time t ('0.4'), or None."""
    for key, value in (values or {}).items():
        try:
            if abs(float(key) - t) < 1e-9:
                return value
        except ValueError:
            continue
    return None


def star(pick, data: dict) -> dict | None:
    """suite_metrics' ours_star/dorn_star/ss_star, None when the data cannot say."""
    try:
        return pick(data)
    except (KeyError, TypeError, ValueError):
        return None


# ---------------------------------------------------------------------------------------------
# numbers as text

def fmt_ms(ms: float | None) -> str:
    if ms is None:
        return "— ms"
    return f"{ms:.0f} ms" if ms >= 100 else f"{ms:.3g} ms"


def fmt_ratio(r: float | None) -> str:
    if r is None:
        return "—×"
    return f"{r:.1f}×" if r >= 10 else f"{r:.2f}×"


def fmt_speedup(v: float) -> str:
    return f"{v:.2f}" if v < 1 else f"{v:.1f}" if v < 10 else f"{v:.0f}"


def fmt_error(e: float | None) -> str:
    return "—" if e is None else f"{e:.4f}" if e < 0.1 else f"{e:.3f}"


# ---------------------------------------------------------------------------------------------
# files

def save_figure(fig: Figure, path: Path) -> None:
    """Save (PNG, or JPEG for a .jpg path) under a temporary name, then move it over `path`."""
    fmt = path.suffix.lstrip(".").lower()
    extra = {"pil_kwargs": {"quality": JPEG_QUALITY}} if fmt == "jpg" else {}
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=DPI, **extra)
    print(f"wrote {path}")


def copy_file(src: Path, path: Path) -> None:
    """Copy under a temporary name, then move it over `path`."""
    atomic_write(path, src.read_bytes())
    print(f"wrote {path}")


def load_rgb(path: Path | None) -> np.ndarray | None:
    """An image as floats in [0, 1], shape (h, w, 3); None if missing or unreadable."""
    if path is None or not path.is_file():
        return None
    try:
        raw = np.asarray(imread(path))
    except (OSError, ValueError, SyntaxError):
        return None
    img = raw.astype(np.float64)
    if raw.dtype.kind in "ui":      # imread gives floats in [0, 1] for PNG; 8-bit otherwise
        img /= 255.0
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    return img[:, :, :3]


def error_map(image: np.ndarray | None, truth: np.ndarray | None) -> np.ndarray | None:
    """|image - truth| averaged over channels; None when either is missing or sizes differ."""
    if image is None or truth is None or image.shape != truth.shape:
        return None
    return np.abs(image - truth).mean(axis=2)


def shared_scale(maps: list[np.ndarray | None]) -> float:
    """The top of the heat maps' common colour scale: the largest per-map percentile."""
    tops = [float(np.percentile(m, HEAT_PERCENTILE)) for m in maps if m is not None]
    return max(max(tops, default=0.0), 1e-3)


# ---------------------------------------------------------------------------------------------
# strips

def image_path(res: Result, row: dict | None) -> Path | None:
    rel = (row or {}).get("image")
    return res.path / rel if rel else None


def truth_path(res: Result) -> Path:
    t = frame_key(res.data)
    rel = at_frame(res.data.get("truth_images"), t) or f"images/truth-t{t:g}.png"
    return res.path / rel


def variant(key: str, name: str, row: dict | None, res: Result) -> Variant:
    if row is None:
        return Variant(key, name, None, None, f"no {name}")
    return Variant(key, name, row, image_path(res, row))


def strip_variants(res: Result) -> list[Variant]:
    """plain, truth, Ours*, Dorn*, SS*: the strip's columns, left to right."""
    data = res.data
    ours = star(suite_metrics.ours_star, data)
    dorn = star(suite_metrics.dorn_star, data)
    ss = star(suite_metrics.ss_star, data)
    truth_n = (data.get("frame") or {}).get("truth_samples")
    truth_title = "ground truth" + (f" ({truth_n} spp)" if truth_n else "")
    return [
        variant("plain", "plain (no AA)", data.get("plain"), res),
        Variant("truth", truth_title, None, truth_path(res)),
        variant("ours", "Ours*" + (f" #{ours['id']}" if ours else ""), ours, res),
        variant("dorn", "Dorn*" + (f" #{dorn['id']}" if dorn else ""), dorn, res),
        variant("ss", f"SS{ss['samples']}*" if ss else "SS*", ss, res),
    ]


def variant_title(v: Variant, data: dict) -> str:
    if v.row is None:
        return v.title
    err = at_frame(v.row.get("errors"), frame_key(data))
    return (f"{v.title}\n{fmt_ms(v.row.get('frame_ms'))} · {fmt_ratio(ratio(v.row, data))}"
            f" · RMSE {fmt_error(err)}")


def not_available(ax, why: str) -> None:
    """A grey cell saying what is missing."""
    ax.set_facecolor(NA_GREY)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.text(0.5, 0.5, f"not available\n{why}", ha="center", va="center", fontsize=8,
            color="0.35", transform=ax.transAxes)


def show_image(ax, img: np.ndarray) -> None:
    ax.imshow(np.clip(img, 0, 1), interpolation="antialiased")
    ax.set_xticks([])
    ax.set_yticks([])


def strip_layout(fig: Figure, aspect: float) -> tuple[list, list, object]:
    """Axes for 2 rows x 5 columns of images (height/width = aspect) and a colour bar."""
    w_in, left, gap, bar_w, bar_gap, right = STRIP_WIDTH_IN, 0.12, 0.08, 0.14, 0.1, 0.5
    cell_w = (w_in - left - right - bar_w - bar_gap - 4 * gap) / 5
    cell_h = cell_w * aspect
    top_pad, title_top, title_bottom, caption = 0.35, 0.5, 0.3, 0.35
    h_in = top_pad + title_top + cell_h + title_bottom + cell_h + caption
    fig.set_size_inches(w_in, h_in)

    def rect(x, y, w, h):
        return [x / w_in, y / h_in, w / w_in, h / h_in]

    y_bottom = caption
    y_top = caption + cell_h + title_bottom
    xs = [left + i * (cell_w + gap) for i in range(5)]
    top = [fig.add_axes(rect(x, y_top, cell_w, cell_h)) for x in xs]
    bottom = [fig.add_axes(rect(x, y_bottom, cell_w, cell_h)) for x in xs]
    cax = fig.add_axes(rect(xs[-1] + cell_w + bar_gap, y_bottom, bar_w, cell_h))
    return top, bottom, cax


def strip_caption(res: Result) -> str:
    t = frame_key(res.data)
    return (f"Top: the t = {t:g} frame; ms = single-threaded frame time, × = ratio to plain, "
            f"RMSE at t = {t:g} (frontier.json, float renders). Bottom: per-pixel "
            f"|image − ground truth| averaged over channels, computed from the 8-bit PNGs, one "
            f"shared colour scale (top = largest per-map {HEAT_PERCENTILE:g}th percentile).")


def truth_note(ax, res: Result) -> None:
    """The ground-truth column's bottom cell: a short description of the frame."""
    ax.axis("off")
    frame = res.data.get("frame") or {}
    size = f"{frame.get('width', '?')}×{frame.get('height', '?')} px"
    lines = [res.combo.name, f"{size}, t = {frame_key(res.data):g}",
             "heat maps: |image − truth|",
             "mean over RGB, 8-bit PNGs"]
    ax.text(0.5, 0.5, "\n".join(lines), ha="center", va="center", fontsize=9,
            transform=ax.transAxes)


def strip_figure(res: Result) -> Figure:
    """The strip of one combination (see the module doc)."""
    variants = strip_variants(res)
    images = {v.key: load_rgb(v.image) for v in variants}
    truth = images["truth"]
    maps = {v.key: error_map(images[v.key], truth) for v in variants if v.key != "truth"}
    norm = Normalize(0.0, shared_scale(list(maps.values())))

    frame = res.data.get("frame") or {}
    shape = truth.shape if truth is not None else None
    aspect = (shape[0] / shape[1]) if shape else frame.get("height", 2) / frame.get("width", 3)
    fig = Figure()
    top, bottom, cax = strip_layout(fig, aspect)
    fig.text(0.5, 1 - 0.12 / fig.get_figheight(), res.combo.name, ha="center", va="top",
             fontsize=12, weight="bold")
    mappable = None
    for v, ax_img, ax_err in zip(variants, top, bottom):
        ax_img.set_title(variant_title(v, res.data), fontsize=8.5)
        img = images[v.key]
        if img is None:
            not_available(ax_img, v.missing or "image missing")
        else:
            show_image(ax_img, img)
        if v.key == "truth":
            truth_note(ax_err, res)
            continue
        emap = maps[v.key]
        if emap is None:
            why = v.missing or ("ground truth missing" if truth is None else
                                "image missing" if img is None else "image size differs")
            not_available(ax_err, why)
            continue
        mappable = ax_err.imshow(emap, cmap=HEAT_CMAP, norm=norm, interpolation="antialiased")
        ax_err.set_xticks([])
        ax_err.set_yticks([])
        ax_err.set_title(f"|{v.title.split()[0]} − truth|, mean {emap.mean():.4f}", fontsize=8)
    colour_bar(fig, cax, mappable)
    fig.text(0.5, 0.08 / fig.get_figheight(), strip_caption(res), ha="center", va="bottom",
             fontsize=7, color="0.3", wrap=True)
    return fig


def colour_bar(fig: Figure, cax, mappable) -> None:
    """The heat maps' shared scale, next to the bottom row (nothing if no map was drawn)."""
    if mappable is None:
        cax.axis("off")
        return
    bar = fig.colorbar(mappable, cax=cax, extend="max")
    bar.ax.tick_params(labelsize=7)
    bar.set_label("|image − truth|", fontsize=7)


# ---------------------------------------------------------------------------------------------
# overview

def overview_grid(results: list[Result]) -> tuple[list[str], list[tuple[str, str]]]:
    """Columns: the shaders present; rows: the (geometry, parallax) pairs present."""
    shaders = [s for s in suite_common.SHADERS if any(r.combo.shader == s for r in results)]
    rows = [(g, p) for g in suite_common.GEOMETRIES for p in suite_common.PARALLAX
            if any((r.combo.geometry, r.combo.parallax) == (g, p) for r in results)]
    return shaders, rows


def frontier_xy(rows: list[dict], data: dict) -> tuple[list[float], list[float]]:
    pts = [(ratio(r, data), r["error"]) for r in usable(rows)]
    pts = [(x, y) for x, y in pts if x and x > 0 and y > 0]
    return [x for x, _ in pts], [y for _, y in pts]


def draw_frontier(ax, rows: list[dict], data: dict, colour: str) -> None:
    xs, ys = frontier_xy(rows, data)
    if xs:
        ax.step(xs, ys, where="post", color=colour, lw=1.2)
        ax.plot(xs, ys, ".", color=colour, ms=3)


def draw_ss(ax, data: dict) -> None:
    for r in usable(data.get("supersampling")):
        x = ratio(r, data)
        if not x or x <= 0 or r["error"] <= 0:
            continue
        ax.plot([x], [r["error"]], "o", color=SS_COLOUR, ms=4)
        ax.annotate(str(r.get("samples", "?")), (x, r["error"]), xytext=(3, 2),
                    textcoords="offset points", fontsize=6, color=SS_COLOUR)


def draw_point(ax, row: dict | None, data: dict, **style) -> None:
    if row is None or not row.get("frame_ms") or not row.get("error"):
        return
    x = ratio(row, data)
    if x and x > 0:
        ax.plot([x], [row["error"]], linestyle="none", **style)


def minor_mantissas(lo: float, hi: float) -> tuple[int, ...]:
    """Which minor log ticks (2, 3, 5 times a power of ten) to label for a range."""
    decades = np.log10(hi / lo) if lo > 0 and hi > lo else 0.0
    return (2, 3, 5) if decades < 0.7 else (2, 5) if decades < 1.5 else ()


def plain_log_labels(axis, limits: tuple[float, float]) -> None:
    """Tick labels as plain numbers (0.05, 2) instead of powers of ten."""
    keep = minor_mantissas(*limits)

    def minor(v, _pos):
        mantissa = v / 10 ** np.floor(np.log10(v)) if v > 0 else 0
        return f"{v:g}" if any(abs(mantissa - k) < 1e-6 for k in keep) else ""

    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    axis.set_minor_formatter(FuncFormatter(minor) if keep else NullFormatter())


def overview_panel(ax, res: Result) -> None:
    data = res.data
    draw_frontier(ax, data.get("ours"), data, OURS_COLOUR)
    draw_frontier(ax, data.get("dorn"), data, DORN_COLOUR)
    draw_ss(ax, data)
    draw_point(ax, data.get("plain"), data, marker="s", color=PLAIN_COLOUR, ms=4)
    draw_point(ax, star(suite_metrics.ours_star, data), data, marker="*", ms=11,
               color=OURS_COLOUR, markeredgecolor="k", markeredgewidth=0.5)
    draw_point(ax, star(suite_metrics.dorn_star, data), data, marker="D", ms=6,
               color=DORN_COLOUR, markeredgecolor="k", markeredgewidth=0.5)
    ax.set_xscale("log")
    ax.set_yscale("log")
    plain_log_labels(ax.xaxis, ax.get_xlim())
    plain_log_labels(ax.yaxis, ax.get_ylim())
    ax.set_title(res.combo.name, fontsize=8)
    ax.tick_params(labelsize=6, which="both")
    ax.grid(True, which="major", lw=0.3, alpha=0.5)


def overview_legend(fig: Figure) -> None:
    handles = [Line2D([], [], color=OURS_COLOUR, lw=1.2, label="ours (frontier)"),
               Line2D([], [], color=DORN_COLOUR, lw=1.2, label="Dorn (frontier)"),
               Line2D([], [], color=SS_COLOUR, marker="o", ls="none", ms=4,
                      label="supersampling (N samples)"),
               Line2D([], [], color=PLAIN_COLOUR, marker="s", ls="none", ms=4, label="plain"),
               Line2D([], [], color=OURS_COLOUR, marker="*", ls="none", ms=11,
                      markeredgecolor="k", markeredgewidth=0.5, label="Ours*"),
               Line2D([], [], color=DORN_COLOUR, marker="D", ls="none", ms=6,
                      markeredgecolor="k", markeredgewidth=0.5, label="Dorn*")]
    ncol = len(handles) if fig.get_figwidth() >= 10 else 3
    fig.legend(handles=handles, loc="upper center", ncol=ncol, fontsize=8,
               frameon=False, bbox_to_anchor=(0.5, 1.0))


def overview_figure(results: list[Result]) -> Figure:
    """One time-error panel per combination, shaders across, parallax/geometry down."""
    shaders, rows = overview_grid(results)
    ncol, nrow = len(shaders), len(rows)
    panel_w, panel_h = 2.3, 1.9
    width = max(ncol * panel_w + 0.9, 6.5)
    legend_h = 0.45 if width >= 10 else 0.75
    fig = Figure(figsize=(width, nrow * panel_h + legend_h + 0.5))
    axes = fig.subplots(nrow, ncol, squeeze=False)
    by_cell = {(rows.index((r.combo.geometry, r.combo.parallax)), shaders.index(r.combo.shader)): r
               for r in results}
    for i in range(nrow):
        for j in range(ncol):
            if (i, j) in by_cell:
                overview_panel(axes[i][j], by_cell[(i, j)])
            else:
                axes[i][j].axis("off")
    fig.supxlabel("frame time / plain (log)", fontsize=8)
    fig.supylabel("error (RMSE, log)", fontsize=8)
    overview_legend(fig)
    top = 1 - (legend_h + 0.1) / fig.get_figheight()
    fig.subplots_adjust(left=0.9 / fig.get_figwidth(), right=0.99, top=top,
                        bottom=0.5 / fig.get_figheight(), wspace=0.35, hspace=0.5)
    return fig


# ---------------------------------------------------------------------------------------------
# speed-ups

def speedup_values(data: dict) -> dict[int, tuple[float | None, bool]]:
    """For SS4/8/16: (the speed-up against the supersampling frontier at SS_N's error, the
    headline's SSF_N, or None; whether it is only a lower bound, which SSF never is)."""
    out = {}
    for n in suite_metrics.SPEEDUP_AT:
        try:
            s = suite_metrics.ssf_speedup(data, n)
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            s = None
        out[n] = (s.get("value") if s else None, False)
    return out


def speedup_limits(values: list[float]) -> tuple[float, float]:
    lo = min(min(values, default=1.0), 1.0) / 2
    hi = max(max(values, default=10.0), 10.0) * 2.5
    return lo, hi


def speedup_bars(ax, results: list[Result], lo: float) -> None:
    ns = suite_metrics.SPEEDUP_AT
    width = 0.8 / len(ns)
    many = len(results) > 12
    for i, res in enumerate(results):
        for k, (n, (value, bound)) in enumerate(speedup_values(res.data).items()):
            x = i - 0.4 + width * (k + 0.5)
            if value is None:
                ax.text(x, lo * 1.05, "—", ha="center", va="bottom", fontsize=11,
                        weight="bold", color="0.25")
                continue
            ax.bar(x, value - lo, width, bottom=lo, color=SS_BAR_COLOURS.get(n, "0.5"),
                   edgecolor="0.2" if bound else "none", hatch="xx" if bound else None,
                   lw=0.5)
            label = ("≥" if bound else "") + fmt_speedup(value)
            ax.text(x, value * 1.06, label, ha="center", va="bottom", fontsize=6,
                    rotation=90 if many else 0)


def speedup_references(ax) -> None:
    for level in (1, 5, 10):
        ax.axhline(level, color="0.5", lw=0.8, ls="--" if level > 1 else "-", zorder=0)
        ax.annotate(f"{level}×", (1.0, level), xycoords=("axes fraction", "data"),
                    xytext=(3, 0), textcoords="offset points", va="center", fontsize=7,
                    color="0.4")


def speedups_figure(results: list[Result]) -> Figure:
    """Grouped bars: the speed-up over supersampling at SS4/8/16's error, per combination."""
    values = [v for r in results for v, _ in speedup_values(r.data).values() if v]
    lo, hi = speedup_limits(values)
    fig = Figure(figsize=(max(6.0, 0.55 * len(results) + 2.5), 5.0))
    ax = fig.add_subplot()
    ax.set_yscale("log")
    ax.set_ylim(lo, hi)
    ax.set_xlim(-0.6, len(results) - 0.4)
    speedup_bars(ax, results, lo)
    speedup_references(ax)
    ax.set_xticks(range(len(results)))
    ax.set_xticklabels([r.combo.name for r in results], rotation=45 if len(results) > 3 else 0,
                       ha="right" if len(results) > 3 else "center", fontsize=7)
    ax.set_ylabel("speed-up over supersampling (log)", fontsize=8)
    ax.tick_params(axis="y", labelsize=7)
    ax.set_title("Speed-up over the supersampling frontier (the faster of pattern and "
                 "independent-jitter supersampling) at the error of SS4, SS8, SS16", fontsize=9)
    handles = [Patch(color=c, label=f"at SS{n}'s error") for n, c in SS_BAR_COLOURS.items()]
    handles += [Patch(facecolor="0.7", edgecolor="0.2", hatch="xx",
                      label="≥: below SS32's error (lower bound)"),
                Line2D([], [], ls="none", marker="$—$", ms=9, color="0.25",
                       label="no variant of ours reaches it")]
    wide = fig.get_figwidth() >= 9
    fig.legend(handles=handles, fontsize=7, loc="lower center", ncol=5 if wide else 3,
               frameon=False)
    fig.tight_layout(rect=(0, (0.3 if wide else 0.5) / fig.get_figheight(), 1, 1))
    return fig


# ---------------------------------------------------------------------------------------------
# driver

def write_strip(res: Result, dest: Path) -> None:
    save_figure(strip_figure(res), dest / "strips" / f"{res.combo.slug}.jpg")


def write_plot(res: Result, dest: Path) -> None:
    src = res.path / "time_error.png"
    if not src.is_file():
        print(f"note: {res.combo.name} has no time_error.png; plots/{res.combo.slug}.png "
              f"not written", file=sys.stderr)
        return
    copy_file(src, dest / "plots" / f"{res.combo.slug}.png")


def write_all(results: list[Result], dest: Path) -> None:
    for res in results:
        write_strip(res, dest)
    save_figure(overview_figure(results), dest / "overview.png")
    save_figure(speedups_figure(results), dest / "speedups.png")
    for res in results:
        write_plot(res, dest)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="suite_figures.py",
        description="Draw the suite's figures (strips, overview, speed-ups, time-error plots) "
                    "from finished shd tune result directories.")
    p.add_argument("outs", nargs="+", type=Path, metavar="OUT",
                   help="a directory holding finished combination directories")
    p.add_argument("-o", "--output", type=Path, default=Path("results/suite"),
                   help="where the figures go (default: results/suite)")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        results = load_results(args.outs)
        if args.output.exists() and not args.output.is_dir():
            raise FigureError(f"'{args.output}' exists and is not a directory")
        write_all(results, args.output)
    except (FigureError, OSError) as e:
        print(f"suite_figures: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
