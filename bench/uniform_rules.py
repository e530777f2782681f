"""Every uniform rule on every benchmark combination: NaN, the largest pixel against the ground
truth's largest, and the RMSE against the truth beside the plain shader's.

    .venv/bin/python bench/uniform_rules.py -o results/uniform_rules

For each of the 63 combinations (7 shaders x plane, sphere, saddle x none, ripples, bumps), at
every `--stride`-th pixel centre of the 480x320 frame both ways (default 4: 120 x 80 points over
the whole image), t = 0, path 1: the ground truth (two estimates of `--samples`
pattern draws each) and the frame under `--rule X` for X in exact, dorn, gaussian, box, tent,
truncated and mc:8 (the C backend). Reports per combination and rule: NaN pixels, the largest
value over the truth's largest value in that frame (the goal: at most 1.1), and the RMSE against
the truth (values clamped to [0, 1], as everywhere in this project) beside the plain shader's.
Writes OUT/README.md and OUT/uniform_rules.json. It does not measure time.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

SHADERS = ("bricks", "checkerboard", "circles", "color_circles", "fire", "quadratic_sine",
           "zigzag")
GEOMETRIES = ("plane", "sphere", "saddle")
PARALLAX = ("none", "ripples", "bumps")
RULES = ("exact", "dorn", "gaussian", "box", "tent", "truncated", "mc:8")
ROOT = Path(__file__).resolve().parent.parent


def one(shader: str, geometry: str, parallax: str, stride: int, samples: int,
        rules: tuple[str, ...] = RULES) -> dict:
    import numpy as np

    from shd_lang.scene import Scene, compile_scene
    from shd_lang.variant import Choice, variant
    from shd_render.frame import STREAM_GT, Frame, stream_seed
    from shd_render.image_error import rmse
    from shd_render.points import run
    from shd_render.truth import program_key, truth

    dag, binding = compile_scene(str(ROOT / "examples" / f"{shader}.shd"), Scene(geometry, parallax))
    frame = Frame(480, 320, 0.0, 1)
    jj, ii = np.mgrid[0:frame.height:stride, 0:frame.width:stride]
    values = {"x": ii.ravel() + 0.5, "y": jj.ravel() + 0.5, "t": 0.0, "path": 1.0}
    n = ii.size
    key = f"{program_key(dag)}-stride{stride}-p1-t0.0-n{samples}"
    seeds = (stream_seed(STREAM_GT, frame, 0), stream_seed(STREAM_GT, frame, 1))
    gt = truth(dag, binding, values, n, key, seeds, samples).halves.mean(axis=0)
    tmax = float(np.nanmax(gt))
    plain = run(variant(dag, binding), values, n)
    row = {"truth_max": tmax, "plain_rmse": rmse(plain, gt).rmse, "rules": {}}
    for r in rules:
        img = run(variant(dag, binding, Choice.smooth(r)), values, n)
        finite = img[np.isfinite(img)]
        row["rules"][r] = {"nan": int(np.isnan(img).sum()), "inf": int(np.isinf(img).sum()),
                           "max_over_truth_max": float(finite.max() / tmax) if finite.size else None,
                           "rmse": rmse(img, gt).rmse}
    return row


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("-o", "--output", type=Path, default=Path("results/uniform_rules"))
    p.add_argument("--stride", type=int, default=4,
                   help="every STRIDE-th pixel of the 480x320 frame, both ways (default 4)")
    p.add_argument("--samples", type=int, default=256)
    p.add_argument("--shader", action="append", choices=SHADERS, default=[])
    p.add_argument("--rule", action="append", choices=RULES, default=[],
                   help="only these rules (repeatable; default: all)")
    a = p.parse_args()
    rows = {}
    rules = tuple(a.rule) or RULES
    started = time.time()
    from shd_tuner.machine import commit, cpu_model

    at = commit()
    for sh in a.shader or SHADERS:
        for g in GEOMETRIES:
            for par in PARALLAX:
                key = f"{sh}_{par}@{g}"
                rows[key] = one(sh, g, par, a.stride, a.samples, rules)
                worst = max((v["max_over_truth_max"] or 0.0) for v in rows[key]["rules"].values())
                print(f"{key}: worst max/truth max {worst:.3f} "
                      f"({time.time() - started:.0f} s)", file=sys.stderr, flush=True)
    a.output.mkdir(parents=True, exist_ok=True)
    meta = {"command": f"python bench/uniform_rules.py -o {a.output} --stride {a.stride} "
                       f"--samples {a.samples}" + "".join(f" --shader {x}" for x in a.shader)
                       + "".join(f" --rule {r}" for r in a.rule), "commit": at,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "machine": cpu_model()}
    (a.output / "uniform_rules.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    lines = ["# Every uniform rule on every combination", "",
             f"Command: `{meta['command']}` at commit {meta['commit']}, {meta['date']}. "
             f"Every {a.stride}th pixel of the 480x320 frame both ways, t = 0, path 1; truth: two estimates of {a.samples} pattern "
             "draws. Per rule: NaN pixels, max/T (the frame's largest value over the truth's "
             "largest; the goal is at most 1.1) and the RMSE against the truth (clamped to "
             "[0, 1]); `plain` is the plain shader's RMSE.", ""]
    head = "| combination | plain | " + " | ".join(rules) + " |"
    lines += [head, "|---|---:|" + "---:|" * len(rules)]
    for key, row in rows.items():
        cells = []
        for r in rules:
            v = row["rules"][r]
            m = v["max_over_truth_max"]
            flag = " **NaN %d**" % v["nan"] if v["nan"] else ""
            cells.append(f"{v['rmse']:.4f} ({m:.2f}){flag}" if m is not None else "all NaN")
        lines.append(f"| {key} | {row['plain_rmse']:.4f} | " + " | ".join(cells) + " |")
    over = [(k, r, v["rules"][r]["max_over_truth_max"]) for k, v in rows.items() for r in rules
            if (v["rules"][r]["max_over_truth_max"] or 0) > 1.1]
    nans = [(k, r) for k, v in rows.items() for r in rules if v["rules"][r]["nan"]]
    lines += ["", "Cells: RMSE (max/T).", "",
              f"Above 1.1 x the truth's largest value: {len(over)} of {len(rows) * len(rules)} "
              "(combination, rule) frames" + (": " + ", ".join(f"{k} {r} {m:.2f}" for k, r, m in over)
                                             if over else "") + ".",
              f"With NaN pixels: {len(nans)}" + (": " + ", ".join(f"{k} {r}" for k, r in nans)
                                                 if nans else "") + "."]
    (a.output / "README.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
