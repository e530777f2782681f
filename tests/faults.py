"""Faulty generated C, for the tests of failure isolation: the product never branches on it.

`faulty(source, kind)` takes C that `shd_backend_c.emit.emit` wrote and returns it with one
fault spliced into the entry point:
- "segv": writes through a null pointer before the point loop;
- "hang": spins for ever before the point loop (no CPU-time exit, only a timeout ends it);
- "oom": touches 16 x 256 MiB before the point loop, aborting when a malloc is refused;
- "garbage": after the point loop, overwrites every output with NaN, infinity and 1e300.
"""
from __future__ import annotations

from shd_backend_c.emit import ENTRY, emit

_BEFORE = {
    "segv": ["  { volatile int *p = (volatile int *)0; *p = 1; }"],
    "hang": ["  for (;;) { __asm__ volatile(\"\"); }"],
    "oom": ["  for (int k = 0; k < 16; ++k) {",
            "    char *p = (char *)__builtin_malloc((__SIZE_TYPE__)1 << 28);",
            "    if (!p) __builtin_abort();",
            "    __builtin_memset(p, 1, (__SIZE_TYPE__)1 << 28);",
            "  }"],
}
_GARBAGE = ["  for (int64_t k = 0; k < n * shd_n_outputs(); ++k)",
            "    out[k] = k % 3 == 0 ? __builtin_nan(\"\") : k % 3 == 1 ? __builtin_inf() : 1e300;"]
KINDS = (*_BEFORE, "garbage")


def faulty(source: str, kind: str | None) -> str:
    if kind is None:
        return source
    if kind not in KINDS:
        raise ValueError(f"unknown fault {kind!r}; one of {', '.join(KINDS)}")
    lines = source.split("\n")
    entry = next(i for i, line in enumerate(lines) if f" {ENTRY}(" in line and line.endswith("{"))
    if kind == "garbage":
        end = len(lines) - 1 - lines[::-1].index("  return 0;")
        if end < entry:
            raise ValueError("the entry point has no final return")
        lines[end:end] = _GARBAGE
    else:
        lines[entry + 1:entry + 1] = _BEFORE[kind]
    return "\n".join(lines)


def emit_faulty(dag, varying=None, kind: str | None = None):
    """emit(), then the fault: (source, layout)."""
    source, layout = emit(dag, varying)
    return faulty(source, kind), layout


# ---- a fuzz-pool worker that fails on purpose (bench/fuzz_frontend.py's run_pool) -----------
def sleep_on_0_crash_on_2(inp, mirror, limits):
    """The fuzz check, except that input 0 sleeps (no CPU time: only the pool's wall-clock
    limit ends it) and input 2 aborts its worker process."""
    import os
    import time

    from fuzz_check import check

    if inp.id == 0:
        time.sleep(3600)
    if inp.id == 2:
        os.abort()
    return check(inp, mirror, limits)
