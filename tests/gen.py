"""Hypothesis strategies for random well-typed shd expressions.

Each generated expression is a pair (source text, reference evaluator). The evaluator is a
direct numpy transcription written here, independent of shd's op table: literals are numpy
0-d scalars and inputs are arrays, so constant subtrees are computed exactly as shd's
constant folder computes them and the comparison can be exact.
"""
from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

INPUTS = ("x", "y", "z")
f64 = np.float64


def _lit(v: float):
    return (f"{v!r}" if "e" in repr(v) or "." in repr(v) else f"{v!r}.0", lambda env: f64(v))


def _where(c, a, b):
    return np.where(c, a, b) if np.ndim(c) or np.ndim(a) or np.ndim(b) else (a if c else b)


UNARY = {
    "sin": np.sin, "cos": np.cos, "abs": np.abs, "floor": np.floor, "ceil": np.ceil,
    "fract": lambda a: a - np.floor(a), "exp": np.exp, "sqrt": np.sqrt, "sign": np.sign,
    "atan": np.arctan, "tan": np.tan, "log": np.log, "exp2": np.exp2,
}
BINARY = {
    "+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide,
    "min": lambda a, b: _where(b < a, b, a), "max": lambda a, b: _where(a < b, b, a),
    "mod": lambda a, b: a - b * np.floor(a / b), "step": lambda e, x: _where(x < e, f64(0), f64(1)),
    "atan": np.arctan2, "pow": np.power,
}


def _unary(name, a):
    src, fn = a
    return (f"{name}({src})", lambda env: UNARY[name](fn(env)))


def _binary(name, a, b):
    (sa, fa), (sb, fb) = a, b
    text = f"({sa} {name} {sb})" if name in "+-*/" else f"{name}({sa}, {sb})"
    return (text, lambda env: BINARY[name](fa(env), fb(env)))


def _cmp(op, a, b, c, d):
    (sa, fa), (sb, fb), (sc, fc), (sd, fd) = a, b, c, d
    test = {"<": np.less, ">": np.greater, "<=": np.less_equal, ">=": np.greater_equal}[op]
    form = "ternary" if op in "<>" else "select"
    text = (f"({sa} {op} {sb} ? {sc} : {sd})" if form == "ternary"
            else f"select({sa} {op} {sb}, {sc}, {sd})")
    return (text, lambda env: _where(test(fa(env), fb(env)), fc(env), fd(env)))


def _clamp(a, b, c):
    (sa, fa), (sb, fb), (sc, fc) = a, b, c

    def ref(env):
        x, lo, hi = fa(env), fb(env), fc(env)
        m = _where(x < lo, lo, x)
        return _where(hi < m, hi, m)
    return (f"clamp({sa}, {sb}, {sc})", ref)


def _mix(a, b, c):
    (sa, fa), (sb, fb), (sc, fc) = a, b, c
    return (f"mix({sa}, {sb}, {sc})",
            lambda env: fa(env) * (f64(1.0) - fc(env)) + fb(env) * fc(env))


def _length(a, b):
    (sa, fa), (sb, fb) = a, b
    return (f"length(vec2({sa}, {sb}))",
            lambda env: np.sqrt(fa(env) * fa(env) + fb(env) * fb(env)))


leaves = st.one_of(
    st.sampled_from(INPUTS).map(lambda n: (n, lambda env, n=n: env[n])),
    st.floats(-10, 10, allow_nan=False).map(lambda v: _lit(round(v, 3))),
)


def _extend(children):
    return st.one_of(
        st.tuples(st.sampled_from(sorted(UNARY)), children).map(lambda t: _unary(*t)),
        st.tuples(st.sampled_from(sorted(BINARY)), children, children).map(lambda t: _binary(*t)),
        st.tuples(st.sampled_from(["<", ">", "<=", ">="]), children, children, children,
                  children).map(lambda t: _cmp(*t)),
        st.tuples(children, children, children).map(lambda t: _clamp(*t)),
        st.tuples(children, children, children).map(lambda t: _mix(*t)),
        st.tuples(children, children).map(lambda t: _length(*t)),
    )


expressions = st.recursive(leaves, _extend, max_leaves=24)
