"""load: a built program's shared library, called through ctypes with checked buffers."""
from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from shd_lang.diagnostics import InternalError

from shd_lang.binding import Layout

from .emit import ABI_VERSION, ENTRY

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


class LoadError(Exception):
    """The library does not have the expected entry point or layout."""


class Program:
    """A loaded program: call `run` with per-point and per-call input arrays."""

    def __init__(self, path: Path, layout: Layout):
        self.path, self.layout = Path(path), layout
        self.lib = ctypes.CDLL(str(self.path))
        for name in ("shd_abi_version", "shd_n_varying", "shd_n_uniform", "shd_n_outputs"):
            getattr(self.lib, name).argtypes = []
            getattr(self.lib, name).restype = ctypes.c_int
        if self.lib.shd_abi_version() != ABI_VERSION:
            raise LoadError(f"{path}: ABI version {self.lib.shd_abi_version()}, expected "
                            f"{ABI_VERSION}")
        got = (self.lib.shd_n_varying(), self.lib.shd_n_uniform(), self.lib.shd_n_outputs())
        want = (len(layout.varying), len(layout.uniform), layout.outputs)
        if got != want:
            raise LoadError(f"{path}: layout {got}, expected {want}")
        self.fn = getattr(self.lib, ENTRY)
        self.fn.argtypes = [ctypes.c_int64, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, ctypes.c_int64,
                            ctypes.c_int]
        self.fn.restype = ctypes.c_int

    def run(self, varying: np.ndarray, uniform: np.ndarray | None = None, point0: int = 0,
            threads: int = 1, out: np.ndarray | None = None) -> np.ndarray:
        """varying: (n_varying_lanes, n); uniform: (n_uniform_lanes,). Returns (outputs, n)."""
        lay = self.layout
        varying = np.ascontiguousarray(varying, dtype=np.float64)
        if varying.ndim != 2 or varying.shape[0] != len(lay.varying):
            raise ValueError(f"varying must have shape ({len(lay.varying)}, n), got {varying.shape}")
        n = varying.shape[1]
        uniform = np.ascontiguousarray(np.zeros(0) if uniform is None else uniform,
                                       dtype=np.float64).reshape(-1)
        if uniform.shape != (len(lay.uniform),):
            raise ValueError(f"uniform must have {len(lay.uniform)} values, got {uniform.shape}")
        if out is None:
            out = np.empty((lay.outputs, n), dtype=np.float64)
        elif out.shape != (lay.outputs, n) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError("out must be a C-contiguous float64 array of shape (outputs, n)")
        dummy = np.zeros(1)
        rc = self.fn(n, _ptr(varying if varying.size else dummy),
                     _ptr(uniform if uniform.size else dummy), _ptr(out if out.size else dummy),
                     int(point0), int(threads))
        if rc != 0:
            raise InternalError(f"{ENTRY} returned {rc}; the generated code only returns 0")
        return out


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_DOUBLE_P)
