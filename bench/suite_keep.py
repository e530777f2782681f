"""Keep a suite run's finished combinations, so that a run longer than one machine's life
can resume on another (bench/suite.py skips a combination whose frontier.json exists).

    .venv/bin/python bench/suite_keep.py OUT DEST            # OUT's finished ones into DEST
    .venv/bin/python bench/suite_keep.py --restore DEST OUT  # and back, before resuming

What is kept of each finished combination is what bench/suite_summary.py, bench/lever_usage.py,
bench/archive_nan.py and bench/suite_figures.py read: every file but the C sources (c/, which
the schedules rebuild) and of the images only those the figures draw (plain, the ground truth,
Ours*, Dorn*, SS* and the crops); plus the run's suite.jsonl lines of those combinations. A
combination already in DEST is not copied again.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

SKIP_DIRS = ("c", "glsl")


def finished(out: Path) -> list[Path]:
    return sorted(d for d in out.iterdir() if d.is_dir() and (d / "frontier.json").is_file())


def headline_images(d: Path) -> set[str]:
    data = json.loads((d / "frontier.json").read_text())
    h = data.get("headline") or {}
    keep = {"plain.png"}
    keep |= {Path(p).name for p in (data.get("truth_images") or {}).values()}
    for kind, key, field in (("ours", h.get("ours_star"), "id"), ("dorn", h.get("dorn_star"), "id"),
                             ("supersampling", h.get("ss_star"), "samples")):
        for row in data.get(kind) or []:
            if row.get(field) == key and row.get("image"):
                keep.add(Path(row["image"]).name)
    return keep


def keep(out: Path, dest: Path) -> list[str]:
    dest.mkdir(parents=True, exist_ok=True)
    done = []
    for d in finished(out):
        target = dest / d.name
        if (target / "frontier.json").is_file():
            continue
        images = headline_images(d)
        tmp = dest / (d.name + ".partial")
        shutil.rmtree(tmp, ignore_errors=True)
        for f in d.rglob("*"):
            rel = f.relative_to(d)
            if f.is_dir() or rel.parts[0] in SKIP_DIRS:
                continue
            if rel.parts[0] == "images" and not (f.name in images or f.name.startswith("crop-")):
                continue
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, tmp / rel)
        tmp.rename(target)
        done.append(d.name)
    runs = out / "suite.jsonl"
    if runs.is_file():
        names = {p.name for p in finished(dest)}
        lines = [ln for ln in runs.read_text().splitlines() if ln
                 and json.loads(ln)["command"][-1].rsplit("/", 1)[-1] in names]
        old = (dest / "suite.jsonl").read_text().splitlines() if (dest / "suite.jsonl").is_file() else []
        (dest / "suite.jsonl").write_text("".join(x + "\n" for x in dict.fromkeys(old + lines)))
    return done


def restore(src: Path, out: Path) -> list[str]:
    out.mkdir(parents=True, exist_ok=True)
    done = []
    for d in finished(src):
        if not (out / d.name / "frontier.json").is_file():
            shutil.copytree(d, out / d.name, dirs_exist_ok=True)
            done.append(d.name)
    if (src / "suite.jsonl").is_file() and not (out / "suite.jsonl").is_file():
        shutil.copy2(src / "suite.jsonl", out / "suite.jsonl")
    return done


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--restore", action="store_true", help="copy SRC's combinations into DEST")
    p.add_argument("src", type=Path)
    p.add_argument("dest", type=Path)
    args = p.parse_args(argv)
    if not args.src.is_dir():
        print(f"bench/suite_keep.py: error: no directory {args.src}", file=sys.stderr)
        return 2
    done = (restore if args.restore else keep)(args.src, args.dest)
    print(f"{'restored' if args.restore else 'kept'} {len(done)} combination(s): "
          f"{', '.join(done) or 'none new'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
