"""lower(): schedules, choices, fallbacks, located errors, pruning, MC groups."""
import json

import numpy as np
import pytest

from shd_cli import main
from shd_lang.compile import compile_source
from shd_lang.diagnostics import CompileError
from shd_lang.interp import evaluate
from shd_lang.ops import OPS
from shd_lang.rules import registry
from shd_lang.rules.lower import LowerConfig, lower
from shd_lang.rules.schedule import ChoiceError, RuleChoice, Schedule

SRC = "float main(float x, float t) {\n  float a = sin(x * 3.0) + t;\n  return fract(a) * cos(t);\n}\n"


def node_of(dag, op):
    return next(nid for nid, n in dag.nodes.items() if n.op == op)


def smooth(src, rule, sigmas, **inputs):
    dag = compile_source(src)
    sm = lower(dag, Schedule.uniform(rule) if isinstance(rule, str) else rule, sigmas)
    out = evaluate(sm.dag, inputs)[:, 0]
    return out[: len(sm.means)], out[len(sm.means):], sm


def test_every_language_op_has_exact_and_every_rule_names_an_op():
    for op in registry.LANGUAGE_OPS:
        assert "exact" in registry.rules_for(op), op
        assert OPS[op].d is not None and OPS[op].fn is not None, op
    for (op, name) in registry.RULES:
        assert op in OPS and name in ("exact", "gaussian", "dorn", "box", "tent", "truncated", "mc")


def test_ops_with_a_finite_gaussian_smoothing_have_gaussian():
    no_gaussian = {"tan", "asin", "acos", "log", "log2", "sqrt", "inversesqrt", "eq", "ne"}
    for op in registry.LANGUAGE_OPS:
        assert ("gaussian" in registry.rules_for(op)) == (op not in no_gaussian), op


def test_choice_parsing_and_json_round_trip():
    assert str(RuleChoice.parse("mc:16")) == "mc:16"
    assert RuleChoice.parse("gaussian:rho=affine").param("rho") == "affine"
    for bad in ["", ":3", "gaussian:rho=", "x y"]:
        with pytest.raises(ChoiceError):
            RuleChoice.parse(bad)
    dag = compile_source(SRC)
    s = Schedule(RuleChoice.parse("dorn"), {node_of(dag, "sin"): RuleChoice.parse("mc:8"),
                                            node_of(dag, "fract"): RuleChoice.parse("truncated")})
    back = Schedule.from_json(json.loads(s.dumps()))
    assert back == s and back.content_hash() == s.content_hash()
    assert s.with_choice(node_of(dag, "sin"), RuleChoice("exact")).content_hash() != s.content_hash()


def test_schedule_survives_whitespace_edits():
    dag = compile_source(SRC)
    s = Schedule(RuleChoice("gaussian"), {node_of(dag, "fract"): RuleChoice("truncated")})
    edited = compile_source("// edited\n" + SRC.replace("  ", "\t\t").replace("\n", "\n\n"))
    sm = lower(edited, s, {"x": 0.1})
    assert sm.rules_used.get("truncated") == 1


def test_a_choice_that_does_not_apply_is_a_located_error(tmp_path, capsys):
    dag = compile_source(SRC, "prog.shd")
    s = Schedule(RuleChoice("gaussian"), {node_of(dag, "sin"): RuleChoice("truncated")})
    with pytest.raises(CompileError) as info:
        lower(dag, s, {"x": 0.1})
    d = info.value.diagnostics[0]
    assert "rule 'truncated' does not apply to 'sin'" in d.message
    assert (d.span.line, d.span.col) == (2, 13)
    f = tmp_path / "prog.shd"
    f.write_text(SRC)
    sched = tmp_path / "s.json"
    sched.write_text(s.dumps())
    code = main(["eval", str(f), "-i", "x=0.2:0.1", "-i", "t=0", "--schedule", str(sched)])
    err = capsys.readouterr().err
    assert code == 1 and f"{f}:2:13: error: rule 'truncated' does not apply to 'sin'" in err
    assert "note: rules for 'sin': dorn, exact, gaussian, mc" in err


