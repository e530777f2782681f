"""The report of a tuning result directory DIR: from DIR/frontier.json, the time–error plot
(DIR/time_error.png), the rule-usage statistics (DIR/rule_usage.json and .md) and a
self-contained DIR/report.html (inline CSS, images by relative path, and the live view's
script and shaders inline: tuner/viewer.py).

It displays what the tuner measured and decided (docs/benchmark.md#reported-error-and-time); it computes nothing
but the rule shares and formatting. Every failure in the file is listed, none is dropped."""
from __future__ import annotations

import html
import json
import math
from pathlib import Path
from urllib.parse import quote

from shd_lang.diagnostics import InputError
from shd_lang.fileio import atomic_write

from .plot import NOISE_FLOOR, plot_time_error, title_of
from .rule_usage import gene_shares, rule_usage, usage_table_html, usage_table_markdown
from .viewer import VIEWER_CSS, viewer_section

FRONTIER_NAME = "frontier.json"
PLOT_NAME = "time_error.png"
USAGE_NAME = "rule_usage.json"
USAGE_MD_NAME = "rule_usage.md"
REPORT_NAME = "report.html"
SUPPORTED_VERSIONS = (1,)
DASH = "—"
ORDER_OF_MAGNITUDE = 10.0


# ---------------------------------------------------------------------------------------------
# Entry point

def write_report(dir: Path) -> Path:
    """Write DIR/time_error.png, DIR/rule_usage.json, DIR/rule_usage.md and DIR/report.html
    from DIR/frontier.json; return the report's path. Without matplotlib the report is still
    written, with the reason in place of the plot."""
    dir = Path(dir)
    data = load_frontier(dir)

    plot_error = None
    try:
        plot_time_error(data, dir / PLOT_NAME)
    except InputError as e:
        plot_error = str(e)

    usage = usage_of(data)
    atomic_write(dir / USAGE_NAME, json.dumps(usage, indent=2, ensure_ascii=False) + "\n")
    atomic_write(dir / USAGE_MD_NAME, usage_markdown(data, usage))
    out = dir / REPORT_NAME
    atomic_write(out, render_html(data, usage, dir, plot_error))
    return out


