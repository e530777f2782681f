"""Denoising on the benchmark suite: for every finished combination whose frontier of ours uses
Monte Carlo, re-measure a copy of its tune with denoised candidates, and report the error and
time with and without denoising.

    .venv/bin/python bench/denoise_suite.py out/suite -o out/denoise --h 10,20,30,40 \\
        [--coarse 3,10] [--levels 1,3] --summary results/denoise

Each combination's result directory is copied to OUT/SLUG (the suite's own is never changed)
and `shd tune ... --no-search --denoise H,... [--denoise-coarse C,...] [--denoise-levels
L,...]` runs on the copy (every combination is a setting): nothing is searched, the
measurements already made are reused, and only the denoised copies are measured (render every
held-out frame, denoise, compare; the denoiser's single-threaded time is added to the
variant's frame time). A copy that already has the same settings measured is skipped; a copy
measured with other settings is measured again, reusing what its cache holds.
"""
from __future__ import annotations

import argparse
import json
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import suite_metrics as M  # noqa: E402
from suite_common import Combo, finished  # noqa: E402

from shd_lang.fileio import atomic_write  # noqa: E402


def uses_mc(data: dict) -> bool:
    return any((r.get("genes") or {}).get("mc") for r in data.get("ours", []))


def denoise_flags(hs: str, coarse: str | None, levels: str | None) -> list[str]:
    return (["--denoise", hs] + (["--denoise-coarse", coarse] if coarse else [])
            + (["--denoise-levels", levels] if levels else []))


def tune_command(combo: Combo, data: dict, out: Path, flags: list[str]) -> list[str]:
    f = data["frame"]
    return [sys.executable, "-m", "shd_cli", "tune", str(ROOT / "examples" / f"{combo.shader}.shd"),
            "--scene", combo.geometry, "--parallax", combo.parallax,
            "--size", f"{f['width']}x{f['height']}", "--repeats", str(f.get("repeats", 5)),
            "--truth-samples", str(f["truth_samples"]), "--no-search", *flags,
            "--quiet", "-o", str(out)]


def run_one(src: Path, combo: Combo, data: dict, work: Path, flags: list[str],
            log) -> dict | None:
    dest = work / combo.slug
    result = dest / "frontier.json"
    if result.exists():
        done = json.loads(result.read_text())
        if done.get("denoised") is not None and \
                done.get("command", "").endswith(" ".join(flags) + f" --quiet -o {dest}"):
            return done
    if not dest.exists():
        shutil.copytree(src / combo.slug, dest)
    cmd = tune_command(combo, data, dest, flags)
    print(f"{combo.name}: {' '.join(cmd[2:])}", flush=True)
    start = time.monotonic()
    with (work / "logs" / f"{combo.slug}.log").open("w") as fh:
        rc = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT, cwd=ROOT).returncode
    wall = time.monotonic() - start
    log.write(json.dumps({"combo": combo.name, "exit": rc, "wall_seconds": round(wall, 1),
                          "command": cmd[2:]}) + "\n")
    log.flush()
    print(f"  exit {rc} in {wall / 60:.1f} min", flush=True)
    return json.loads(result.read_text()) if rc == 0 else None


def setting_label(d: dict) -> str:
    levels = d.get("levels", 3)
    if levels == 1:
        return f"h {d['h']:g}, 1 level"
    return f"h {d['h']:g}, coarse {d.get('h_coarse') or 10:g}, {levels} levels"


def compare(combo: Combo, before: dict, after: dict) -> dict:
    """With and without denoising: per Monte-Carlo variant (its best setting), per setting
    (error ratios over the variants) and in the headline ratios."""
    dn = after.get("denoised") or []
    per_base: dict = {}
    by_setting: dict = {}
    for d in dn:
        cur = per_base.get(d["base_id"])
        if cur is None or d["error"] < cur["error"]:
            per_base[d["base_id"]] = d
        by_setting.setdefault(setting_label(d), []).append(
            {"ratio": d["error"] / d["base_error"], "denoise_ms": d["denoise_ms"]})
    best = sorted(per_base.values(), key=lambda d: d["base_error"])
    h0, h1 = M.headline(before), M.headline(after)
    kept = [r for r in after.get("ours", []) if "denoise" in r]
    return {
        "combo": combo.name, "mc_variants": len(per_base), "candidates": len(dn),
        "on_frontier": len(kept),
        "denoise_ms": sorted(d["denoise_ms"] for d in dn),
        "variants": [{"id": d["base_id"], "ms": d["base_frame_ms"], "error": d["base_error"],
                      "h": d["h"], "setting": setting_label(d), "dn_ms": d["frame_ms"],
                      "dn_error": d["error"]} for d in best],
        "settings": by_setting,
        "speedup": {str(n): {"without": (h0["speedup"][n] or {}).get("value"),
                             "with": (h1["speedup"][n] or {}).get("value")}
                    for n in M.SPEEDUP_AT},
        "lowest_error": {"without": min(r["error"] for r in before["ours"]),
                         "with": min(r["error"] for r in after["ours"])},
    }


def _x(v) -> str:
    return "miss" if v is None else f"{v:.2f}x"


def _median(values: list[float]) -> float:
    v = sorted(values)
    return v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])


