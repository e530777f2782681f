"""How fast the tuner evaluates variants, from a cold cache, and where a variant's time goes.

    .venv/bin/python bench/tune_throughput.py stages examples/checkerboard.shd --size 240x160
    .venv/bin/python bench/tune_throughput.py tune examples/checkerboard.shd --size 240x160 \\
        --minutes 2 -o results/tune_throughput

`stages`: N genomes drawn as the search's first guesses are (crossovers of uniform schedules,
then a mutation), each evaluated step by step in this process from an empty build cache, one
at a time: lowering (the variant), emitting C, gcc, running the tuning points once in the
measuring process (the error run), timing (a warm-up and 5 runs), and the interpreter on the
same points. Prints the mean and median seconds per step.

`tune`: `shd tune` (both searches, population 40, 20 generations) in a fresh process with
an empty cache (SHD_CACHE_DIR in a temporary directory), then its frontier.json's search
statistics: variants evaluated per search, generations, whether each completed, the search's
wall time, and how the evaluator spent it. Appends a row to OUT/runs.jsonl.

Run either on an otherwise idle machine: they measure time.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def stages(a) -> dict:
    os.environ["SHD_CACHE_DIR"] = tempfile.mkdtemp(prefix="shd-cold-")
    from shd_backend_c import api as backend
    from shd_lang.scene import Scene, compile_scene
    from shd_render.points import run
    from shd_tuner.cost import work
    from shd_tuner.problem import Problem, TuningSet
    from shd_tuner.search import Search, SearchConfig

    w, h = (int(v) for v in a.size.split("x"))
    dag, binding = compile_scene(a.shader, Scene("plane", a.parallax))
    problem = Problem.build(dag, binding, TuningSet(w, h))
    rng = random.Random(a.seed)
    s = Search(problem.space, SearchConfig(), None, None)
    genomes = [s.mutate(s.crossover(rng.choice(s.pool), rng.choice(s.pool)))
               for _ in range(a.variants)]
    steps = {k: [] for k in ("lower", "emit", "gcc", "error run", "timing", "interpreter")}
    with backend.MeasurePool(timeout=600) as pool:
        for i, g in enumerate(genomes):
            t0 = time.perf_counter()
            v = problem.variant(g)
            t1 = time.perf_counter()
            src = backend.source(v)
            t2 = time.perf_counter()
            lib = str(backend.build(src))
            t3 = time.perf_counter()
            var, uni = v.pack(problem.values())
            pool.measure(backend.Job(lib, v.layout, var, uni, repeats=1, warmup=0,
                                     want_outputs=True))
            t4 = time.perf_counter()
            pool.measure(backend.Job(lib, v.layout, var, uni, repeats=5, warmup=1))
            t5 = time.perf_counter()
            run(v, problem.values(), problem.points.shape[1], "interp")
            t6 = time.perf_counter()
            for k, x in zip(steps, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5)):
                steps[k].append(x)
            print(f"[{i + 1}/{len(genomes)}] work {work(v.dag):.0f}: "
                  + ", ".join(f"{k} {steps[k][-1]:.3f} s" for k in steps), file=sys.stderr)
    return {"shader": a.shader, "size": a.size, "variants": len(genomes),
            "mean_seconds": {k: statistics.fmean(x) for k, x in steps.items()},
            "median_seconds": {k: statistics.median(x) for k, x in steps.items()}}


def tune(a) -> dict:
    out = Path(tempfile.mkdtemp(prefix="shd-throughput-")) / "tune"
    env = {**os.environ, "SHD_CACHE_DIR": tempfile.mkdtemp(prefix="shd-cold-")}
    cmd = [sys.executable, "-m", "shd_cli", "tune", a.shader, "--scene", "plane", "--parallax",
           a.parallax, "--size", a.size, "--minutes", str(a.minutes), "--quiet", "-o", str(out)]
    start = time.monotonic()
    subprocess.run(cmd, env=env, check=True)
    wall = time.monotonic() - start
    data = json.loads((out / "frontier.json").read_text())
    search = data["search"]
    return {"shader": a.shader, "size": a.size, "minutes": a.minutes,
            "commit": data["machine"]["commit"], "cpu": data["machine"]["cpu"],
            "whole_tune_seconds": wall,
            "searches": {k: {f: search[k].get(f) for f in ("evaluated", "unique", "timed",
                                                           "estimated", "generations",
                                                           "complete", "wall_seconds")}
                         for k in ("ours", "dorn") if k in search},
            "evaluation": data.get("evaluation"), "headline": data["headline"]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mode", choices=("stages", "tune"))
    p.add_argument("shader")
    p.add_argument("--parallax", default="none")
    p.add_argument("--size", default="240x160")
    p.add_argument("--minutes", type=float, default=2.0)
    p.add_argument("--variants", type=int, default=24)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="append the result to OUTPUT/runs.jsonl")
    a = p.parse_args(argv)
    result = stages(a) if a.mode == "stages" else tune(a)
    result = {"mode": a.mode, "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "command": " ".join(["python", "bench/tune_throughput.py", *sys.argv[1:]]),
              **result}
    print(json.dumps(result, indent=1))
    if a.output is not None:
        a.output.mkdir(parents=True, exist_ok=True)
        with (a.output / "runs.jsonl").open("a") as fh:
            fh.write(json.dumps(result, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
