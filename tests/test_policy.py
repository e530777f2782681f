"""Rules the test files keep, checked on their source.

A test file that needs an optional dependency says so at its top with `pytest.importorskip`,
before its first function or class: called halfway down a module it skips every test above
it too, and called inside a test it hides a missing install behind one skip among hundreds.
(.ci/run also fails on any skip whose reason does not start with "hardware:".)
"""
import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
FILES = sorted(p for p in TESTS.rglob("*.py") if "__pycache__" not in p.parts)


def _is_importorskip(node: ast.AST) -> bool:
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and node.func.attr == "importorskip")


def misplaced_importorskips(source: str) -> list[int]:
    """Lines of importorskip calls that are not top-level statements above every def."""
    tree = ast.parse(source)
    first_def = min((n.lineno for n in tree.body
                     if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))),
                    default=None)
    top = {id(n.value) for n in tree.body
           if isinstance(n, (ast.Expr, ast.Assign)) and _is_importorskip(n.value)
           and (first_def is None or n.lineno < first_def)}
    return [n.lineno for n in ast.walk(tree) if _is_importorskip(n) and id(n) not in top]


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(TESTS)))
def test_optional_dependencies_are_imported_at_the_top(path):
    lines = misplaced_importorskips(path.read_text())
    assert not lines, (f"{path.name}: pytest.importorskip at line(s) {lines}: call it at the "
                       "top of a file of its own, before the first def")


def test_the_check_finds_a_misplaced_importorskip():
    good = 'import pytest\ncv2 = pytest.importorskip("cv2")\n\ndef test_a():\n    pass\n'
    inside = 'import pytest\n\ndef test_a():\n    pytest.importorskip("cv2")\n'
    below = 'import pytest\n\ndef test_a():\n    pass\n\ncv2 = pytest.importorskip("cv2")\n'
    assert misplaced_importorskips(good) == []
    assert misplaced_importorskips(inside) == [4]
    assert misplaced_importorskips(below) == [6]
