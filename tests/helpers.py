"""Small helpers shared by the tests."""
from shd_lang.compile import compile_source
from shd_lang.interp import evaluate


def run(src: str, **inputs):
    """Compile `src` and evaluate it at one point; returns the output lanes as a list."""
    dag = compile_source(src, "test.shd")
    return evaluate(dag, {k: v for k, v in inputs.items()})[:, 0].tolist()
