"""The error corpus: every tests/errors/*.shd fails with the messages and places it names,
through the library and through the CLI (exit code 1, no traceback)."""
import pytest

from corpus import ERRORS, expected_errors
from shd_cli import main
from shd_lang.compile import check_file
from shd_lang.diagnostics import CompileError


def test_corpus_is_not_empty():
    assert len(ERRORS) >= 20


@pytest.mark.parametrize("path", ERRORS, ids=lambda p: p.stem)
def test_error_program(path, capsys):
    wanted = expected_errors(path)
    assert wanted, f"{path.name} has no '// error:' lines"
    with pytest.raises(CompileError) as info:
        check_file(path)
    found = [(d.span.line, d.span.col, d.message) for d in info.value.diagnostics if d.span]
    for line, col, text in wanted:
        assert any(l == line and c == col and text in m for l, c, m in found), (
            f"{path.name}: expected {line}:{col}: {text!r}; got {found}")
    assert main(["check", str(path)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    first = wanted[0]
    assert f"{path}:{first[0]}:{first[1]}: error:" in err
