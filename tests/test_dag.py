"""The DAG: constant folding, CSE through hash-consing, pruning, stable structural ids."""
from shd_lang.compile import compile_source
from shd_lang.dag import DagBuilder, node_key


def ops(dag):
    return [n.op for n in dag.nodes.values()]


def test_constants_fold_to_one_node():
    dag = compile_source("float main() { return sin(1.0) * 2.0 + pow(2.0, 10.0); }")
    assert ops(dag) == ["const"]


def test_common_subexpressions_share_a_node():
    dag = compile_source("float main(float x) { float a = sin(x * 3.0); float b = sin(x * 3.0);"
                         " return a + b; }")
    assert ops(dag).count("sin") == 1 and ops(dag).count("mul") == 1


def test_dead_code_is_pruned():
    dag = compile_source("float main(float x) { float unused = exp(x); float a = cos(x); "
                         "a = x; return a; }")
    assert "exp" not in ops(dag) and "cos" not in ops(dag)


def test_constant_if_takes_one_branch_runtime_if_selects():
    const = compile_source("float main(float x) { if (1.0 < 2.0) { return x; } return -x; }")
    assert "select" not in ops(const)
    rt = compile_source("float main(float x) { if (x < 2.0) { return x; } return -x; }")
    assert ops(rt).count("select") == 1


def test_vectors_are_scalarized_into_lanes():
    dag = compile_source("vec3 main(vec3 p) { return p * 2.0; }")
    assert len(dag.outputs) == 3 and ops(dag).count("mul") == 3
    assert [n.attrs for n in dag.nodes.values() if n.op == "input"] == [("p", 0), ("p", 1), ("p", 2)]


def test_functions_are_inlined_and_loops_unrolled():
    dag = compile_source("float sq(float v) { return v * v; }\n"
                         "float main(float x) { float s = 0.0; for (int i = 0; i < 3; i++) "
                         "{ s += sq(x + float(i)); } return s; }")
    assert ops(dag).count("mul") == 3


def test_ids_are_structural_and_ignore_spans():
    a = DagBuilder()
    b = DagBuilder()
    xa = a.input("x", 0)
    xb = b.input("x", 0)
    assert a.apply("sin", [xa]) == b.apply("sin", [xb])
    assert node_key("const", (), "f", (0.0,)) != node_key("const", (), "f", (-0.0,))


def test_x_times_zero_is_not_folded():
    # x*0 is NaN for x = inf or NaN, so it must stay an op.
    dag = compile_source("float main(float x) { return x * 0.0; }")
    assert "mul" in ops(dag)
