"""Checks before a command writes a file: never over one of its inputs, never onto a
directory, and a clear message when the place cannot be written."""
from __future__ import annotations

import os
from pathlib import Path

from .errors import UsageError


def check_output(path: Path, option: str, inputs=()) -> Path:
    """`path` as given, after refusing a directory, a parent that is a file, and any of
    `inputs` (paths, or None)."""
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"{option} '{path}' is a directory; name a file")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise UsageError(f"{option} '{path}': '{parent}' is a file, not a directory")
            break
    target = os.path.realpath(path)
    for item in inputs:
        if item is not None and os.path.realpath(item) == target:
            raise UsageError(f"{option} '{path}' is an input of this command "
                             f"('{item}'); not overwriting it")
    return path


def program_files(dag) -> list[str]:
    """Every source file a compiled program was read from (the file and its imports)."""
    files = {span.file for span in dag.spans.values()}
    for decl in dag.inputs:
        if decl.span is not None:
            files.add(decl.span.file)
    return sorted(f for f in files if f and not f.startswith("<"))
