"""Bad input of every kind gives a clear message and exit code, never a traceback."""
import time

import pytest

import helpers


def shd(capsys, *argv):
    """helpers.shd, and no input of this file may cause a traceback."""
    code, out, err = helpers.shd(capsys, *argv)
    assert "Traceback" not in err
    return code, out, err


def test_empty_file_is_an_empty_library(tmp_path, capsys):
    f = tmp_path / "empty.shd"
    f.write_text("")
    assert shd(capsys, "check", str(f))[0] == 0
    code, _, err = shd(capsys, "eval", str(f))
    assert code == 1 and "no entry function 'main'" in err


@pytest.mark.parametrize("data", [b"\x00\x01\x02\xff\xfe", b"\x89PNG\r\n\x1a\n\x00\x00",
                                  b"float main() { return 1.0; }\xff"])
def test_binary_garbage(tmp_path, capsys, data):
    f = tmp_path / "garbage.shd"
    f.write_bytes(data)
    code, _, err = shd(capsys, "check", str(f))
    assert code == 1 and f"{f}:1:" in err and "error:" in err


def test_missing_file(capsys):
    code, _, err = shd(capsys, "eval", "/nonexistent/dir/x.shd", "-i", "x=1")
    assert code == 1 and "cannot read '/nonexistent/dir/x.shd': no such file" in err


def test_directory_instead_of_file(tmp_path, capsys):
    code, _, err = shd(capsys, "check", str(tmp_path))
    assert code == 1 and "is a directory" in err


@pytest.mark.parametrize("argv", [["--bogus"], ["check"], ["frob", "x.shd"],
                                  ["eval", "x.shd", "--no-such-option"],
                                  ["render", "x.shd"]])
def test_usage_errors_exit_2(capsys, argv):
    assert shd(capsys, *argv)[0] == 2


@pytest.mark.parametrize("item,message", [("x", "expected NAME=VALUE"), ("x=", "expected NAME=VALUE"),
                                          ("x=abc", "'abc' is not a number"),
                                          ("=1", "expected NAME=VALUE")])
def test_malformed_inputs_are_usage_errors(tmp_path, capsys, item, message):
    f = tmp_path / "p.shd"
    f.write_text("float main(float x) { return x; }")
    code, _, err = shd(capsys, "eval", str(f), "-i", item)
    assert code == 2 and message in err


@pytest.mark.parametrize("items,message", [
    (["y=1"], "no value for input(s) x"),
    (["x=1", "z=2"], "has no parameter named z"),
    (["x=1,2"], "needs 1 value, got 2"),
])
def test_inputs_that_do_not_fit_are_user_errors(tmp_path, capsys, items, message):
    f = tmp_path / "p.shd"
    f.write_text("float main(float x) { return x; }")
    argv = ["eval", str(f)] + [a for i in items for a in ("-i", i)]
    code, _, err = shd(capsys, *argv)
    assert code == 1 and message in err


def test_nan_output_warns(tmp_path, capsys):
    f = tmp_path / "p.shd"
    f.write_text("float main(float x) { return sqrt(x); }")
    code, out, err = shd(capsys, "eval", str(f), "-i", "x=-1")
    assert code == 0 and out.strip() == "nan" and "is NaN" in err


def _deep(expr: str, tmp_path):
    f = tmp_path / "deep.shd"
    f.write_text(f"float main(float x) {{ return {expr}; }}")
    return f


@pytest.mark.parametrize("kind", ["add", "parens", "unary", "calls", "ternary"])
def test_deeply_nested_expressions(tmp_path, capsys, kind):
    n = 5000
    expr = {"add": "(" * n + "x" + " + 1.0)" * n, "parens": "(" * n + "x" + ")" * n,
            "unary": "- " * n + "x", "calls": "abs(" * n + "x" + ")" * n,
            "ternary": "x < 0.0 ? 1.0 : " * n + "2.0"}[kind]
    want = {"add": 5000.5, "parens": 0.5, "unary": 0.5, "calls": 0.5, "ternary": 2.0}[kind]
    code, out, _ = shd(capsys, "eval", str(_deep(expr, tmp_path)), "-i", "x=0.5")
    assert code == 0 and float(out) == want


@pytest.mark.parametrize("count", [2_500, pytest.param(10_000, marks=pytest.mark.slow)])
def test_ten_thousand_line_program(tmp_path, capsys, count):
    lines = ["float main(float x) {", "  float a = x;"]
    lines += [f"  a = a * 1.0001 + sin(a) * {i % 7}.0; // line {i}" for i in range(count)]
    lines += ["  return a;", "}"]
    f = tmp_path / "big.shd"
    f.write_text("\n".join(lines))
    start = time.perf_counter()
    code, out, _ = shd(capsys, "check", str(f))
    assert code == 0 and "ok" in out, out
    print(f"{count:,}-line program: check took {time.perf_counter() - start:.2f} s")


def test_internal_errors_are_reported_as_bugs(monkeypatch, capsys, tmp_path):
    import shd_cli.commands as commands

    def boom(*a, **k):
        raise ValueError("simulated invariant failure")

    monkeypatch.setattr(commands, "check_file", boom)
    f = tmp_path / "p.shd"
    f.write_text("float main(float x) { return x; }")
    code, _, err = shd(capsys, "check", str(f))
    assert code == 70 and "internal error" in err and "bug in shd" in err


def test_byte_order_mark_is_accepted(tmp_path, capsys):
    f = tmp_path / "bom.shd"
    f.write_bytes(b"\xef\xbb\xbffloat main(float x) { return x * 2.0; }")
    code, out, _ = shd(capsys, "eval", str(f), "-i", "x=1")
    assert code == 0 and out.strip() == "2.0"


def test_error_in_an_imported_file_names_the_import(tmp_path, capsys):
    (tmp_path / "lib.shd").write_text("float helper(float a) {\n  return a +;\n}\n")
    main_file = tmp_path / "main.shd"
    main_file.write_text('import "lib.shd";\nfloat main(float x) { return helper(x); }\n')
    code, _, err = shd(capsys, "check", str(main_file))
    assert code == 1 and "lib.shd:2:13: error:" in err
    assert f"{main_file}:1:1: note: in the module imported here" in err
