"""Fuzz shd's front end: tens of thousands of bad (and good) programs, each of which must end
as a valid program or a located error -- never a traceback, exit 70, a hang, a crash or
runaway memory.

Inputs: mutations of every .shd under examples/, stdlib/ and tests/programs/ (bench/
fuzz_mutate.py) and hypothesis-generated programs (bench/fuzz_programs.py). Each runs in a
worker process (bench/fuzz_check.py says what is checked); a worker that hangs past the time
limit is killed (faulthandler has dumped where it was) and one that dies is replaced, and the
input is saved either way. Failures are grouped by signature to count distinct ones.

    nice -n 19 .venv/bin/python bench/fuzz_frontend.py --count 50000 --seed 1 -o out/fuzz \\
        --summary results/fuzz
    .venv/bin/python bench/fuzz_frontend.py --replay out/fuzz/failures/0003/input-123.json
"""
from __future__ import annotations

import argparse
import base64
import datetime
import itertools
import json
import multiprocessing as mp
import os
import platform
import random
import re
import resource
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict
from dataclasses import asdict
from multiprocessing.connection import wait
from pathlib import Path

# One thread per numpy in every worker: the machine is shared and workers are many.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fuzz_check import (MAX_LOWER_NODES, ROOT, Input, Limits, Result, check, hang_site,  # noqa: E402
                        make_mirror)

from shd_lang.fileio import atomic_write  # noqa: E402

RECYCLE_AFTER = 1500  # inputs per worker before a fresh one (caches stay small)


# ---- inputs --------------------------------------------------------------------------------
def hypothesis_batch(seed: int, n: int, bad: float) -> list[str]:
    """n programs from the hypothesis strategy, reproducibly from `seed`."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hseed

    from fuzz_programs import programs

    out: list[str] = []

    @hseed(seed)
    @settings(max_examples=n, database=None, deadline=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(programs(bad=bad))
    def collect(text):
        out.append(text)

    collect()
    return out


def inputs(seed: int, count: int, share: float):
    """Input number 0..count-1: hypothesis programs at the given share, mutations otherwise."""
    from fuzz_mutate import Mutator

    mutator = Mutator()
    pending: list[str] = []
    batch = itertools.count()
    every = max(1, round(1 / share)) if share > 0 else 0
    for i in range(count):
        if every and i % every == every - 1:
            if not pending:
                b = next(batch)
                bad = (0.0, 0.02, 0.05, 0.15)[b % 4]  # some batches well-typed, some not
                pending = hypothesis_batch(seed * 1_000_003 + b, 200, bad)
                pending.reverse()
            yield Input(i, "hypothesis", "fuzz_programs.programs", "hypothesis",
                        pending.pop().encode())
        else:
            yield mutator.make(i, random.Random(f"{seed}:{i}"))


def input_to_json(inp: Input) -> dict:
    return {"id": inp.id, "source": inp.source, "origin": inp.origin, "kind": inp.kind,
            "reldir": inp.reldir, "data": base64.b64encode(inp.data).decode(),
            "extra": [[n, base64.b64encode(d).decode()] for n, d in inp.extra]}


def input_from_json(d: dict) -> Input:
    return Input(d["id"], d["source"], d["origin"], d["kind"], base64.b64decode(d["data"]),
                 d["reldir"], tuple((n, base64.b64decode(b)) for n, b in d["extra"]))


# ---- workers -------------------------------------------------------------------------------
def worker_main(conn, limits: Limits, as_limit_mb: float, dump_path: str,
                run_one=check) -> None:
    """A pool worker: `run_one(input, mirror, limits)` on each input it is sent (`check`;
    the tests pass a function of their own, e.g. one that crashes on a given input)."""
    import faulthandler

    limit = int(as_limit_mb * 1024 * 1024)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    dump = open(dump_path, "w")
    faulthandler.enable(file=dump)  # a crash leaves its Python stack here
    # Imported before the first input, so that no input's time includes them.
    import numpy  # noqa: F401
    import shd_backend_c.emit  # noqa: F401
    import shd_cli  # noqa: F401
    import shd_lang.rules.lower  # noqa: F401
    from shd_lang.parser import _parser

    _parser()  # the grammar is built once, before the first input too

    with tempfile.TemporaryDirectory(prefix="shd-fuzz-") as tmp:
        mirror = make_mirror(Path(tmp))
        os.chdir(tmp)
        conn.send("ready")
        while True:
            inp = conn.recv()
            if inp is None:
                break
            dump.seek(0)
            dump.truncate()
            faulthandler.dump_traceback_later(wall_limit(limits, inp) - limits.grace / 2,
                                              file=dump)
            res = run_one(inp, mirror, limits)
            faulthandler.cancel_dump_traceback_later()
            conn.send(res)


def wall_limit(limits: Limits, inp: Input | None = None) -> float:
    seconds = limits.most_seconds_for(inp)
    return seconds * limits.wall_factor + limits.grace


class Worker:
    def __init__(self, ctx, limits: Limits, as_limit_mb: float, index: int, tmp: Path,
                 run_one=check):
        self.dump_path = str(tmp / f"worker-{index}.dump")
        parent, child = ctx.Pipe()
        self.conn = parent
        self.proc = ctx.Process(target=worker_main, args=(child, limits, as_limit_mb,
                                                          self.dump_path, run_one), daemon=True)
        self.proc.start()
        child.close()
        if self.conn.recv() != "ready":
            raise RuntimeError("worker did not start")
        self.current: Input | None = None
        self.started = 0.0
        self.done = 0

    def give(self, inp: Input) -> None:
        self.current, self.started = inp, time.monotonic()
        self.conn.send(inp)

    def stop(self) -> None:
        try:
            self.conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()

    def kill(self) -> None:
        self.proc.kill()
        self.proc.join()

    def dumped_stack(self) -> str:
        try:
            return Path(self.dump_path).read_text()
        except OSError:
            return ""


_DUMP_FRAME = re.compile(r'File "(?P<file>[^"]+)", line \d+ in (?P<fn>\S+)')


def stack_signature(stage: str, kind: str, stack: str) -> str:
    """Signature of a hang or crash from faulthandler's dump (most recent call first)."""
    frames = []
    for m in _DUMP_FRAME.finditer(stack.split("\n\n")[0]):  # the thread that was running
        try:
            rel = Path(m["file"]).resolve().relative_to(ROOT)
        except ValueError:
            continue
        if rel.parts[0] not in ("bench", "tests", ".venv"):
            frames.append((str(rel), m["fn"]))
    if not frames:
        return f"{stage}: {kind}"
    file, fn = hang_site(list(reversed(frames)))
    return f"{stage}: {kind} in {file}:{fn}"


