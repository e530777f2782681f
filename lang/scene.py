"""Binding a shader to a scene: compose pixel → camera ray → surface → parallax → shade →
background select into one program, `main(float x, float y, float t, float path)`.

A shader is a .shd file with a `shade` function that asks for what it needs by parameter
name (any subset, any order) and returns a float (grey, replicated to RGB) or a vec3:

    position  vec3   hit point P                 normal    vec3   shading normal N'
    uv        vec2   texture coords (u', v')     tangent   vec3   T (along increasing u)
    binormal  vec3   B (along increasing v)      light     vec3   unit light direction L
    viewer    vec3   unit direction to camera V  time      float  t

A geometry is a stdlib module `geometry/NAME` defining surface_hit (bool), surface_position,
surface_uv, surface_normal, surface_tangent, surface_binormal, surface_viewer and
surface_light, each taking (float x, float y, float t, float path). A parallax mapping is a
module `parallax/NAME` defining parallax_uv and parallax_normal, each taking
(vec2 uv, vec3 N, vec3 Ts, vec3 Bs, vec3 V, float t) with Ts, Bs the dual frame vectors.
Everything is inlined; whatever the shader does not ask for is pruned from the DAG. The
program comes with its binding (shd_lang.binding): x and y per pixel, each Gaussian with
sigma 0.5 px; t and path per-frame uniforms.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from . import syntax as S
from .binding import Binding, Bound
from .diagnostics import CompileError, Diagnostic, Note, Span
from .loader import STDLIB, load_program, read_source
from .typecheck import build_dag

GEOMETRIES = ("plane", "sphere", "saddle")
PARALLAX = ("none", "bumps", "ripples")
SHADE_PARAMS = {"position": ("vec3", "P"), "uv": ("vec2", "uv"), "normal": ("vec3", "N"),
                "tangent": ("vec3", "T"), "binormal": ("vec3", "B"), "light": ("vec3", "L"),
                "viewer": ("vec3", "V"), "time": ("float", "t")}


@dataclass(frozen=True)
class Scene:
    geometry: str = "plane"
    parallax: str = "none"

    def validate(self) -> None:
        for kind, name, folder in (("geometry", self.geometry, "geometry"),
                                   ("parallax mapping", self.parallax, "parallax")):
            if not (STDLIB / folder / f"{name}.shd").is_file():
                known = sorted(p.stem for p in (STDLIB / folder).glob("*.shd"))
                raise CompileError([Diagnostic(f"unknown {kind} '{name}'", None,
                                               (Note(f"available: {', '.join(known)}"),))])


def _shade_function(modules: list[S.Module], shader_file: str) -> S.Function:
    for m in modules:
        if m.file == shader_file:
            for item in m.items:
                if isinstance(item, S.Function) and item.name == "shade":
                    return item
    raise CompileError([Diagnostic(f"{shader_file} has no 'shade' function", Span(
        shader_file, 1, 1, 1, 2), (Note("a shader defines e.g. vec3 shade(vec2 uv, vec3 normal,"
                                        " vec3 light, vec3 viewer)"),))])


def driver_source(shader_path: Path, shade: S.Function, scene: Scene) -> str:
    args, errors = [], []
    for p in shade.params:
        want = SHADE_PARAMS.get(p.name)
        if want is None:
            errors.append(Diagnostic(f"'shade' parameter '{p.name}' is not something a scene "
                                     "provides", p.span,
                                     (Note("scene inputs: " + ", ".join(SHADE_PARAMS)),)))
        elif p.type.name != want[0]:
            errors.append(Diagnostic(f"'shade' parameter '{p.name}' must be a {want[0]}, not "
                                     f"{p.type.name}", p.type.span))
        else:
            args.append(want[1])
    if shade.ret.name not in ("float", "vec3"):
        errors.append(Diagnostic(f"'shade' must return float or vec3, not {shade.ret.name}",
                                 shade.ret.span))
    if errors:
        raise CompileError(errors)
    g = "x, y, t, path"
    return f'''import "{shader_path.resolve()}";
import "geometry/{scene.geometry}";
import "parallax/{scene.parallax}";
import "frame";
vec3 main(float x, float y, float t, float path) {{
    bool hit = surface_hit({g});
    vec3 P = surface_position({g});
    vec2 uv0 = surface_uv({g});
    vec3 N0 = surface_normal({g});
    vec3 T = surface_tangent({g});
    vec3 B = surface_binormal({g});
    vec3 V = surface_viewer({g});
    vec3 L = surface_light({g});
    vec3 Ts = dual_tangent(T, B, N0);
    vec3 Bs = dual_binormal(T, B, N0);
    vec2 uv = parallax_uv(uv0, N0, Ts, Bs, V, t);
    vec3 N = parallax_normal(uv0, N0, Ts, Bs, V, t);
    vec3 c = vec3(shade({", ".join(args)}));
    return select(hit, c, vec3(0.0));
}}
'''


def compile_scene(shader_path: str | Path, scene: Scene) -> Bound:
    """The program of `shader_path` bound to `scene`, main(x, y, t, path) -> vec3, with the
    pixel binding."""
    scene.validate()
    shader_path = Path(shader_path)
    text = read_source(shader_path)
    modules, sources = load_program(text, str(shader_path))
    try:
        shade = _shade_function(modules, str(shader_path))
        driver = driver_source(shader_path, shade, scene)
    except CompileError as exc:
        raise CompileError(exc.diagnostics, sources) from None
    name = f"<scene {scene.geometry}/{scene.parallax}>"
    modules, sources = load_program(driver, name, sources)
    return Bound(build_dag(modules, "main", sources), Binding.pixels())
