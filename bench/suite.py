"""Tune any subset of the 63 benchmark combinations, one `shd tune` result directory each.

    .venv/bin/python bench/suite.py --set plane --minutes 5 -o out/suite
    .venv/bin/python bench/suite.py --combo fire_bumps@sphere --combo zigzag_ripples@saddle
    .venv/bin/python bench/suite.py --set figure7 --size-for bricks=240x160 --dry-run

Each combination runs `shd tune` in its own process with the per-combination budget
(--minutes, both searches together) into OUT/SHADER-GEOMETRY-PARALLAX, its output in
OUT/logs/. The suite is resumable: a combination whose frontier.json exists is done and
skipped; an unfinished one is resumed by `shd tune` itself (its archive replays for free and
every cached ground truth and build is reused). OUT/suite.jsonl records each run. Then
bench/suite_transfer.py evaluates the schedules across geometries and
bench/suite_summary.py writes the results/ summary.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from suite_common import SETS, Combo, named_set  # noqa: E402


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="bench/suite.py", description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Combinations are SHADER_PARALLAX@GEOMETRY (docs/benchmark.md), e.g. "
               "checkerboard_ripples@plane. Sets: plane (the 21 plane programs), figure7 (the "
               "7 shader/parallax pairs of the paper's Figures 1 and 5 on sphere and saddle), "
               "all (63). --set and --combo add up, in the order given; --shader, --parallax "
               "and --geometry then filter.")
    p.add_argument("--set", action="append", default=[], choices=SETS, help="a named set")
    p.add_argument("--combo", action="append", default=[], metavar="NAME",
                   help="one combination, e.g. fire_bumps@plane (repeatable)")
    for name in ("shader", "parallax", "geometry"):
        p.add_argument(f"--{name}", action="append", default=[], metavar=name.upper(),
                       help=f"keep only this {name} (repeatable)")
    p.add_argument("-o", "--output", default="out/suite", metavar="DIR",
                   help="where the result directories go (default: out/suite)")
    p.add_argument("--minutes", type=float, default=5.0, metavar="M",
                   help="tuning budget per combination, both searches (default: 5)")
    p.add_argument("--size", default="480x320", metavar="WxH",
                   help="frame and tuning-set size (default: 480x320, the protocol)")
    p.add_argument("--size-for", action="append", default=[], metavar="SHADER=WxH",
                   help="another size for one shader, e.g. bricks=240x160 (its Gabor noise "
                        "makes a ground truth of 2 x 1024 samples cost minutes a frame at "
                        "480x320)")
    p.add_argument("--dry-run", action="store_true", help="list what would run and stop")
    p.add_argument("tune_args", nargs="*", metavar="-- SHD-TUNE-OPTION",
                   help="passed to every shd tune (after --), e.g. -- --population 20")
    return p.parse_args(argv)


def select(args) -> list[Combo]:
    combos: list[Combo] = []
    for s in args.set:
        combos += named_set(s)
    for c in args.combo:
        combos.append(Combo.parse(c))
    if not combos:
        combos = named_set("plane")
    for name in ("shader", "parallax", "geometry"):
        keep = getattr(args, name)
        if keep:
            combos = [c for c in combos if getattr(c, name) in keep]
    seen, out = set(), []
    for c in combos:
        if c not in seen:
            seen.add(c)
            out.append(c)
    return out


def sizes(args) -> dict[str, str]:
    table = {}
    for item in args.size_for:
        shader, eq, size = item.partition("=")
        if not eq or "x" not in size:
            raise ValueError(f"--size-for wants SHADER=WxH, not '{item}'")
        table[shader] = size
    return table


def tune_command(combo: Combo, out: Path, args, size: str) -> list[str]:
    return [sys.executable, "-m", "shd_cli", "tune", str(combo.source), "--scene",
            combo.geometry, "--parallax", combo.parallax, "--minutes", f"{args.minutes:g}",
            "--size", size, "--quiet", "-o", str(out / combo.slug), *args.tune_args]


def _record(out: Path, entry: dict) -> None:
    with open(out / "suite.jsonl", "a") as f:
        f.write(json.dumps(entry, sort_keys=True) + "\n")


def _headline(d: Path) -> str:
    data = json.loads((d / "frontier.json").read_text())
    h = data["headline"]
    star = next((r for r in data["ours"] if r["id"] == h["ours_star"]), None)
    sp = h["speedups"].get("8")
    text = f"plain {data['plain']['error']:.4f}"
    if star:
        text += f"; Ours* {star['frame_ms']:.1f} ms ({star['ratio']:.2f}x) {star['error']:.4f}"
    return text + ("" if sp is None else f"; {sp:.1f}x at SS8's error")


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        combos = select(args)
        size_for = sizes(args)
    except ValueError as e:
        print(f"bench/suite.py: error: {e}", file=sys.stderr)
        return 2
    if not args.minutes > 0:
        print("bench/suite.py: error: --minutes must be positive", file=sys.stderr)
        return 2
    out = Path(args.output)
    todo = [c for c in combos if not (out / c.slug / "frontier.json").is_file()]
    print(f"{len(combos)} combination(s), {len(combos) - len(todo)} already done, "
          f"{len(todo)} to tune at {args.minutes:g} min each into {out}", flush=True)
    if args.dry_run:
        for c in combos:
            state = "done" if c not in todo else size_for.get(c.shader, args.size)
            print(f"  {c.name:32s} {state}")
        return 0
    (out / "logs").mkdir(parents=True, exist_ok=True)
    failed, start = [], time.monotonic()
    child = None

    def forward(signum, frame):
        if child is not None and child.poll() is None:
            child.send_signal(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, forward)
    try:
        for i, c in enumerate(todo, 1):
            size = size_for.get(c.shader, args.size)
            cmd = tune_command(c, out, args, size)
            elapsed = (time.monotonic() - start) / 60
            eta = "" if i == 1 else f", about {elapsed / (i - 1) * (len(todo) - i + 1):.0f} min left"
            print(f"[{i}/{len(todo)}] {c.name} ({size}){eta}", flush=True)
            t0 = time.time()
            with open(out / "logs" / f"{c.slug}.log", "a") as log:
                log.write(f"$ {' '.join(cmd)}\n")
                log.flush()
                child = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                         env={**os.environ, "PYTHONUNBUFFERED": "1"})
                rc = child.wait()
                child = None
            wall = time.time() - t0
            _record(out, {"combo": c.name, "size": size, "minutes": args.minutes,
                          "started": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(t0)),
                          "wall_seconds": round(wall, 1), "exit": rc, "command": cmd[1:]})
            if rc == 0:
                print(f"    done in {wall / 60:.1f} min: {_headline(out / c.slug)}", flush=True)
            else:
                failed.append(c.name)
                print(f"    FAILED (exit {rc}) after {wall / 60:.1f} min; see "
                      f"{out / 'logs' / (c.slug + '.log')}", flush=True)
    except KeyboardInterrupt:
        if child is not None:
            try:
                child.wait(timeout=60)
            except subprocess.TimeoutExpired:
                child.kill()
        print("interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    if failed:
        print(f"{len(failed)} combination(s) failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
