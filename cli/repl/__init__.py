"""`shd repl`: try smoothing rules interactively (see `:help`)."""
from __future__ import annotations

import os
import sys
import traceback

from shd_lang.diagnostics import ShdError

from ..errors import UsageError
from .commands import handle, help_text
from .reader import Reader
from .session import ReplError, Session

BANNER = "shd repl: declare inputs (x ~ 0.3 ± 0.25), type expressions; :help for commands"


def cmd_repl(args) -> int:
    session = Session()
    if args.truth is not None:
        if args.truth < 100:
            raise UsageError("--truth needs at least 100 samples")
        session.truth_samples = args.truth
    history = None if args.no_history else os.path.expanduser("~/.shd_history")
    reader = Reader(history=history)
    for path in args.load:
        session.load(path)
    return loop(session, reader, sys.stdout, sys.stderr)


def loop(session: Session, reader: Reader, out, err) -> int:
    """Read-eval-print until end of input or :quit. The exit code is 0 unless input that was
    not typed at a terminal (a pipe, a script) had an error, or ended inside an entry."""
    if reader.interactive:
        print(BANNER, file=out)
    failed = False
    while True:
        try:
            got = reader.read()
        except KeyboardInterrupt:  # Ctrl-C at the prompt drops the line being typed
            print("(interrupted: the entry was dropped; Ctrl-D or :quit leaves)", file=err)
            continue
        if got is None:
            break
        text, complete = got
        if not complete:
            print(f"error: input ended inside an unfinished entry: {text.splitlines()[0]!r}"
                  " (an open bracket, or a function without its closing '}')", file=err)
            failed = True
            break
        try:
            if not handle(session, text, out):
                break
        except ShdError as exc:
            print(exc.render(), file=err)
            failed = True
        except ReplError as exc:
            print(f"error: {exc}", file=err)
            failed = True
        except KeyboardInterrupt:
            print("(interrupted)", file=err)
        except Exception as exc:  # noqa: BLE001 - a bug must not lose the session
            print(f"internal error: {type(exc).__name__}: {exc} (a bug in shd; the session "
                  "goes on)", file=err)
            if os.environ.get("SHD_TRACEBACK"):
                traceback.print_exc()
            failed = True
        out.flush()
        err.flush()
    return 1 if failed and not reader.interactive else 0


__all__ = ["cmd_repl", "loop", "help_text"]
