"""Helper processes end with the process that started them, even when it is killed with
SIGKILL and no clean-up runs (Linux: PR_SET_PDEATHSIG; elsewhere this does nothing)."""
from __future__ import annotations

import ctypes
import os
import signal
import sys

PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int | None) -> None:
    """Call in a child process, with its parent's pid: it gets SIGKILL when the parent ends
    (and ends now if the parent already has)."""
    if not sys.platform.startswith("linux"):
        return
    parent = parent or os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent ended before the call: follow it now
        os._exit(1)
