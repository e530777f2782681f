"""Source spans, user-facing diagnostics and the error classes the CLI maps to exit codes.

A `Diagnostic` renders gcc-style: `file:line:col: error: message`, the source line, a caret
run under the span, then `note:` lines. `CompileError` carries every diagnostic a pass found
so all of them are reported at once. `InternalError` is a compiler bug, never a user mistake.
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Span:
    """A 1-based, end-exclusive region of one source file."""

    file: str
    line: int
    col: int
    end_line: int
    end_col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


@dataclass(frozen=True)
class Note:
    message: str
    span: Span | None = None


@dataclass(frozen=True)
class Diagnostic:
    message: str
    span: Span | None
    notes: tuple[Note, ...] = ()
    severity: str = "error"

    def render(self, sources: "SourceMap | None" = None) -> str:
        out = [_header(self.span, self.severity, self.message)]
        out += _excerpt(self.span, sources)
        for note in self.notes:
            # A note without a place of its own is shown at its error's place, unquoted.
            out.append(_header(note.span or self.span, "note", note.message))
            out += _excerpt(note.span, sources)
        return "\n".join(out)


MAX_MESSAGE = 400  # characters: a message quoting a 100,000-character name is cut short


def _header(span: Span | None, kind: str, message: str) -> str:
    if len(message) > MAX_MESSAGE:
        message = f"{message[:MAX_MESSAGE - 100]}...{message[-60:]} ({len(message)} characters)"
    return f"{span}: {kind}: {message}" if span else f"shd: {kind}: {message}"


MAX_EXCERPT = 200  # characters of a long source line shown, around the caret


def _excerpt(span: Span | None, sources: "SourceMap | None") -> list[str]:
    if span is None or sources is None:
        return []
    text = sources.line(span.file, span.line)
    if text is None:
        return []
    shown = text.expandtabs(1)  # one column a tab, so the caret stays under its column
    col = span.col
    width = (span.end_col - span.col) if span.end_line == span.line else len(shown) - span.col + 1
    if len(shown) > MAX_EXCERPT:  # a window around the caret, with '...' where it is cut
        start = max(0, min(col - 1 - MAX_EXCERPT // 4, len(shown) - MAX_EXCERPT))
        cut = shown[start:start + MAX_EXCERPT]
        before = "..." if start > 0 else ""
        shown = before + cut + ("..." if start + MAX_EXCERPT < len(shown) else "")
        col = col - start + len(before)
        width = min(width, len(before) + len(cut) - col + 1)
    width = max(1, min(width, max(1, len(shown) - col + 1)))
    return [f"  {shown}", "  " + " " * (col - 1) + "^" + "~" * (width - 1)]


@dataclass
class SourceMap:
    """Source texts by file name, so diagnostics can quote the offending line."""

    texts: dict[str, str] = field(default_factory=dict)
    _lines: dict[str, list[str]] = field(default_factory=dict, repr=False, compare=False)

    def add(self, name: str, text: str) -> None:
        self.texts[name] = text
        self._lines.pop(name, None)

    def line(self, name: str, line: int) -> str | None:
        text = self.texts.get(name)
        if text is None:
            return None
        lines = self._lines.get(name)
        if lines is None:  # split once: a file with thousands of errors is quoted as often
            # Lines end at '\n' only, as the lexer counts them: str.splitlines() would also
            # split at form feeds, U+2028 and more, and quote the wrong line after them.
            lines = self._lines[name] = text.split("\n")
        return lines[line - 1].removesuffix("\r") if 0 < line <= len(lines) else None


class ShdError(Exception):
    """Base class of every error the user caused (bad program, bad input, missing file)."""

    def __init__(self, diagnostics: list[Diagnostic], sources: SourceMap | None = None):
        super().__init__(diagnostics[0].message if diagnostics else "error")
        self.diagnostics = list(diagnostics)
        self.sources = sources

    def render(self, limit: int = 100) -> str:
        """Every diagnostic, up to `limit`; then how many more there are."""
        out = [d.render(self.sources) for d in self.diagnostics[:limit]]
        if len(self.diagnostics) > limit:
            out.append(f"shd: note: {len(self.diagnostics) - limit} more errors not shown")
        return "\n".join(out)


class CompileError(ShdError):
    """One or more errors in a .shd program (syntax, types, imports)."""


class InputError(ShdError):
    """A bad value bound to a program input, or an unreadable file."""

    def __init__(self, message: str, notes: tuple[Note, ...] = ()):
        super().__init__([Diagnostic(message, None, notes)])


class InternalError(Exception):
    """A bug in shd itself: an invariant broke. Never raised for a user mistake."""


def error(message: str, span: Span | None, *notes: Note) -> Diagnostic:
    return Diagnostic(message, span, tuple(notes))
