"""What the suite's tuned variants (Ours*) cost at several commits of the compiler: the same
schedules lowered, built and timed by the code of each commit, side by side.

    .venv/bin/python bench/ours_cost.py --revs bf0849a,c55519e,worktree -o results/ours_cost

For every combination in results/suite/runs whose frontier names an Ours* (the headline's
pick), its schedule (copied once from the tune's output directory into OUT/schedules/, so
that the run can be repeated without it) is lowered to means only, as the tuner times it,
at each of `--revs` (commits, or `worktree` for the working tree), each in a child process
whose imports come from a git worktree of that commit. Per child: the lowered node count, the
C source's lines, gcc's build time (an empty build cache), and `--frames` frame times at the
suite's frame size on one thread after an untimed one; the children take turns `--rounds`
times per combination (A B C A B C), and a commit's frame time is the median of all its
frames. Each image is compared with the first commit's (largest absolute difference). Writes OUT/README.md and
OUT/ours_cost.json. Run on an otherwise idle machine: it measures time.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "results" / "suite" / "runs"
PACKAGES = {"shd_lang": "lang", "shd_backend_c": "backend_c", "shd_render": "render",
            "shd_stdlib": "stdlib", "shd_tuner": "tuner", "shd_cli": "cli"}


def child(args) -> None:
    """Measure one schedule with the code on sys.path; print one JSON line."""
    import numpy as np

    from shd_backend_c import api as backend
    from shd_lang.rules.schedule import Schedule
    from shd_lang.scene import Scene, compile_scene
    from shd_lang.variant import Choice, variant
    from shd_render.frame import Frame, render

    dag, binding = compile_scene(args.shader, Scene(args.scene, args.parallax))
    schedule = Schedule.from_json(json.loads(Path(args.schedule).read_text()))
    # Schedules saved before their sampled correlations were (7408e62) need an estimate: from
    # every 16th pixel of the frame, the same points at every commit.
    jj, ii = np.mgrid[0:args.height:16, 0:args.width:16]
    k = ii.size
    points = {"x": ii.ravel() + 0.5, "y": jj.ravel() + 0.5, "t": np.full(k, args.time),
              "path": np.full(k, float(args.path))}
    v = variant(dag, binding, Choice.smooth(schedule), sample_points=points)
    src = backend.source(v)
    start = time.perf_counter()
    backend.build(src)
    gcc = time.perf_counter() - start
    frame = Frame(args.width, args.height, args.time, args.path)
    times = []
    for _ in range(args.frames):
        r = render(v, frame)
        times.append(r.seconds * 1e3)
    np.save(args.image, np.asarray(r.image, dtype=np.float64))
    print(json.dumps({"nodes": len(v.dag.nodes), "c_lines": src.count("\n"),
                      "gcc_seconds": gcc, "frame_ms_runs": times}))


def worktree(rev: str, tmp: Path) -> Path:
    """A directory whose shd_* names point into a worktree of `rev` (or this tree)."""
    if rev == "worktree":
        src = ROOT
    else:
        src = tmp / f"tree-{rev}"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "-q", "--detach", str(src),
                        rev], check=True)
    links = tmp / f"path-{rev}"
    links.mkdir()
    for name, sub in PACKAGES.items():
        (links / name).symlink_to(src / sub)
    return links


def combinations(out: Path) -> list[dict]:
    """The suite's combinations with an Ours*, their schedule copied into out/schedules."""
    found = []
    (out / "schedules").mkdir(parents=True, exist_ok=True)
    for run in sorted(RUNS.iterdir()):
        f = run / "frontier.json"
        if not f.exists():
            continue
        data = json.loads(f.read_text())
        star = data["headline"].get("ours_star")
        row = next((r for r in data.get("ours", []) if r["id"] == star), None)
        if row is None:
            continue
        cmd = data["command"].split()
        tune_out = ROOT / cmd[cmd.index("-o") + 1]
        kept = (out / "schedules" / f"{run.name}.json").resolve()
        if not kept.exists():
            src = tune_out / row["schedule"]
            if not src.exists():
                print(f"{run.name}: no schedule at {src}, skipped", file=sys.stderr)
                continue
            shutil.copyfile(src, kept)
        fr = data["frame"]
        found.append({"combo": run.name, "shader": cmd[cmd.index("tune") + 1],
                      "scene": cmd[cmd.index("--scene") + 1],
                      "parallax": cmd[cmd.index("--parallax") + 1], "schedule": str(kept.relative_to(ROOT)) if kept.is_relative_to(ROOT) else str(kept),
                      "width": fr["width"], "height": fr["height"], "time": fr["time_frame"],
                      "path": fr["paths"][0], "id": star, "suite_frame_ms": row["frame_ms"],
                      "suite_plain_ms": data["plain"]["frame_ms"]})
    return found


def measure(c: dict, links: Path, frames: int, image: Path, cache: Path) -> dict:
    """One child: an empty build cache of its own, so gcc's time is a real build."""
    env = dict(os.environ, PYTHONPATH=str(links), OMP_NUM_THREADS="1", SHD_CACHE_DIR=str(cache))
    cmd = [sys.executable, __file__, "--child", "--shader", c["shader"], "--scene", c["scene"],
           "--parallax", c["parallax"], "--schedule", str(ROOT / c["schedule"]), "--width", str(c["width"]),
           "--height", str(c["height"]), "--time", str(c["time"]), "--path", str(c["path"]),
           "--frames", str(frames), "--image", str(image)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=links)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["(no message)"])[-1]
        print(f"{c['combo']}: the child failed: {last}", file=sys.stderr)
        return {"failed": last}
    return json.loads(done.stdout.strip().splitlines()[-1])