def run_pool(source, jobs: int, limits: Limits, as_limit_mb: float, deadline: float | None,
             on_result, run_one=check) -> None:
    """Feed inputs from `source` to `jobs` workers; call on_result(input, result) for each.
    `run_one` is what a worker runs on an input (a module-level function, for spawn)."""
    ctx = mp.get_context("spawn")
    with tempfile.TemporaryDirectory(prefix="shd-fuzz-pool-") as tmp:
        tmpdir = Path(tmp)
        serial = itertools.count()
        workers = [Worker(ctx, limits, as_limit_mb, next(serial), tmpdir, run_one) for _ in range(jobs)]
        source = iter(source)
        exhausted = False
        try:
            while True:
                for w in workers:
                    if w.current is None and not exhausted:
                        if deadline is not None and time.monotonic() > deadline:
                            exhausted = True
                            break
                        inp = next(source, None)
                        if inp is None:
                            exhausted = True
                            break
                        w.give(inp)
                busy = [w for w in workers if w.current is not None]
                if not busy:
                    break
                ready = wait([w.conn for w in busy], timeout=0.5)
                for i, w in enumerate(workers):
                    if w.current is None:
                        continue
                    lost = None
                    if w.conn in ready:
                        try:
                            res = w.conn.recv()
                        except (EOFError, ConnectionResetError, OSError):
                            w.proc.join(timeout=5)
                            lost = "crash"
                        else:
                            on_result(w.current, res)
                            w.current = None
                            w.done += 1
                            if w.done >= RECYCLE_AFTER:
                                w.stop()
                                workers[i] = Worker(ctx, limits, as_limit_mb, next(serial), tmpdir, run_one)
                            continue
                    elif time.monotonic() - w.started > wall_limit(limits, w.current):
                        lost = "hang"
                        w.kill()
                    if lost is None:
                        continue
                    stack = w.dumped_stack()
                    code = w.proc.exitcode
                    kind = lost if lost == "hang" else f"crash (exit code {code})"
                    res = Result(w.current.id, "failure", "?", failure=lost,
                                 signature=stack_signature("worker", kind, stack),
                                 detail=stack[-4000:], seconds=time.monotonic() - w.started)
                    on_result(w.current, res)
                    workers[i] = Worker(ctx, limits, as_limit_mb, next(serial), tmpdir, run_one)
        finally:
            for w in workers:
                w.stop()


