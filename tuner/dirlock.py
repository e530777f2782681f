"""One tune at a time per directory: an exclusive lock on DIR/.tune.lock, held while the tune
runs. The kernel drops the lock when its process ends however it ends (kill -9 included),
so a stale lock never blocks a resume; the file keeps who holds it, for the message."""
from __future__ import annotations

import fcntl
import os
import time
from contextlib import contextmanager
from pathlib import Path

from shd_lang.diagnostics import InputError

LOCK_NAME = ".tune.lock"


@contextmanager
def locked(out: Path):
    """Create `out` if needed and hold its lock; InputError if another tune holds it."""
    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
            raise InputError(f"'{out}' is in use by another shd tune ({holder}); wait for it "
                             "to finish, or tune into another -o DIRECTORY") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()}, since {time.strftime('%Y-%m-%d %H:%M:%S %Z')}\n"
                  .encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock
