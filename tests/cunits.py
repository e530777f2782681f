"""Many DAGs in one C library, for tests that compare many programs with the interpreter.

Each gcc run has a fixed cost (about 0.1 s: the driver, the prelude, the linker) that is
larger than compiling a small corpus program, so the tests build one translation unit with
an entry point `shd_eval_<k>` per DAG (the text emit() writes, renamed) and load it once.
`Library(dags).evaluate(k, inputs, n)` is helpers.evaluate_c for the k-th.
"""
from __future__ import annotations

import ctypes

import numpy as np

from shd_backend_c.build import build
from shd_backend_c.emit import ENTRY, emit
from shd_lang.dag import Dag
from shd_lang.binding import bind_values

_DP = ctypes.POINTER(ctypes.c_double)
_ONCE = ("SHD_EXPORT int shd_abi_version", "SHD_EXPORT int shd_n_")  # one copy is enough


def c_units(dags: list[Dag], varying=None) -> tuple[str, list]:
    """One C source with `shd_eval_<k>` for each DAG, and each one's layout."""
    parts, layouts = [], []
    for k, dag in enumerate(dags):
        src, layout = emit(dag, varying)
        keep = [ln for ln in src.splitlines() if not ln.startswith(_ONCE)]
        parts.append("\n".join(keep).replace(f"SHD_EXPORT int {ENTRY}(",
                                             f"SHD_EXPORT int {ENTRY}_{k}("))
        layouts.append(layout)
    return "\n".join(parts), layouts


class Library:
    """The DAGs built into one shared library (through the build cache); every input varying."""

    def __init__(self, dags: list[Dag]):
        self.dags = list(dags)
        source, self.layouts = c_units(self.dags)
        self.lib = ctypes.CDLL(str(build(source)))

    def run(self, k: int, varying: np.ndarray) -> np.ndarray:
        """varying: (lanes, n) in the k-th layout's order. Returns (outputs, n)."""
        fn = getattr(self.lib, f"{ENTRY}_{k}")
        fn.argtypes = [ctypes.c_int64, _DP, _DP, _DP, ctypes.c_int64, ctypes.c_int]
        fn.restype = ctypes.c_int
        varying = np.ascontiguousarray(varying, dtype=np.float64)
        n = varying.shape[1]
        out = np.empty((self.layouts[k].outputs, n))
        dummy = np.zeros(1)
        rc = fn(n, (varying if varying.size else dummy).ctypes.data_as(_DP),
                dummy.ctypes.data_as(_DP), (out if out.size else dummy).ctypes.data_as(_DP), 0, 1)
        if rc != 0:
            raise RuntimeError(f"{ENTRY}_{k} returned {rc}")
        return out

    def evaluate(self, k: int, inputs: dict, n: int | None = None) -> np.ndarray:
        """Like evaluate_c(self.dags[k], inputs, n)."""
        bound, n = bind_values(self.dags[k], inputs, n)
        lanes = self.layouts[k].varying
        varying = np.stack([np.broadcast_to(bound[key], (n,)) for key in lanes]) \
            if lanes else np.zeros((0, n))
        return self.run(k, varying)
