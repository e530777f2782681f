"""The backend's front door: DAG → built, loaded Program (emit + build + load)."""
from __future__ import annotations

import numpy as np

from shd_lang.dag import Dag

from .build import build
from .emit import emit
from .load import Program


def compile_dag(dag: Dag, varying=None) -> Program:
    source, layout = emit(dag, varying)
    return Program(build(source), layout)


def evaluate_c(dag: Dag, inputs: dict, n: int | None = None, threads: int = 1,
               point0: int = 0) -> np.ndarray:
    """Like shd_lang.interp.evaluate, through C: every input is varying."""
    from shd_lang.interp import bind_inputs

    bound, n = bind_inputs(dag, inputs, n)
    prog = compile_dag(dag)
    varying = np.stack([bound[key] for key in prog.layout.varying]) if prog.layout.varying \
        else np.zeros((0, n))
    return prog.run(varying, None, point0, threads)