def test_stale_node_ids_are_reported():
    dag = compile_source(SRC)
    with pytest.raises(CompileError, match="not in this program"):
        lower(dag, Schedule(RuleChoice("gaussian"), {"0123456789abcdef": RuleChoice("exact")}),
              {"x": 0.1})


def test_uniform_default_falls_back_where_an_op_lacks_the_rule():
    mean, var, sm = smooth("float main(float x) { return sqrt(x) + sin(x); }", "gaussian",
                           {"x": 0.1}, x=2.0)
    assert sm.rules_used == {"box": 1, "gaussian": 2}
    assert np.isfinite(mean).all() and (var > 0).all()


def test_deterministic_nodes_carry_no_variance_and_are_not_smoothed():
    dag = compile_source(SRC)
    sm = lower(dag, Schedule.uniform("gaussian"), {"x": 0.1})  # t is a uniform
    t_lane = dag.input("t").lanes[0]
    assert any(n.op == "cos" and n.args == (t_lane,) for n in sm.dag.nodes.values())
    assert sm.rules_used == {"gaussian": 5}  # mul, sin, add, fract, mul: not cos(t)


def test_means_only_prunes_variance_work():
    dag = compile_source(SRC)
    both = lower(dag, Schedule.uniform("gaussian"), {"x": 0.1})
    means = lower(dag, Schedule.uniform("gaussian"), {"x": 0.1}, LowerConfig(want_variance=False))
    assert len(means.dag) < len(both.dag) <= both.unpruned_nodes


def test_no_random_input_means_the_plain_program():
    dag = compile_source(SRC)
    sm = lower(dag, Schedule.uniform("gaussian"), {})
    got = evaluate(sm.dag, {"x": 0.3, "t": 0.2})[:, 0]
    assert got[0] == evaluate(dag, {"x": 0.3, "t": 0.2})[0, 0] and got[1] == 0.0


@pytest.mark.parametrize("shader,parallax", [("checkerboard", "none"), ("bricks", "bumps"),
                                             ("fire", "ripples"), ("zigzag", "none")])
def test_an_all_exact_schedule_lowers_to_the_plain_program(shader, parallax):
    """exact over plain values is the plain program's node: no guard, variance or fallback
    survives into a means-only variant, so it has the plain node count and the same C."""
    from pathlib import Path

    from shd_backend_c import api as backend
    from shd_lang.scene import Scene, compile_scene
    from shd_lang.variant import Choice, variant

    path = Path(__file__).resolve().parent.parent / "examples" / f"{shader}.shd"
    dag, binding = compile_scene(str(path), Scene("plane", parallax))
    plain, exact = variant(dag, binding), variant(dag, binding, Choice.smooth("exact"))
    assert len(exact.dag.nodes) == len(plain.dag.nodes)
    assert backend.source(exact) == backend.source(plain)


def test_exact_keeps_its_secant_fallback_over_a_smoothed_argument():
    """0 / X at a mean of 0 is NaN in the plain program, and so under exact over the plain X;
    over a smoothed denominator (gaussian sin, whose mean at 0 is exactly 0) exact's mean takes
    the secant fallback and is the principal value 0."""
    src = "float main(float x, float u) { return u / sin(x); }\n"
    dag = compile_source(src)
    plain_x, _, _ = smooth(src, "exact", {"x": 1e-8}, x=0.0, u=0.0)
    assert np.isnan(plain_x[0])
    sched = Schedule.uniform("exact").with_choice(node_of(dag, "sin"), RuleChoice.parse("gaussian"))
    m, v, _ = smooth(src, sched, {"x": 0.1}, x=0.0, u=0.0)
    assert m[0] == 0.0 and np.isfinite(v[0])


