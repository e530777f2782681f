"""Time parse + DAG build for the largest programs: the test corpus and generated stress
programs (10,000 lines; 5,000-deep nesting). Prints one line per program.

    .venv/bin/python bench/parse_build.py
"""
from __future__ import annotations

import platform
import subprocess
import sys
import time
from pathlib import Path

from shd_lang.compile import compile_source
from shd_lang.loader import read_source
from shd_lang.parser import parse

ROOT = Path(__file__).resolve().parent.parent


def generated() -> dict[str, str]:
    lines = ["float main(float x) {", "  float a = x;"]
    lines += [f"  a = a * 1.0001 + sin(a) * {i % 7}.0; // line {i}" for i in range(10_000)]
    lines += ["  return a;", "}"]
    n = 5000
    return {
        "generated: 10,000 statements": "\n".join(lines),
        "generated: depth-5000 sum": "float main(float x) { return " + "(" * n + "x" + " + 1.0)" * n + "; }",
        "generated: depth-5000 calls": "float main(float x) { return " + "abs(" * n + "x" + ")" * n + "; }",
    }


def best_of(fn, k=3) -> float:
    times = []
    for _ in range(k):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip()
    print(f"# parse + DAG build, best of 3; commit {commit}; {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}")
    programs = {str(p.relative_to(ROOT)): read_source(p) for p in
                sorted((ROOT / "tests" / "programs").glob("*.shd"), key=lambda p: -p.stat().st_size)[:3]}
    programs.update(generated())
    for name, src in programs.items():
        lines = src.count("\n") + 1
        t_parse = best_of(lambda: parse(src, name))
        t_all = best_of(lambda: compile_source(src, str(ROOT / name) if not name.startswith("gen") else name))
        nodes = len(compile_source(src, str(ROOT / name) if not name.startswith("gen") else name))
        print(f"{name:40s} {lines:6d} lines {nodes:7d} nodes  parse {t_parse * 1e3:8.1f} ms  "
              f"parse+build {t_all * 1e3:8.1f} ms")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
