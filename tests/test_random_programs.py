"""Property tests: random well-typed programs evaluate without crashing and agree exactly
with a direct numpy evaluation; the DAG (its node ids) ignores whitespace and comments."""
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from gen import INPUTS, expressions
from shd_lang.compile import compile_source
from shd_lang.interp import evaluate

POINTS = {name: np.linspace(-3.0, 3.0, 25) * (i + 1) + 0.1 * i for i, name in enumerate(INPUTS)}


def program(expr_src: str) -> str:
    return f"float main(float x, float y, float z) {{ return {expr_src}; }}"


@given(expressions)
def test_random_expressions_match_numpy(expr):
    src, ref = expr
    dag = compile_source(program(src), "random.shd")
    got = evaluate(dag, POINTS)[0]
    with np.errstate(all="ignore"):
        want = np.broadcast_to(ref(POINTS), got.shape)
    np.testing.assert_array_equal(got, want, err_msg=src)


SEPARATORS = [" ", "  ", "\n", "\t", " /* note */ ", " // line comment\n", "\n\n   "]


def tokens_of(src: str) -> list[str]:
    import re
    return re.findall(r"\d+\.\d*(?:e[+-]?\d+)?|\d+e[+-]?\d+|\w+|[<>=!]=|&&|\|\||\S", src)


@given(expressions, st.randoms(use_true_random=False))
def test_dag_ids_ignore_whitespace_and_comments(expr, rnd):
    src = program(expr[0])
    toks = tokens_of(src)
    respaced = toks[0] + "".join(rnd.choice(SEPARATORS) + t for t in toks[1:])
    a = compile_source(src, "a.shd")
    b = compile_source("// an edited header\n\n" + respaced, "b.shd")
    assert list(a.nodes) == list(b.nodes)
    assert a.outputs == b.outputs