@pytest.mark.parametrize("rho", ["affine", "sampled"])
def test_a_division_by_a_random_value_of_variance_zero_has_no_nan(rho):
    """rho(A, 1/B) = -rho(A, B) scales Cov(A, B) by sd(1/B) / sd(B); where B is random but its
    variance is 0 at a point (a Gaussian select far from its threshold: P = 0 exactly), so is
    the covariance, and 0 / 0 was NaN (a zigzag/bumps variant: 523 NaN tuning points)."""
    src = "float main(float x) { float b = select(x > 100.0, x, 2.0); return x / b; }"
    dag = compile_source(src)
    cfg = LowerConfig(sample_points={"x": np.linspace(-3.0, 3.0, 50)})
    sm = lower(dag, Schedule.uniform(f"gaussian:rho={rho}"), {"x": 1.0}, cfg)
    m, v = evaluate(sm.dag, {"x": np.array([0.0, 1.0])})
    assert m.tolist() == [0.0, 0.5] and v.tolist() == [0.25, 0.25]


def test_a_mixed_monte_carlo_group_keeps_its_members_in_their_ranges():
    """A group that samples a smoothed node (here the length of normalize, under dorn, with
    a huge variance) samples it from its marginal alone: x / length can then be anything, and
    pow(max(N.x, 0), 50) overflows. Its members whose static range is tighter than interval
    arithmetic of their arguments (N.x in [-1, 1]) are clamped to it, so the result stays in
    [0, 1]; supersampling samples the inputs jointly and gets no clamp."""
    from shd_lang.binding import Binding
    from shd_lang.variant import Choice, variant

    src = ("float main(float x, float y) { vec3 N = normalize(vec3(x, y, 0.01));\n"
           "  return pow(max(N.x, 0.0), 50.0); }")
    dag = compile_source(src)
    sqrt = node_of(dag, "sqrt")
    under = {sqrt}
    todo = [sqrt]
    while todo:
        for a in dag.nodes[todo.pop()].args:
            if a not in under and dag.nodes[a].op not in ("input", "const"):
                under.add(a)
                todo.append(a)
    sched = Schedule(RuleChoice.parse("mc:8"), {nid: RuleChoice.parse("dorn") for nid in under})
    binding = Binding(("x", "y"), (("x", (3.0,)), ("y", (3.0,))))
    mixed = variant(dag, binding, Choice.smooth(sched))
    (body,) = mixed.dag.regions.values()
    clamps = [n for n in body.nodes.values() if n.op in ("min", "max")
              and any(body.nodes[a].op == "const" and abs(abs(body.nodes[a].value) - 1.0) < 1e-12
                      for a in n.args)]
    assert len(clamps) >= 2  # N.x kept in [-1, 1]
    pts = {"x": np.linspace(-0.5, 0.5, 64), "y": np.linspace(0.5, -0.5, 64)}
    m = evaluate(mixed.dag, pts)[0]
    assert np.all(np.isfinite(m)) and np.all((m >= 0.0) & (m <= 1.0))
    (ss_body,) = variant(dag, binding, Choice.supersample(8)).dag.regions.values()
    assert not [n for n in ss_body.nodes.values() if n.op == "min"]


@pytest.mark.parametrize("k1,k2,sigma", [(0.3, 0.1, 0.1), (0.6, 0.2, 17.0), (1.1, 0.1, 0.1)])
def test_a_delta_variance_that_cancels_is_never_below_zero(k1, k2, sigma):
    """a - b with a = k1 x and b = (k2 x)(k1 / k2): rho = 1 under affine, va + vb - 2 cov
    cancels to 0 and rounded to -2e-19 .. -3e-14 on these (a quadratic_sine/bumps variant took
    sqrt of one such: 740 NaN tuning points)."""
    src = f"float main(float x) {{ float a = x * {k1}; float b = (x * {k2}) * {k1 / k2!r};\n" \
          "  return a - b; }"
    _, var, _ = smooth(src, "exact:rho=affine", {"x": sigma}, x=0.0)
    assert var[0] >= 0.0


