"""A broken invariant is an InternalError: exit code 70 and a message that calls it a bug in
shd, the traceback only with SHD_TRACEBACK=1. No product code uses `assert`, so `python -O`
(which strips assert statements) cannot change what shd does."""
import ast
from pathlib import Path

import pytest

import shd_lang.rules.lower as lower_module
from shd_cli import main
from shd_lang.diagnostics import InternalError

ROOT = Path(__file__).resolve().parent.parent
PRODUCT = ("lang", "backend_c", "render", "tuner", "cli", "bench")
# sin(x) and the product are grouped for mc, cos(sin(x)) is left out: it needs the group's
# member and the group needs it, so no order can evaluate them.
PROGRAM = "float main(float x) { float a = sin(x); return a * cos(a); }\n"


def product_files() -> list[Path]:
    return sorted(p for d in PRODUCT for p in (ROOT / d).rglob("*.py"))


def test_the_product_files_are_found():
    names = {p.relative_to(ROOT).as_posix() for p in product_files()}
    assert {"lang/rules/lower.py", "cli/repl/session.py", "bench/suite.py"} <= names


def test_no_product_code_asserts():
    """An assert is compiled away by python -O; an invariant is an explicit check that
    raises InternalError (and AssertionError is not raised by hand either)."""
    found = []
    for path in product_files():
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Assert):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}: assert")
            elif isinstance(node, ast.Raise) and node.exc is not None:
                exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                if isinstance(exc, ast.Name) and exc.id == "AssertionError":
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno}: raise AssertionError")
    assert found == []


@pytest.fixture
def broken_groups(monkeypatch, tmp_path):
    """mc groups that are not convex: lower()'s ordering check must trip."""
    def groups(dag, mc_n):
        ops = {dag.nodes[nid].op: nid for nid in dag.nodes}
        return {ops["sin"]: 0, ops["mul"]: 0}

    monkeypatch.setattr(lower_module, "mc_groups", groups)
    prog = tmp_path / "p.shd"
    prog.write_text(PROGRAM)
    return ["eval", str(prog), "-i", "x=0.5:0.1", "--rule", "mc:4"]


def test_the_check_raises_internal_error(broken_groups):
    from shd_lang.compile import compile_source
    from shd_lang.rules.schedule import Schedule

    dag = compile_source(PROGRAM)
    with pytest.raises(InternalError, match="mc groups are not convex"):
        lower_module.lower(dag, Schedule.uniform("mc:4"), {"x": [0.1]})


def test_a_broken_invariant_exits_70_as_a_bug_in_shd(broken_groups, capsys, monkeypatch):
    monkeypatch.delenv("SHD_TRACEBACK", raising=False)
    code = main(broken_groups)
    err = capsys.readouterr().err
    assert code == 70
    assert "shd: internal error: InternalError: mc groups are not convex" in err
    assert "This is a bug in shd, not in your program" in err
    assert "Traceback" not in err


def test_shd_traceback_shows_where(broken_groups, capsys, monkeypatch):
    monkeypatch.setenv("SHD_TRACEBACK", "1")
    code = main(broken_groups)
    err = capsys.readouterr().err
    assert code == 70 and "bug in shd" in err
    assert "Traceback (most recent call last)" in err and "in _units" in err
