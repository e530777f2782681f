"""The default run's slices of the test matrices (slices.py) still cover every op, every rule
and both backends; the slow run holds the rest of each matrix."""
from functools import lru_cache

import pytest

import slices
from corpus import PROGRAMS, eval_cases
from shd_lang.compile import compile_file
from shd_lang.ops import OPS
from shd_lang.rules import registry
from shd_lang.rules.lower import lower
from shd_lang.rules.schedule import Schedule
from shd_lang.scene import GEOMETRIES, PARALLAX, Scene, compile_scene
from shd_lang.types import BOOL

BY_STEM = {p.stem: p for p in PROGRAMS}
STRUCTURAL = {"const", "input"}


@lru_cache(maxsize=None)
def dag_of(stem: str):
    path = BY_STEM[stem]
    return compile_file(path, eval_cases(path)[0])


def ops_of(dag) -> set[str]:
    return {n.op for n in dag.nodes.values()} - STRUCTURAL


def smoothed(stem: str, rule: str):
    dag = dag_of(stem)
    return lower(dag, Schedule.uniform(rule), {d.name: 0.05 for d in dag.inputs
                                               if d.type != BOOL}).dag


def small_stems():
    return [s for s in BY_STEM if s not in slices.BIG_PROGRAMS]


def test_big_programs_are_the_ones_past_the_size():
    big = {s for s in BY_STEM if len(dag_of(s).nodes) > slices.BIG_NODES}
    assert big == set(slices.BIG_PROGRAMS)


@pytest.mark.parametrize("rule", slices.RULES)
def test_each_rule_meets_every_op_that_has_it(rule):
    family = rule.split(":")[0]
    wanted = {op for s in small_stems() for op in ops_of(dag_of(s))
              if family in ("exact", "mc") or family in registry.rules_for(op)}
    covered = {op for s in slices.COVER[rule] for op in ops_of(dag_of(s))}
    assert wanted and not wanted - covered, f"{rule}: no covering program has {wanted - covered}"
    assert all(s in BY_STEM and s not in slices.BIG_PROGRAMS for s in slices.COVER[rule])


def test_every_rule_of_the_registry_is_in_the_matrices():
    families = {r.split(":")[0] for r in slices.RULES}
    names = {name for op in registry.LANGUAGE_OPS for name in registry.rules_for(op)}
    assert names <= families, names - families
    assert set(slices.COVER) == set(slices.RULES)


def test_what_c_cannot_build_is_only_in_the_slow_run():
    params = slices.corpus_params(PROGRAMS, every_program=False, backend="c")
    skipped = {(p.values[0].stem, p.values[1]) for p in params
               if any(m.name == "skip" for m in p.marks)}
    assert skipped == set(slices.C_TOO_LARGE)
    assert all(any(m.name == "slow" for m in p.marks) for p in params
               if (p.values[0].stem, p.values[1]) in skipped)


def test_every_program_is_smoothed_in_the_default_run():
    params = slices.corpus_params(PROGRAMS, every_program=True)
    fast = {p.values[0].stem for p in params if not p.marks}
    assert fast == set(small_stems())


def test_every_op_goes_through_c_in_the_default_run():
    """The default run's C tests see every op of the table: the corpus plain (every program
    but the BIG_PROGRAMS ones), the corpus smoothed (the covers: rules add erfc, expm1, ...), and the
    scenes, where bricks brings Gabor noise (smoothed in test_render.SMOOTHED_IN_C)."""
    from test_render import SMOOTHED_IN_C

    seen = set()
    for p in slices.plain_params(PROGRAMS):
        if not p.marks:
            seen |= ops_of(dag_of(p.values[0].stem))
    for p in slices.corpus_params(PROGRAMS, every_program=False):
        if not p.marks:
            seen |= ops_of(smoothed(p.values[0].stem, p.values[1]))
    bricks = [p for p in slices.scene_params("shader,geometry,parallax", 2)
              if not p.marks and p.values[0] == "bricks"]
    assert bricks
    for _, geometry, parallax in (p.values for p in bricks):
        seen |= ops_of(compile_scene(slices.ROOT / "examples" / "bricks.shd",
                                     Scene(geometry, parallax)).dag)
    for shader, parallax, rule in SMOOTHED_IN_C:
        dag, _ = compile_scene(slices.ROOT / "examples" / f"{shader}.shd", Scene("plane", parallax))
        seen |= ops_of(lower(dag, Schedule.uniform(rule), {"x": 0.5, "y": 0.5}).dag)
    assert not set(OPS) - STRUCTURAL - seen, set(OPS) - STRUCTURAL - seen


def test_the_scene_slices_are_a_covering_array_and_partition_the_combinations():
    picked = [{(sh, par, geo) for sh in slices.SHADERS for par in PARALLAX for geo in GEOMETRIES
               if slices.in_scene_slice(sh, par, geo, offset)} for offset in range(3)]
    assert sum(len(p) for p in picked) == len(set().union(*picked)) == 63
    for p in picked:
        assert {(a, b) for a, b, _ in p} == {(a, b) for a in slices.SHADERS for b in PARALLAX}
        assert {(a, c) for a, _, c in p} == {(a, c) for a in slices.SHADERS for c in GEOMETRIES}
        assert {(b, c) for _, b, c in p} == {(b, c) for b in PARALLAX for c in GEOMETRIES}
