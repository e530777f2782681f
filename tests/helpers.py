"""Small helpers shared by the tests."""
import contextlib
import os
import stat

from shd_backend_c.api import Program, load
from shd_lang.binding import Binding, bind_values
from shd_lang.compile import compile_source
from shd_lang.interp import evaluate
from shd_lang.variant import variant
from shd_render.points import run as run_points


def run(src: str, **inputs):
    """Compile `src` and evaluate it at one point; returns the output lanes as a list."""
    dag = compile_source(src, "test.shd")
    return evaluate(dag, {k: v for k, v in inputs.items()})[:, 0].tolist()


def every_input_varying(dag) -> Binding:
    return Binding(tuple(d.name for d in dag.inputs))


def evaluate_c(dag, inputs: dict, n: int | None = None, threads: int = 1):
    """Like shd_lang.interp.evaluate, through the C backend (every input per point)."""
    if n is None:
        n = bind_values(dag, inputs)[1]
    return run_points(variant(dag, every_input_varying(dag)), inputs, n, "c", threads)


def compile_dag(dag, varying=None) -> Program:
    """`dag` built and loaded with `varying` (default: every input) per point."""
    binding = every_input_varying(dag) if varying is None else Binding(tuple(varying))
    return load(variant(dag, binding))


# ---- tiny tunes --------------------------------------------------------------------------
import shutil  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CHECKER = str(ROOT / "examples" / "checkerboard.shd")


def tiny(population: int = 4, generations: int = 2, repeats: int = 2, workers: int = 1) -> list[str]:
    """`shd tune` options for a tune of a 40x24 frame that takes seconds, not minutes. One
    worker: the test run already keeps both cores busy (the shared tune uses two)."""
    return ["--size", "40x24", "--points", "200", "--truth-samples", "48",
            "--population", str(population), "--generations", str(generations),
            "--repeats", str(repeats), "--workers", str(workers), "--quiet"]


TINY = tiny(workers=2)  # the options of the shared tune (conftest.py's tiny_tune_master)


def copy_tune(master: Path, dest: Path) -> Path:
    """A copy of a finished tune directory, to resume or add to (a tune is resumable from
    anywhere: it records no path of its own)."""
    shutil.copytree(master, dest)
    return dest


# ---- the command line and the files it writes ---------------------------------------------
def shd(capsys, *argv) -> tuple[int, str, str]:
    """Run `shd ARGV...` in this process: (exit code, stdout, stderr)."""
    from shd_cli import main

    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@contextlib.contextmanager
def umask(mask: int):
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def temporaries(folder: Path) -> list[Path]:
    """What a failed or unfinished atomic write would leave behind (shd_lang.fileio)."""
    from shd_lang import fileio

    return [p for p in folder.rglob("*") if p.name.startswith(fileio.TEMP_PREFIX)]


# ---- the REPL ------------------------------------------------------------------------------
def repl(text: str, session=None) -> tuple[str, str, int]:
    """Feed `text` to a REPL session as piped input: (stdout, stderr, exit code)."""
    import io

    from shd_cli.repl import loop
    from shd_cli.repl.reader import Reader
    from shd_cli.repl.session import Session

    out, err = io.StringIO(), io.StringIO()
    rc = loop(session or Session(), Reader(stdin=io.StringIO(text), interactive=False), out, err)
    return out.getvalue(), err.getvalue(), rc


# ---- GLSL ----------------------------------------------------------------------------------

def assert_glslang_accepts(text: str, flavor: str, path: Path) -> None:
    """glslangValidator (Debian glslang-tools) accepts a shader of `flavor` as a user pastes
    it: a Shadertoy one inside Shadertoy's header and main. `path`: where to write it (.frag)."""
    import subprocess

    from shd_backend_glsl import gl

    if flavor == "shadertoy":
        text = gl.SHADERTOY_WRAP + text + gl.SHADERTOY_MAIN
    path.write_text(text)
    r = subprocess.run(["glslangValidator", str(path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:]
