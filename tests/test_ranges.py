"""Static ranges (lang/intervals.py, lang/passes/ranges.py) and the rules' projection onto them
(lang/rules/lower.py): every op's interval holds every value the op takes on points inside its
arguments' intervals; every node of the benchmark scenes stays inside its range on random
pixels; normalize, Cauchy-Schwarz and reflection give the bounds that
docs/smoothing.md#ranges-every-rule-stays-inside-its-nodes-range states; and a smoothed program's means stay in range where the rule alone would blow up."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shd_lang import gabor
from shd_lang import intervals as I
from shd_lang.compile import compile_source
from shd_lang.dag import Dag
from shd_lang.interp import evaluate
from shd_lang.ops import OPS
from shd_lang.passes.ranges import ranges
from shd_lang.rules.lower import lower
from shd_lang.rules.registry import LANGUAGE_OPS
from shd_lang.rules.schedule import Schedule

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
BOOL_ARG_OPS = ("and", "or", "not", "select")
RANGED = [op for op in LANGUAGE_OPS if OPS[op].rng is not None and op not in ("gabor",)]


def test_every_language_op_has_a_range():
    assert not [op for op in LANGUAGE_OPS if OPS[op].rng is None]


def endpoint():
    return st.one_of(st.floats(-1e3, 1e3), st.floats(-1e300, 1e300),
                     st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, math.inf, -math.inf]))


@st.composite
def interval(draw):
    a, b = draw(endpoint()), draw(endpoint())
    lo, hi = min(a, b), max(a, b)
    if lo == math.inf or hi == -math.inf:  # no real value in it
        return (0.0, 0.0)
    if draw(st.booleans()):
        return (lo, lo) if math.isfinite(lo) else (0.0, 0.0)
    return (lo, hi)


def inside(iv, u: np.ndarray) -> np.ndarray:
    """Points of the interval (its infinite ends stand for +-1e300), its ends included."""
    lo, hi = max(iv[0], -1e300), min(iv[1], 1e300)
    pts = lo * (1.0 - u) + hi * u
    pts = np.concatenate([pts, [lo, hi]])
    return np.clip(pts, lo, hi)


@pytest.mark.parametrize("op", RANGED)
@settings(max_examples=int(__import__("os").environ.get("RANGE_EXAMPLES", "60")), deadline=None)
@given(data=st.data())
def test_an_ops_range_holds_its_values(op, data):
    row = OPS[op]
    ivs, pts = [], []
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    for k, kind in enumerate(row.args):
        if kind == "b" or (op == "select" and k == 0):
            iv = data.draw(st.sampled_from([(0.0, 0.0), (1.0, 1.0), (0.0, 1.0)]))
            p = np.where(rng.random(66) < 0.5, iv[0], iv[1])
        else:
            iv = data.draw(interval())
            p = inside(iv, rng.random(64))
        ivs.append(iv)
        pts.append(p)
    n = min(len(p) for p in pts)
    pts = [rng.permutation(p)[:n] for p in pts]
    lo, hi = row.rng(*ivs)
    assert lo <= hi
    with np.errstate(all="ignore"):
        vals = np.asarray(row.fn(*pts), dtype=np.float64)
    vals = vals[~np.isnan(vals)]
    bad = vals[(vals < lo) | (vals > hi)]
    assert bad.size == 0, (op, ivs, (lo, hi), bad[:5])


def test_gabor_stays_inside_its_bound():
    rng = np.random.default_rng(3)
    u, v = rng.uniform(-3e4, 3e4, 20000), rng.uniform(-3e4, 3e4, 20000)
    b = gabor.bound()
    assert np.abs(gabor.gabor(u, v)).max() <= b and b < 100.0


def all_nodes(dag: Dag) -> Dag:
    """The same DAG with every float node an output, to read every node's value."""
    floats = tuple(nid for nid, n in dag.nodes.items() if n.kind == "f" and n.op != "mc")
    return Dag(dag.nodes, dag.inputs, floats, dag.out_type, dag.spans, dag.entry, dag.sources,
               dag.regions)


