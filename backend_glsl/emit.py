"""emit: a variant's DAG → one GLSL fragment shader (float32), in one of four flavors.

The structure is the C backend's (shd_backend_c.emit.Emitter: what is computed once and
what per point, the lazy branches of selects, the Monte-Carlo sample loops); this module
gives it GLSL's text: `float` for every value, decimal float32 literals, `uint` for the
32-bit decorrelation hash, constant arrays for the sample patterns' tables, an op's `glsl`
column where GLSL spells it differently from C. The generated function is

    void shd_eval(float shd_v[V], float shd_u[U], float shd_point, out float shd_o[O]);

(`shd_v` the varying input lanes in the variant's layout order, `shd_u` the uniform lanes,
`shd_point` the point index the Monte-Carlo draws are keyed by, `shd_o` the output lanes,
padded to a multiple of 4 with zeros; an empty list is given one unused slot). A flavor
wraps it:

    shadertoy  mainImage(out vec4 fragColor, in vec2 fragCoord): x, y from fragCoord, t is
               iTime, the camera path a #define; paste into shadertoy.com as it is
    glsl330    a standalone fragment shader (#version 330 core) for desktop GL, with
               uniforms for the resolution, t, the path and any other per-call input
    es300      the same for OpenGL ES 3.0 and WebGL2 (#version 300 es)
    points     (tests) per-point input lanes read from a float texture, four output
               lanes per draw: evaluates a variant at any points, as the C entry point does

Pixel convention: this project's y grows downward from the top edge, GL's upward from the
bottom; a frame flavor maps the canvas pixel (i, j from the top-left) to x = i + 1/2,
y = j + 1/2, as `shd render` does, and the point index to j * width + i. `fit` (W, H)
scales the canvas to a W x H frame instead (a scene's 480 x 320 view on any canvas).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from shd_lang.binding import Layout
from shd_lang.codegen import BodyEmitter, Emitter
from shd_lang.dag import Dag, Node
from shd_lang.diagnostics import InputError
from shd_lang.ops import OPS
from shd_lang.patterns import PATTERNS

FLAVORS = ("shadertoy", "glsl330", "es300", "points")
FRAME_FLAVORS = ("shadertoy", "glsl330", "es300")
FLT_MAX = float(np.finfo(np.float32).max)
FLT_MAX_TEXT = "3.4028234e+38"  # below FLT_MAX as a decimal, FLT_MAX when rounded to float
FLT_MIN = float(np.finfo(np.float32).tiny)  # the smallest normal float
PIXEL_LANES = (("x", 0), ("y", 0))
SHADERTOY_INPUTS = {("t", 0): "iTime", ("path", 0): "SHD_PATH"}
TABLE_PATTERNS = tuple(p for p in PATTERNS if p != "random")


def prelude() -> str:
    return resources.files("shd_backend_glsl").joinpath("prelude.glsl").read_text()


def literal(x: float) -> str:
    """A float32 literal for a double constant. Beyond float's range a constant keeps its
    role: one above FLT_MAX (a cap such as the largest double) becomes FLT_MAX, a non-zero
    one below the smallest normal float (a floor such as 1e-300, which float would flush
    to 0) becomes +-FLT_MIN; inf and NaN are the prelude's shd_inf and shd_nan."""
    if math.isnan(x):
        return "shd_nan"
    if math.isinf(x):
        return "shd_inf" if x > 0 else "(-shd_inf)"
    if x != 0.0 and abs(x) < FLT_MIN:
        x = math.copysign(FLT_MIN, x)
    x = max(-FLT_MAX, min(FLT_MAX, x))
    text = format(float(np.float32(x)), ".9g")
    if abs(float(text)) > FLT_MAX:  # FLT_MAX's nearest 9 digits lie above it, and ANGLE
        text = ("-" if x < 0 else "") + FLT_MAX_TEXT  # reads such a literal as inf
    if not any(ch in text for ch in ".en"):
        text += ".0"
    return f"({text})" if text.startswith("-") else text


def glsl_expr(op_name: str) -> str:
    """An op's GLSL expression: its `glsl` column, or its C one where the two agree."""
    row = OPS[op_name]
    return row.glsl if row.glsl is not None else row.c