# ---- bookkeeping ---------------------------------------------------------------------------
class Tally:
    def __init__(self, out: Path | None, keep: int = 3):
        self.out, self.keep = out, keep
        self.n = 0
        self.outcomes = Counter()
        self.by_source = defaultdict(Counter)
        self.by_kind = defaultdict(Counter)
        self.stages = Counter()
        self.modes = Counter()
        self.error_shapes = Counter()
        self.failures: dict[str, dict] = {}
        self.seconds: list[float] = []
        self.cpu: list[float] = []
        self.slowest: list[tuple] = []
        self.peak_rss_kb = 0
        self.rules = Counter()

    def add(self, inp: Input, res: Result) -> None:
        self.n += 1
        self.outcomes[res.outcome] += 1
        self.by_source[inp.source][res.outcome] += 1
        self.by_kind[inp.kind][res.outcome] += 1
        self.stages[f"{res.outcome}@{res.stage}"] += 1
        if res.mode:
            self.modes[res.mode] += 1
        if res.stage == "done" and res.mode in ("entry", "scene"):
            self.rules[res.rule or "not lowered (too large)"] += 1
        if res.error_shape:
            self.error_shapes[res.error_shape] += 1
        self.seconds.append(res.seconds)
        self.cpu.append(res.cpu_seconds)
        self.slowest = sorted(self.slowest + [(res.cpu_seconds, res.seconds, inp.id, inp.kind,
                                               inp.origin)], reverse=True)[:10]
        self.peak_rss_kb = max(self.peak_rss_kb, res.maxrss_kb)
        if res.outcome == "failure":
            f = self.failures.setdefault(res.signature, {
                "number": len(self.failures) + 1, "signature": res.signature,
                "failure": res.failure, "count": 0, "inputs": [], "kinds": Counter(),
                "detail": res.detail[-3000:]})
            f["count"] += 1
            f["kinds"][inp.kind] += 1
            if len(f["inputs"]) < self.keep:
                f["inputs"].append(inp.id)
                self.save(f["number"], inp, res)

    def save(self, number: int, inp: Input, res: Result) -> None:
        if self.out is None:
            return
        d = self.out / "failures" / f"{number:04d}"
        d.mkdir(parents=True, exist_ok=True)
        atomic_write(d / f"input-{inp.id}.json", json.dumps(
            {"input": input_to_json(inp), "result": asdict(res)}, indent=1))
        atomic_write(d / f"input-{inp.id}.shd", inp.data)

    def line(self, elapsed: float, total: int | None) -> str:
        rate = self.n / elapsed if elapsed > 0 else 0.0
        eta = f", ETA {(total - self.n) / rate / 60:.1f} min" if total and rate else ""
        o = self.outcomes
        return (f"[{elapsed / 60:6.1f} min] {self.n}{'/' + str(total) if total else ''} inputs "
                f"({rate:.1f}/s{eta}): {o['valid']} valid, {o['error']} located errors, "
                f"{o['failure']} failures, {len(self.failures)} distinct")

    def as_json(self) -> dict:
        def stats(values):
            v = sorted(values) or [0.0]
            return {"mean": sum(v) / len(v), "median": v[len(v) // 2],
                    "p99": v[min(len(v) - 1, int(0.99 * len(v)))], "max": v[-1]}

        return {
            "inputs": self.n, "outcomes": dict(self.outcomes),
            "by_source": {k: dict(v) for k, v in sorted(self.by_source.items())},
            "by_kind": {k: dict(v) for k, v in sorted(self.by_kind.items())},
            "stages": dict(sorted(self.stages.items())), "modes": dict(self.modes),
            "rules_completed": dict(sorted(self.rules.items())),
            "seconds_per_input": stats(self.seconds), "cpu_seconds_per_input": stats(self.cpu),
            "slowest": [{"cpu_seconds": round(c, 3), "seconds": round(s, 3), "id": i, "kind": k,
                         "origin": o} for c, s, i, k, o in self.slowest],
            "peak_worker_rss_mb": round(self.peak_rss_kb / 1024, 1),
            "distinct_failures": len(self.failures),
            "failures": [{**f, "kinds": dict(f["kinds"])} for f in self.failures.values()],
            "top_error_messages": self.error_shapes.most_common(40),
        }


# ---- the summary for results/ --------------------------------------------------------------
def machine() -> str:
    from shd_tuner.machine import cpu_model

    return f"{cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def git_commit() -> str:
    def git(*a):
        return subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True).stdout.strip()

    commit = git("rev-parse", "--short", "HEAD")
    dirty = [line.split(maxsplit=1)[1] for line in git("status", "--porcelain", "--untracked-files=no", "--",
                                      "lang", "cli", "backend_c", "bench").splitlines()]
    return commit + (f" (plus uncommitted changes to {', '.join(dirty)})" if dirty else "")


