"""Reading .shd files and resolving `import`s.

`import "name";` loads `stdlib/name.shd`; a string ending in `.shd` is a path relative to the
importing file. Each file is loaded once (so import cycles are harmless) and modules come
back in dependency order, imports first.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from shd_stdlib import DIR as STDLIB

from . import syntax as S
from .diagnostics import CompileError, InputError, Note, SourceMap, Span, error
from .parser import normalize_newlines, parse


def read_source(path: Path) -> str:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"cannot read '{path}': no such file") from None
    except IsADirectoryError:
        raise InputError(f"cannot read '{path}': it is a directory") from None
    except OSError as exc:
        raise InputError(f"cannot read '{path}': {exc.strerror}") from None
    try:
        return data.decode("utf-8").removeprefix("\ufeff")  # a byte-order mark is not code
    except UnicodeDecodeError as exc:
        # Place it as the parser would: lines as it counts them, columns in characters.
        head = normalize_newlines(data[: exc.start].decode("utf-8").removeprefix("\ufeff"))
        line = head.count("\n") + 1
        col = len(head) - (head.rfind("\n") + 1) + 1
        span = Span(str(path), line, col, line, col + 1)
        raise CompileError([error("file is not UTF-8 text (is it a binary file?)", span)]) from None


def display_name(path: Path) -> str:
    """A path as diagnostics show it: relative to the working directory when inside it."""
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _shorten(text: str, limit: int = 200) -> str:
    return text if len(text) <= limit else f"{text[:limit - 40]}...{text[-30:]} ({len(text)} characters)"


def resolve(name: str, importer: Path) -> Path:
    if name.endswith(".shd"):
        return (importer.parent / name).resolve()
    return (STDLIB / f"{name}.shd").resolve()


def load_program(text: str, file: str, sources: SourceMap | None = None) -> tuple[list[S.Module], SourceMap]:
    """Parse `text` (the main file, named `file`) and everything it imports."""
    sources = sources or SourceMap()
    order: list[S.Module] = []
    seen: dict[Path, bool] = {}
    errors = []

    def visit(module: S.Module, path: Path) -> None:
        # Iterative depth-first walk; a module goes after everything it imports.
        stack = [(module, path, iter(module.items))]
        while stack:
            mod, mpath, items = stack[-1]
            for item in items:
                if not isinstance(item, S.Import):
                    continue
                target = resolve(item.path, mpath)
                if target in seen:
                    continue
                seen[target] = True
                try:
                    found = target.is_file()
                except OSError as exc:  # e.g. a name too long for the file system
                    found, why = False, exc.strerror or str(exc)
                else:
                    why = None
                if not found:
                    where = "stdlib/" if not item.path.endswith(".shd") else str(mpath.parent) + "/"
                    looked = Note(f"looked for {_shorten(display_name(target))} (in {where})")
                    notes = (looked, Note(why)) if why else (looked,)
                    errors.append(error(f"cannot find module '{_shorten(item.path)}'", item.span,
                                        *notes))
                    continue
                try:
                    child = parse(read_source(target), display_name(target), sources)
                except CompileError as exc:
                    note = Note("in the module imported here", item.span)
                    errors.extend(replace(d, notes=d.notes + (note,)) for d in exc.diagnostics)
                    continue
                except InputError as exc:  # unreadable: placed at the import, not unlocated
                    errors.append(error(exc.diagnostics[0].message, item.span))
                    continue
                stack.append((child, target, iter(child.items)))
                break
            else:
                order.append(mod)
                stack.pop()

    main_path = Path(file).resolve() if not file.startswith("<") else Path.cwd() / "<input>"
    seen[main_path] = True
    visit(parse(text, file, sources), main_path)
    if errors:
        raise CompileError(errors, sources)
    return order, sources
