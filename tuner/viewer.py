"""The live viewer of a tune's report: the variants drawn by WebGL2 in the browser.

Four panels side by side: the plain shader, a chosen variant of ours, the supersampling of
about its cost (the pattern kind, the nearest frame time on a log scale) and the ground
truth (the precomputed image at the report's frame time). The three live panels are the
variants' es300 shaders (DIR/glsl/*.es300.glsl, written by the tune; docs/backend_glsl.md),
embedded gzip-compressed in the page, so the report works opened from disk. Animated over t
(play/pause, a slider), with a nearest-neighbour zoom; a click on a point of the time-error
plot (an SVG drawn here, log-log) picks the variant. Without WebGL2 the section says so and
the static images below stay. `window.shdViewer` lets a test drive it (select, time, read
pixels): tests/test_viewer.py.
"""
from __future__ import annotations

import base64
import gzip
import html
import json
import math
from pathlib import Path

from .plot import time_error_point

FLAVOR = "es300"
W_PLOT, H_PLOT, PAD, PAD_L = 560, 300, 44, 64  # PAD_L: room for the error ticks
ZOOMS = (1, 2, 4, 8)
MIN_PANEL_PX = 360  # a small frame starts zoomed in to about this width


def _glsl(dir: Path, v: dict) -> str | None:
    rel = (v.get("glsl") or {}).get(FLAVOR)
    path = dir / rel if rel else None
    if path is None or not path.is_file():
        return None
    return base64.b64encode(gzip.compress(path.read_bytes(), mtime=0)).decode()


def viewer_variants(data: dict, dir: Path) -> list[dict]:
    """The variants the viewer can draw: kind, key, label, frame ms, error, shader."""
    out = []

    def add(kind, key, v):
        src = _glsl(dir, v)
        p = time_error_point(v)
        if src and p:
            out.append({"kind": kind, "key": key, "label": v.get("label") or key,
                        "ms": p[0], "error": p[1], "src": src})

    if data.get("plain"):
        add("plain", "plain", data["plain"])
    for v in data.get("supersampling") or []:
        add("ss", f"ss{v.get('samples')}", v)
    for kind in ("ours", "dorn"):
        for v in data.get(kind) or []:
            add(kind, f"{kind}-{v.get('id')}", v)
    return out


def log_ticks(lo: float, hi: float) -> list[float]:
    """Tick values for a log axis from 10**lo to 10**hi: steps of 1-2-5 per decade, every
    digit when the axis spans too little for two of those, only the powers of ten when it
    spans so much that those would crowd."""
    def ticks(mantissas):
        return [m * 10.0 ** e for e in range(math.floor(lo), math.ceil(hi) + 1)
                for m in mantissas if lo <= math.log10(m) + e <= hi]
    t = ticks((1, 2, 5))
    if len(t) < 2:
        t = ticks(range(1, 10))
    elif len(t) > 7:
        t = ticks((1,))
    return t