def summary(rows: list[dict], provenance: list[str]) -> str:
    lines = ["# Denoising Monte-Carlo variants (the paper's §6)", "", *provenance, "",
             "Non-local means (OpenCV `fastNlMeansDenoising`, patch 5, search radius 10) on a "
             "Laplacian pyramid of 8-bit levels (`render/denoise.py`): the paper's setting is "
             "3 levels, h = 10 on the two coarser ones and h searched on the finest; the "
             "coarse strength and the number of levels (1 = the image itself) were searched "
             "too where the command says so. Denoised copies of every frontier "
             "variant of ours that uses Monte Carlo were measured on the held-out frames; "
             "their time is the variant's single-threaded frame time plus the denoiser's "
             "(single-threaded, minimum of the tune's repeats). Errors are the mean RMSE "
             "over t = 0.1, 0.4, 0.7 of path 1, as everywhere.", "",
             "## Headline: with and without denoising", "",
             "| combination | MC variants | denoised on the frontier | lowest error without → "
             "with | speed-up at SS4 | at SS8 | at SS16 | denoiser ms (median) |",
             "|---|---:|---:|---|---|---|---|---:|"]
    for r in rows:
        s = r["speedup"]
        med = _median(r["denoise_ms"]) if r["denoise_ms"] else None
        lines.append(
            f"| {r['combo']} | {r['mc_variants']} | {r['on_frontier']} of {r['candidates']} | "
            f"{r['lowest_error']['without']:.4f} → {r['lowest_error']['with']:.4f} | "
            + " | ".join(f"{_x(s[n]['without'])} → {_x(s[n]['with'])}" for n in ("4", "8", "16"))
            + f" | {'—' if med is None else f'{med:.0f}'} |")
    lines += ["", "Speed-ups over supersampling at SS_N's error as in results/suite "
              "(bench/suite_metrics.py); supersampling itself is not denoised.", "",
              "## Each setting, over all Monte-Carlo variants", "",
              "Error ratio = denoised error / the variant's own; below 1 denoising helped.", "",
              "| setting | variants | median error ratio | best | worst | helped (< 1) | "
              "denoiser ms (median) |", "|---|---:|---:|---:|---:|---:|---:|"]
    pooled: dict = {}
    for r in rows:
        for label, vals in (r.get("settings") or {}).items():
            pooled.setdefault(label, []).extend(vals)
    for label, vals in sorted(pooled.items(), key=lambda kv: _median([v["ratio"] for v in kv[1]])):
        ratios = [v["ratio"] for v in vals]
        lines.append(f"| {label} | {len(vals)} | {_median(ratios):.3f} | {min(ratios):.3f} | "
                     f"{max(ratios):.3f} | {sum(x < 1 for x in ratios)} | "
                     f"{_median([v['denoise_ms'] for v in vals]):.0f} |")
    lines += ["", "## Each Monte-Carlo variant: its best setting", "",
              "| combination | variant | without: ms, error | best setting | with: ms, error | "
              "error ratio |", "|---|---:|---|---|---|---:|"]
    for r in rows:
        for v in r["variants"]:
            lines.append(f"| {r['combo']} | #{v['id']} | {v['ms']:.1f}, {v['error']:.4f} | "
                         f"{v.get('setting', v['h'])} | {v['dn_ms']:.1f}, {v['dn_error']:.4f} | "
                         f"{v['dn_error'] / v['error']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="bench/denoise_suite.py", description=__doc__.split("\n\n")[0])
    p.add_argument("suite", type=Path, help="the suite's OUT directory (read only)")
    p.add_argument("-o", "--output", type=Path, required=True, help="where the copies go")
    p.add_argument("--h", default="10,20,30,40", help="finest-level strengths (default: "
                   "10,20,30,40)")
    p.add_argument("--coarse", help="coarse-level strengths to try too (default: 10)")
    p.add_argument("--levels", help="pyramid levels to try (default: 3)")
    p.add_argument("--combo", action="append", default=[], help="only these combinations")
    p.add_argument("--summary", type=Path, help="write README.md and summary.json here")
    p.add_argument("--note", default="", help="a provenance line for the summary")
    args = p.parse_args(argv)
    if not args.suite.is_dir():
        p.error(f"{args.suite} is not a directory")
    for name, kind in (("h", float), ("coarse", float), ("levels", int)):
        text = getattr(args, name)
        try:
            if text is not None:
                [kind(v) for v in text.split(",")]
        except ValueError:
            p.error(f"--{name} '{text}': expected numbers like 10,20,30")
    flags = denoise_flags(args.h, args.coarse, args.levels)
    todo = [(c, d) for c, d in finished(args.suite) if uses_mc(d)
            and (not args.combo or c.name in args.combo)]
    if not todo:
        print("no finished combination uses Monte Carlo on its frontier")
        return 1
    (args.output / "logs").mkdir(parents=True, exist_ok=True)
    rows = []
    with (args.output / "denoise.jsonl").open("a") as log:
        for i, (combo, data) in enumerate(todo, 1):
            print(f"[{i}/{len(todo)}] {combo.name}", flush=True)
            after = run_one(args.suite, combo, data, args.output, flags, log)
            if after is not None:
                rows.append(compare(combo, data, after))
    if args.summary:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True).stdout.strip()
        prov = [f"Written by `bench/denoise_suite.py` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} "
                f"at commit {commit}, Python {platform.python_version()}, "
                f"{len(rows)} combination(s).", "",
                f"Command: `python bench/denoise_suite.py SUITE -o OUT --h {args.h}"
                f"{f' --coarse {args.coarse}' if args.coarse else ''}"
                f"{f' --levels {args.levels}' if args.levels else ''}"
                f"{''.join(' --combo ' + c for c in args.combo)} --summary {args.summary}`"]
        if args.note:
            prov += ["", args.note]
        args.summary.mkdir(parents=True, exist_ok=True)
        atomic_write(args.summary / "README.md", summary(rows, prov))
        atomic_write(args.summary / "summary.json", json.dumps(rows, indent=1) + "\n")
        print(f"wrote {args.summary / 'README.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