def load_frontier(dir: Path) -> dict:
    path = Path(dir) / FRONTIER_NAME
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"'{dir}' holds no {FRONTIER_NAME}: is it a `shd tune` result "
                         "directory?") from None
    except OSError as e:
        raise InputError(f"cannot read '{path}': {e.strerror or e}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"'{path}' is not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise InputError(f"'{path}': expected a JSON object")
    if data.get("version") not in SUPPORTED_VERSIONS:
        raise InputError(f"'{path}': unsupported frontier.json version {data.get('version')!r} "
                         f"(this shd reads version {', '.join(map(str, SUPPORTED_VERSIONS))})")
    return data


def usage_of(data: dict) -> dict:
    """rule_usage for each search's frontier (members that re-measured successfully), with the
    headline variant's own shares as the "star" row, as in the paper's per-shader rows."""
    headline = data.get("headline") or {}
    out = {}
    for search, star_key, star_name in (("ours", "ours_star", "Ours*"),
                                        ("dorn", "dorn_star", "Dorn*")):
        members = [v for v in data.get(search) or [] if v.get("ok", True) is not False]
        usage = rule_usage(members)
        star = find_by_id(data.get(search), headline.get(star_key))
        if star is not None:
            usage["star"] = gene_shares(star)
            usage["star_heading"] = f"{star_name} ({star.get('label', '?')})"
        out[search] = usage
    return out


def usage_markdown(data: dict, usage: dict) -> str:
    parts = [f"# Rule usage: {title_of(data)}\n"]
    for search, name in (("ours", "Ours"), ("dorn", "Dorn et al. 2015")):
        parts.append(f"## {name} ({usage[search]['count']} frontier variants)\n")
        parts.append(usage_table_markdown(usage[search]))
    return "\n".join(parts)


# ---------------------------------------------------------------------------------------------
# Looking things up

def find_by_id(variants: list[dict] | None, vid) -> dict | None:
    if vid is None:
        return None
    return next((v for v in variants or [] if v.get("id") == vid), None)


def find_ss(data: dict, samples) -> dict | None:
    if samples is None:
        return None
    return next((v for v in data.get("supersampling") or [] if v.get("samples") == samples),
                None)


def at_time(values: dict | None, t):
    """values[t] for a dict keyed by time strings ("0.4"), matched as numbers."""
    if not values or t is None:
        return None
    try:
        want = float(t)
    except (TypeError, ValueError):
        return None
    for k, v in values.items():
        try:
            if math.isclose(float(k), want, rel_tol=0.0, abs_tol=1e-9):
                return v
        except (TypeError, ValueError):
            continue
    return None


FLAVOR_NAMES = {"shadertoy": "Shadertoy", "glsl330": "GLSL 3.30", "es300": "WebGL2"}
KIND_NAMES = {"plain": "plain", "ss": "supersampling", "paper_ss": "paper-style supersampling",
              "ours": "ours", "dorn": "dorn"}


def measured_rows(data: dict) -> list[tuple[str, dict]]:
    """Every measured variant, in the report's order: plain, SS_N by N, ours, Dorn."""
    rows: list[tuple[str, dict]] = []
    if data.get("plain"):
        rows.append(("plain", data["plain"]))
    ss = sorted(data.get("supersampling") or [],
                key=lambda v: (v.get("samples") is None, v.get("samples") or 0))
    rows += [("ss", v) for v in ss]
    rows += [("paper_ss", v) for v in sorted(data.get("paper_supersampling") or [],
                                             key=lambda v: v.get("samples") or 0)]
    rows += [("ours", v) for v in data.get("ours") or []]
    rows += [("dorn", v) for v in data.get("dorn") or []]
    return rows


# ---------------------------------------------------------------------------------------------
# Formatting (every function returns escaped HTML)

def esc(x) -> str:
    """Text from the JSON, escaped; None (null) is a dash."""
    if x is None:
        return DASH
    return html.escape(str(x), quote=True)


def _num(x) -> float | None:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        return None
    return float(x)


def fmt(x, digits: int) -> str:
    """A number with `digits` decimals; null is a dash, NaN and infinities are spelled out."""
    if x is None:
        return DASH
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return esc(x)
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    return f"{x:.{digits}f}"


def fmt_ms(x) -> str:
    return fmt(x, 2)


def fmt_err(x) -> str:
    return fmt(x, 4)


def round_half_up(x: float) -> int:
    return math.floor(x + 0.5)


def fmt_ratio(x) -> str:
    """The paper's "(3x)" with two decimals in front: '3.41 (3x)'."""
    v = _num(x)
    if v is None:
        return DASH
    return f"{v:.2f} ({round_half_up(v)}x)"


def fmt_speedup(x) -> str:
    v = _num(x)
    if v is None:
        return DASH
    return f"{v:.1f}×"


def fmt_int(x) -> str:
    if isinstance(x, bool) or not isinstance(x, int):
        v = _num(x)
        return DASH if v is None else f"{v:g}"
    return str(x)


def fmt_duration(seconds) -> str:
    s = _num(seconds)
    if s is None:
        return DASH
    if s < 60:
        return f"{s:.1f} s"
    m, sec = divmod(round(s), 60)
    if m < 60:
        return f"{m} min {sec:02d} s"
    h, m = divmod(m, 60)
    return f"{h} h {m:02d} min"


def fmt_time_value(t) -> str:
    v = _num(t)
    return f"{v:g}" if v is not None else esc(t)


def href(path) -> str | None:
    """A relative link, percent-encoded (so no scheme such as javascript: survives) and
    escaped for an attribute; None for a missing path."""
    if not path:
        return None
    return html.escape(quote(str(path), safe="/"), quote=True)


def link(path, text: str) -> str:
    h = href(path)
    return DASH if h is None else f'<a href="{h}">{text}</a>'


# ---------------------------------------------------------------------------------------------
# Sections

CSS = """
.intro { font-size: 1.05em; max-width: 62em; }
.zoom img { width: 192px; height: auto; image-rendering: pixelated; }
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 1.5em auto;
       max-width: 1280px; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.8em;
     border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: right; vertical-align: top; }
th { background: #f3f3f3; } tbody th, td.label, .meta td { text-align: left; }
.meta th { text-align: left; white-space: nowrap; }
caption { caption-side: top; text-align: left; font-weight: bold; padding: 0.3em 0; }
tr.failed td { background: #fdecea; } tr.star td { background: #eef5ff; }
code, .mono { font-family: ui-monospace, Menlo, Consolas, monospace; font-size: 0.92em;
              word-break: break-all; }
.gallery { display: flex; flex-wrap: wrap; gap: 0.8em; align-items: flex-start; }
figure { margin: 0; } figcaption { font-size: 0.82em; max-width: 480px; }
figure.small img { width: 240px; } figure.small figcaption { max-width: 240px; }
img { display: block; border: 1px solid #ccc; image-rendering: auto; }
.missing { border: 1px dashed #aaa; color: #777; padding: 2em 1em; width: 240px;
           text-align: center; font-size: 0.85em; }
.note { color: #555; font-size: 0.88em; }
.good { color: #0a6e0a; font-weight: bold; }
""".strip()


def _kv_table(rows: list[tuple[str, str]]) -> str:
    body = "".join(f"<tr><th>{esc(k)}</th><td>{v}</td></tr>" for k, v in rows)
    return f'<table class="meta"><tbody>{body}</tbody></table>'


def header_section(data: dict) -> str:
    frame = data.get("frame") or {}
    machine = data.get("machine") or {}
    scene = data.get("scene") or {}
    times = frame.get("times") or []
    paths = frame.get("paths") or []
    w, h = frame.get("width"), frame.get("height")
    size = f"{esc(w)} × {esc(h)}" if w is not None or h is not None else DASH
    cpu = esc(machine.get("cpu"))
    if machine.get("cores") is not None:
        cpu += f" ({esc(machine.get('cores'))} cores)"
    rows = [
        ("shader", f'<span class="mono">{esc(data.get("shader"))}</span>'),
        ("scene", f"{esc(scene.get('geometry'))} / {esc(scene.get('parallax'))}"),
        ("frame size", size),
        ("held-out times (path 1)", ", ".join(fmt_time_value(t) for t in times) or DASH),
        ("timed frame", f"path 1, t = {fmt_time_value(frame.get('time_frame'))}"
                        if frame.get("time_frame") is not None else DASH),
        ("camera paths", ", ".join(esc(p) for p in paths) + (" (path 2: transfer)"
                                                              if len(paths) > 1 else "")
         if paths else DASH),
        ("ground truth", f"{esc(frame.get('truth_samples'))} samples per pixel"
                         if frame.get("truth_samples") is not None else DASH),
        ("machine", cpu),
        ("compiler", esc(machine.get("compiler"))),
        ("compiler flags", f'<code>{esc(machine.get("flags"))}</code>'),
        ("commit", f'<code>{esc(machine.get("commit"))}</code>'),
        ("python", esc(machine.get("python"))),
        ("threads (multi-threaded time)", esc(data.get("threads"))),
        ("command line", f'<code>{esc(data.get("command"))}</code>'),
    ]
    return "<h2>Setting</h2>\n" + _kv_table(rows) + "\n" + search_table(data)


def generations_cell(s: dict) -> str:
    """'10 of 10', '12 (10 + 2 extra)' or '4 of 10, stopped by the budget'."""
    done, want = _num(s.get("generations")), _num(s.get("configured_generations"))
    if done is None or want is None:
        return fmt_int(s.get("generations"))
    if done > want:
        return f"{fmt_int(done)} ({fmt_int(want)} + {fmt_int(done - want)} extra)"
    return f"{fmt_int(done)} of {fmt_int(want)}" + ("" if s.get("complete") else
                                                    ", stopped by the budget")


def search_table(data: dict) -> str:
    search = data.get("search") or {}
    head = ("<tr><th>search</th><th>population</th><th>generations</th>"
            "<th>variants evaluated</th><th>unique C programs</th><th>failures</th>"
            "<th>wall time</th><th>variants / minute</th></tr>")
    body = []
    for key, name in (("ours", "ours (all rules)"), ("dorn", "Dorn et al. 2015 {exact, dorn}")):
        s = search.get(key)
        if s is None:
            body.append(f"<tr><th>{esc(name)}</th>" + f"<td>{DASH}</td>" * 7 + "</tr>")
            continue
        evaluated, wall = _num(s.get("evaluated")), _num(s.get("wall_seconds"))
        rate = evaluated / (wall / 60.0) if evaluated is not None and wall else None
        cells = [fmt_int(s.get("population")), generations_cell(s),
                 fmt_int(s.get("evaluated")), fmt_int(s.get("unique")),
                 fmt_int(s.get("failures")), fmt_duration(s.get("wall_seconds")), fmt(rate, 1)]
        body.append(f"<tr><th>{esc(name)}</th>" + "".join(f"<td>{c}</td>" for c in cells)
                    + "</tr>")
    return ('<table class="search"><caption>search</caption><thead>' + head
            + "</thead><tbody>" + "".join(body) + "</tbody></table>")


def intro_section(data: dict) -> str:
    """What the reader is looking at, and the headline in words, with the baseline named."""
    frame = data.get("frame") or {}
    scene = data.get("scene") or {}
    headline = data.get("headline") or {}
    star = find_by_id(data.get("ours"), headline.get("ours_star"))
    ss = find_ss(data, headline.get("ss_star"))
    text = [f"shd tuned <span class=\"mono\">{esc(data.get('shader'))}</span> on the "
            f"{esc(scene.get('geometry'))} scene ({esc(scene.get('parallax'))} parallax) at "
            f"{esc(frame.get('width'))} × {esc(frame.get('height'))}: it searched for rule "
            "assignments that band-limit the shader (each node’s mean and variance under a "
            "Gaussian pixel footprint), then rendered the frontier variants, the plain shader "
            "and the baseline on full frames and measured each one’s frame time (one thread) "
            "and its error against a ground truth of "
            f"{esc(frame.get('truth_samples'))} samples per pixel. The baseline is "
            "supersampling as a renderer does it: SS_N runs the shader at N points of a fixed "
            "low-discrepancy pattern per pixel."]
    if star is not None:
        text.append(f"Ours* ({esc(star.get('label'))}) takes {fmt_ms(star.get('frame_ms'))} ms "
                    f"at error {fmt_err(star.get('error'))}"
                    + (f"; SS{esc(ss.get('samples'))}, the supersampling of about that time, "
                       f"takes {fmt_ms(ss.get('frame_ms'))} ms at error "
                       f"{fmt_err(ss.get('error'))}" if ss is not None else "") + ".")
    wins, losses, missing = [], [], []
    for n, v in sorted((headline.get("speedups") or {}).items(),
                       key=lambda kv: _sort_num(kv[0])):
        if _num(v) is None:
            missing.append(f"SS{esc(n)}")
        else:
            (wins if v > 1.0 else losses).append(f"{fmt_speedup(v)} at SS{esc(n)}’s error")
    if wins:
        text.append("At matched error, smoothing is faster than supersampling: "
                    + ", ".join(wins) + ".")
    if losses:
        text.append("It is not faster (supersampling wins or ties): " + ", ".join(losses) + ".")
    if missing:
        text.append("No variant of ours reaches the error of " + ", ".join(missing) + ".")
    return '<p class="intro">' + " ".join(text) + "</p>"


def crops_section(data: dict, dir: Path) -> str:
    """The crops the tune cut where the plain shader aliases most, shown at 4x, pixelated."""
    crops = data.get("crops") or {}
    images = crops.get("images") or {}
    if not images:
        return ""
    x, y, w, h = crops.get("box") or (None,) * 4
    labels = crops.get("labels") or {}
    names = {"plain": "no AA (plain)", "ours_star": "Ours*", "ss_star": "SS* (about Ours*’s time)",
             "truth": "ground truth"}
    out = ['<div class="gallery zoom">']
    for key in ("plain", "ours_star", "ss_star", "truth"):
        if key in images:
            cap = f"<b>{esc(names[key])}</b>" + (f"<br>{esc(labels[key])}" if key in labels
                                                  else "")
            out.append(_figure(dir, images[key], esc(names[key]), cap, small=False))
    out.append("</div>")
    return (f'<p class="note">A {esc(w)} × {esc(h)} pixel crop at x = {esc(x)}, y = {esc(y)} '
            "(where the plain shader differs most from the ground truth), shown 4× with "
            "square pixels.</p>" + "\n".join(out))


def headline_section(data: dict) -> str:
    headline = data.get("headline") or {}
    plain = data.get("plain")
    rows = [
        ("no AA (plain)", plain, "f evaluated once at the pixel centre"),
        ("Ours*", find_by_id(data.get("ours"), headline.get("ours_star")),
         "fastest variant of ours with error ≤ 1.25 × our lowest error"),
        ("Dorn*", find_by_id(data.get("dorn"), headline.get("dorn_star")),
         "lowest-error Dorn variant"),
        ("SS*", find_ss(data, headline.get("ss_star")),
         "the SS_N whose time is closest to that of Ours*"),
    ]
    out = ["<h2>Headline (docs/benchmark.md#frontiers-and-headline-rows)</h2>",
           '<table class="headline"><thead><tr><th>row</th><th>variant</th><th>frame ms</th>'
           "<th>ratio to plain</th><th>mean error</th><th>transfer error (path 2)</th>"
           "<th>definition</th></tr></thead><tbody>"]
    for name, v, definition in rows:
        if v is None:
            out.append(f'<tr><th>{esc(name)}</th><td class="label">none</td>'
                       + f"<td>{DASH}</td>" * 4
                       + f'<td class="label note">{esc(definition)}</td></tr>')
            continue
        out.append(f'<tr><th>{esc(name)}</th><td class="label">{esc(v.get("label"))}</td>'
                   f"<td>{fmt_ms(v.get('frame_ms'))}</td><td>{fmt_ratio(v.get('ratio'))}</td>"
                   f"<td>{fmt_err(v.get('error'))}</td>"
                   f"<td>{fmt_err(v.get('transfer_error'))}</td>"
                   f'<td class="label note">{esc(definition)}</td></tr>')
    out.append("</tbody></table>")

    speedups = headline.get("speedups") or {}
    ns = sorted({*map(str, speedups)} | {str(v.get("samples")) for v in
                                          data.get("supersampling") or []
                                          if v.get("samples") is not None},
                key=lambda n: (_sort_num(n), n))
    paper = headline.get("paper_speedups") or {}
    out.append('<table class="speedups"><caption>matched-error speed-up at the error E of '
               "SS_N (a fixed sample pattern, as a renderer draws it): T(the fastest "
               "supersampling of either kind with error ≤ E) / T(the fastest variant of ours "
               "with error ≤ E); paper-style: against SS_N of independent jitters, at its own "
               "error</caption><thead><tr><th>N</th><th>SS_N frame ms</th>"
               "<th>SS_N mean error</th><th>speed-up</th><th>paper-style speed-up</th>"
               "</tr></thead><tbody>")
    for n in ns:
        ss = next((v for v in data.get("supersampling") or [] if str(v.get("samples")) == n),
                  None) or {}
        s = speedups.get(n)
        cell = fmt_speedup(s)
        if _num(s) is not None and s >= ORDER_OF_MAGNITUDE:
            cell = f'<span class="good">{cell}</span>'
        out.append(f"<tr><th>{esc(n)}</th><td>{fmt_ms(ss.get('frame_ms'))}</td>"
                   f"<td>{fmt_err(ss.get('error'))}</td><td>{cell}</td>"
                   f"<td>{fmt_speedup(paper.get(n))}</td></tr>")
    out.append("</tbody></table>")
    out.append(f'<p class="note">{DASH}: not available (no variant of ours reaches E(SS_N), '
               f"or SS_N failed). A speed-up of at least {ORDER_OF_MAGNITUDE:g} is "
               "“an order of magnitude” and is shown in bold.</p>")
    return "\n".join(out)


def _sort_num(s: str) -> float:
    try:
        return float(s)
    except ValueError:
        return math.inf


def plot_section(data: dict, plot_error: str | None) -> str:
    out = ["<h2>Time against error</h2>"]
    if plot_error is not None:
        out.append(f'<p class="missing">no plot: {esc(plot_error)}</p>')
    else:
        out.append(f'<img src="{href(PLOT_NAME)}" alt="time–error plot of '
                   f'{esc(title_of(data))}">')
    out.append(f'<p class="note">Frame time of path 1 at the timed frame, single-threaded, '
               f"against the mean error over the held-out frames. Dotted: the noise floor "
               f"{NOISE_FLOOR:g} of a 1000-sample ground truth. Failed variants are not "
               f"plotted; they are listed under Failures.</p>")
    return "\n".join(out)


def variants_section(data: dict) -> str:
    frame = data.get("frame") or {}
    times = frame.get("times") or []
    headline = data.get("headline") or {}
    stars = {("ours", headline.get("ours_star")), ("dorn", headline.get("dorn_star")),
             ("ss", headline.get("ss_star"))}
    threads = data.get("threads")
    head = ["label", "frame ms (1 thread)",
            f"frame ms ({esc(threads)} threads)" if threads is not None else "frame ms (threads)",
            "ratio to plain"]
    head += [f"error t = {fmt_time_value(t)}" for t in times]
    head += ["mean error", "transfer error (path 2)", "NaN count", "schedule"]
    out = ["<h2>Every variant</h2>",
           '<table class="variants"><thead><tr>' + "".join(f"<th>{h}</th>" for h in head)
           + "</tr></thead><tbody>"]
    for kind, v in measured_rows(data):
        key = v.get("samples") if kind == "ss" else v.get("id")
        classes = []
        if v.get("ok") is False:
            classes.append("failed")
        if kind != "plain" and (kind, key) in stars and key is not None:
            classes.append("star")
        label = esc(v.get("label"))
        if v.get("ok") is False:
            reason = esc(v.get("reason") or "no reason given")
            label += f' <span class="note">(failed: {reason})</span>'
        cells = [f'<td class="label">{label}</td>', f"<td>{fmt_ms(v.get('frame_ms'))}</td>",
                 f"<td>{fmt_ms(v.get('frame_ms_threads'))}</td>",
                 f"<td>{fmt_ratio(v.get('ratio'))}</td>"]
        cells += [f"<td>{fmt_err(at_time(v.get('errors'), t))}</td>" for t in times]
        cells += [f"<td>{fmt_err(v.get('error'))}</td>",
                  f"<td>{fmt_err(v.get('transfer_error'))}</td>",
                  f"<td>{fmt_int(v.get('nan'))}</td>",
                  f"<td>{link(v.get('schedule'), 'JSON')}"
                  + (f", {link(v.get('c'), 'C')}" if v.get("c") else "")
                  + "".join(f", {link(path, FLAVOR_NAMES.get(fl, fl))}"
                            for fl, path in (v.get("glsl") or {}).items()) + "</td>"]
        cls = f' class="{" ".join(classes)}"' if classes else ""
        out.append(f"<tr{cls}>" + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    out.append('<p class="note">Ratio: frame time over the plain shader’s, with the paper’s '
               "rounded integer in brackets. Highlighted: the headline variants. Transfer: the "
               "schedule tuned on path 1, applied unchanged to path 2. C: the variant as one "
               "standalone C file (docs/backend_c.md#taking-a-tuned-shader-out); Shadertoy, GLSL 3.30, "
               "WebGL2: the variant as a GLSL fragment shader (docs/backend_glsl.md).</p>")
    return "\n".join(out)


def _figure(dir: Path, image, alt: str, caption: str, small: bool) -> str:
    """An image by relative path with its caption (`alt` and `caption` already escaped); a
    placeholder when there is no image or its file is missing."""
    cls = ' class="small"' if small else ""
    if not image:
        body = '<div class="missing">no image</div>'
    elif not (dir / str(image)).is_file():
        body = f'<div class="missing">missing: {esc(image)}</div>'
    else:
        body = f'<img src="{href(image)}" alt="{alt}" loading="lazy">'
    return f"<figure{cls}>{body}<figcaption>{caption}</figcaption></figure>"


def _caption(name: str | None, v: dict, t_frame) -> str:
    label = esc(v.get("label"))
    title = f"<b>{esc(name)}</b>: {label}" if name else label
    bits = [f"{fmt_ms(v.get('frame_ms'))} ms", fmt_ratio(v.get("ratio"))]
    e_frame = at_time(v.get("errors"), t_frame)
    if t_frame is not None:
        bits.append(f"error {fmt_err(e_frame)} at t = {fmt_time_value(t_frame)}")
    bits.append(f"mean {fmt_err(v.get('error'))}")
    if v.get("ok") is False:
        bits.append(f"failed: {esc(v.get('reason') or 'no reason given')}")
    return title + "<br>" + ", ".join(bits)


def images_section(data: dict, dir: Path) -> str:
    frame = data.get("frame") or {}
    t_frame = frame.get("time_frame")
    headline = data.get("headline") or {}
    ours_star = find_by_id(data.get("ours"), headline.get("ours_star"))
    dorn_star = find_by_id(data.get("dorn"), headline.get("dorn_star"))
    ss_star = find_ss(data, headline.get("ss_star"))

    truth = at_time(data.get("truth_images"), t_frame)
    samples = frame.get("truth_samples")
    truth_caption = ("<b>ground truth</b>"
                     + (f" ({esc(samples)} samples)" if samples is not None else "")
                     + (f"<br>t = {fmt_time_value(t_frame)}" if t_frame is not None else ""))
    out = ["<h2>Images</h2>",
           f'<p class="note">Path 1 at t = {fmt_time_value(t_frame)}, at full size.</p>'
           if t_frame is not None else "",
           '<div class="gallery">', _figure(dir, truth, "ground truth", truth_caption, small=False)]
    for name, v in (("no AA", data.get("plain")), ("Ours*", ours_star), ("Dorn*", dorn_star),
                    ("SS*", ss_star)):
        if v is not None:
            out.append(_figure(dir, v.get("image"), esc(f"{name}: {v.get('label')}"),
                               _caption(name, v, t_frame), small=False))
    out.append("</div>")

    shown = {id(v) for v in (ours_star, dorn_star) if v is not None}
    others = [v for v in (data.get("ours") or []) + (data.get("dorn") or [])
              if id(v) not in shown]
    if others:
        out.append("<h3>The other frontier variants</h3>")
        out.append('<div class="gallery">')
        out += [_figure(dir, v.get("image"), esc(v.get("label")), _caption(None, v, t_frame),
                        small=True) for v in others]
        out.append("</div>")
    return "\n".join(x for x in out if x)


def usage_section(usage: dict) -> str:
    out = ["<h2>Rule usage (the paper’s Table 2)</h2>",
           '<p class="note">Shares of the approximable nodes by rule family; “none” is the '
           "exact rule. Pooled: the counts of every frontier variant added up. Fastest, "
           "median (lower median for an even count) and slowest by frame time. ρ shares: at "
           "the binary + − × ÷ nodes, where ρ matters. For comparison, the paper reports "
           "that on its frontiers 87% of variants use ρ = 0, 4% a constant ρ and 6% the affine ρ "
           "(docs/benchmark.md#where-the-numbers-are).</p>"]
    for search, name in (("ours", "Ours"), ("dorn", "Dorn et al. 2015")):
        u = usage[search]
        out.append(f"<h3>{esc(name)} ({esc(u.get('count'))} frontier variants)</h3>")
        out.append(usage_table_html(u))
    return "\n".join(out)


def failures_section(data: dict) -> str:
    rows = []
    for f in data.get("failures") or []:
        rows.append((f.get("search"), f.get("id"), "search", f.get("reason"), f.get("genome")))
    for kind, v in measured_rows(data):
        if v.get("ok") is False:
            rows.append((KIND_NAMES[kind], v.get("label"), "re-measurement", v.get("reason"),
                         None))
    out = ["<h2>Failures</h2>"]
    if not rows:
        out.append("<p>none</p>")
        return "\n".join(out)
    out.append('<table class="failures"><thead><tr><th>search</th><th>variant</th><th>stage</th>'
               "<th>reason</th><th>genome</th></tr></thead><tbody>")
    for search, vid, stage, reason, genome in rows:
        out.append(f'<tr><td class="label">{esc(search)}</td><td class="label">{esc(vid)}</td>'
                   f'<td class="label">{esc(stage)}</td>'
                   f'<td class="label"><code>{esc(reason or "no reason given")}</code></td>'
                   f'<td class="label">{_long_code(genome)}</td></tr>')
    out.append("</tbody></table>")
    return "\n".join(out)


def _long_code(text, limit: int = 160) -> str:
    """Code, folded into a <details> element (no script needed) when it is long."""
    if text is None:
        return DASH
    text = str(text)
    if len(text) <= limit:
        return f"<code>{esc(text)}</code>"
    return (f"<details><summary><code>{esc(text[:limit // 2])}</code>… ({len(text)} "
            f"characters)</summary><code>{esc(text)}</code></details>")


def render_html(data: dict, usage: dict, dir: Path, plot_error: str | None = None) -> str:
    body = [f"<h1>shd tune: {esc(title_of(data))}</h1>", intro_section(data),
            crops_section(data, Path(dir)), headline_section(data),
            header_section(data), plot_section(data, plot_error),
            viewer_section(data, Path(dir), at_time(data.get("truth_images"),
                                                    (data.get("frame") or {}).get("time_frame"))),
            variants_section(data), images_section(data, Path(dir)), usage_section(usage),
            failures_section(data)]
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>shd tune: {esc(title_of(data))}</title>\n<style>\n{CSS}{VIEWER_CSS}\n</style>\n"
            "</head>\n<body>\n" + "\n".join(body)
            + f'\n<p class="note">Written from {esc(FRONTIER_NAME)} (version '
              f"{esc(data.get('version'))}).</p>\n</body>\n</html>\n")
