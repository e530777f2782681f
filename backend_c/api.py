"""The C backend's interface: everything outside backend_c does with C goes through here.

    source(variant)            the translation unit of a Variant (shd_lang.variant)
    standalone(source)         the same with prelude.h pasted in: builds with plain gcc
    key(source)                its build-cache key (source, prelude, flags, compiler)
    build(source)              the shared library's path, compiled on a cache miss
    load(variant)              built and loaded: a Program whose run() takes Layout.pack's arrays
    MeasurePool, Job           run and time built libraries in isolated worker processes
    InterleavedJob, Timed      time several libraries side by side, in rounds
    toolchain()                the compiler and flags, for reports

Errors: BuildError (gcc failed or timed out), LoadError (a library without the expected
entry point).
"""
from __future__ import annotations

from shd_lang.variant import Variant

from .build import CC, FLAGS, PRELUDE, BuildError, build, cache_key, compiler_version
from .emit import emit_layout
from .lifetime import die_with_parent
from .load import LoadError, Program
from .measure import InterleavedJob, Job, Measurement, MeasurePool, Timed

__all__ = ["BuildError", "InterleavedJob", "Job", "LoadError", "Measurement", "MeasurePool",
           "Program", "Timed", "build", "build_or_reason", "die_with_parent", "key", "load",
           "source", "standalone", "toolchain"]

INCLUDE = '#include "prelude.h"'


def source(v: Variant) -> str:
    return emit_layout(v.dag, v.layout)


def key(text: str) -> str:
    return cache_key(text)


def standalone(text: str) -> str:
    """`text` with its `#include "prelude.h"` replaced by the prelude itself."""
    if INCLUDE not in text:
        raise ValueError("not a translation unit emitted by shd")
    prelude = PRELUDE.read_text()
    return text.replace(INCLUDE, f"/* ---- prelude.h ---- */\n{prelude.rstrip()}\n"
                                 "/* ---- end of prelude.h ---- */", 1)


def load(v: Variant) -> Program:
    """The variant built (a cache hit when it was built before) and loaded."""
    return Program(build(source(v)), v.layout)


def build_or_reason(text: str) -> tuple[str | None, str | None]:
    """(library path, None), or (None, the reason it could not be built): for measuring
    many variants, where a failed build costs one variant."""
    try:
        return str(build(text)), None
    except BuildError as exc:
        first = (exc.stderr or "").strip().splitlines()[:3]
        return None, "build error: " + "; ".join([str(exc).splitlines()[0], *first])


def toolchain() -> dict[str, str]:
    return {"compiler": compiler_version(CC), "flags": " ".join(FLAGS)}
