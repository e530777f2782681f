"""Time CI as it runs on a clean clone: `CI=true bash .ci/run` (the install included), for one
or more commits, interleaved (A B A B ...), so that a slow phase of a shared machine hits
every commit alike. Prints and writes each run's wall time, split into the environment's
install and pytest, pytest's test count, and the slowest tests of the last run of each commit.

    python bench/ci_time.py --commit e5873a7 --commit HEAD --repeats 2 -o results/ci_time

Each run clones the repository into a new temporary directory and deletes it afterwards; it
uses the machine's package caches as they are (pip's and uv's), as a CI machine's first run
would not. A loop of 10 million integer additions is timed before each run, to show the
machine's speed at the time (this machine's speed varies by up to 2x from minute to minute).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from shd_lang.fileio import atomic_write  # noqa: E402
from shd_tuner.machine import cpu_model  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SUMMARY = re.compile(r"^=*\s*(?P<rest>(?:\d+ \w+, )*(?P<passed>\d+) passed[^=\n]*?) in "
                     r"(?P<secs>[\d.]+)s", re.M)
DURATION = re.compile(r"^(?P<secs>[\d.]+)s (?P<when>call|setup|teardown)\s+(?P<test>\S+)$", re.M)


def loop_seconds() -> float:
    start = time.perf_counter()
    s = 0
    for i in range(10_000_000):
        s += i
    return time.perf_counter() - start


def one_run(commit: str, slowest: int) -> dict:
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", commit],
                         capture_output=True, text=True, check=True).stdout.strip()
    speed = loop_seconds()
    with tempfile.TemporaryDirectory(prefix="shd-ci-time-") as tmp:
        clone = Path(tmp) / "p"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        subprocess.run(["git", "-C", str(clone), "checkout", "-q", sha], check=True)
        env = {k: v for k, v in os.environ.items() if not k.startswith(("SHD_", "_SHD_"))}
        env.update(CI="true", PYTEST_ADDOPTS=f"--durations={slowest} -p no:cacheprovider")
        start = time.perf_counter()
        install = subprocess.run(["make", ".venv/.installed-stamp"], cwd=clone, env=env,
                                 capture_output=True, text=True)
        installed = time.perf_counter()
        run = subprocess.run(["bash", ".ci/run"], cwd=clone, env=env, capture_output=True,
                             text=True)
        end = time.perf_counter()
    out = run.stdout + run.stderr
    m = SUMMARY.search(out)
    rows = [(float(d["secs"]), d["when"], d["test"]) for d in DURATION.finditer(out)]
    return {"commit": sha, "exit": run.returncode if install.returncode == 0 else install.returncode,
            "wall_s": round(end - start, 1), "install_s": round(installed - start, 1),
            "ci_run_s": round(end - installed, 1),
            "pytest_s": float(m["secs"]) if m else None, "passed": int(m["passed"]) if m else None,
            "summary_rest": m["rest"].strip(" ,") if m else out[-2000:],
            "loop_s_before": round(speed, 3), "slowest": rows[:slowest]}


def spread(values: list[float]) -> str:
    if not values:
        return "-"
    med = statistics.median(values)
    return f"{med:.0f} s (min {min(values):.0f}, max {max(values):.0f}, n = {len(values)})"


def report(runs: list[dict], args, started: str) -> str:
    lines = ["# The CI run's wall time on a clean clone", "",
             f"Command: `python bench/ci_time.py {' '.join(args.argv)}`  ",
             f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
             f"started {started}  ",
             "Each run: `git clone` of the commit into a new directory, then "
             "`CI=true bash .ci/run` (make installs `.venv`, then runs the tests). Runs are "
             "interleaved by commit; `loop` is the time of a fixed Python loop just before the run "
             "(lower is a faster machine at that moment).", "",
             "| run | commit | exit | wall | install | pytest | tests passed | pytest's summary | loop |",
             "|---:|---|---:|---:|---:|---:|---:|---|---:|"]
    for i, r in enumerate(runs, 1):
        lines.append(f"| {i} | {r['commit']} | {r['exit']} | {r['wall_s']:.0f} s | "
                     f"{r['install_s']:.0f} s | {r['pytest_s'] or 0:.0f} s | {r['passed']} | "
                     f"{r['summary_rest'] or ''} | {r['loop_s_before']:.2f} s |")
    lines += ["", "| commit | wall, median | pytest, median |", "|---|---|---|"]
    for c in dict.fromkeys(r["commit"] for r in runs):
        mine = [r for r in runs if r["commit"] == c]
        lines.append(f"| {c} | {spread([r['wall_s'] for r in mine])} | "
                     f"{spread([r['pytest_s'] for r in mine if r['pytest_s']])} |")
    for c in dict.fromkeys(r["commit"] for r in runs):
        last = [r for r in runs if r["commit"] == c][-1]
        lines += ["", f"Slowest tests of the last run of {c}:", "",
                  "| seconds | phase | test |", "|---:|---|---|"]
        lines += [f"| {s:.2f} | {w} | `{t}` |" for s, w, t in last["slowest"]]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--commit", action="append", help="a commit to time (repeatable; "
                    "default HEAD)")
    ap.add_argument("--repeats", type=int, default=1, help="runs of each commit (default 1)")
    ap.add_argument("--slowest", type=int, default=20, help="slowest tests to list (default 20)")
    ap.add_argument("-o", "--output", type=Path, help="folder for README.md and runs.json")
    args = ap.parse_args(argv)
    args.argv = sys.argv[1:] if argv is None else argv
    commits = args.commit or ["HEAD"]
    if args.repeats < 1 or shutil.which("git") is None:
        ap.error("--repeats must be at least 1, and git must be installed")
    started = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    runs = []
    for k in range(args.repeats):
        for c in commits:
            print(f"[{len(runs) + 1}/{args.repeats * len(commits)}] {c} ...", flush=True)
            runs.append(one_run(c, args.slowest))
            r = runs[-1]
            print(f"  exit {r['exit']}: {r['wall_s']:.0f} s (install {r['install_s']:.0f} s, "
                  f"pytest {r['pytest_s']} s, {r['passed']} passed {r['summary_rest']}), "
                  f"loop {r['loop_s_before']:.2f} s", flush=True)
    text = report(runs, args, started)
    print(text)
    if args.output:
        atomic_write(args.output / "README.md", text)
        atomic_write(args.output / "runs.json", json.dumps(runs, indent=1) + "\n")
    return 0 if all(r["exit"] == 0 for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
