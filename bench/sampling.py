"""Sample patterns for supersampling, compared by measurement (results/sampling/).

Part 1, error against N: for each shader (plane, parallax none, path 1, t = 0.4, 480x320),
the RMSE after clamping of SS_N (N = 1..64) drawn from each pattern of lang/patterns.py,
against a ground truth of 2 x 4096 lattice samples on its own streams (whose own error is
printed); each SS_N is rendered with `--seeds` independent seeds (pattern copies and per-pixel
decorrelations) and the mean RMSE and its range are reported.

Part 2, cost: for the 7 shaders, the single-threaded frame time of the plain shader and of
SS_N (N = 1..32) with the default pattern and with independent jitters (paper-style), timed in
this process, interleaved (plain, SS1, SS2, ... per round) over `--rounds` rounds, with the
median and the spread (min..max). The target: T(SS_N) <= 1.15 N T(plain) + the per-pixel
decorrelation, which is estimated as T(SS1) - T(plain).

    .venv/bin/python bench/sampling.py --out results/sampling
"""
from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from shd_backend_c.api import load  # noqa: E402
from shd_lang import patterns  # noqa: E402
from shd_lang.fileio import atomic_write  # noqa: E402
from shd_lang.scene import Scene, compile_scene  # noqa: E402
from shd_render.image_error import rmse  # noqa: E402
from shd_lang.variant import Choice, variant  # noqa: E402
from shd_render.frame import (STREAM_SS, Frame, frame_values,  # noqa: E402
                              render, stream_seed)
from shd_render.truth import ground_truth  # noqa: E402
from shd_tuner.machine import cpu_model  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ERROR_SHADERS = ("checkerboard", "circles", "zigzag", "quadratic_sine")
COST_SHADERS = ("bricks", "checkerboard", "circles", "color_circles", "fire", "quadratic_sine",
                "zigzag")
ERROR_NS = (1, 2, 4, 8, 16, 32, 64)
COST_NS = (1, 2, 4, 8, 16, 32)
FRAME = Frame(480, 320, 0.4, 1)


def error_part(shaders, seeds: int, truth_samples: int, log) -> dict:
    out = {}
    for shader in shaders:
        dag, binding = compile_scene(ROOT / "examples" / f"{shader}.shd", Scene("plane", "none"))
        t = ground_truth(dag, binding, FRAME, truth_samples)
        log(f"{shader}: truth 2 x {truth_samples} samples, own RMSE {t.own_rmse:.2g}"
            + (" (cached)" if t.cached else f" ({t.seconds:.0f} s)"))
        rows = {"truth_rmse": t.own_rmse, "patterns": {}}
        for pattern in patterns.PATTERNS:
            per_n = {}
            for n in ERROR_NS:
                errs = [rmse(render(variant(dag, binding, Choice.supersample(n, pattern),
                                            stream_seed(STREAM_SS, FRAME, k)),
                                    FRAME, threads=2).image, t.image).rmse
                        for k in range(seeds)]
                per_n[n] = {"mean": statistics.fmean(errs), "min": min(errs), "max": max(errs)}
            rows["patterns"][pattern] = per_n
            log(f"  {pattern:>10}: " + " ".join(f"SS{n} {v['mean']:.4f}" for n, v in per_n.items()))
        out[shader] = rows
    return out


def _timed(prog, var, uni, out) -> float:
    start = time.perf_counter()
    prog.run(var, uni, 0, 1, out)
    return time.perf_counter() - start


def cost_part(shaders, rounds: int, log) -> dict:
    out = {}
    for shader in shaders:
        dag, binding = compile_scene(ROOT / "examples" / f"{shader}.shd", Scene("plane", "none"))
        variants = {"plain": variant(dag, binding)}
        for pattern in (patterns.DEFAULT, "random"):
            for n in COST_NS:
                variants[f"{pattern} SS{n}"] = variant(dag, binding, Choice.supersample(n, pattern),
                                                       stream_seed(STREAM_SS, FRAME))
        progs = {}
        for name, v in variants.items():
            p = load(v)
            var, uni = v.pack(frame_values(FRAME))
            buf = np.empty((p.layout.outputs, var.shape[1]))
            p.run(var, uni, 0, 1, buf)  # warm-up: page faults
            progs[name] = (p, var, uni, buf)
        times = {name: [] for name in progs}
        for _ in range(rounds):  # interleaved: a slow moment hits every variant alike
            for name, args in progs.items():
                times[name].append(_timed(*args))
        stats = {name: {"median_ms": statistics.median(ts) * 1e3, "min_ms": min(ts) * 1e3,
                        "max_ms": max(ts) * 1e3} for name, ts in times.items()}
        out[shader] = stats
        plain = stats["plain"]["median_ms"]
        log(f"{shader}: plain {plain:.2f} ms; " + ", ".join(
            f"{k} {v['median_ms'] / plain:.2f}x" for k, v in stats.items() if k != "plain"))
    return out


def _check(shader_stats: dict, pattern: str) -> dict:
    plain = shader_stats["plain"]["median_ms"]
    dec = shader_stats[f"{pattern} SS1"]["median_ms"] - plain
    rows = {}
    for n in COST_NS[1:]:
        t = shader_stats[f"{pattern} SS{n}"]["median_ms"]
        bound = 1.15 * n * plain + max(dec, 0.0)
        rows[n] = {"ratio": t / plain, "per_sample": t / (n * plain), "bound_ms": bound,
                   "met": t <= bound}
    return {"decorrelation_ms": dec, "rows": rows}


