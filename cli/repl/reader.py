"""Reading REPL entries: prompt_toolkit line editing and history when it is installed and
the terminal is interactive, plain `input()` otherwise (pipes, dumb terminals). An entry
continues over several lines while it is incomplete (open brackets, a trailing operator, or
a function head without its body yet)."""
from __future__ import annotations

import os
import re
import sys

from shd_lang.types import BY_NAME

PROMPT, MORE = "shd> ", "...> "
_TRAILING = re.compile(r"(\+|-|\*|/|,|\?|:|&&|\|\||<|>|<=|>=|==|!=|=|!|\()\s*$")
FUNC_HEAD = re.compile(r"^\s*(const\s+)?(" + "|".join(sorted(BY_NAME)) + r")\s+[A-Za-z_]\w*\s*(\(|=)")


def _strip(text: str) -> str:
    """The entry without comments and string literals."""
    text = re.sub(r'"[^"\n]*"', '""', text)
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r"/\*.*\Z", "/*", text, flags=re.S)
    return re.sub(r"//[^\n]*", "", text)


def incomplete(text: str) -> bool:
    """Is this entry waiting for more lines?"""
    if text.lstrip().startswith(":"):
        return False
    body = _strip(text)
    if "/*" in body:
        return True
    depth = 0
    for ch in body:
        depth += ch in "([{"
        depth -= ch in ")]}"
    if depth > 0:
        return True
    if depth < 0 or not body.strip():
        return False
    if FUNC_HEAD.match(body) and "=" not in body.split("(")[0]:
        # a function: complete once its body's braces have opened and closed again
        return "{" not in body or not body.rstrip().endswith("}")
    if FUNC_HEAD.match(body):  # const float K = ...;
        return not body.rstrip().endswith(";")
    return bool(_TRAILING.search(body))


class Reader:
    """`read()` returns one whole entry, or None at end of input."""

    def __init__(self, stdin=None, interactive: bool | None = None, history: str | None = None):
        self.stdin = stdin or sys.stdin
        self.interactive = (self.stdin.isatty() and sys.stdout.isatty()
                            if interactive is None else interactive)
        self.session = None
        if self.interactive and os.environ.get("TERM", "") not in ("", "dumb"):
            try:
                from prompt_toolkit import PromptSession  # optional (the repl extra)
                from prompt_toolkit.history import FileHistory, InMemoryHistory
            except ImportError:
                pass
            else:
                hist = InMemoryHistory()
                if history:
                    try:
                        hist = FileHistory(history)
                    except OSError:
                        pass
                self.session = PromptSession(history=hist)
        self.editing = self.session is not None

    def _line(self, prompt: str) -> str | None:
        if self.session is not None:
            try:
                return self.session.prompt(prompt)
            except EOFError:
                return None
        if self.interactive:
            try:
                return input(prompt)
            except EOFError:
                return None
        line = self.stdin.readline()
        return None if line == "" else line.rstrip("\n")

    def read(self) -> tuple[str, bool] | None:
        """(entry, complete): complete is False when input ended inside the entry."""
        lines: list[str] = []
        while True:
            line = self._line(MORE if lines else PROMPT)
            if line is None:
                if lines:
                    return "\n".join(lines), False
                return None
            if not lines and not line.strip():
                continue
            lines.append(line)
            text = "\n".join(lines)
            if not incomplete(text):
                return text, True