def _svg_plot(variants: list[dict], star: str | None) -> str:
    pts = [v for v in variants if v["kind"] != "plain"]
    if not pts:
        return ""
    lx = [math.log10(v["ms"]) for v in pts]
    ly = [math.log10(max(v["error"], 1e-9)) for v in pts]
    x0, x1 = min(lx) - 0.05, max(lx) + 0.05
    y0, y1 = min(ly) - 0.05, max(ly) + 0.05

    def at(v):
        return sx(math.log10(v["ms"])), sy(math.log10(max(v["error"], 1e-9)))

    def sx(lx):
        return PAD_L + (lx - x0) / (x1 - x0) * (W_PLOT - PAD_L - PAD)

    def sy(ly):
        return H_PLOT - PAD - (ly - y0) / (y1 - y0) * (H_PLOT - 2 * PAD)

    colours = {"ours": "#1f77b4", "dorn": "#ff7f0e", "ss": "#2ca02c"}
    out = [f'<svg class="tplot" width="{W_PLOT}" height="{H_PLOT}" viewBox="0 0 {W_PLOT} '
           f'{H_PLOT}" role="img" aria-label="time against error; click a point">',
           f'<rect x="{PAD_L}" y="{PAD}" width="{W_PLOT - PAD_L - PAD}" '
           f'height="{H_PLOT - 2 * PAD}" fill="none" stroke="#999"/>',
           f'<text x="{(W_PLOT + PAD_L - PAD) / 2}" y="{H_PLOT - 6}" text-anchor="middle">'
           'frame ms (log)</text>',
           f'<text x="12" y="{H_PLOT / 2}" transform="rotate(-90 12 {H_PLOT / 2})" '
           'text-anchor="middle">mean error (log)</text>']
    bottom = H_PLOT - PAD
    for t in log_ticks(x0, x1):
        x = sx(math.log10(t))
        out.append(f'<line class="tick" x1="{x:.1f}" y1="{bottom}" x2="{x:.1f}" '
                   f'y2="{bottom + 5}" stroke="#999"/><text class="tick" x="{x:.1f}" '
                   f'y="{bottom + 18}" text-anchor="middle">{t:g}</text>')
    for t in log_ticks(y0, y1):
        y = sy(math.log10(t))
        out.append(f'<line class="tick" x1="{PAD_L - 5}" y1="{y:.1f}" x2="{PAD_L}" '
                   f'y2="{y:.1f}" stroke="#999"/><text class="tick" x="{PAD_L - 8}" '
                   f'y="{y + 4:.1f}" text-anchor="end">{t:g}</text>')
    names = {"ours": "ours", "dorn": "Dorn et al.", "ss": "supersampling"}
    x = PAD_L
    for kind in ("ours", "dorn", "ss"):  # the legend, above the plot
        if any(v["kind"] == kind for v in pts):
            out.append(f'<circle class="legend" cx="{x + 5}" cy="{PAD - 14}" r="5" '
                       f'fill="{colours[kind]}"/><text class="legend" x="{x + 14}" '
                       f'y="{PAD - 10}">{names[kind]}</text>')
            x += 24 + 7 * len(names[kind])
    for kind in ("ss", "dorn", "ours"):
        line = sorted((at(v) for v in pts if v["kind"] == kind))
        if len(line) > 1:
            d = " ".join(f"{x:.1f},{y:.1f}" for x, y in line)
            out.append(f'<polyline points="{d}" fill="none" stroke="{colours[kind]}" '
                       'stroke-opacity="0.5"/>')
    for v in pts:
        x, y = at(v)
        r = 7 if v["key"] == star else 5
        out.append(f'<circle class="pt {v["kind"]}" data-key="{html.escape(v["key"])}" '
                   f'cx="{x:.1f}" cy="{y:.1f}" r="{r}" fill="{colours[v["kind"]]}">'
                   f'<title>{html.escape(v["label"])}: {v["ms"]:.3g} ms, error '
                   f'{v["error"]:.4f}</title></circle>')
    out.append("</svg>")
    return "\n".join(out)


