"""gl: run generated fragment shaders on an OpenGL 3.3+ context (moderngl; headless through
EGL, e.g. Mesa's llvmpipe on a machine without a GPU).

A shader is drawn as one full-screen triangle into an RGBA32F texture and read back with
numpy (GL's row 0 is the bottom row; `draw` returns rows from the top). A compile error in
a generated shader is an InternalError that names the shader and the log's first error with
the generated line it points at. Without moderngl or an EGL driver, `context()` raises
GlUnavailable saying what to install.
"""
from __future__ import annotations

import re
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from shd_lang.diagnostics import InputError, InternalError

from .emit import Shader

DEBIAN_PACKAGES = ("libegl1", "libegl-mesa0", "libgl1-mesa-dri", "libgles2")
INSTALL_HINT = ("pip install 'shd-smooth[gpu]' (moderngl) and, on Debian, apt-get install "
                + " ".join(DEBIAN_PACKAGES))

# the shadertoy flavor defines mainImage; this is what shadertoy.com wraps it in
SHADERTOY_WRAP = ("#version 300 es\nprecision highp float;\nprecision highp int;\n"
                  "uniform vec3 iResolution;\nuniform float iTime;\nout vec4 shd_fragColor;\n")
SHADERTOY_MAIN = "\nvoid main() { mainImage(shd_fragColor, gl_FragCoord.xy); }\n"


class GlUnavailable(InputError):
    """No OpenGL 3.3 context can be made here; the message says what to install."""


_CONTEXT = None


def context():
    """The process's headless OpenGL context (made on first use)."""
    global _CONTEXT
    if _CONTEXT is None:
        try:
            import moderngl
        except ImportError:
            raise GlUnavailable("moderngl is not installed: " + INSTALL_HINT) from None
        try:
            ctx = moderngl.create_context(standalone=True, backend="egl")
        except Exception as e:  # glcontext reports a missing libEGL or driver as several kinds
            raise GlUnavailable(f"no headless OpenGL context through EGL ({e}): "
                                + INSTALL_HINT) from None
        if ctx.version_code < 330:
            raise GlUnavailable(f"OpenGL {ctx.version_code} is older than 3.3")
        _CONTEXT = ctx
    return _CONTEXT


def renderer() -> str:
    """The GL renderer's name (e.g. 'llvmpipe (LLVM 15.0.6, 256 bits)')."""
    return context().info["GL_RENDERER"]


def _vertex(version_line: str) -> str:
    # one triangle covering the viewport: (-1, -1), (3, -1), (-1, 3)
    return (version_line + "\nvoid main() {\n"
            "  vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, "
            "float((gl_VertexID & 2) << 1) - 1.0);\n"
            "  gl_Position = vec4(p, 0.0, 1.0);\n}\n")


def fragment_source(shader: Shader) -> tuple[str, int]:
    """(the source to compile, how many lines precede the generated text in it)."""
    if shader.flavor == "shadertoy":
        return SHADERTOY_WRAP + shader.source + SHADERTOY_MAIN, SHADERTOY_WRAP.count("\n")
    return shader.source, 0


@dataclass
class Compiled:
    shader: Shader
    program: object  # moderngl.Program
    vao: object

    def set(self, name: str, value) -> bool:
        """Set a uniform if the compiled program kept it (unused ones are dropped)."""
        try:
            u = self.program[name]
        except KeyError:
            return False
        if isinstance(value, (list, tuple, np.ndarray)):
            u.write(np.asarray(value, dtype=np.float32).tobytes())
        else:
            u.value = value
        return True


def compile_shader(shader: Shader, name: str) -> Compiled:
    """Compile and link `shader`; an InternalError naming `name` and the failing line."""
    import moderngl

    ctx = context()
    source, offset = fragment_source(shader)
    version = source.splitlines()[0] if source.startswith("#version") else "#version 330 core"
    try:
        program = ctx.program(vertex_shader=_vertex(version), fragment_shader=source)
    except moderngl.Error as e:
        raise InternalError(compile_error(str(e), source, offset, name, shader.flavor)) from None
    return Compiled(shader, program, ctx.vertex_array(program, []))


_LOG_LINE = re.compile(r"\b0[:(](\d+)")


def compile_error(log: str, source: str, offset: int, name: str, flavor: str) -> str:
    lines = [ln for ln in log.splitlines() if ln.strip()]
    first = next((ln for ln in lines if "error" in ln.lower() and _LOG_LINE.search(ln)),
                 lines[0] if lines else "(no log)")
    text = f"the GLSL ({flavor}) generated for {name} does not compile: {first.strip()}"
    m = _LOG_LINE.search(first)
    src = source.splitlines()
    if m and 1 <= int(m.group(1)) <= len(src):
        n = int(m.group(1))
        text += f"\n  generated line {n - offset}: {src[n - 1].strip()}"
    return text


@contextmanager
def _target(width: int, height: int, textures):
    """A width x height RGBA32F framebuffer in use, `textures` ((location, texture)) bound;
    released on leaving."""
    ctx = context()
    target = ctx.texture((width, height), 4, dtype="f4")
    fbo = ctx.framebuffer(color_attachments=[target])
    try:
        fbo.use()
        for loc, tex in textures:
            tex.use(location=loc)
        yield fbo
    finally:
        fbo.release()
        target.release()


def _render(c: Compiled) -> None:
    import moderngl

    c.vao.render(moderngl.TRIANGLES, vertices=3)
    context().finish()


def draw(c: Compiled, width: int, height: int, textures=()) -> np.ndarray:
    """One draw of `c` into a width x height RGBA32F target: (height, width, 4) float32,
    row 0 the bottom row (GL's order). `textures`: (location, moderngl texture) to bind."""
    with _target(width, height, textures) as fbo:
        _render(c)
        data = fbo.read(components=4, dtype="f4")
    return np.frombuffer(data, dtype=np.float32).reshape(height, width, 4).copy()


def timed_draws(c: Compiled, width: int, height: int, repeats: int, textures=()) -> list[float]:
    """Seconds of each of `repeats` draws (after a warm-up), each ended by glFinish."""
    out = []
    with _target(width, height, textures):
        context().finish()
        for k in range(repeats + 1):
            start = time.perf_counter()
            _render(c)
            if k:
                out.append(time.perf_counter() - start)
    return out


def input_texture(values: np.ndarray):
    """A nearest-filtered R32F texture holding `values` (rows, width), row 0 first."""
    import moderngl

    rows, width = values.shape
    tex = context().texture((width, rows), 1, data=np.ascontiguousarray(values, np.float32).tobytes(),
                            dtype="f4")
    tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    return tex
