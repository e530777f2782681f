"""The one pipeline: a Binding decides what is random and what varies per point, variant()
builds every program any command runs, a saved schedule carries what rebuilds its variant."""
import json

import numpy as np
import pytest

from shd_lang.binding import Binding, Layout, bind_values, random_nodes
from shd_lang.compile import compile_source
from shd_lang.diagnostics import CompileError, InputError, InternalError
from shd_lang.interp import evaluate
from shd_lang.rules.schedule import ChoiceError, RuleChoice, Schedule
from shd_lang.variant import Choice, variant
from shd_tuner.genome import GeneSpace

SRC = """float main(vec2 p, float t) {
  float a = fract(p.x * 3.0);
  float b = fract(p.y * 5.0);
  return a + b * t;
}"""


def test_the_pixel_binding_is_the_scene_contract():
    b = Binding.pixels()
    assert b.varying == ("x", "y") and b.sigma_map() == {"x": (0.5,), "y": (0.5,)}
    assert b.random_inputs() == ("x", "y")
    assert b.with_varying("t").varying == ("t", "x", "y")
    assert hash(b) == hash(Binding.pixels()) and b.key() == Binding.pixels().key()


def test_a_lane_with_sigma_0_is_not_random_for_lowering_nor_for_the_genome():
    """The two used to disagree: the genome went by input name, lowering by lane."""
    dag = compile_source(SRC)
    binding = Binding.of_inputs(dag, {"p": [0.5, 0.0]})
    random = random_nodes(dag, binding.sigma_map())
    space = GeneSpace.of(dag, binding)
    assert set(space.nodes) <= random
    fract_ops = [nid for nid in space.nodes if dag.nodes[nid].op == "fract"]
    assert len(fract_ops) == 1  # fract(p.x * 3), not fract(p.y * 5): lane 1 has sigma 0
    v = variant(dag, binding, Choice.smooth("gaussian"), variance=True)
    out = evaluate(v.dag, {"p": [0.2, 0.3], "t": 2.0})[:, 0]
    plain_b = (0.3 * 5.0) % 1.0
    assert out[0] == pytest.approx(0.5 + plain_b * 2.0, abs=1e-6)  # E fract over many periods


def test_bindings_are_checked_against_the_program():
    dag = compile_source(SRC)
    with pytest.raises(InputError, match="has no parameter named q"):
        Binding(("q",)).checked(dag)
    with pytest.raises(CompileError, match="must be finite and >= 0"):
        Binding.of_inputs(dag, {"t": -1.0})
    with pytest.raises(CompileError, match="no parameter 'z' to give a sigma"):
        Binding.of_inputs(dag, {"z": 1.0})


def test_the_layout_packs_values_once_for_every_backend():
    dag = compile_source(SRC)
    layout = Binding(("p",)).layout(dag)
    assert layout == Layout((("p", 0), ("p", 1)), (("t", 0),), 1)
    var, uni = layout.pack(dag, {"p": np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]), "t": 0.5})
    assert var.tolist() == [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]] and uni.tolist() == [0.5]
    with pytest.raises(InputError, match="per-call uniform"):
        layout.pack(dag, {"p": [1.0, 2.0], "t": np.array([0.1, 0.2])})
    bound, n = bind_values(dag, {"p": [1.0, 2.0], "t": 3.0})
    assert n == 1 and bound[("p", 1)].tolist() == [2.0]


def test_variants_are_keyed_by_what_they_run():
    dag = compile_source(SRC)
    b = Binding.of_inputs(dag, {"p": 0.5}, varying=("p",))
    plain, gauss = variant(dag, b), variant(dag, b, Choice.smooth("gaussian"))
    assert plain.dag is dag and plain.key != gauss.key
    assert gauss.key == variant(dag, b, Choice.smooth(Schedule.uniform("gaussian"))).key
    ss = variant(dag, b, Choice.supersample(8), seed=3)
    assert ss.samples == 8 and ss.key != variant(dag, b, Choice.supersample(8), seed=4).key
    assert variant(dag, b.with_varying("t"), Choice.smooth("gaussian")).key != gauss.key
    with pytest.raises(InternalError):
        Choice("smooth")  # a smoothed choice needs its schedule


def test_a_saved_schedule_carries_its_seed_and_sampled_correlations():
    dag = compile_source(SRC)
    nid = next(n for n, node in dag.nodes.items() if node.op == "mul"
               and any(dag.nodes[a].op == "input" for a in node.args))
    s = Schedule(RuleChoice("mc", (("n", "4"),)),
                 {nid: RuleChoice("gaussian", (("rho", "sampled"),))})
    table = {(nid, 0, 1): 0.25, (nid, 1, 0): 0.25, ("other", 0, 1): 0.5}
    saved = s.with_constants(7, table)
    assert saved.seed == 7 and set(saved.rho) == {(nid, 0, 1), (nid, 1, 0)}
    back = Schedule.from_json(json.loads(saved.dumps()))
    assert back == saved and back.content_hash() == saved.content_hash()
    assert Schedule.from_json(json.loads(s.dumps())).seed is None  # old files still load
    b = Binding.of_inputs(dag, {"p": 0.5})
    # the schedule's own seed wins over the caller's: it rebuilds what was measured
    assert variant(dag, b, Choice.smooth(saved), seed=99).key == \
        variant(dag, b, Choice.smooth(saved), seed=7).key
    for bad in ({"seed": -1}, {"seed": "x"}, {"rho": {"n 0": 0.1}}, {"rho": {f"{nid} 0 1": 2.0}}):
        with pytest.raises(ChoiceError):
            Schedule.from_json({"version": 1, "default": "gaussian", "rules": {}, **bad})
