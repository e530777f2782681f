"""The README's tour and the other console sessions of docs/ run as written, and every link in
them stays inside the repository.

Convention for the markdown files (README.md and docs/*.md):

- A block fenced with ```console is a shell session, and this test runs it. A line starting
  with "$ " is a command (a line ending in a backslash goes on into the next line); the lines
  after it, up to the next command or the end of the block, are what a terminal shows: its
  stdout and stderr together.
- In an expected line, "..." matches any text, so a timing like "(52.3 ms)" is written
  "(... ms)". A line that is only "..." matches any number of whole lines, none included.
  Trailing spaces are ignored.
- `shd` is the shd of the Python that runs the tests. Each block runs in one bash process, in a
  new empty directory that holds copies of examples/ and docs/examples/, with its own HOME and
  a build and ground-truth cache of this test's own: a session reads the repository's files
  and writes nothing into it.
- A command must exit with 0, unless the next command of the block is `echo $?`, whose
  expected output then shows the code.
- Any other fence (```sh, ```text, ...) is not run: the make commands, long tunes, examples.

The README must also show examples/rings.shd exactly as it is (its ```glsl block), and each
decimal number of its Results section must appear in a results file that section links to.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"
MARKDOWN = [README, *sorted(DOCS.glob("*.md"))]
# What a session may read, copied into its directory (relative to the repository root).
INPUTS = ("examples", "docs/examples")
BLOCK_TIMEOUT = 120  # seconds


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


# ---- reading sessions out of markdown --------------------------------------------------------
@dataclass
class Command:
    line: int  # 1-based line of the "$ " in the markdown file
    text: str
    expected: list[str]


@dataclass
class Session:
    file: Path
    line: int  # the opening fence
    commands: list[Command]

    def where(self, cmd: Command | None = None) -> str:
        return f"{_rel(self.file)}:{cmd.line if cmd else self.line}"


def fenced_blocks(text: str):
    """(info string, first line number of the body, body lines) of every top-level fence."""
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        m = re.match(r"^(```+|~~~+)\s*([^\s`]*)", lines[i])
        if not m:
            i += 1
            continue
        fence, info, start = m.group(1), m.group(2), i + 1
        j = start
        while j < len(lines) and not lines[j].startswith(fence):
            j += 1
        yield info, start + 1, lines[start:j]
        i = j + 1


def sessions(path: Path) -> list[Session]:
    out = []
    for info, first, body in fenced_blocks(path.read_text(encoding="utf-8")):
        if info != "console":
            continue
        session = Session(path, first - 1, [])
        k = 0
        while k < len(body):
            line = body[k]
            if not line.startswith("$ "):
                raise AssertionError(f"{_rel(path)}:{first + k}: a console block holds commands "
                                     f"('$ ...') and their output; this line belongs to no "
                                     f"command: {line!r}")
            start, text = first + k, line[2:]
            while text.endswith("\\") and k + 1 < len(body):
                k += 1
                text = text[:-1] + "\n" + body[k]
            k += 1
            expected = []
            while k < len(body) and not body[k].startswith("$ "):
                expected.append(body[k])
                k += 1
            session.commands.append(Command(start, text, expected))
        if not session.commands:
            raise AssertionError(f"{_rel(path)}:{first - 1}: an empty console block")
        out.append(session)
    return out


# ---- running them ------------------------------------------------------------------------------
MARK = "\x1eSHD-DOC"


def _script(session: Session) -> str:
    parts = ["exec 2>&1", "__st=0"]
    for i, cmd in enumerate(session.commands):
        parts += [f"printf '%s\\n' '{MARK} begin {i}'",
                  "(exit $__st)",  # so that `echo $?` sees the previous command's code
                  cmd.text,
                  "__st=$?",
                  f"printf '\\n%s %d\\n' '{MARK} end {i}' \"$__st\""]
    return "\n".join(parts) + "\n"


def _environment(tmp: Path) -> dict[str, str]:
    bin_dir = tmp / "bin"
    if not (bin_dir / "shd").exists():
        bin_dir.mkdir(parents=True, exist_ok=True)
        shd = bin_dir / "shd"
        shd.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m shd_cli "$@"\n')
        shd.chmod(0o755)
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("SHD_") and k not in ("COLUMNS", "LINES")}
    home = tmp / "home"
    home.mkdir(exist_ok=True)
    env.update(PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}", HOME=str(home),
               SHD_CACHE_DIR=str(tmp / "cache"), PYTHONUNBUFFERED="1",
               PYTHONIOENCODING="utf-8", TERM="dumb", COLUMNS="80", LC_ALL="C.UTF-8")
    return env


def run_session(session: Session, workdir: Path, env: dict[str, str]) -> list[tuple[str, int]]:
    """(output, exit code) of each command."""
    workdir.mkdir(parents=True)
    for rel in INPUTS:
        src = ROOT / rel
        if src.is_dir():
            shutil.copytree(src, workdir / rel)
    script = workdir.parent / f"{workdir.name}.sh"
    script.write_text(_script(session))
    proc = subprocess.run(["bash", "--noprofile", "--norc", str(script)], cwd=workdir, env=env,
                          stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, timeout=BLOCK_TIMEOUT)
    text = proc.stdout.decode("utf-8", errors="replace")
    results = []
    for i in range(len(session.commands)):
        begin, end = f"{MARK} begin {i}\n", f"\n{MARK} end {i} "
        a = text.find(begin)
        b = text.find(end, a)
        if a < 0 or b < 0:
            raise AssertionError(f"{session.where()}: the session stopped before command {i + 1}"
                                 f"; its output:\n{text}")
        code = int(text[b + len(end):].split("\n", 1)[0])
        results.append((text[a + len(begin):b], code))
    return results


# ---- comparing -----------------------------------------------------------------------------------
def _line_pattern(expected: str) -> re.Pattern:
    return re.compile(".*".join(re.escape(p) for p in expected.split("...")), re.DOTALL)


def lines_match(expected: list[str], actual: list[str]) -> bool:
    """Whether `actual` fits `expected`, "..." matching within a line and a "..." line any
    number of lines."""
    exp = [e.rstrip() for e in expected]
    act = [a.rstrip() for a in actual]
    while exp and not exp[-1]:
        exp.pop()
    while act and not act[-1]:
        act.pop()
    pats = [None if e == "..." else _line_pattern(e) for e in exp]
    memo: dict[tuple[int, int], bool] = {}

    def fits(i: int, j: int) -> bool:
        if (i, j) in memo:
            return memo[(i, j)]
        if i == len(pats):
            ok = j == len(act)
        elif pats[i] is None:
            ok = fits(i + 1, j) or (j < len(act) and fits(i, j + 1))
        else:
            ok = j < len(act) and pats[i].fullmatch(act[j]) is not None and fits(i + 1, j + 1)
        memo[(i, j)] = ok
        return ok

    return fits(0, 0)


def check_session(session: Session, results: list[tuple[str, int]]) -> list[str]:
    problems = []
    for k, (cmd, (output, code)) in enumerate(zip(session.commands, results)):
        actual = output.splitlines()
        nxt = session.commands[k + 1].text.strip() if k + 1 < len(session.commands) else ""
        if code != 0 and nxt != "echo $?":
            problems.append(f"{session.where(cmd)}: `{cmd.text}` exited with {code} (a failing "
                            f"command is followed by `$ echo $?` showing its code); it printed:\n"
                            + "\n".join(actual))
        elif not lines_match(cmd.expected, actual):
            problems.append(f"{session.where(cmd)}: `{cmd.text}` printed\n"
                            + "\n".join(f"    {a}" for a in actual)
                            + "\n  but the document shows\n"
                            + "\n".join(f"    {e}" for e in cmd.expected))
    return problems


@pytest.fixture(scope="module")
def session_env(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("doc-sessions")
    return tmp, _environment(tmp)


@pytest.mark.parametrize("path", [p for p in MARKDOWN if sessions(p)], ids=_rel)
def test_console_sessions_run_as_written(path, session_env):
    tmp, env = session_env
    found = sessions(path)
    base = tmp / path.stem
    with ThreadPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        runs = list(pool.map(lambda ks: run_session(ks[1], base / f"block{ks[0]}", env),
                             enumerate(found)))
    problems = [p for s, r in zip(found, runs) for p in check_session(s, r)]
    assert not problems, "\n\n".join(problems)


def test_the_readme_has_a_checked_tour():
    found = sessions(README)
    commands = [c.text for s in found for c in s.commands]
    for want in ("shd check", "shd eval", "--json", "--rule gaussian", "shd dag", "shd render"):
        assert any(want in c for c in commands), f"the README's tour lost its '{want}' step"


def test_the_matcher_can_fail():
    assert lines_match(["a (... ms)", "...", "z"], ["a (52.3 ms)", "b", "c", "z"])
    assert lines_match(["x", "...", "y"], ["x", "y"])
    assert not lines_match(["a (... ms)"], ["b (52.3 ms)"])
    assert not lines_match(["x", "y"], ["x", "y", "extra"])
    assert not lines_match(["x", "...", "y"], ["x", "z"])


def test_the_readme_shows_the_real_rings_example():
    source = (ROOT / "examples" / "rings.shd").read_text(encoding="utf-8").rstrip("\n")
    shown = ["\n".join(body) for info, _, body in fenced_blocks(README.read_text(encoding="utf-8"))
             if info == "glsl"]
    assert source in shown, "README.md must show examples/rings.shd as it is, in a ```glsl block"


def _section(text: str, title: str) -> str:
    m = re.search(rf"^## {re.escape(title)}\b.*?$(.*?)(?=^## |\Z)", text, re.M | re.S)
    assert m, f"README.md has no '## {title}' section"
    return m.group(1)


def test_the_readme_results_come_from_the_results_files():
    section = _section(README.read_text(encoding="utf-8"), "Results")
    linked = {t.split("#")[0] for t in _links(section) if t.startswith("results/")}
    texts = [(ROOT / t).read_text(encoding="utf-8") for t in linked if t.endswith(".md")]
    assert texts, "the Results section links no results/*.md file"
    number = r"(?<![\w.])\d+\.\d+(?![\d])"
    held = {n for t in texts for n in re.findall(number, t)}
    missing = [n for n in re.findall(number, _strip_code(section, inline=False)) if n not in held]
    assert not missing, (f"numbers in the README's Results section that no linked results file "
                         f"holds: {', '.join(missing)}")


# ---- links -------------------------------------------------------------------------------------
def _strip_code(text: str, inline: bool = True) -> str:
    text = re.sub(r"^(```+|~~~+).*?^\1[^\n]*$", "", text, flags=re.M | re.S)
    return re.sub(r"`[^`\n]*`", "", text) if inline else text


def _links(text: str) -> list[str]:
    text = _strip_code(text)
    found = re.findall(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)",
                       text)
    found += re.findall(r"^\s*\[[^\]]+\]:\s*<?(\S+?)>?(?:\s|$)", text, flags=re.M)
    return found


def slugs(path: Path) -> set[str]:
    """GitHub's anchors for the headings of a markdown file."""
    out, seen = set(), {}
    for line in _strip_code(path.read_text(encoding="utf-8"), inline=False).splitlines():
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        title = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", m.group(1))  # a link keeps its text
        slug = re.sub(r"[^\w\- ]", "", title.lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def link_problems(text: str, here: Path) -> list[str]:
    """What is wrong with the links of `text`, a markdown file that lives at `here`."""
    problems = []
    for target in _links(text):
        if re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", target) or target.startswith(("/", "//")):
            problems.append(f"{target}: not a relative link (nothing outside the repository)")
            continue
        file_part, _, fragment = target.partition("#")
        dest = (here.parent / file_part).resolve() if file_part else here
        if not dest.is_relative_to(ROOT):
            problems.append(f"{target}: leaves the repository")
        elif not dest.exists():
            problems.append(f"{target}: no such file in the repository")
        elif fragment and dest.suffix == ".md" and fragment not in slugs(dest):
            problems.append(f"{target}: {_rel(dest)} has no heading '#{fragment}'")
    return problems


@pytest.mark.parametrize("path", MARKDOWN, ids=_rel)
def test_links_stay_in_the_repository(path):
    problems = link_problems(path.read_text(encoding="utf-8"), path)
    assert not problems, f"{_rel(path)}:\n  " + "\n  ".join(problems)


def test_nothing_refers_to_files_outside_the_repository():
    for path in MARKDOWN:
        text = path.read_text(encoding="utf-8")
        assert "../shared" not in text, f"{_rel(path)} mentions ../shared, which a clone lacks"


def test_the_link_checker_can_fail():
    here = DOCS / "not-a-page.md"  # never written: only its place matters
    text = ("[a](../README.md#a-tour) [b](../../shared/SMOOTHING.md) [c](https://example.org)\n"
            "[d](cli.md#no-such-heading) [e](no-such-file.md) `[f](ignored)`\n"
            "```sh\n[g](inside-a-fence)\n```\n[h]: ../results/suite/README.md\n")
    assert link_problems(text, here) == [
        "../../shared/SMOOTHING.md: leaves the repository",
        "https://example.org: not a relative link (nothing outside the repository)",
        "cli.md#no-such-heading: docs/cli.md has no heading '#no-such-heading'",
        "no-such-file.md: no such file in the repository"]
