"""docs/cli.md against the command line itself, so the reference cannot go stale in silence.

docs/cli.md has a section headed "## `shd COMMAND`" for every command `shd --help` lists, and in
it a table whose rows start with the command's options ("| `--entry NAME` | ..."). Each table must
list exactly the long options that `shd COMMAND --help` prints (`--help` itself is said once for
all). The page must also name every exit code the CLI defines and every `SHD_*` environment
variable the code reads; and every ```glsl block of README.md and docs/*.md must compile.
Fast: the help texts come from the parser in this process, no subprocess.
"""
from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

import shd_cli
from shd_cli.args import build_parser
from shd_lang.compile import compile_source

ROOT = Path(__file__).resolve().parent.parent
CLI_MD = ROOT / "docs" / "cli.md"
LONG = re.compile(r"(?<![\w-])--[a-z][a-z0-9]*(?:-[a-z0-9]+)*")


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    raise AssertionError("shd has no sub-commands")


@pytest.fixture(scope="module")
def helps(request) -> dict[str, str]:
    """What `shd --help` and each `shd COMMAND --help` print, one long line per option (wide
    enough that nothing wraps, so no option name is split at a hyphen)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("COLUMNS", "10000")
    try:
        parser = build_parser()
        out = {"": parser.format_help()}
        out.update({name: sub.format_help() for name, sub in _subcommands(parser).items()})
    finally:
        mp.undo()
    return out


def _listed_commands(main_help: str) -> list[str]:
    """The commands as `shd --help` prints them (the indented list under COMMAND)."""
    return re.findall(r"^ {4}([a-z][a-z0-9-]*)\s{2,}\S", main_help, flags=re.M)


def _sections(text: str) -> dict[str, str]:
    parts = re.split(r"^## `shd ([a-z][a-z0-9-]*)`\s*$", text, flags=re.M)
    return {parts[i]: parts[i + 1].split("\n## ")[0] for i in range(1, len(parts), 2)}


def _table_options(section: str) -> set[str]:
    """The long options in the first cell of each table row of a section."""
    found = set()
    for line in section.splitlines():
        if not line.startswith("|"):
            continue
        first = re.split(r"(?<!\\)\|", line)[1]  # a cell may hold an escaped pipe, \|
        if first.strip().startswith("`"):
            found |= set(LONG.findall(first))
    return found


def test_every_command_has_a_section(helps):
    commands = _listed_commands(helps[""])
    assert len(commands) == len(_subcommands(build_parser())) >= 9, commands
    sections = _sections(CLI_MD.read_text(encoding="utf-8"))
    assert sorted(sections) == sorted(commands), (
        f"docs/cli.md has sections for {sorted(sections)}; shd --help lists {sorted(commands)}")


@pytest.mark.parametrize("command", sorted(_subcommands(build_parser())))
def test_each_section_lists_exactly_the_options_of_its_help(command, helps):
    printed = set(LONG.findall(helps[command])) - {"--help"}
    section = _sections(CLI_MD.read_text(encoding="utf-8")).get(command)
    assert section is not None, f"docs/cli.md has no section '## `shd {command}`'"
    listed = _table_options(section)
    assert printed <= listed, (f"shd {command} --help prints {sorted(printed - listed)}, which "
                               f"the table of its section in docs/cli.md does not list")
    assert listed <= printed, (f"docs/cli.md lists {sorted(listed - printed)} for shd {command}, "
                               f"which its --help does not print")


def test_every_option_of_shd_itself_is_documented(helps):
    intro = CLI_MD.read_text(encoding="utf-8").split("\n## ")[0]
    missing = sorted(set(LONG.findall(helps[""])) - set(LONG.findall(intro)))
    assert not missing, f"the introduction of docs/cli.md does not mention {missing}"


def test_every_exit_code_is_documented():
    text = CLI_MD.read_text(encoding="utf-8")
    codes = {v for k, v in vars(shd_cli).items() if k.startswith("EXIT_") and isinstance(v, int)}
    assert {0, 1, 2, 70} <= codes
    table = set(re.findall(r"^\| `(\d+)` \|", text, flags=re.M))
    assert {str(c) for c in codes} <= table, (
        f"exit codes {sorted(codes)} of shd_cli; docs/cli.md's table has {sorted(table)}")


def test_every_environment_variable_is_documented():
    names = set()
    for folder in ("lang", "cli", "render", "tuner", "backend_c", "bench", "tests"):
        for path in (ROOT / folder).rglob("*.py"):
            names |= set(re.findall(r"[\"'](SHD_[A-Z0-9_]+)[\"']", path.read_text(encoding="utf-8")))
    assert {"SHD_CACHE_DIR", "SHD_NO_CACHE", "SHD_CC", "SHD_TRACEBACK"} <= names
    text = CLI_MD.read_text(encoding="utf-8")
    missing = sorted(n for n in names if f"`{n}`" not in text)
    assert not missing, f"docs/cli.md's Environment section does not name {missing}"


def _glsl_blocks():
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        lines = path.read_text(encoding="utf-8").splitlines()
        for i, line in enumerate(lines):
            if line.strip() == "```glsl":
                end = next(j for j in range(i + 1, len(lines)) if lines[j].startswith("```"))
                yield pytest.param(path, i + 2, "\n".join(lines[i + 1:end]),
                                   id=f"{path.relative_to(ROOT)}:{i + 2}")


@pytest.mark.parametrize("path,line,source", list(_glsl_blocks()))
def test_glsl_blocks_compile(path, line, source):
    dag = compile_source(source, f"{path.relative_to(ROOT)}:{line}")
    assert len(dag) > 0


def test_the_option_parser_of_these_tests_can_fail():
    assert _table_options("| `-o OUT.c`, `--output OUT.c` | the file |\n| `x` | no |") == \
        {"--output"}
    assert _table_options("| `--executor process\\|tcp://HOST:PORT` | where |") == {"--executor"}
    assert LONG.findall("--denoise-coarse C[,C...]  x --no-search") == \
        ["--denoise-coarse", "--no-search"]
    assert _listed_commands("  COMMAND\n    check     type-check\n    emit-c    write\n") == \
        ["check", "emit-c"]


# ---- the code's pointers into docs/ ----------------------------------------------------------
CODE = [p for d in ("lang", "backend_c", "render", "tuner", "cli", "bench", "stdlib", "examples",
                    "tests") for p in sorted((ROOT / d).rglob("*"))
        if p.suffix in (".py", ".shd", ".h", ".lark") and "__pycache__" not in p.parts]
DOC_REF = re.compile(r"docs/([a-z_]+)\.md((?:#[a-z0-9-]+)?(?:(?:,| and|/) ?\n?\s*(?://|#)?\s*#[a-z0-9-]+)*)")
OUTSIDE = re.compile(r"\b(?:SMOOTHING|BENCHMARK|DESIGN)(?:\.md)?\s*§|\b(?:SMOOTHING|BENCHMARK|DESIGN)"
                     r"\.md|\.\./shared/")


def code_refs(text: str) -> list[tuple[str, str]]:
    """(doc, anchor or "") of every docs/NAME.md[#anchor][, #anchor ...] in a source text."""
    out = []
    for m in DOC_REF.finditer(text):
        anchors = re.findall(r"#([a-z0-9-]+)", m.group(2)) or [""]
        out += [(m.group(1), a) for a in anchors]
    return out


@pytest.mark.parametrize("path", CODE, ids=lambda p: str(p.relative_to(ROOT)))
def test_code_points_into_the_repository_docs(path):
    """Comments, docstrings and --help texts cite docs/NAME.md#heading, which must exist; no
    source cites the reference notes that live outside the repository."""
    from test_readme import slugs

    if path.name in ("test_docs.py", "test_readme.py"):  # they quote bad references on purpose
        return
    text = path.read_text(encoding="utf-8")
    bad = [m.group(0) for m in OUTSIDE.finditer(text)]
    assert not bad, f"{path.name} cites notes outside the repository: {bad}"
    for doc, anchor in code_refs(text):
        page = ROOT / "docs" / f"{doc}.md"
        assert page.is_file(), f"{path.name}: docs/{doc}.md does not exist"
        assert not anchor or anchor in slugs(page), f"{path.name}: docs/{doc}.md has no #{anchor}"


def test_code_refs_are_read_as_written():
    text = ("(docs/smoothing.md#dorn and #exact) x docs/benchmark.md y\n"
            "# (docs/smoothing.md#sin-cos-exp-exp2,\n#numerical-hazards) SMOOTHING.md §2")
    assert code_refs(text) == [("smoothing", "dorn"), ("smoothing", "exact"), ("benchmark", ""),
                               ("smoothing", "sin-cos-exp-exp2"), ("smoothing", "numerical-hazards")]
    assert OUTSIDE.search(text) and not OUTSIDE.search("docs/smoothing.md")
