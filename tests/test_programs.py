"""The program corpus: every tests/programs/*.shd evaluates to the values in its comments."""
import numpy as np
import pytest

from corpus import PROGRAMS, eval_cases
from shd_lang.compile import compile_file
from shd_lang.interp import evaluate


def test_corpus_is_not_empty():
    assert len(PROGRAMS) >= 10


@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.stem)
def test_program(path):
    entry, cases = eval_cases(path)
    assert cases, f"{path.name} has no '// eval:' lines"
    dag = compile_file(path, entry)
    for case in cases:
        got = evaluate(dag, case.inputs)[:, 0]
        want = np.array(case.expected)
        assert got.shape == want.shape, f"line {case.line}: {len(got)} lanes, expected {len(want)}"
        ok = np.isclose(got, want, rtol=1e-12, atol=1e-12, equal_nan=True)
        assert ok.all(), f"{path.name}:{case.line}: got {got.tolist()}, expected {want.tolist()}"
