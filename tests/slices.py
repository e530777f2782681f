"""Deterministic slices of the test matrices: the default run takes a slice, `-m slow` the rest.

A slice is never a random sample: it is chosen so that what it leaves out is covered in
another way, and tests/test_slices.py checks that it still covers every op, every rule and
both backends.

- `scene_params(order, offset)`: the 63 benchmark combinations (7 shaders x 3 parallax
  mappings x 3 geometries) as pytest params, all but 21 marked slow. The 21 are a covering
  array of strength 2: shader i with parallax j on geometry (i + j + offset) mod 3, so every
  shader meets every parallax mapping and every geometry, and every parallax mapping every
  geometry. The three offsets 0, 1, 2 are disjoint and together hold all 63, so three tests
  that take different offsets run every combination once between them.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from shd_lang.scene import GEOMETRIES, PARALLAX

ROOT = Path(__file__).resolve().parent.parent
SHADERS = ("bricks", "checkerboard", "circles", "color_circles", "fire", "quadratic_sine",
           "zigzag")


def in_scene_slice(shader: str, parallax: str, geometry: str, offset: int) -> bool:
    i, j, k = SHADERS.index(shader), PARALLAX.index(parallax), GEOMETRIES.index(geometry)
    return (i + j + offset) % len(GEOMETRIES) == k


def scene_params(order: str, offset: int) -> list:
    """Params for `@pytest.mark.parametrize(order, ...)`, where `order` names the three
    arguments, e.g. "shader,par,geom" (shader, parallax, geometry in any order, any names;
    the id joins the values in that order, as stacked parametrize decorators would)."""
    names = [n.strip() for n in order.split(",")]
    roles = [_role(n) for n in names]
    out = []
    for shader in SHADERS:
        for parallax in PARALLAX:
            for geometry in GEOMETRIES:
                value = {"shader": shader, "parallax": parallax, "geometry": geometry}
                args = [value[r] for r in roles]
                slow = not in_scene_slice(shader, parallax, geometry, offset)
                out.append(pytest.param(*args, id="-".join(args),
                                        marks=[pytest.mark.slow] if slow else []))
    return out


def _role(name: str) -> str:
    for role in ("shader", "parallax", "geometry"):
        if role.startswith(name[:3]):
            return role
    raise ValueError(f"{name!r} is not a shader, parallax or geometry argument")


# ---- the corpus under the smoothing rules ------------------------------------------------
RULES = ("gaussian", "gaussian:rho=affine", "exact", "dorn", "box", "tent", "truncated",
         "mc:4", "mc:32")
# Programs whose DAG has more than BIG_NODES nodes run only in the slow matrices (loops_more,
# 10,046 nodes, took 6-8 s a test through C); test_slices.py keeps this list true.
BIG_NODES = 5000
BIG_PROGRAMS = ("loops_more",)
# Per rule, corpus programs in whose DAGs every op that has that rule occurs (for exact and
# mc: every op of the corpus), small ones first, plus a select-heavy program (example_rings,
# builtins_select) for the C emitter's lazy branches. test_slices.py checks the coverage.
_EVERY_OP = ("degenerate_nonfinite", "builtins_minmax", "builtins_trig", "bool_variables",
             "builtins_inverse_trig", "operators_compare", "operators_arith",
             "builtins_rounding")
_COMPACT = ("builtins_rounding", "builtins_sqrt_pow", "builtins_trig", "builtins_exp_log",
            "builtins_inverse_trig", "builtins_mod", "operators_arith")
_SELECTS = ("example_rings", "builtins_select")
COVER = {
    "gaussian": _EVERY_OP + _SELECTS,
    "gaussian:rho=affine": _EVERY_OP + _SELECTS,
    "exact": _EVERY_OP + _SELECTS,
    "dorn": _EVERY_OP + _SELECTS,
    "box": _COMPACT + _SELECTS,
    "tent": _COMPACT + _SELECTS,
    "truncated": ("builtins_mod", "builtins_rounding") + _SELECTS,
    "mc:4": _EVERY_OP + _SELECTS,
    "mc:32": _EVERY_OP + _SELECTS,
}


def rule_for_program(stems: list[str], stem: str) -> str:
    """The rule a program gets in the default smoothing run beside the covers: the rules in
    turn, by the program's place in the sorted corpus, so each program is smoothed once."""
    return RULES[sorted(stems).index(stem) % len(RULES)]


# (program, rule) pairs whose C gcc cannot build within the build's limit (COMPILE_TIMEOUT,
# 600 s): the C backend's known limit, not a test to wait for. loops_more under dorn is
# 53,608 lines of C, 4,800 selects and 4,800 min/max calls in one loop body; gcc -O2 was
# still compiling it after 12 minutes on an idle core (if-conversion and PRE grow faster than
# the code: deep_expressions under dorn, 12,425 lines, takes 24 s).
C_TOO_LARGE = {("loops_more", "dorn"): "gcc takes over 600 s (the build limit) on the 53,608 "
               "lines of C of loops_more under dorn"}


def corpus_params(paths, every_program: bool, backend: str = "interp") -> list:
    """(path, rule) params for every corpus program under every rule; the default run takes
    the covers, and with `every_program` also each program once (rule_for_program), all
    but the BIG_PROGRAMS programs. For the C backend, the C_TOO_LARGE pairs are skipped, saying why."""
    stems = [p.stem for p in paths]
    out = []
    for path in paths:
        for rule in RULES:
            fast = path.stem not in BIG_PROGRAMS and (
                path.stem in COVER[rule]
                or (every_program and rule_for_program(stems, path.stem) == rule))
            marks = [] if fast else [pytest.mark.slow]
            if backend == "c" and (path.stem, rule) in C_TOO_LARGE:
                marks.append(pytest.mark.skip(reason=C_TOO_LARGE[(path.stem, rule)]))
            out.append(pytest.param(path, rule, id=f"{path.stem}-{rule}", marks=marks))
    return out


def plain_params(paths) -> list:
    """Every corpus program, the BIG_PROGRAMS ones marked slow."""
    return [pytest.param(p, id=p.stem, marks=[pytest.mark.slow] if p.stem in BIG_PROGRAMS else [])
            for p in paths]
