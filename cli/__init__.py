"""The `shd` command line, one sub-command per job: check, dag, eval, emit-c and rules
(commands.py), repl (repl/), render and compare (render.py), tune (tune.py); the parser and
its help are in args.py.

Exit codes: 0 success; 1 an error in the user's program or inputs (syntax, types, missing
file, a value that does not fit a parameter) or in the environment (a full disk, a folder
that cannot be written); 2 a usage error (unknown option, malformed
argument); 70 an internal error (a bug in shd); 130 interrupted; 143 terminated (SIGTERM).
"""
from __future__ import annotations

import os
import signal
import sys
import threading
import traceback

from shd_lang.diagnostics import InternalError, ShdError

from .args import build_parser
from .errors import UsageError

EXIT_OK, EXIT_USER, EXIT_USAGE, EXIT_INTERNAL, EXIT_INTERRUPT = 0, 1, 2, 70, 130
EXIT_TERMINATED = 143


class Terminated(BaseException):
    """SIGTERM, raised like Ctrl-C so that worker pools and compilers are cleaned up."""


def _terminate(signum, frame):
    raise Terminated


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse has printed the usage message
        return EXIT_OK if exc.code == 0 else EXIT_USAGE
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
    else:
        previous = None
    try:
        return args.handler(args) or EXIT_OK
    except ShdError as exc:
        print(exc.render(), file=sys.stderr)
        count = len(exc.diagnostics)
        if count > 1:
            print(f"{count} errors", file=sys.stderr)
        return EXIT_USER
    except UsageError as exc:
        print(f"shd {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # e.g. `shd dag f.shd | head`: the reader left, nothing to report
        sys.stdout = open(os.devnull, "w")
        return EXIT_OK
    except OSError as exc:  # the environment: a full disk, a read-only or vanished folder
        what = f" '{exc.filename}'" if exc.filename else ""
        print(f"shd: error: cannot use{what}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USER
    except KeyboardInterrupt:
        print("shd: interrupted", file=sys.stderr)
        return EXIT_INTERRUPT
    except Terminated:
        print("shd: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except (InternalError, Exception) as exc:  # noqa: BLE001 - the last line of defence
        print(f"shd: internal error: {type(exc).__name__}: {exc}\n"
              "This is a bug in shd, not in your program. Set SHD_TRACEBACK=1 to see the "
              "Python traceback.", file=sys.stderr)
        if os.environ.get("SHD_TRACEBACK"):
            traceback.print_exc()
        return EXIT_INTERNAL
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def run() -> None:
    sys.exit(main())
