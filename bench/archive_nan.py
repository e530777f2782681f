"""Tune archives re-checked: every archived variant that had NaN or infinite values at its
tuning points, rebuilt by today's compiler and traced again at those points.

    .venv/bin/python bench/archive_nan.py out/suite19/*-*-* -o results/archive_nan

Each argument is a `shd tune` output directory named SHADER-GEOMETRY-PARALLAX (as bench/suite.py
writes them). The tuning points and truth are the tuner's defaults; each variant is lowered
from its genome and run by the reference interpreter (lang/nan_trace.py), which names the
node each remaining bad value starts at. Writes OUT/README.md and OUT/archive_nan.json. No
timing.
"""
from __future__ import annotations

import argparse
import collections
import json
import sys
from pathlib import Path


def check(tune_dir: Path) -> dict:
    from shd_lang.nan_trace import trace
    from shd_lang.scene import Scene, compile_scene
    from shd_tuner.genome import parse_genome
    from shd_tuner.problem import Problem, TuningSet

    shader, geometry, parallax = tune_dir.name.rsplit("-", 2)
    rows = [json.loads(line) for line in (tune_dir / "archive.jsonl").open()]
    bad = [r for r in rows if r["fitness"].get("nan")]
    out = {"combo": tune_dir.name, "archived": len(rows), "bad_before": len(bad),
           "bad_now": [], "origins": {}}
    if not bad:
        return out
    root = Path(__file__).resolve().parent.parent
    dag, binding = compile_scene(root / "examples" / f"{shader}.shd", Scene(geometry, parallax))
    problem = Problem.build(dag, binding, TuningSet())
    origins: collections.Counter = collections.Counter()
    for r in bad:
        v = problem.variant(parse_genome(r["genome"]))
        tr = trace(v.dag, problem.values(), problem.points.shape[1])
        if tr.bad_count:
            out["bad_now"].append({"id": r["id"], "search": r["search"], "points": tr.bad_count})
            for o in tr.origins:
                origins[o.describe(dag)] += 1
    out["origins"] = dict(origins.most_common())
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dirs", nargs="+", type=Path)
    p.add_argument("-o", "--out", type=Path, required=True)
    args = p.parse_args()
    from shd_tuner.machine import commit

    result = {"command": "python bench/archive_nan.py " + " ".join(sys.argv[1:]),
              "commit": commit(), "combos": []}
    for d in args.dirs:
        row = check(d)
        result["combos"].append(row)
        print(f"{row['combo']}: {row['bad_before']} -> {len(row['bad_now'])}", file=sys.stderr,
              flush=True)
    before = sum(r["bad_before"] for r in result["combos"])
    now = sum(len(r["bad_now"]) for r in result["combos"])
    lines = ["# Archived variants with non-finite tuning points, re-checked", "",
             f"`{result['command']}` at commit {result['commit']}: variants whose archived "
             "fitness had NaN or infinite values at the tuning points, rebuilt from their genome "
             "by this commit and traced by the interpreter at the same points.", "",
             f"**{before} such variants in {len(result['combos'])} archives; {now} still bad.**",
             "", "| archive | variants | bad then | bad now | where the rest start |",
             "|---|---:|---:|---:|---|"]
    for r in result["combos"]:
        where = "; ".join(f"{k} ({n})" for k, n in r["origins"].items())
        lines.append(f"| {r['combo']} | {r['archived']} | {r['bad_before']} | "
                     f"{len(r['bad_now'])} | {where} |")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "archive_nan.json").write_text(json.dumps(result, indent=1) + "\n")
    (args.out / "README.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