def report(data: dict, meta: dict) -> str:
    lines = ["# Sample patterns for supersampling", "",
             f"Measured by `{meta['command']}` at commit {meta['commit']} on {meta['date']}, "
             f"{meta['machine']}.", ""]
    err = data.get("error")
    if err:
        lines += ["## Error against N", "",
                  "RMSE after clamping against a ground truth of 2 x "
                  f"{meta['truth_samples']} lattice samples (its own RMSE in each heading), mean "
                  f"over {meta['seeds']} independent seeds (pattern copies and per-pixel "
                  "decorrelations); plane, parallax none, path 1, t = 0.4, 480x320.", ""]
        for shader, rows in err.items():
            lines += [f"### {shader} (truth's own RMSE {rows['truth_rmse']:.2g})", "",
                      "| pattern | " + " | ".join(f"SS{n}" for n in ERROR_NS) + " |",
                      "|---|" + "---:|" * len(ERROR_NS)]
            best = {n: min(per_n[str(n)]["mean"] for per_n in rows["patterns"].values())
                    for n in ERROR_NS}
            for pattern, per_n in rows["patterns"].items():
                cells = []
                for n in ERROR_NS:
                    v = per_n[str(n)]  # JSON's keys: main() round-trips the measurements
                    c = f"{v['mean']:.4f}"
                    cells.append(f"**{c}**" if v["mean"] == best[n] else c)
                lines.append(f"| {pattern} | " + " | ".join(cells) + " |")
            lines.append("")
        lines += ["Bold: the lowest error at that N. Relative to independent jitters (random), "
                  "the error of each pattern, as the geometric mean over the shaders of "
                  "E(pattern)/E(random):", "",
                  "| pattern | " + " | ".join(f"SS{n}" for n in ERROR_NS) + " |",
                  "|---|" + "---:|" * len(ERROR_NS)]
        for pattern in patterns.PATTERNS:
            cells = []
            for n in ERROR_NS:
                k = str(n)
                ratios = [rows["patterns"][pattern][k]["mean"] / rows["patterns"]["random"][k]["mean"]
                          for rows in err.values()]
                cells.append(f"{float(np.exp(np.mean(np.log(ratios)))):.2f}")
            lines.append(f"| {pattern} | " + " | ".join(cells) + " |")
        lines.append("")
    cost = data.get("cost")
    if cost:
        lines += ["## Cost", "",
                  f"Single-threaded frame time (480x320), median of {meta['rounds']} interleaved "
                  "rounds in one process; T(SS_N)/T(plain), and whether T(SS_N) <= 1.15 N "
                  "T(plain) + the decorrelation (T(SS1) - T(plain)).", "",
                  "| shader | plain ms (min..max) | decorrelation ms | " + " | ".join(
                      f"SS{n}" for n in COST_NS[1:]) + " | paper-style " + " | ".join(
                      f"SS{n}" for n in COST_NS[1:]) + " |",
                  "|---|---:|---:|" + "---:|" * (2 * len(COST_NS[1:]))]
        for shader, st in cost.items():
            chk = _check(st, patterns.DEFAULT)
            paper = _check(st, "random")
            p = st["plain"]
            cells = [f"{r['ratio']:.2f}x" + ("" if r["met"] else " (missed)")
                     for r in chk["rows"].values()]
            cells += [f"{r['ratio']:.2f}x" for r in paper["rows"].values()]
            lines.append(f"| {shader} | {p['median_ms']:.2f} ({p['min_ms']:.2f}..{p['max_ms']:.2f})"
                         f" | {chk['decorrelation_ms']:.2f} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def plot(data: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    err = data["error"]
    fig, axes = plt.subplots(1, len(err), figsize=(4 * len(err), 3.6), squeeze=False)
    for ax, (shader, rows) in zip(axes[0], err.items()):
        for pattern, per_n in rows["patterns"].items():
            ns = [int(n) for n in per_n]
            ax.loglog(ns, [v["mean"] for v in per_n.values()], marker="o", label=pattern)
        ax.axhline(rows["truth_rmse"], color="grey", linestyle=":", label="truth's own RMSE")
        ax.set_title(f"{shader} (plane)")
        ax.set_xlabel("samples per pixel N")
        ax.set_xticks(ERROR_NS, [str(n) for n in ERROR_NS])
    axes[0][0].set_ylabel("RMSE against the ground truth")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    with open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=110)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/sampling")
    ap.add_argument("--part", choices=("error", "cost", "both"), default="both")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--truth-samples", type=int, default=4096)
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = lambda s: print(s, flush=True)  # noqa: E731
    old = out / "sampling.json"
    data = json.loads(old.read_text()) if old.exists() else {}
    if args.part in ("error", "both"):
        data["error"] = json.loads(json.dumps(error_part(ERROR_SHADERS, args.seeds,
                                                         args.truth_samples, log)))
    if args.part in ("cost", "both"):
        data["cost"] = cost_part(COST_SHADERS, args.rounds, log)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip()
    meta = {"command": "python bench/sampling.py " + " ".join(sys.argv[1:]), "commit": commit,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "machine": f"{cpu_model()}, {platform.python_version()}", "seeds": args.seeds,
            "truth_samples": args.truth_samples, "rounds": args.rounds}
    data["meta"] = meta
    atomic_write(out / "sampling.json", json.dumps(data, indent=1))
    atomic_write(out / "README.md", report(data, meta))
    if data.get("error"):
        plot(data, out / "error_vs_n.png")
    print(f"wrote {out}/README.md, sampling.json" + (", error_vs_n.png" if data.get("error") else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
