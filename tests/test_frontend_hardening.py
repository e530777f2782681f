"""Regression tests for front-end failures that fuzzing found (bench/fuzz_frontend.py) and
that do not fit the tests/errors corpus: line ends, quoted source lines, long lines, floods of
errors, file columns, unreadable imports, work limits and the cost of automatic
differentiation. The corpus holds the rest (int_literal_*, int_overflow, nesting_too_deep,
calls_nested_too_deep, program_too_large_loops, import_name_too_long)."""
import pytest

from shd_cli import main
from shd_lang.compile import compile_source
from shd_lang.diagnostics import CompileError, InputError
from shd_lang.interp import evaluate


def errors_of(src: str, file: str = "t.shd") -> CompileError:
    with pytest.raises(CompileError) as info:
        compile_source(src, file)
    return info.value


def places(exc: CompileError) -> list[tuple[int, int, str]]:
    return [(d.span.line, d.span.col, d.message) for d in exc.diagnostics]


@pytest.mark.parametrize("newline", ["\r\n", "\r"])
def test_crlf_and_lone_cr_line_ends_number_lines_like_lf(newline):
    exc = errors_of(newline.join(["float main(float x) {", "  return x +;", "}", ""]))
    assert places(exc)[0][:2] == (2, 13)
    assert "\n    return x +;\n" in exc.render()


@pytest.mark.parametrize("odd", ["\x0c", "\u2028", "\x85", "\x1c", "\x0b"])
def test_a_line_break_that_is_not_a_newline_does_not_shift_quoted_lines(odd):
    # str.splitlines() breaks lines at these too, so the error on line 3 quoted line 4.
    exc = errors_of(f"// a comment with {odd} inside\nfloat main(float x) {{\n  return y;\n}}\n")
    assert places(exc)[0][:2] == (3, 10)
    assert exc.render().split("\n")[1] == "    return y;"


def test_an_error_at_the_end_of_a_file_with_a_form_feed():
    exc = errors_of("float main(float x) {\x0c\n  return x;\n")
    assert places(exc)[0][:2] == (2, 12)


def test_a_long_line_is_quoted_as_a_window_around_the_caret():
    src = "float main(float x) { return " + " + ".join(["x"] * 2000 + ["y"] + ["x"] * 2000) + "; }"
    text = errors_of(src).render()
    header, quoted, caret = text.split("\n")[:3]
    assert header.startswith("t.shd:1:8030: error: undefined name 'y'")
    assert len(quoted) < 220 and quoted.startswith("  ...") and quoted.endswith("...")
    assert quoted[caret.index("^")] == "y"


def test_a_very_long_name_gets_no_suggestion_and_a_short_message():
    from shd_lang.exprs import suggest

    long = "a" * 100_000
    assert suggest(long, [long[:-1]]) == () and suggest("valeu", ["value", long]) != ()
    exc = errors_of("float main(float x) {\n  for (int i = 0; i < 1000; i++) { x += " + long
                    + "; }\n  return x;\n}\n")
    assert len(exc.diagnostics) == 1  # once, not once per iteration
    header = exc.render().split("\n")[0]
    assert header.startswith("t.shd:2:41: error: undefined name 'aaa") and len(header) < 500


def test_a_flood_of_errors_is_cut_short_when_shown_but_all_are_kept():
    exc = errors_of("float main(float x) {\n" + "  q = 1.0;\n" * 150 + "  return x;\n}\n")
    assert len(exc.diagnostics) == 150
    text = exc.render()
    assert text.count(": error: ") == 100 and text.endswith("shd: note: 50 more errors not shown")


def test_a_bad_utf8_byte_is_placed_at_its_character_column(tmp_path, capsys):
    f = tmp_path / "bad.shd"
    f.write_bytes(b"float main(float x) {\n  // \xc3\xa9\xc3\xa9\xc3\xa9 \xff\n}\n")
    assert main(["check", str(f)]) == 1
    # The byte is the 10th character of line 2 (the 13th byte: each é is two bytes).
    assert f"{f}:2:10: error: file is not UTF-8 text" in capsys.readouterr().err


def test_a_nul_byte_is_placed_at_its_column():
    exc = errors_of("float main(float x) {\n  ret\x00urn x;\n}\n")
    assert places(exc)[0][:2] == (2, 6)


def test_an_unreadable_import_is_a_located_error(tmp_path, monkeypatch):
    import shd_lang.loader as loader

    (tmp_path / "lib.shd").write_text("float f(float v) { return v; }\n")
    main_file = tmp_path / "main.shd"
    main_file.write_text('import "lib.shd";\nfloat main(float x) { return f(x); }\n')
    real = loader.read_source

    def unreadable(path):
        if path.name == "lib.shd":
            raise InputError(f"cannot read '{path}': Permission denied")
        return real(path)

    monkeypatch.setattr(loader, "read_source", unreadable)
    with pytest.raises(CompileError) as info:
        loader.load_program(main_file.read_text(), str(main_file))
    (line, col, message), = places(info.value)
    assert (line, col) == (1, 1) and "Permission denied" in message


def test_leading_zeros_do_not_count_towards_the_size_of_an_int():
    dag = compile_source("float main(float x) { return x + " + "0" * 5000 + "1; }")
    assert evaluate(dag, {"x": 1.0})[0, 0] == 2.0


def test_the_ends_of_the_int_range_are_ints():
    src = ("float main(float x) { int a = 9223372036854775807; int b = -9223372036854775807 - 1;"
           " return x + float(a + b); }")
    assert evaluate(compile_source(src), {"x": 0.5})[0, 0] == -0.5


def test_calls_that_fan_out_are_stopped_with_one_error():
    """f0 calls f1 twice, f1 calls f2 twice...: 2**24 inlined calls. One error, at a call in
    the function being checked when the limit is reached (each is also checked on its own)."""
    fns = [f"float f{i}(float v) {{ return f{i + 1}(v) + f{i + 1}(v * 2.0); }}" for i in range(24)]
    src = "\n".join(fns + ["float f24(float v) { return v; }",
                           "float main(float x) {", "  return f0(x);", "}"])
    exc = errors_of(src)
    (line, col, message), = places(exc)
    assert line <= 24 and col in (28, 29)  # the first call in that function
    assert message.startswith("program too large: unrolling its loops and inlining its calls")
    assert message.endswith("the limit was reached inlining this call")


def test_gradients_visit_only_what_the_node_depends_on():
    """Asking for every node's gradient in turn (as `exact` and rho=affine do) must not walk
    the whole DAG each time: only the node's cone that is not known yet."""
    from shd_lang.dag import DagBuilder
    from shd_lang.passes.ad import gradients

    dag = compile_source("float main(float x, float y) {\n  float a = sin(x) * 2.0;\n"
                         "  float b = cos(y) + a;\n  return a * b + exp(y);\n}\n")
    b = DagBuilder()
    b.nodes.update(dag.nodes)
    lanes = [("x", 0, 0.5), ("y", 0, 0.5)]
    order = list(dag.nodes)
    first = next(n for n in order if dag.nodes[n].op == "sin")
    got = gradients(dag, b, lanes, first, {})
    assert set(got) == {first, dag.nodes[first].args[0]}  # sin(x) and x only
    known = dict(got)
    later = gradients(dag, b, lanes, dag.outputs[0], known)
    assert not set(later) & set(known) and dag.outputs[0] in later
    full = gradients(dag, b, lanes, dag.outputs[0], {})
    assert [g.id for g in full[dag.outputs[0]]] == [g.id for g in later[dag.outputs[0]]]