def viewer_section(data: dict, dir: Path, truth_img: str | None) -> str:
    """The report's live-view section ('' when the tune wrote no GLSL); `truth_img`: the
    ground truth's image at the frame time, relative to `dir`."""
    variants = viewer_variants(data, dir)
    ours = [v for v in variants if v["kind"] == "ours"]
    if not ours or not any(v["kind"] == "plain" for v in variants):
        return ""
    frame = data.get("frame") or {}
    star = f"ours-{(data.get('headline') or {}).get('ours_star')}"
    if star not in {v["key"] for v in ours}:
        star = ours[0]["key"]
    t_frame = frame.get("time_frame") or 0.0
    config = {"width": frame.get("width", 480), "height": frame.get("height", 320),
              "t": t_frame, "path": (frame.get("paths") or [1])[0], "star": star,
              "variants": variants}
    panels = "".join(
        f'<figure class="live"><canvas id="shd-{name}" width="{config["width"]}" '
        f'height="{config["height"]}"></canvas><figcaption id="shd-{name}-cap">{title}'
        "</figcaption></figure>"
        for name, title in (("plain", "no AA"), ("ours", "ours"), ("ss", "supersampling")))
    truth_fig = (f'<figure class="live"><img id="shd-truth" src="{html.escape(truth_img)}" '
                 f'width="{config["width"]}" height="{config["height"]}" alt="ground truth">'
                 f"<figcaption>ground truth (t = {t_frame:g}, precomputed)</figcaption></figure>"
                 if truth_img else "")
    zoom = next((z for z in reversed(ZOOMS) if z * config["width"] <= MIN_PANEL_PX), 1)
    config["zoom"] = zoom
    data_json = json.dumps(config, separators=(",", ":")).replace("</", "<\\/")
    return "\n".join([
        "<h2>Live view</h2>",
        '<p class="note">The variants as WebGL2 shaders (the es300 files in glsl/), drawn by '
        "your browser in float32: click a point of the plot to pick a variant; the "
        "supersampling panel follows it at about the same cost. The zoom is nearest-neighbour, "
        "to see aliasing.</p>",
        '<div id="shd-viewer">',
        '<div class="controls"><button id="shd-play" type="button">pause</button> '
        '<label>t <input id="shd-t" type="range" min="0" max="1" step="0.001" '
        f'value="{t_frame}"></label> <span id="shd-tval">{t_frame:g}</span> '
        '<label>zoom <select id="shd-zoom">'
        + "".join(f"<option{' selected' if z == zoom else ''}>{z}</option>" for z in ZOOMS)
        + "</select></label> "
        '<span id="shd-status" class="note">loading…</span></div>',
        _svg_plot(variants, star),
        f'<div class="gallery live-row">{panels}{truth_fig}</div>',
        "</div>",
        f'<script type="application/json" id="shd-viewer-data">{data_json}</script>',
        f"<script>\n{SCRIPT}\n</script>"])


VIEWER_CSS = """
#shd-viewer .controls { margin: 0.5em 0; }
#shd-viewer canvas, #shd-viewer img#shd-truth { image-rendering: pixelated; display: block; }
#shd-viewer .live-row { overflow-x: auto; }
#shd-viewer svg.tplot circle.pt { cursor: pointer; stroke: #000; stroke-width: 0; }
#shd-viewer svg.tplot circle.pt.selected { stroke-width: 2.5; }
#shd-viewer svg.tplot text { font-size: 12px; fill: #444; }
"""