@pytest.mark.parametrize("shader", ["bricks", "checkerboard", "circles", "color_circles", "fire",
                                    "quadratic_sine", "zigzag"])
@pytest.mark.parametrize("geometry,parallax", [("plane", "bumps"), ("sphere", "ripples"),
                                               ("saddle", "none")])
def test_every_scene_node_stays_in_its_range(shader, geometry, parallax):
    from shd_lang.scene import Scene, compile_scene

    dag, binding = compile_scene(str(EXAMPLES / f"{shader}.shd"), Scene(geometry, parallax))
    r = ranges(dag)
    full = all_nodes(dag)
    rng = np.random.default_rng(1)
    n = 400
    inputs = {"x": rng.uniform(0, 480, n), "y": rng.uniform(0, 320, n), "t": rng.uniform(0, 6, n),
              "path": np.where(rng.random(n) < 0.5, 1.0, 2.0)}
    inputs = {d.name: inputs[d.name] for d in dag.inputs}
    with np.errstate(all="ignore"):
        vals = evaluate(full, inputs, n)
    for nid, row in zip(full.outputs, vals):
        lo, hi = r[nid]
        row = row[~np.isnan(row)]
        assert np.all((row >= lo) & (row <= hi)), (dag.nodes[nid].op, (lo, hi), row.min(), row.max())
    outs = [r[o] for o in dag.outputs]
    assert all(math.isfinite(lo) and math.isfinite(hi) for lo, hi in outs), outs


def out_range(src: str):
    dag = compile_source(src)
    return ranges(dag)[dag.outputs[0]]


def test_normalize_gives_unit_components_and_cauchy_schwarz_bounds_dots():
    head = "float main(float x, float y, float z, float a, float b, float c) {\n"
    n = "vec3 N = normalize(vec3(x, y, z));\n"
    assert out_range(head + n + "return N.y; }") == pytest.approx((-1.0, 1.0))
    lo, hi = out_range(head + n + "return dot(N, vec3(0.6, 0.0, 0.8)); }")
    assert hi == pytest.approx(1.0) and lo == pytest.approx(-1.0)
    v = "vec3 V = normalize(vec3(a, b, c));\n"
    assert out_range(head + n + v + "return dot(N, V); }") == pytest.approx((-1.0, 1.0))
    # a folded constant lane (the saddle's normal has y = -1)
    c = "vec3 C = normalize(vec3(x, -1.0, z));\n"
    # (-1 / sqrt(x*x + 1 + z*z): the squares are never negative, so it is in [-1, 0])
    assert out_range(head + c + "return C.y; }") == pytest.approx((-1.0, 0.0))
    assert out_range(head + c + "return dot(C, vec3(0.6, 0.0, 0.8)); }")[1] == pytest.approx(1.0)
    # not a unit vector: x / sqrt(y*y + z*z) is unbounded
    assert out_range(head + "return x / sqrt(y * y + z * z); }") == (-math.inf, math.inf)


@pytest.mark.parametrize("m", ["max(dot(L, N), 0.0)", "dot(L, N)"])
def test_a_reflection_has_the_length_of_the_reflected_vector(m):
    src = ("float main(float x, float y, float z, float a, float b, float c) {\n"
           "vec3 N = normalize(vec3(x, y, z)); vec3 V = normalize(vec3(a, b, c));\n"
           "vec3 L = vec3(0.36, 0.48, 0.8);\n"  # |L| = 1
           f"vec3 R = 2.0 * {m} * N - L;\n"
           "return pow(max(dot(R, V), 0.0), 50.0); }")
    lo, hi = out_range(src)
    assert lo == 0.0 and hi == pytest.approx(1.0, rel=1e-12)
    # the same with the wrong weight on one lane is no reflection: unbounded by the analysis
    wrong = src.replace("- L;", "- vec3(0.36, 0.48, 0.7);")
    assert out_range(wrong)[1] > 2.0


