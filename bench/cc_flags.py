"""What gcc's flags do to the frame time of generated code, side by side in one process.

    .venv/bin/python bench/cc_flags.py -o results/cc_flags.md

Each variant (a schedule from results/ours_cost/schedules, a uniform rule, or the plain
shader; sampled correlations estimated at 100 random pixels) is emitted once and built with
each flag set: the flags before -fno-math-errno was added, with it (today's), with -O3, and
with -march=native. Full 480x320 frames, t = 0.3, path 1, one thread; the builds take turns
in each of `--rounds` rounds; the table gives the median frame time and its ratio to the
first set, and says whether every output bit was the same.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = ("zigzag:plane:none:results/ours_cost/schedules/zigzag-plane-none.json",
         "checkerboard:plane:none:results/ours_cost/schedules/checkerboard-plane-none.json",
         "checkerboard:plane:bumps:gaussian", "circles:plane:ripples:gaussian",
         "zigzag:plane:none:plain", "zigzag:plane:none:ss8")


def flag_sets() -> dict[str, tuple[str, ...]]:
    from shd_backend_c.build import FLAGS

    before = tuple(f for f in FLAGS if f != "-fno-math-errno")
    return {"before": before, "today": FLAGS,
            "today -O3": tuple("-O3" if f == "-O2" else f for f in FLAGS),
            "today -march=native": FLAGS + ("-march=native",)}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--case", action="append", metavar="SHADER:GEOMETRY:PARALLAX:WHAT")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("-o", "--out", type=Path, required=True)
    args = p.parse_args()
    import numpy as np

    from shd_backend_c import api
    from shd_backend_c.build import build
    from shd_backend_c.load import Program
    from shd_lang.rules.schedule import Schedule
    from shd_lang.scene import Scene, compile_scene
    from shd_lang.variant import Choice, variant
    from shd_tuner.machine import commit, cpu_model

    sets = flag_sets()
    rng = np.random.default_rng(0)
    sample = {"x": rng.uniform(0, 480, 100), "y": rng.uniform(0, 320, 100),
              "t": np.full(100, 0.3), "path": np.ones(100)}
    ys, xs = np.mgrid[0:320, 0:480]
    frame = {"x": xs.ravel() + 0.5, "y": ys.ravel() + 0.5, "t": 0.3, "path": 1.0}
    lines = ["# gcc flags and the frame time of generated code", "",
             f"`python bench/cc_flags.py {' '.join(sys.argv[1:])}` at commit {commit()}, "
             f"{cpu_model()}, one thread, 480x320 frames, median of {args.rounds} rounds (ms, "
             "and the ratio to the first column). Flag sets:", ""]
    lines += [f"- {k}: `{' '.join(v)}`" for k, v in sets.items()]
    lines += ["", "| variant | " + " | ".join(sets) + " | same bits |",
              "|---|" + "---:|" * len(sets) + "---|"]
    for case in args.case or CASES:
        shader, geometry, parallax, what = case.split(":", 3)
        dag, binding = compile_scene(ROOT / "examples" / f"{shader}.shd", Scene(geometry, parallax))
        if what == "plain":
            choice = Choice.plain()
        elif what.startswith("ss"):
            choice = Choice.supersample(int(what[2:]))
        elif what.endswith(".json"):
            choice = Choice.smooth(Schedule.from_json(json.loads((ROOT / what).read_text())))
        else:
            choice = Choice.smooth(what)
        v = variant(dag, binding, choice, sample_points=sample)
        text = api.source(v)
        progs = {k: Program(build(text, f), v.layout) for k, f in sets.items()}
        packed = v.pack(frame, xs.size)
        outs = {k: prog.run(*packed) for k, prog in progs.items()}
        first = next(iter(outs.values()))
        same = all(np.array_equal(o, first, equal_nan=True) for o in outs.values())
        times = {k: [] for k in progs}
        for _ in range(args.rounds):
            for k, prog in progs.items():
                t = time.perf_counter()
                prog.run(*packed)
                times[k].append(1e3 * (time.perf_counter() - t))
        base = float(np.median(times["before"]))
        cells = [f"{np.median(t):.1f} ({np.median(t) / base:.2f})" for t in times.values()]
        name = f"{shader}_{parallax}@{geometry} {Path(what).stem}"
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {'yes' if same else 'NO'} |")
        print(lines[-1], file=sys.stderr, flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