SCRIPT = r"""
(function () {
  const cfg = JSON.parse(document.getElementById('shd-viewer-data').textContent);
  const status = document.getElementById('shd-status');
  const VS = '#version 300 es\nvoid main() {\n' +
    '  vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);\n' +
    '  gl_Position = vec4(p, 0.0, 1.0);\n}\n';
  const byKey = {};
  cfg.variants.forEach(v => { byKey[v.key] = v; });
  async function sourceOf(v) {
    if (v.text) return v.text;
    const bytes = Uint8Array.from(atob(v.src), c => c.charCodeAt(0));
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream('gzip'));
    v.text = await new Response(stream).text();
    return v.text;
  }
  function Panel(name) {
    this.canvas = document.getElementById('shd-' + name);
    this.cap = document.getElementById('shd-' + name + '-cap');
    this.gl = this.canvas.getContext('webgl2', {preserveDrawingBuffer: true, antialias: false});
    this.program = null; this.variant = null;
  }
  Panel.prototype.load = async function (v) {
    const gl = this.gl;
    const text = await sourceOf(v);
    const compile = (type, src) => {
      const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      return s;
    };
    const p = gl.createProgram();
    gl.attachShader(p, compile(gl.VERTEX_SHADER, VS));
    gl.attachShader(p, compile(gl.FRAGMENT_SHADER, text));
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
    if (this.program) gl.deleteProgram(this.program);
    this.program = p; this.variant = v;
    if (!this.vao) this.vao = gl.createVertexArray();
    this.cap.textContent = v.label + ': ' + v.ms.toPrecision(3) + ' ms, error ' + v.error.toFixed(4);
  };
  Panel.prototype.draw = function (t) {
    const gl = this.gl;
    if (!this.program) return;
    gl.viewport(0, 0, this.canvas.width, this.canvas.height);
    gl.useProgram(this.program);
    gl.bindVertexArray(this.vao);
    const set = (name, f) => { const u = gl.getUniformLocation(this.program, name); if (u) f(u); };
    set('shd_resolution', u => gl.uniform2f(u, this.canvas.width, this.canvas.height));
    set('shd_t', u => gl.uniform1f(u, t));
    set('shd_path', u => gl.uniform1f(u, cfg.path));
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  };
  Panel.prototype.pixels = function () {
    const gl = this.gl, w = this.canvas.width, h = this.canvas.height;
    const out = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, out);
    return Array.from(out);
  };
  const panels = {};
  let t = cfg.t, playing = false, last = null, selected = null;
  function nearestSS(v) {
    let best = null;
    cfg.variants.filter(s => s.kind === 'ss').forEach(s => {
      const d = Math.abs(Math.log(s.ms) - Math.log(v.ms));
      if (!best || d < best.d) best = {d: d, s: s};
    });
    return best && best.s;
  }
  function drawAll() { Object.values(panels).forEach(p => p.draw(t)); }
  async function select(key) {
    const v = byKey[key];
    if (!v) throw new Error('no variant ' + key);
    selected = key;
    document.querySelectorAll('#shd-viewer circle.pt').forEach(
      c => c.classList.toggle('selected', c.dataset.key === key));
    const ss = v.kind === 'ss' ? v : nearestSS(v);
    await panels.ours.load(v);
    if (ss) await panels.ss.load(ss);
    drawAll();
  }
  function setTime(x) {
    t = x;
    document.getElementById('shd-t').value = x;
    document.getElementById('shd-tval').textContent = x.toFixed(3);
    drawAll();
  }
  function frame(now) {
    if (playing) {
      if (last !== null) setTime((t + (now - last) / 4000) % 1);
      last = now;
      requestAnimationFrame(frame);
    }
  }
  function play(on) {
    playing = on; last = null;
    document.getElementById('shd-play').textContent = on ? 'pause' : 'play';
    if (on) requestAnimationFrame(frame);
  }
  async function start() {
    ['plain', 'ours', 'ss'].forEach(n => { panels[n] = new Panel(n); });
    if (!panels.plain.gl) throw new Error('this browser has no WebGL2: the static images below stay');
    await panels.plain.load(byKey.plain);
    await select(cfg.star);
    document.querySelectorAll('#shd-viewer circle.pt').forEach(
      c => c.addEventListener('click', () => { select(c.dataset.key); }));
    document.getElementById('shd-t').addEventListener('input', e => { play(false); setTime(+e.target.value); });
    document.getElementById('shd-play').addEventListener('click', () => play(!playing));
    const zoom = z => {
      document.querySelectorAll('#shd-viewer canvas, #shd-viewer img#shd-truth').forEach(el => {
        el.style.width = (cfg.width * z) + 'px'; el.style.height = (cfg.height * z) + 'px';
      });
    };
    document.getElementById('shd-zoom').addEventListener('change', e => zoom(+e.target.value));
    zoom(cfg.zoom);
    status.textContent = '';
    play(true);
  }
  const ready = start().catch(e => { status.textContent = 'no live view: ' + e.message; throw e; });
  window.shdViewer = {
    ready: ready, select: select, setTime: setTime, play: play,
    selected: () => selected, pixels: name => panels[name].pixels(),
    size: () => [cfg.width, cfg.height]
  };
})();
"""
