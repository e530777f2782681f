"""Rules the product code keeps, checked on its source: imports at the top of a module (an
import inside a function is for an optional dependency only), smoothing-rule files that
import only what lies below them, no reaching into another module's private names, and one
door to the C backend."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("lang", "cli", "render", "tuner", "backend_c", "backend_glsl")
FILES = sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")
               if "__pycache__" not in p.parts)
# what may be imported inside a function: the optional extras (pyproject.toml)
OPTIONAL = {"scipy", "matplotlib", "prompt_toolkit", "cv2", "OpenImageIO", "distributed",
            "moderngl", "playwright"}
RULE_FILES = ("compact", "dorn", "exact", "gabor", "gaussian_arith", "gaussian_piecewise",
              "gaussian_unary")


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


def _nested_imports(tree: ast.Module) -> list[tuple[int, str]]:
    """(line, module) of every import that is not a module-level statement (TYPE_CHECKING
    blocks excepted: they import nothing at run time)."""
    top = set()
    for node in tree.body:
        if isinstance(node, ast.If) and ast.unparse(node.test).endswith("TYPE_CHECKING"):
            top.update(id(n) for n in ast.walk(node))
        else:
            top.add(id(node))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) not in top:
            names = [a.name for a in node.names] if isinstance(node, ast.Import) \
                else [node.module or ""]
            out += [(node.lineno, n) for n in names]
    return out


@pytest.mark.parametrize("path", FILES, ids=_rel)
def test_imports_inside_functions_are_for_optional_dependencies_only(path):
    bad = [(line, mod) for line, mod in _nested_imports(ast.parse(path.read_text()))
           if mod.split(".")[0] not in OPTIONAL]
    assert not bad, f"{_rel(path)}: imports inside functions (move them up): {bad}"


@pytest.mark.parametrize("name", RULE_FILES)
def test_a_rule_file_imports_no_other_rule_file(name):
    tree = ast.parse((ROOT / "lang" / "rules" / f"{name}.py").read_text())
    siblings = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                and n.level == 1 and n.module in RULE_FILES}
    assert not siblings, f"lang/rules/{name}.py imports {sorted(siblings)}: share through moments.py"


@pytest.mark.parametrize("path", FILES, ids=_rel)
def test_no_module_imports_another_modules_private_names(path):
    tree = ast.parse(path.read_text())
    bad = [(n.lineno, a.name) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
           for a in n.names if a.name.startswith("_") and not a.name.startswith("__")]
    assert not bad, f"{_rel(path)}: {bad}"


@pytest.mark.parametrize("path", [p for p in FILES if p.parts[-2] != "backend_c"], ids=_rel)
def test_the_c_backend_is_reached_through_its_interface(path):
    tree = ast.parse(path.read_text())
    mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    inner = sorted(m for m in mods if m.startswith("shd_backend_c.") and m != "shd_backend_c.api")
    assert not inner, f"{_rel(path)} imports {inner}: use shd_backend_c.api"


def test_the_checks_find_what_they_look_for():
    tree = ast.parse("import os\ndef f():\n    import numpy\n    from scipy import stats\n")
    assert [m for _, m in _nested_imports(tree)] == ["numpy", "scipy"]
