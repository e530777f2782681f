"""Every corpus program lowers and evaluates under every rule: no crash, no negative
variance, and sigma -> 0 gives back the plain program's values."""
import numpy as np
import pytest

from corpus import PROGRAMS, eval_cases
from shd_lang.compile import compile_file
from shd_lang.interp import evaluate
from shd_lang.rules.lower import lower
from shd_lang.rules.schedule import Schedule
from shd_lang.types import BOOL

FAST_RULES = ["gaussian", "exact", "mc:4"]
ALL_RULES = ["gaussian", "gaussian:rho=affine", "exact", "dorn", "box", "tent", "truncated",
             "mc:4", "mc:32"]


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


@pytest.mark.parametrize("rule", FAST_RULES)
@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.stem)
def test_corpus_smooths(path, rule):
    check(path, rule)


@pytest.mark.slow
@pytest.mark.parametrize("rule", [r for r in ALL_RULES if r not in FAST_RULES])
@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.stem)
def test_corpus_smooths_every_rule(path, rule):
    check(path, rule)