class GlslEmitter(Emitter):
    REAL, INT, UINT = "float", "int", "uint"
    literal = staticmethod(literal)

    def decl(self, type_: str, v: str, expr: str) -> str:
        return f"{type_} {v} = {expr};"  # GLSL's const takes constant expressions only

    def cast(self, type_: str, expr: str) -> str:
        return f"{type_}({expr})"

    def finite(self, expr: str) -> str:
        return f"!(isnan({expr}) || isinf({expr}))"

    def hex32(self, value: int) -> str:
        return f"{value:#010x}u"

    def expr(self, node: Node, args: list[str]) -> str:
        return glsl_expr(node.op).format(*args)

    def input_expr(self, node: Node) -> str:
        if node.attrs[0] == "#point":
            return "shd_point"
        if node.attrs in self.var_slot:
            return f"shd_v[{self.var_slot[node.attrs]}]"
        return f"shd_u[{self.uni_slot[node.attrs]}]"

    def body_emitter(self, body: Dag, group: str) -> Emitter:
        return _GlslBody(body, group, self.lazy, self.tables)

    def line_mark(self, file: str, line: int) -> str:
        # GLSL's #line takes no file name, and a comment keeps the log's line numbers the
        # generated file's own
        return f"// {file}:{line}"

    def random_draws(self, node, point, random):
        raise InputError("the 'random' sample pattern draws with 64-bit integer hashes, which "
                         "GLSL ES does not have; the GLSL backend takes the table patterns ("
                         + ", ".join(TABLE_PATTERNS) + ")")

    def table_text(self, name: str, flat) -> str:
        rows = [", ".join(literal(float(x)) for x in flat[k:k + 6]) for k in range(0, len(flat), 6)]
        return "\n".join([f"const float {name}[{len(flat)}] = float[{len(flat)}]("]
                         + ["  " + r + ("," if k < len(rows) - 1 else "") for k, r in enumerate(rows)]
                         + [");"])

    def function(self) -> str:
        """The tables and `shd_eval` (see the module doc)."""
        hoisted, body = self.point_code()
        outs = _padded(self.layout.outputs)
        lines = [f"void shd_eval(float shd_v[{max(1, len(self.layout.varying))}], "
                 f"float shd_u[{max(1, len(self.layout.uniform))}], float shd_point, "
                 f"out float shd_o[{outs}]) {{"]
        lines += ["  " + h for h in hoisted + body]
        for k in range(outs):
            val = self.name(self.dag.outputs[k]) if k < len(self.dag.outputs) else "0.0"
            lines.append(f"  shd_o[{k}] = {val};")
        lines.append("}")
        return "\n".join([*self.tables.values(), "", *lines])


class _GlslBody(BodyEmitter, GlslEmitter):
    """A group's body in GLSL."""


