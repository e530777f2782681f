"""Atomic file writes, the one way every part of shd writes a file it hands to the user or
keeps in a cache.

A file is written under a temporary name in its own folder (`.shd-XXXXXXXX` plus the file's
suffix), then renamed over its final name, so a reader or a concurrent writer of the same
file sees the old file or the new one, never half of one, and a failed write leaves the old
file as it was and no temporary file behind. The new file gets the mode a plain `open(path,
"w")` would give it, 0o666 less the process's umask (0o777 less the umask for the build
cache's shared libraries), not the private 0o600 of `tempfile.mkstemp`.

- `atomic_write(path, data)`: bytes, or text (written as UTF-8);
- `atomic_path(path)`: a context manager yielding the temporary path, for writers that want
  a name to write to (gcc, OpenImageIO, matplotlib); the rename happens when the block ends
  without an exception.

Nothing is fsynced: a crash of the machine (not of shd) can lose the newest write, as it
could before this module existed.

`cache_root()` is where shd keeps what it can recompute (built libraries, ground truths,
the parser's tables): SHD_CACHE_DIR, default ~/.cache/shd.

It lives in shd_lang, the package every other one (the C backend, render, the tuner, the CLI
and the bench scripts) builds on; shd_lang itself writes only the parser's tables.
"""
from __future__ import annotations

import os
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

TEMP_PREFIX = ".shd-"
FILE_MODE = 0o666  # what open(path, "w") asks for; the umask takes its bits away
EXECUTABLE_MODE = 0o777  # what the linker asks for a shared library

_umask_lock = threading.Lock()


def cache_root() -> Path:
    """The cache folder: $SHD_CACHE_DIR, or ~/.cache/shd."""
    root = os.environ.get("SHD_CACHE_DIR")
    return Path(root) if root else Path.home() / ".cache" / "shd"


def umask() -> int:
    """The process's umask, without changing it where the system can tell: Linux reports it
    in /proc/self/status. Elsewhere it is set and restored under a lock; a file another
    thread creates in that instant gets the stricter 0o077 mask, never a looser one."""
    try:
        with open("/proc/self/status", "rb") as f:
            for line in f:
                if line.startswith(b"Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _umask_lock:
        old = os.umask(0o077)
        os.umask(old)
    return old


@contextmanager
def atomic_path(path: str | os.PathLike, mode: int = FILE_MODE) -> Iterator[Path]:
    """Yield a new, empty temporary file next to `path` (same suffix, so writers that go by
    the extension pick the right format); when the block ends, give it `mode` less the umask
    and rename it over `path`. On any exception (Ctrl-C included) the temporary file is
    removed and `path` is left untouched. Creates `path`'s folder if needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=TEMP_PREFIX, suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        # chmod by name, not the descriptor: a writer given a name may replace the file.
        os.chmod(tmp, mode & ~umask())
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise


def atomic_write(path: str | os.PathLike, data: bytes | str, mode: int = FILE_MODE) -> None:
    """Write `data` (bytes, or text as UTF-8) to `path` atomically, with `mode` less the umask."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    with atomic_path(path, mode) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