def test_gaussian_means_stay_inside_the_range_where_the_rule_alone_blows_up():
    """x / y with y near 0 has a huge Gaussian variance; its clamp is in [0, 1], and exp of 20
    times it in [1, e^20], but exp's Gaussian moment e^(mu + v/2) of a variable with variance
    up to 20^2/4 goes far past e^20: the projection keeps it in range. (pow(s, 50) of the
    same base used to be the example; the clamped-Gaussian model now keeps that one in range
    by itself: tests/rules/test_rules_clamped.py.)"""
    src = ("float main(float x, float y) { float s = clamp(x / (y - 0.5), 0.0, 1.0);\n"
           "return exp(20.0 * s); }")
    dag = compile_source(src)
    pts = {"x": np.linspace(-1.0, 1.0, 41), "y": np.linspace(0.45, 0.55, 41)}
    sm = lower(dag, Schedule.uniform("gaussian"), {"x": 0.5, "y": 0.5})
    m = evaluate(sm.dag, pts)[0]
    top = math.exp(20.0) * (1.0 + 1e-12)  # exp's range is rounded outward
    assert np.all((m >= 1.0 - 1e-15) & (m <= top))
    # and without it the same rules leave [1, e^20]: the projection is what holds it
    from shd_lang.rules.lower import Lowerer
    orig = Lowerer._in_range
    try:
        Lowerer._in_range = lambda self, nid, st, *_: st
        raw = evaluate(lower(dag, Schedule.uniform("gaussian"), {"x": 0.5, "y": 0.5}).dag, pts)[0]
    finally:
        Lowerer._in_range = orig
    assert np.nanmax(raw) > top


def test_a_rotation_keeps_the_length_of_what_it_turns():
    """(p c - q s)^2 + (p s + q c)^2 = p^2 + q^2 for c, s the cosine and sine of one angle:
    with q = 3 the length is at least 3, also when the rotation is written with negations
    (Ry's -p sin + q cos) or applied twice (a camera's pitch, then its yaw)."""
    head = "float main(float p, float q, float a, float b) {\n"
    one = "vec2 v = vec2(p * cos(a) - 3.0 * sin(a), p * sin(a) + 3.0 * cos(a));\n"
    assert out_range(head + one + "return length(v); }")[0] == pytest.approx(3.0)
    neg = "vec2 v = vec2(p * cos(a) + 3.0 * sin(a), -p * sin(a) + 3.0 * cos(a));\n"
    assert out_range(head + neg + "return length(v); }")[0] == pytest.approx(3.0)
    twice = ("vec3 d = vec3(p, q * cos(a) - 3.0 * sin(a), q * sin(a) + 3.0 * cos(a));\n"
             "vec3 e = vec3(d.x * cos(b) + d.z * sin(b), d.y, -d.x * sin(b) + d.z * cos(b));\n")
    assert out_range(head + twice + "return length(e); }")[0] == pytest.approx(3.0)
    # the cross terms do not cancel (both +): no rotation, no bound
    wrong = "vec2 v = vec2(p * cos(a) + 3.0 * sin(a), p * sin(a) + 3.0 * cos(a));\n"
    assert out_range(head + wrong + "return length(v); }")[0] == 0.0
    # two different angles: no rotation either
    mixed = "vec2 v = vec2(p * cos(a) - 3.0 * sin(a), p * sin(b) + 3.0 * cos(b));\n"
    assert out_range(head + mixed + "return length(v); }")[0] == 0.0


@pytest.mark.parametrize("geometry", ["plane", "sphere", "saddle"])
def test_every_cameras_ray_is_at_least_half_the_image_width_long(geometry):
    """The unnormalised ray (x - W/2, y +- ..., +-W/2), turned by the camera: the static range
    of its length starts at W/2 = 240, so a Monte-Carlo group that samples that length from a
    wide smoothed marginal divides by at least 240, never by 0."""
    from shd_lang.scene import Scene, compile_scene

    dag, _ = compile_scene(str(EXAMPLES / "checkerboard.shd"), Scene(geometry, "none"))
    r = ranges(dag)
    lows = [r[nid][0] for nid, node in dag.nodes.items() if node.op == "sqrt"]
    assert max(lows) == pytest.approx(240.0)
