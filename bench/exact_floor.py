"""What `--rule exact` costs over the plain shader: the floor every tuned variant pays on its
exact genes.

    .venv/bin/python bench/exact_floor.py -o results/exact_floor

For each of the 7 benchmark shaders on the plane (no parallax): the plain program and its
all-`exact` variant (means only, as the tuner and `shd render` build them), each with its
lowered node count, its C source's lines, gcc's time to build it (an empty build cache), its
frame time at 480x320 on one thread (the median of `--repeats` rounds, plain and exact in
turn, each timed run after an untimed one) and the largest difference between the two images
(exact's mean is f(mu), the plain value, wherever that is finite). Writes OUT/README.md (the
table, the command, the commit and machine) and OUT/exact_floor.json. Run on an otherwise idle
machine: it measures time.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

SHADERS = ("bricks", "checkerboard", "circles", "color_circles", "fire", "quadratic_sine",
           "zigzag")
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def measure(shader: str, repeats: int) -> dict:
    import numpy as np

    from shd_backend_c import api as backend
    from shd_lang.scene import Scene, compile_scene
    from shd_lang.variant import Choice, variant
    from shd_render.frame import Frame, render

    dag, binding = compile_scene(str(EXAMPLES / f"{shader}.shd"), Scene("plane", "none"))
    out, images, times = {}, {}, {}
    variants = {"plain": variant(dag, binding), "exact": variant(dag, binding,
                                                                  Choice.smooth("exact"))}
    for name, v in variants.items():
        src = backend.source(v)
        start = time.perf_counter()
        backend.build(src)
        out[name] = {"nodes": len(v.dag.nodes), "c_lines": src.count("\n"),
                     "gcc_seconds": time.perf_counter() - start,
                     "top_ops": Counter(n.op for n in v.dag.nodes.values()).most_common(6)}
        times[name] = []
    frame = Frame(480, 320, 0.4, 1)
    for _ in range(repeats):
        for name, v in variants.items():
            r = render(v, frame)
            times[name].append(r.seconds * 1e3)
            images[name] = r.image
    for name in variants:
        out[name]["frame_ms"] = statistics.median(times[name])
        out[name]["frame_ms_runs"] = times[name]
    a, b = images["plain"], images["exact"]
    both = np.isfinite(a) & np.isfinite(b)
    out["max_abs_difference"] = float(np.max(np.abs(a - b)[both])) if both.any() else None
    out["nonfinite_pixels"] = {"plain": int((~np.isfinite(a)).sum()),
                               "exact": int((~np.isfinite(b)).sum())}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--output", type=Path, default=Path("results/exact_floor"))
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--shader", action="append", choices=SHADERS, default=[])
    a = p.parse_args(argv)
    os.environ["SHD_CACHE_DIR"] = tempfile.mkdtemp(prefix="shd-cold-")
    from shd_tuner.machine import machine

    rows = {}
    for s in a.shader or SHADERS:
        rows[s] = measure(s, a.repeats)
        r = rows[s]
        print(f"{s}: nodes {r['plain']['nodes']} -> {r['exact']['nodes']}, "
              f"gcc {r['plain']['gcc_seconds']:.2f} -> {r['exact']['gcc_seconds']:.2f} s, "
              f"frame {r['plain']['frame_ms']:.2f} -> {r['exact']['frame_ms']:.2f} ms",
              file=sys.stderr)
    m = machine()
    cmd = "python bench/exact_floor.py " + " ".join(argv if argv is not None else sys.argv[1:])
    a.output.mkdir(parents=True, exist_ok=True)
    (a.output / "exact_floor.json").write_text(json.dumps(
        {"command": cmd, "machine": m, "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
         "shaders": rows}, indent=1))
    lines = ["# What `--rule exact` costs over the plain shader", "",
             f"Command: `{cmd.strip()}` at commit {m.get('commit')}, "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, on {m.get('cpu')} "
             f"({m.get('cores')} cores), otherwise idle. Plane, no parallax, 480x320, t = 0.4, "
             f"one thread; frame ms: the median of {a.repeats} rounds (plain and exact in "
             "turn); gcc s: one build from an empty cache.", "",
             "| shader | nodes plain → exact | C lines | gcc s | frame ms | exact / plain | "
             "max abs difference | exact's most frequent ops |",
             "|---|---:|---:|---:|---:|---:|---:|---|"]
    for s, r in rows.items():
        pl, ex = r["plain"], r["exact"]
        diff = r["max_abs_difference"]
        lines.append(
            f"| {s} | {pl['nodes']} → {ex['nodes']} | {pl['c_lines']} → {ex['c_lines']} | "
            f"{pl['gcc_seconds']:.2f} → {ex['gcc_seconds']:.2f} | {pl['frame_ms']:.2f} → "
            f"{ex['frame_ms']:.2f} | {ex['frame_ms'] / pl['frame_ms']:.2f}x | "
            + (f"{diff:.1e}" if diff is not None else "—") + " | "
            + ", ".join(f"{op} {n}" for op, n in ex["top_ops"]) + " |")
    (a.output / "README.md").write_text("\n".join(lines) + "\n")
    print((a.output / "README.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
