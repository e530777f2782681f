"""Which of issue 22's levers the tuned frontiers use, per combination.

    .venv/bin/python bench/lever_usage.py out/suite23/*-*-* -o results/suite/levers.md

For each `shd tune` output directory (SHADER-GEOMETRY-PARALLAX) and each member of its
measured Ours frontier, from its schedule and the program alone (nothing is lowered or run):

- Stein select: a `select` on a comparison under gaussian with rho=affine or sampled (the
  jointly Gaussian select; rho=zero keeps the mixture);
- clamped pow: `pow` under gaussian with a constant exponent above 2 and a bounded base (the
  clamped-Gaussian moments);
- repeated factors: a `mul` under gaussian (rho=zero) in a product tree where a random factor
  repeats (x*x*x as an integer power);
- ranges: nodes under a smoothing rule (not exact, not mc) whose static range is finite: the
  projection onto it may act there;
- exact over plain: exact genes all of whose random arguments are exact too (they lower to the
  plain program's node, at no cost).

Reports, per combination, how many frontier members use each (and the nodes in Ours*).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
COMPARISONS = ("lt", "le", "gt", "ge")
LEVERS = ("stein_select", "clamped_pow", "repeated_factors", "ranges", "exact_over_plain")


def _uses(dag, ranges, random, schedule) -> dict[str, int]:
    used = dict.fromkeys(LEVERS, 0)
    for nid, node in dag.nodes.items():
        if nid not in random or node.op == "input":
            continue
        choice, _ = schedule.choice(nid)
        name, rho = choice.name, choice.param("rho", "zero")
        if name == "exact":
            if all(schedule.choice(a)[0].name == "exact" or a not in random
                   or dag.nodes[a].op == "input" for a in node.args):
                used["exact_over_plain"] += 1
            continue
        if name != "mc" and all(map(math.isfinite, ranges[nid])):
            used["ranges"] += 1
        if name != "gaussian":
            continue
        if node.op == "select" and rho != "zero" and dag.nodes[node.args[0]].op in COMPARISONS:
            used["stein_select"] += 1
        if node.op == "pow":
            p = dag.nodes[node.args[1]]
            lo, hi = ranges[node.args[0]]
            if p.op == "const" and p.value > 2 and math.isfinite(lo) and math.isfinite(hi):
                used["clamped_pow"] += 1
        if node.op == "mul" and rho == "zero":
            factors, stack = [], list(node.args)
            while stack and len(factors) < 32:
                a = stack.pop()
                if dag.nodes[a].op == "mul" and a in random:
                    stack.extend(dag.nodes[a].args)
                else:
                    factors.append(a)
            if any(factors.count(a) > 1 and a in random for a in set(factors)):
                used["repeated_factors"] += 1
    return used


def one(tune_dir: Path) -> dict:
    from shd_lang.binding import random_nodes
    from shd_lang.passes.ranges import ranges
    from shd_lang.rules.schedule import Schedule
    from shd_lang.scene import Scene, compile_scene

    shader, geometry, parallax = tune_dir.name.rsplit("-", 2)
    dag, binding = compile_scene(ROOT / "examples" / f"{shader}.shd", Scene(geometry, parallax))
    rng, random = ranges(dag), random_nodes(dag, binding.sigma_map())
    data = json.loads((tune_dir / "frontier.json").read_text())
    star = data["headline"].get("ours_star")
    members = dict.fromkeys(LEVERS, 0)
    in_star = dict.fromkeys(LEVERS, 0)
    rows = [r for r in data.get("ours", []) if r.get("ok") and r.get("schedule")]
    for r in rows:
        schedule = Schedule.from_json(json.loads((tune_dir / r["schedule"]).read_text()))
        used = _uses(dag, rng, random, schedule)
        for k, v in used.items():
            members[k] += v > 0
            if r["id"] == star:
                in_star[k] = v
    return {"combo": tune_dir.name, "frontier": len(rows), "members_using": members,
            "ours_star_nodes": in_star}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dirs", nargs="+", type=Path)
    p.add_argument("-o", "--out", type=Path, required=True)
    args = p.parse_args()
    rows = [one(d) for d in args.dirs if (d / "frontier.json").exists()]
    head = " | ".join(k.replace("_", " ") for k in LEVERS)
    lines = ["# Which levers the tuned frontiers use", "",
             f"`python bench/lever_usage.py {' '.join(map(str, args.dirs))} -o {args.out}`. Per "
             "combination: frontier members of ours using each (of the frontier's size), and in "
             "brackets the nodes of Ours* that do (bench/lever_usage.py says what each counts).",
             "", f"| combination | frontier | {head} |", "|---|---:|" + "---:|" * len(LEVERS)]
    for r in rows:
        cells = [f"{r['members_using'][k]} ({r['ours_star_nodes'][k]})" for k in LEVERS]
        lines.append(f"| {r['combo']} | {r['frontier']} | " + " | ".join(cells) + " |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    (args.out.with_suffix(".json")).write_text(json.dumps(rows, indent=1) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
