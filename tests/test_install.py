"""shd installs as a package: `pip install .` (not editable) into a fresh virtual environment,
and `shd render` of a scene from another directory finds the stdlib, the grammar and the C
prelude as package data. The environment's other packages (numpy, lark, OpenImageIO, ...)
come from the one running the tests, so the test needs no network."""
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# What a build of the distribution reads: pyproject.toml (and the README it names) and the
# packages' folders. Copied, so that the build writes nothing into the repository.
SOURCES = ("pyproject.toml", "README.md", "lang", "cli", "backend_c", "backend_glsl", "render", "tuner",
           "stdlib")
PNG = b"\x89PNG\r\n\x1a\n"


def run(cmd, **kw) -> subprocess.CompletedProcess:
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=300, **kw)
    assert r.returncode == 0, f"{' '.join(map(str, cmd))}: exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    return r


def install(src: Path, venv: Path) -> Path:
    """A new environment at `venv` with the distribution built from `src`; its python."""
    python = venv / "bin" / "python"
    uv = shutil.which("uv", path=str(Path(sys.executable).parent)) or shutil.which("uv")
    if uv:  # `make` installs with uv, and the environment it made has no pip
        run([uv, "venv", "--quiet", "--python", sys.executable, venv])
        run([uv, "pip", "install", "--quiet", "--python", python, "--no-deps", src])
    else:
        run([sys.executable, "-m", "venv", venv])
        run([python, "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
             "--no-deps", "--no-build-isolation", src])
    purelib = run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
    deps = Path(purelib.stdout.strip()) / "shd-test-deps.pth"
    deps.write_text(sysconfig.get_paths()["purelib"] + "\n")  # the dependencies, not shd
    return python


@pytest.mark.gcc
def test_a_plain_install_renders_a_scene_from_another_directory(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for name in SOURCES:
        copy = shutil.copytree if (ROOT / name).is_dir() else shutil.copy
        copy(ROOT / name, src / name, **({"ignore": shutil.ignore_patterns("__pycache__")}
                                          if (ROOT / name).is_dir() else {}))
    python = install(src, tmp_path / "venv")
    where = run([python, "-c", "import shd_lang, shd_stdlib, shd_backend_c, shd_cli\n"
                 "for m in (shd_lang, shd_stdlib, shd_backend_c, shd_cli): print(m.__file__)"])
    for line in where.stdout.split():
        assert line.startswith(str(tmp_path / "venv")), where.stdout  # the installed copy
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    shader = elsewhere / "checkerboard.shd"
    shutil.copy(ROOT / "examples" / "checkerboard.shd", shader)
    shd = python.parent / "shd"
    out = run([shd, "render", shader.name, "--scene", "plane", "--size", "48x32", "-o", "x.png"],
              cwd=elsewhere, env={**os.environ, "SHD_TRACEBACK": "1"})
    assert "wrote x.png" in out.stdout, out.stdout
    assert (elsewhere / "x.png").read_bytes()[:8] == PNG
    shutil.rmtree(src)  # the build kept nothing in the sources it needs afterwards
    run([shd, "check", shader.name], cwd=elsewhere)
