"""`:plot`: the last expression and its smoothed versions as one input's mean sweeps a range
(the other inputs stay at their means), with the ground truth, to a PNG like Figure 3."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from shd_lang.fileio import atomic_path
from shd_lang.interp import evaluate
from shd_lang.types import BOOL, FLOAT

from . import compare
from .session import Expression, ReplError, Session, inputs_of

POINTS = 201
PLOTTED = ("exact", "dorn", "gaussian", "box", "mc:32")


def plot(session: Session, last: Expression, name: str, lo: float, hi: float, path: str) -> str:
    dag = last.dag
    if dag.out_type not in (FLOAT, BOOL):
        raise ReplError(f"the last expression is a {dag.out_type}: plot one lane, e.g. "
                        f"({last.text.strip()}).x")
    inp = session.inputs.get(name)
    if inp is None or all(d.name != name for d in dag.inputs):
        raise ReplError(f"'{name}' is not an input of the last expression")
    if inp.type != FLOAT:
        raise ReplError(f"'{name}' is a {inp.type}: :plot sweeps a float input")
    out = Path(path)
    if out.suffix.lower() != ".png":
        raise ReplError(f"'{path}': the plot is written as .png")
    try:
        import matplotlib  # an optional dependency (the plot extra)
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise ReplError("plotting needs matplotlib: pip install 'shd-smooth[plot]'") from None
    xs = np.linspace(lo, hi, POINTS)
    means, sigmas = inputs_of(dag, session, {name: xs})
    if not sigmas:
        raise ReplError("no random input in the last expression: nothing is smoothed")
    rows = {r.label: r for r in compare.rows(dag, means, sigmas,
                                             session.schedule(dag) if session.custom() else None)}
    samples = min(session.truth_samples, 20_000)
    truth = compare.truth(dag, means, sigmas, samples, quad_points=20_001)
    plain = evaluate(dag, {k: (np.broadcast_to(v, (POINTS,)) if np.ndim(v) == 0 else v)
                           for k, v in means.items()}, POINTS)[0]
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    ax.plot(xs, plain, color="0.6", lw=1, label="plain")
    ax.plot(xs, truth.mean[0], color="k", lw=2.2, label="ground truth")
    for label in PLOTTED + ("current",):
        r = rows.get(label)
        if r is not None and r.mean is not None:
            ax.plot(xs, r.mean[0], lw=1.2, ls="--" if label == "current" else "-", label=label)
    sig = ", ".join(f"{session.inputs[k].name}: σ={s[0]:g}" for k, s in sigmas.items())
    ax.set_title(f"{last.text.strip()}  ({sig})", fontsize=9)
    ax.set_xlabel(f"mean of {name}")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        with atomic_path(out) as tmp:
            fig.savefig(tmp, format="png")
    except OSError as exc:
        raise ReplError(f"cannot write '{path}': {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    errs = []
    for label in PLOTTED:
        r = rows.get(label)
        if r is not None and r.mean is not None:
            e = np.sqrt(np.nanmean((r.mean[0] - truth.mean[0]) ** 2))
            errs.append(f"{label} {e:.3g}")
    return f"wrote {path} ({POINTS} points); RMS error of the mean: " + ", ".join(errs)