def test_var_x_minus_x_is_zero_and_x_plus_x_is_four_v():
    _, var, _ = smooth("float main(float x) { return x - x; }", "gaussian", {"x": 0.5}, x=1.0)
    assert var[0] == 0.0
    _, var, _ = smooth("float main(float x) { return x + x; }", "gaussian", {"x": 0.5}, x=1.0)
    assert var[0] == pytest.approx(1.0)


def test_all_mc_is_supersampling_and_is_deterministic():
    src = "float main(float x, float y) { return fract(x * 7.0) * step(0.3, y); }"
    dag = compile_source(src)
    sm = lower(dag, Schedule.uniform("mc:16"), {"x": 0.2, "y": 0.2})
    assert [n.op for n in sm.dag.nodes.values()].count("mc") == 1
    pts = {"x": np.full(4000, 0.4), "y": np.full(4000, 0.35)}
    a = evaluate(sm.dag, pts)
    assert np.array_equal(a, evaluate(sm.dag, pts))  # a pure function of (point, sample)
    assert len(np.unique(a[0])) > 100  # different points draw different samples
    rng = np.random.default_rng(0)
    xs, ys = 0.4 + 0.2 * rng.standard_normal(400_000), 0.35 + 0.2 * rng.standard_normal(400_000)
    truth = evaluate(dag, {"x": xs, "y": ys})[0].mean()
    # The average of 4000 independent 16-sample estimates is the truth to ~ 0.3 / sqrt(64000).
    assert abs(a[0].mean() - truth) < 5 * 0.3 / np.sqrt(64000)


def test_mc_group_between_other_rules_stays_convex():
    src = ("float main(float x) {\n  float a = sin(x);\n  float b = a * 2.0;\n"
           "  float c = exp(a) + b;\n  return c * a;\n}\n")
    dag = compile_source(src)
    mc = RuleChoice("mc", (("n", "8"),))
    s = Schedule(RuleChoice("gaussian"), {node_of(dag, "sin"): mc, node_of(dag, "add"): mc})
    sm = lower(dag, s, {"x": 0.3})  # sin and add are not adjacent: two groups
    assert [n.op for n in sm.dag.nodes.values()].count("mc") == 2
    out = evaluate(sm.dag, {"x": np.full(8, 0.5)})
    assert np.isfinite(out).all()


def test_sampled_rho_needs_and_uses_points():
    src = "float main(float x) { float a = x * 2.0; float b = x + 1.0; return a * b; }"
    dag = compile_source(src)
    with pytest.raises(CompileError, match="sampled needs sample points"):
        lower(dag, Schedule.uniform("gaussian:rho=sampled"), {"x": 0.1})
    cfg = LowerConfig(sample_points={"x": np.array([0.5, 1.0])})
    sm = lower(dag, Schedule.uniform("gaussian:rho=sampled"), {"x": 0.1}, cfg)
    aff = lower(dag, Schedule.uniform("gaussian:rho=affine"), {"x": 0.1})
    v1, v2 = evaluate(sm.dag, {"x": 0.7})[:, 0], evaluate(aff.dag, {"x": 0.7})[:, 0]
    assert v1 == pytest.approx(v2, rel=1e-6)  # affine operands: rho = 1 exactly either way
    # a precomputed table is used as is (here: rho = 0 everywhere, so it matches rho=zero)
    mul = next(nid for nid, n in dag.nodes.items() if n.op == "mul" and len(set(n.args)) == 2
               and all(dag.nodes[a].op != "const" for a in n.args))
    table = LowerConfig(rho_table={(mul, 0, 1): 0.0, (mul, 1, 0): 0.0})
    zero = lower(dag, Schedule.uniform("gaussian:rho=zero"), {"x": 0.1})
    tab = lower(dag, Schedule.uniform("gaussian:rho=sampled"), {"x": 0.1}, table)
    v3, v4 = evaluate(tab.dag, {"x": 0.7})[:, 0], evaluate(zero.dag, {"x": 0.7})[:, 0]
    assert v3 == pytest.approx(v4, rel=1e-12) and v3[1] != pytest.approx(v1[1], rel=1e-3)