def write_summary(dest: Path, data: dict) -> None:
    dest.mkdir(parents=True, exist_ok=True)
    atomic_write(dest / "summary.json", json.dumps(data, indent=1, default=str) + "\n")
    t = data["tally"]
    o = t["outcomes"]
    lines = [
        "# Front-end fuzzing", "",
        "Every input must end as a valid program or a located error (`file:line:col`, exit "
        "code 1, no traceback); anything else is a failure (see `bench/fuzz_check.py`).", "",
        f"- command: `{data['command']}`", f"- commit: {data['commit']}",
        f"- machine: {data['machine']}", f"- date: {data['date']}",
        f"- seed {data['seed']}, {data['jobs']} worker processes, limits per input: "
        f"{data['limits']['seconds']} s of CPU time "
        f"{Limits(**data['limits']).describe()} (a worker is "
        f"killed after {data['wall_limit_seconds']:.0f} s of wall time, likewise), address space {data['as_limit_mb']:.0f} MB, "
        f"RSS {data['limits']['max_rss_mb']:.0f} MB",
        f"- wall time: {data['wall_seconds'] / 60:.1f} min ({t['inputs'] / data['wall_seconds']:.1f} "
        "inputs/s)",
        f"- peak worker memory (max RSS): {t['peak_worker_rss_mb']} MB",
        f"- CPU time per input: mean {t['cpu_seconds_per_input']['mean'] * 1e3:.0f} ms, median "
        f"{t['cpu_seconds_per_input']['median'] * 1e3:.0f} ms, p99 "
        f"{t['cpu_seconds_per_input']['p99'] * 1e3:.0f} ms, max "
        f"{t['cpu_seconds_per_input']['max']:.2f} s (wall: max {t['seconds_per_input']['max']:.2f} s)",
        "",
        f"**{t['inputs']} inputs: {o.get('valid', 0)} valid programs, {o.get('error', 0)} "
        f"located errors, {o.get('failure', 0)} failures ({t['distinct_failures']} distinct).**",
        "",
        "## Inputs by source", "", "| source | inputs | valid | located error | failure |",
        "|---|---:|---:|---:|---:|"]
    for name, c in t["by_source"].items():
        lines.append(f"| {name} | {sum(c.values())} | {c.get('valid', 0)} | {c.get('error', 0)} "
                     f"| {c.get('failure', 0)} |")
    lines += ["", "## Inputs by mutation kind", "",
              "| kind | inputs | valid | located error | failure |", "|---|---:|---:|---:|---:|"]
    for name, c in t["by_kind"].items():
        lines.append(f"| {name} | {sum(c.values())} | {c.get('valid', 0)} | {c.get('error', 0)} "
                     f"| {c.get('failure', 0)} |")
    lines += ["", "## How far valid programs went", "",
              "Checked programs with `main` were compiled, printed as `shd dag` does, lowered "
              "with one rule for every node, evaluated by the interpreter at one point and "
              "emitted as C; shaders with `shade` were first bound to a scene.", "",
              f"- taken as: {', '.join(f'{k} {v}' for k, v in sorted(t['modes'].items()))}",
              "- outcome@stage: " + ", ".join(f"{k} {v}" for k, v in t["stages"].items()),
              f"- rules of the completed lowerings (DAGs over {MAX_LOWER_NODES:,} nodes are "
              "evaluated and emitted but not lowered): "
              + ", ".join(f"{k} {v}" for k, v in t["rules_completed"].items()), "",
              "## Failures", ""]
    if not t["failures"]:
        lines.append("None.")
    for f in t["failures"]:
        lines.append(f"- #{f['number']} ({f['count']}x, {f['failure']}): `{f['signature']}`; "
                     f"inputs {f['inputs']}")
    notes = dest / "notes.md"
    if notes.is_file():
        lines += ["", notes.read_text().rstrip()]
    lines += ["", "## Most frequent located errors", "", "| count | stage: message |", "|---:|---|"]
    for shape_, count in t["top_error_messages"][:25]:
        lines.append(f"| {count} | {shape_.replace('|', '/')} |")
    lines += ["", "## Slowest inputs (CPU time)", "",
              "| CPU s | wall s | input | kind | origin |", "|---:|---:|---:|---|---|"]
    for s in t["slowest"]:
        lines.append(f"| {s['cpu_seconds']} | {s['seconds']} | {s['id']} | {s['kind']} | "
                     f"{s['origin']} |")
    atomic_write(dest / "README.md", "\n".join(lines) + "\n")


