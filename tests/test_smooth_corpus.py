"""Every corpus program lowers and evaluates under every rule: no crash, no negative
variance, and sigma -> 0 gives back the plain program's values. The default run takes every
program once and, under each rule, programs that hold every op with that rule (slices.py)."""
import numpy as np
import pytest

from corpus import PROGRAMS, eval_cases
from slices import corpus_params
from shd_lang.compile import compile_file
from shd_lang.interp import evaluate
from shd_lang.rules.lower import lower
from shd_lang.rules.schedule import Schedule
from shd_lang.types import BOOL


def check(path, rule):
    entry, cases = eval_cases(path)
    dag = compile_file(path, entry)
    floats = [d.name for d in dag.inputs if d.type != BOOL]
    for sigma in (0.05, 1e-200):
        sm = lower(dag, Schedule.uniform(rule), {n: sigma for n in floats})
        for case in cases[:8]:
            out = evaluate(sm.dag, case.inputs)[:, 0]
            k = len(sm.means)
            mean, var = out[:k], out[k:]
            assert not (var < 0).any(), f"{path.name}:{case.line} {rule}: variance {var}"
            if sigma == 1e-200 and not rule.startswith("mc"):
                plain = evaluate(dag, case.inputs)[:, 0]
                np.testing.assert_allclose(mean, plain, rtol=1e-12, atol=1e-12,
                                           err_msg=f"{path.name}:{case.line} {rule}")


@pytest.mark.parametrize("path, rule", corpus_params(PROGRAMS, every_program=True))
def test_corpus_smooths(path, rule):
    check(path, rule)
