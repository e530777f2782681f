"""`:pixel FILE.shd X Y [scene=G] [parallax=P] [t=T] [path=N]`: a shader at one pixel of a
scene (or a pixel shader main(x, y[, t]) without scene=), every rule beside the ground truth
(the pixel filter: x and y Gaussian with sigma 0.5 px)."""
from __future__ import annotations

import numpy as np

from shd_lang.compile import compile_file
from shd_lang.binding import Binding
from shd_lang.interp import evaluate
from shd_lang.scene import GEOMETRIES, PARALLAX, Scene, compile_scene

from . import compare
from .session import ReplError, Session

USAGE = ("usage: :pixel FILE.shd X Y [scene=plane|sphere|saddle] [parallax=none|bumps|ripples] "
         "[t=T] [path=1|2]")


def _number(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ReplError(f"{what} must be a number, got '{text}'") from None
    if not np.isfinite(v):
        raise ReplError(f"{what} must be finite, got '{text}'")
    return v


def pixel(session: Session, args: list[str]) -> str:
    pos = [a for a in args if "=" not in a]
    opts = dict(a.split("=", 1) for a in args if "=" in a)
    if len(pos) != 3:
        raise ReplError(USAGE)
    unknown = sorted(set(opts) - {"scene", "parallax", "t", "path"})
    if unknown:
        raise ReplError(f"unknown option '{unknown[0]}'; {USAGE}")
    file, x, y = pos[0], _number(pos[1], "X"), _number(pos[2], "Y")
    t = _number(opts.get("t", "0"), "t")
    path = opts.get("path", "1")
    if path not in ("1", "2"):
        raise ReplError("path must be 1 or 2")
    scene = opts.get("scene")
    parallax = opts.get("parallax", "none")
    if scene is not None and scene not in GEOMETRIES:
        raise ReplError(f"unknown scene '{scene}' (scenes: {', '.join(GEOMETRIES)})")
    if parallax not in PARALLAX:
        raise ReplError(f"unknown parallax '{parallax}' (parallax: {', '.join(PARALLAX)})")
    if scene is not None:
        dag = compile_scene(file, Scene(scene, parallax)).dag
    else:
        if "parallax" in opts:
            raise ReplError("parallax= needs scene=")
        dag = compile_file(file)
    values = {"x": x, "y": y, "t": t, "path": float(path)}
    names = {d.name for d in dag.inputs}
    if not {"x", "y"} <= names or names - set(values):
        raise ReplError(f"'{dag.entry}' must take float x, float y (and optionally t, path), or "
                        "give scene= for a shader defining 'shade'")
    means = {d.name: np.array([values[d.name]]) for d in dag.inputs}
    sigmas = Binding.pixels().sigma_map()  # a pixel shader's, and a scene's
    plain = evaluate(dag, means, 1)[:, 0]
    where = f"scene={scene} parallax={parallax}" if scene else "pixel shader"
    head = (f"{file} at pixel ({x:g}, {y:g}), {where}, t={t:g}, path {path}: "
            f"{dag.out_type}, {len(dag)} DAG nodes\n"
            f"plain {', '.join(f'{v:.6g}' for v in plain)}")
    return head + "\n" + compare.report(session, dag, means, sigmas)