# ---- the command -----------------------------------------------------------------------------
def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="exit code: 0 if no input failed, 1 otherwise")
    p.add_argument("--count", type=int, default=50_000, help="inputs to run (default 50000)")
    p.add_argument("--minutes", type=float, help="stop starting new inputs after this long")
    p.add_argument("--seed", type=int, default=1, help="seed of every input (default 1)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--hypothesis-share", type=float, default=0.2,
                   help="fraction of inputs from the hypothesis program strategy (default 0.2)")
    p.add_argument("--timeout", type=float, default=10.0,
                   help=f"CPU seconds per input before it counts as a hang (default 10), "
                   f"{Limits().describe()}")
    p.add_argument("--max-rss-mb", type=float, default=1500.0,
                   help="a worker's peak RSS above this fails the input (default 1500)")
    p.add_argument("--as-limit-mb", type=float, default=4096.0,
                   help="RLIMIT_AS of each worker (default 4096)")
    p.add_argument("--shallow", action="store_true",
                   help="only `shd check`; no DAG printing, lowering, evaluation or C")
    p.add_argument("-o", "--out", type=Path, default=ROOT / "out" / "fuzz",
                   help="where failing inputs and results.json go (default out/fuzz)")
    p.add_argument("--summary", type=Path, metavar="DIR",
                   help="also write DIR/README.md and DIR/summary.json (e.g. results/fuzz)")
    p.add_argument("--replay", type=Path, metavar="INPUT.json",
                   help="run one saved input in this process and print its result")
    return p.parse_args(argv)


def replay(path: Path, limits: Limits) -> int:
    data = json.loads(path.read_text())
    inp = input_from_json(data.get("input", data))
    with tempfile.TemporaryDirectory(prefix="shd-fuzz-") as tmp:
        res = check(inp, make_mirror(Path(tmp)), limits)
    print(json.dumps(asdict(res), indent=1))
    return 0 if res.outcome != "failure" else 1


def main(argv=None) -> int:
    args = parse_args(argv)
    limits = Limits(seconds=args.timeout, max_rss_mb=args.max_rss_mb, deep=not args.shallow)
    if args.replay:
        return replay(args.replay, limits)
    args.out.mkdir(parents=True, exist_ok=True)
    tally = Tally(args.out)
    start = time.monotonic()
    last = [start]
    deadline = start + args.minutes * 60 if args.minutes else None

    def on_result(inp, res):
        tally.add(inp, res)
        if res.outcome == "failure" and tally.failures[res.signature]["count"] == 1:
            print(f"  new failure #{len(tally.failures)} (input {inp.id}, {inp.kind} of "
                  f"{inp.origin}): {res.signature}", flush=True)
        now = time.monotonic()
        if now - last[0] > 10:
            last[0] = now
            print(tally.line(now - start, args.count), flush=True)

    commit = git_commit()  # what the run starts on; checked again at the end
    print(f"fuzzing: {args.count} inputs, seed {args.seed}, {args.jobs} workers, "
          f"{args.timeout} s per input, commit {commit}", flush=True)
    run_pool(inputs(args.seed, args.count, args.hypothesis_share), args.jobs, limits,
             args.as_limit_mb, deadline, on_result)
    wall = time.monotonic() - start
    print(tally.line(wall, None), flush=True)
    data = {"command": " ".join(["python", "bench/fuzz_frontend.py", *sys.argv[1:]]) if argv is None
            else " ".join(["python", "bench/fuzz_frontend.py", *argv]),
            "commit": commit if git_commit() == commit else
            f"{commit} at the start, {git_commit()} at the end (the tree changed during the run)",
            "machine": machine(),
            "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
            "seed": args.seed, "jobs": args.jobs, "limits": asdict(limits),
            "as_limit_mb": args.as_limit_mb, "wall_limit_seconds": wall_limit(limits),
            "wall_seconds": wall, "tally": tally.as_json()}
    atomic_write(args.out / "results.json", json.dumps(data, indent=1, default=str) + "\n")
    print(f"wrote {args.out / 'results.json'}")
    if args.summary:
        write_summary(args.summary, data)
        print(f"wrote {args.summary / 'README.md'} and summary.json")
    return 0 if not tally.failures else 1


if __name__ == "__main__":
    sys.exit(main())