def _padded(n: int) -> int:
    return max(4, -(-n // 4) * 4)


@dataclass(frozen=True)
class Shader:
    """A generated fragment shader and what feeding it takes."""

    source: str
    flavor: str
    layout: Layout
    uniforms: dict  # uniform lane (name, lane) -> the GLSL uniform (or macro) it is read from


def emit(dag: Dag, layout: Layout, flavor: str, name: str = "<program>",
         fit: tuple[float, float] | None = None, lazy: bool = True, path: float = 1.0) -> Shader:
    """The fragment shader of `dag` (a Variant's) taking its inputs in `layout`; `path`: the
    camera path a Shadertoy shader is written for (its SHD_PATH)."""
    if flavor not in FLAVORS:
        raise InputError(f"no GLSL flavor '{flavor}' (flavors: {', '.join(FLAVORS)})")
    em = GlslEmitter(dag, layout, lazy)
    function = em.function()
    if flavor == "points":
        return Shader(_points(function, layout, name), flavor, layout, {})
    bad = [f"{n}[{k}]" if k else n for n, k in layout.varying if (n, k) not in PIXEL_LANES]
    if bad:
        raise InputError(f"a {flavor} shader takes its per-point inputs from the pixel (x and "
                         f"y); {', '.join(bad)} also varies here: make it a per-call input")
    uniforms = {}
    for n, k in layout.uniform:
        if flavor == "shadertoy":
            if (n, k) not in SHADERTOY_INPUTS:
                raise InputError(f"a Shadertoy shader has no source for input '{n}' (it has "
                                 "iTime for t and a #define for path); take --flavor glsl330 "
                                 "or es300, where every per-call input is a uniform")
            uniforms[(n, k)] = SHADERTOY_INPUTS[(n, k)]
        else:
            uniforms[(n, k)] = f"shd_{n}" + (f"_{k}" if _lanes(layout, n) > 1 else "")
    text = _frame(function, layout, flavor, uniforms, name, fit, path)
    return Shader(text, flavor, layout, uniforms)


def _lanes(layout: Layout, name: str) -> int:
    return sum(1 for n, _ in (*layout.varying, *layout.uniform) if n == name)


def _header(flavor: str, name: str, path: float = 1.0) -> list[str]:
    head = [f"// Generated by shd from {name.replace(chr(10), ' ')}: do not edit."]
    if flavor == "shadertoy":
        return head + ["// Paste into a Shadertoy image tab. Camera path of a scene: 1 or 2.",
                       f"#define SHD_PATH {literal(path)}"]
    if flavor == "es300":
        return ["#version 300 es", *head, "precision highp float;", "precision highp int;"]
    return ["#version 330 core", *head]


def _frame(function: str, layout: Layout, flavor: str, uniforms: dict, name: str,
           fit, path: float) -> str:
    toy = flavor == "shadertoy"
    res = "iResolution.xy" if toy else "shd_resolution"
    lines = _header(flavor, name, path)
    if not toy:
        lines += ["uniform vec2 shd_resolution;  // the canvas, in pixels"]
        lines += [f"uniform float {u};" for u in dict.fromkeys(uniforms.values())]
        lines += ["out vec4 shd_color;"]
    lines += ["", prelude(), function, ""]
    scale = (f"vec2({literal(fit[0])}, {literal(fit[1])}) / {res}" if fit else "vec2(1.0)")
    var = [("p.x" if key == ("x", 0) else "p.y") for key in layout.varying]
    uni = [uniforms[key] for key in layout.uniform]
    body = [
        "  // this project's pixels: y down from the top edge (GL's fragCoord: y up)",
        f"  vec2 from_top = vec2(coord.x, {res}.y - coord.y);",
        f"  vec2 p = from_top * {scale};",
        f"  float point = floor(from_top.y) * {res}.x + floor(from_top.x);",
        f"  float v[{max(1, len(var))}] = float[{max(1, len(var))}]({', '.join(var) or '0.0'});",
        f"  float u[{max(1, len(uni))}] = float[{max(1, len(uni))}]({', '.join(uni) or '0.0'});",
        f"  float o[{_padded(layout.outputs)}];",
        "  shd_eval(v, u, point, o);",
    ]
    if toy:
        lines += ["void mainImage(out vec4 fragColor, in vec2 fragCoord) {",
                  "  vec2 coord = fragCoord;", *body, "  " + _color(layout.outputs, "fragColor"), "}"]
    else:
        lines += ["void main() {", "  vec2 coord = gl_FragCoord.xy;", *body,
                  "  " + _color(layout.outputs, "shd_color"), "}"]
    return "\n".join(lines) + "\n"


def _color(outputs: int, target: str) -> str:
    if outputs == 1:
        return f"{target} = vec4(vec3(o[0]), 1.0);"
    if outputs == 2:
        return f"{target} = vec4(o[0], o[1], 0.0, 1.0);"
    if outputs == 3:
        return f"{target} = vec4(o[0], o[1], o[2], 1.0);"
    return f"{target} = vec4(o[0], o[1], o[2], o[3]);"


def _points(function: str, layout: Layout, name: str) -> str:
    nv, nu = max(1, len(layout.varying)), max(1, len(layout.uniform))
    reads = [f"  v[{k}] = texelFetch(shd_inputs, ivec2(col, {k} * shd_rows + row), 0).r;"
             for k in range(len(layout.varying))]
    return "\n".join(_header("glsl330", name) + [
        "// points: lane k of point i at texel (i % shd_width, k * shd_rows + i / shd_width)",
        "uniform sampler2D shd_inputs;",
        "uniform int shd_width;",
        "uniform int shd_rows;",
        "uniform int shd_lane0;",
        "uniform float shd_point0;",
        f"uniform float shd_uniforms[{nu}];",
        "out vec4 shd_color;",
        "", prelude(), function, "",
        "void main() {",
        "  int col = int(gl_FragCoord.x), row = int(gl_FragCoord.y);",
        f"  float v[{nv}];",
        "  v[0] = 0.0;",
        *reads,
        f"  float o[{_padded(layout.outputs)}];",
        "  shd_eval(v, shd_uniforms, shd_point0 + float(row * shd_width + col), o);",
        "  shd_color = vec4(o[shd_lane0], o[shd_lane0 + 1], o[shd_lane0 + 2], o[shd_lane0 + 3]);",
        "}", ""])