def test_a_sampled_select_reads_each_sides_correlation_with_the_margin():
    """rho=sampled on select(x > 0.2, 2x, 1 - x): the sides' correlations with the margin are
    estimated (+1 and -1 for these affine sides), so it matches the exact affine Stein select,
    which the independent mixture (rho=zero) does not."""
    dag = compile_source("float main(float x) { return x > 0.2 ? 2.0 * x : 1.0 - x; }")
    cfg = LowerConfig(sample_points={"x": np.array([0.1, 0.2, 0.4])})
    at = {"x": np.array([0.2, 0.25])}
    out = {rho: evaluate(lower(dag, Schedule.uniform(f"gaussian:rho={rho}"), {"x": 0.3},
                               cfg).dag, at) for rho in ("sampled", "affine", "zero")}
    assert out["sampled"] == pytest.approx(out["affine"], rel=1e-5)
    assert abs(out["zero"][0, 0] - out["affine"][0, 0]) > 0.05
    z, w = np.polynomial.hermite_e.hermegauss(80)
    xs = 0.2 + 0.3 * z
    truth = (w * np.where(xs > 0.2, 2.0 * xs, 1.0 - xs)).sum() / w.sum()
    assert out["affine"][0, 0] == pytest.approx(truth, rel=2e-3)  # 80 nodes across the kink


def test_bad_rule_names_and_params():
    dag = compile_source(SRC)
    with pytest.raises(CompileError, match="unknown rule 'nope'"):
        lower(dag, Schedule.uniform("nope"), {"x": 0.1})
    with pytest.raises(CompileError, match="rho must be one of"):
        lower(dag, Schedule.uniform("gaussian:rho=weird"), {"x": 0.1})
    with pytest.raises(CompileError, match="sigma of 'x' must be finite"):
        lower(dag, Schedule.uniform("gaussian"), {"x": -1.0})


def _units_acyclic(dag, groups) -> bool:
    """Kahn's algorithm on the graph with each mc group contracted to one unit."""
    unit = {nid: groups.get(nid, nid) for nid in dag.nodes}
    deps = {u: set() for u in unit.values()}
    for nid, node in dag.nodes.items():
        deps[unit[nid]].update(unit[a] for a in node.args if unit[a] != unit[nid])
    users = {u: [] for u in deps}
    for u, ds in deps.items():
        for d in ds:
            users[d].append(u)
    pending = {u: len(ds) for u, ds in deps.items()}
    ready = [u for u, k in pending.items() if k == 0]
    done = 0
    while ready:
        u = ready.pop()
        done += 1
        for w in users[u]:
            pending[w] -= 1
            if pending[w] == 0:
                ready.append(w)
    return done == len(deps)


@pytest.mark.parametrize("seed", range(3))
def test_mc_groups_never_depend_on_each_other_in_a_cycle(seed):
    """Random per-node mc choices on a scene program: the contracted graph stays acyclic.
    (Each group being convex on its own is not enough: two groups can depend on each other
    through different members. A tuner schedule once hit exactly that.)"""
    import random

    from shd_lang.rules.mc import mc_groups
    from shd_lang.scene import Scene, compile_scene
    from shd_tuner.genome import Gene, GeneSpace

    root = __import__("pathlib").Path(__file__).resolve().parent.parent
    dag, binding = compile_scene(root / "examples" / "checkerboard.shd", Scene("plane", "ripples"))
    space = GeneSpace.of(dag, binding)
    rng = random.Random(seed)
    for _ in range(60):
        share = rng.random()
        mc_n = {nid: rng.choice((2, 4)) for nid in space.nodes if rng.random() < share}
        groups = mc_groups(dag, mc_n)
        assert set(groups) == set(mc_n) and _units_acyclic(dag, groups)
    genome = tuple(space.canonical(i, Gene(rng.choice(("exact", "mc", "gaussian")), "zero", 2))
                   for i in range(len(space)))
    lower(dag, space.schedule(genome), binding.sigma_map(), LowerConfig(want_variance=False))
