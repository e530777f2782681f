"""build: C source → shared library with gcc, cached by content hash.

Flags are a fixed list (no shell): ISO C11, -O2 (without the superlinear points-to pass),
-fno-math-errno, -fPIC -shared, -ffp-contract=off (so gcc
does not fuse a*b+c and C keeps matching numpy), OpenMP, and never -ffast-math (it folds
isnan to false and reorders arithmetic). The cache key hashes the source, prelude.h, the
flags, the compiler's version and BUILD_VERSION. Libraries are written to a temporary name
and renamed into place, so parallel builders need no locks, and a path is never rewritten
once loaded (dlopen caches by path).

Environment: SHD_CACHE_DIR moves the cache (default ~/.cache/shd); SHD_NO_CACHE=1 builds
into a fresh temporary directory every time; SHD_FORBID_COMPILE=1 makes any compile raise
(the tests use it to prove a cache hit compiles nothing).
"""
from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import tempfile
from functools import lru_cache
from pathlib import Path

from shd_lang.fileio import EXECUTABLE_MODE, atomic_path, atomic_write, cache_root

BUILD_VERSION = 1
PRELUDE = Path(__file__).with_name("prelude.h")
CC = os.environ.get("SHD_CC", "gcc")
# -fno-tree-pta: gcc's points-to analysis is superlinear in the size of one function and took
# over half the compile time of a 15,000-node program (10.1 s -> 5.6 s without it); generated
# code only touches its restrict-qualified input and output arrays, so nothing is lost.
# -fno-math-errno: the generated code never reads errno, so libm's calls need not keep it,
# and gcc inlines sqrt and leaves out the errno paths: 12% off the frame time of the
# gaussian rule on checkerboard/bumps and circles/ripples, results bit for bit the same (it
# is one of the parts of -ffast-math that changes no value; results/cc_flags.md).
FLAGS = ("-std=c11", "-O2", "-fno-tree-pta", "-fno-math-errno", "-fPIC", "-shared",
         "-ffp-contract=off", "-fopenmp", "-fvisibility=hidden")
LIBS = ("-lm",)


class BuildError(Exception):
    """gcc failed: carries its stderr and where the .c file was kept."""

    def __init__(self, message: str, stderr: str = "", source_path: Path | None = None):
        super().__init__(message)
        self.stderr = stderr
        self.source_path = source_path

    def __str__(self) -> str:
        text = super().__str__()
        if self.source_path:
            text += f" (source kept at {self.source_path})"
        if self.stderr:
            text += "\n" + self.stderr.strip()
        return text


@lru_cache(maxsize=None)
def compiler_version(cc: str = CC) -> str:
    try:
        r = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise BuildError(f"cannot run the C compiler '{cc}': {exc}") from None
    return r.stdout.splitlines()[0] if r.stdout else cc


def cache_dir() -> Path:
    return cache_root()


def cache_key(source: str, flags=FLAGS, cc: str = CC) -> str:
    h = hashlib.sha256()
    for part in (source, PRELUDE.read_text(), " ".join(flags), compiler_version(cc),
                 str(BUILD_VERSION)):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]


COMPILE_TIMEOUT = 600.0  # seconds


def _run_compiler(cmd: list[str], timeout: float) -> tuple[int, str]:
    """Run the compiler in its own process group, so that a timeout or an interrupt kills
    the whole group: killing only the gcc driver would leave cc1 running as an orphan."""
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
    except OSError as exc:
        raise BuildError(f"cannot run the C compiler: {exc}") from None
    try:
        _, stderr = proc.communicate(timeout=timeout)
    except BaseException as exc:  # a timeout, Ctrl-C, or SIGTERM turned into an exception
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.communicate()
        if isinstance(exc, subprocess.TimeoutExpired):
            raise BuildError(f"the C compiler ran longer than {timeout:g} s and was "
                             "stopped") from None
        raise
    return proc.returncode, stderr


def build(source: str, flags=FLAGS, cc: str = CC) -> Path:
    """Path of a shared library for `source`, compiling only on a cache miss."""
    key = cache_key(source, flags, cc)
    if os.environ.get("SHD_NO_CACHE"):
        out_dir = Path(tempfile.mkdtemp(prefix="shd-build-"))
    else:
        out_dir = cache_dir()
        out_dir.mkdir(parents=True, exist_ok=True)
    lib = out_dir / f"shd-{key}.so"
    if lib.exists():
        return lib
    if os.environ.get("SHD_FORBID_COMPILE"):
        raise BuildError(f"compilation forbidden by SHD_FORBID_COMPILE (cache miss {key})")
    # The library is linked under a temporary name and renamed into place (atomic: a
    # concurrent builder of the same key is harmless), with the mode the linker would give
    # it, 0o777 less the umask.
    with tempfile.TemporaryDirectory(prefix="shd-cc-", dir=out_dir) as tmp, \
            atomic_path(lib, mode=EXECUTABLE_MODE) as tmp_lib:
        c_file = Path(tmp) / f"shd-{key}.c"
        c_file.write_text(source)
        cmd = [cc, *flags, "-I", str(PRELUDE.parent), str(c_file), "-o", str(tmp_lib), *LIBS]
        returncode, stderr = _run_compiler(cmd, COMPILE_TIMEOUT)
        if returncode != 0:
            kept = out_dir / f"failed-{key}.c"
            atomic_write(kept, source)
            raise BuildError(f"gcc failed with exit code {returncode}", stderr, kept)
    return lib
