"""The front door: a .shd file (or text) → typed DAG of its entry function."""
from __future__ import annotations

from pathlib import Path

from . import syntax as S
from .dag import Dag
from .loader import load_program, read_source
from .typecheck import build_dag


def compile_source(text: str, file: str = "<input>", entry: str = "main") -> Dag:
    modules, sources = load_program(text, file)
    return build_dag(modules, entry, sources)


def compile_file(path: str | Path, entry: str = "main") -> Dag:
    path = Path(path)
    return compile_source(read_source(path), str(path), entry)


def check_file(path: str | Path, entry: str | None = None) -> tuple[Dag | None, list[S.Module]]:
    """Type-check a file. With entry=None, build `main` if the file defines one, else only
    check its functions (a library module). Returns the DAG (or None) and the modules."""
    path = Path(path)
    modules, sources = load_program(read_source(path), str(path))
    if entry is None:
        names = {i.name for m in modules for i in m.items if isinstance(i, S.Function)}
        entry = "main" if "main" in names else None
    return build_dag(modules, entry, sources), modules