def commit_of(rev: str) -> str:
    if rev == "worktree":
        from shd_tuner.machine import commit

        return commit()
    return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", rev],
                          capture_output=True, text=True, check=True).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--revs", help="comma-separated commits ('worktree': the working tree); "
                    "the first is the reference (required)")
    ap.add_argument("-o", "--out", type=Path, default=ROOT / "results" / "ours_cost")
    ap.add_argument("--frames", type=int, default=5, help="timed frames per child")
    ap.add_argument("--rounds", type=int, default=2, help="children per commit and combination")
    ap.add_argument("--only", default="", help="comma-separated combination names")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    for k in ("shader", "scene", "parallax", "schedule", "image"):
        ap.add_argument(f"--{k}", help=argparse.SUPPRESS)
    for k, t in (("width", int), ("height", int), ("time", float), ("path", int)):
        ap.add_argument(f"--{k}", type=t, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        return child(args)
    if not args.revs or len(args.revs.split(",")) < 2:
        ap.error("--revs A,B[,...] (at least two commits) is required")
    import numpy as np

    combos = combinations(args.out)
    if args.only:
        want = set(args.only.split(","))
        combos = [c for c in combos if c["combo"] in want]
    revs = args.revs.split(",")
    commits = {r: commit_of(r) for r in revs}
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    rows = []
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        links = {r: worktree(r, tmp) for r in revs}
        try:
            for i, c in enumerate(combos):
                got = {r: [] for r in revs}
                for p in range(args.rounds):
                    for r in revs:
                        got[r].append(measure(c, links[r], args.frames, tmp / f"{r}.npy",
                                              tmp / f"cache-{i}-{p}-{r}"))
                bad = {r: g[0]["failed"] for r, g in got.items() if "failed" in g[0]}
                if bad:
                    rows.append(dict(c, failed=bad))
                    write(args, revs, rows, commits, started)
                    continue
                images = {r: np.load(tmp / f"{r}.npy") for r in revs}
                row = dict(c, at={})
                for r in revs:
                    runs = [t for g in got[r] for t in g["frame_ms_runs"]]
                    with np.errstate(invalid="ignore"):
                        diff = float(np.nanmax(np.abs(images[r] - images[revs[0]])))
                    row["at"][r] = {
                        "commit": commits[r], "nodes": got[r][0]["nodes"],
                        "c_lines": got[r][0]["c_lines"],
                        "gcc_seconds": statistics.median(g["gcc_seconds"] for g in got[r]),
                        "frame_ms": statistics.median(runs), "frame_ms_runs": runs,
                        "max_abs_diff": diff, "nan": int(np.isnan(images[r]).sum())}
                rows.append(row)
                write(args, revs, rows, commits, started)  # after each combination
                print(f"[{i + 1}/{len(combos)}] {c['combo']}: " + ", ".join(
                    f"{commits[r]} {row['at'][r]['frame_ms']:.2f} ms {row['at'][r]['nodes']} nodes"
                    for r in revs), file=sys.stderr)
        finally:
            for r in revs:
                if r != "worktree":
                    subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                    str(tmp / f"tree-{r}")], check=False)


def write(args, revs: list[str], rows: list[dict], commits: dict, started: str) -> None:
    args.out.mkdir(parents=True, exist_ok=True)
    meta = {"command": " ".join(["python", "bench/ours_cost.py"] + sys.argv[1:]),
            "commits": [commits[r] for r in revs], "started": started, "machine": machine()}
    (args.out / "ours_cost.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    names = [commits[r] for r in revs]
    lines = ["# The suite's Ours\\* at several commits of the compiler", "",
             f"Written by `{meta['command']}` (started {started}) at commits "
             f"{', '.join(names)}; {meta['machine']}. Per commit: lowered nodes, gcc seconds "
             f"(an empty cache), frame ms (the median of {args.rounds} x {args.frames} frames on "
             "one thread, the commits' child processes taking turns), the frame time over the "
             f"first commit's, and the largest absolute difference from {names[0]}'s image. "
             "The schedules are the Ours\\* of results/suite/runs (kept in schedules/).", "",
             "| combination | " + " | ".join(
                 f"{n} nodes | {n} gcc s | {n} ms" + ("" if k == 0 else f" | {n} / {names[0]} | "
                                                      f"{n} diff")
                 for k, n in enumerate(names)) + " |",
             "|---|" + "---:|" * (3 * len(names) + 2 * (len(names) - 1))]
    ratios = {r: [] for r in revs[1:]}
    failed = [row for row in rows if "failed" in row]
    for row in rows:
        if "failed" in row:
            continue
        cells = []
        ref = row["at"][revs[0]]["frame_ms"]
        for k, r in enumerate(revs):
            a = row["at"][r]
            cells += [str(a["nodes"]), f"{a['gcc_seconds']:.2f}", f"{a['frame_ms']:.2f}"]
            if k:
                ratios[r].append(a["frame_ms"] / ref)
                cells += [f"{a['frame_ms'] / ref:.2f}", f"{a['max_abs_diff']:.2g}"]
        lines.append(f"| {row['combo']} | " + " | ".join(cells) + " |")
    lines.append("")
    for r, rs in ratios.items():
        if rs:
            lines.append(f"- {commits[r]} / {names[0]} frame time: median "
                         f"{statistics.median(rs):.2f}, range {min(rs):.2f} to {max(rs):.2f} over "
                         f"{len(rs)} combinations.")
    for row in failed:
        lines.append(f"- {row['combo']}: not measured, " + "; ".join(
            f"{commits[r]}: {msg}" for r, msg in row["failed"].items()))
    (args.out / "README.md").write_text("\n".join(lines) + "\n")


def machine() -> str:
    from shd_tuner.machine import cpu_model

    return f"{cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}"


if __name__ == "__main__":
    main()
