"""`shd tune`: the genetic search with its baselines and report, with a progress bar."""
from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path

from tqdm import tqdm

from shd_backend_glsl import gl
from shd_lang.diagnostics import InputError
from shd_tuner.problem import TuningSet
from shd_tuner.remeasure import FrameSettings
from shd_tuner.tune import TuneConfig, tune

from . import denoise_args
from .errors import UsageError
from .render import parse_size


class BarUI:
    """One tqdm bar per search (generation, evaluations, best error, frontier size, ETA);
    notes are printed above the bar. Progress goes to stderr, so stdout stays for results.
    The rate and the ETA count only the variants evaluated in this run: a resumed search
    replays its archive in moments, and counting that would show thousands a second."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self.bar = None
        self.search = None

    def note(self, text: str) -> None:
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)
        else:
            print(text, file=sys.stderr, flush=True)

    def progress(self, p) -> None:
        if not self.enabled:
            return
        if self.search != p.search:
            self.close()
            self.search = p.search
            self.bar = tqdm(total=p.total, desc=f"{p.search:>4}", unit="variant",
                            file=sys.stderr, dynamic_ncols=True)
        self.bar.total = p.total  # grows in the extra generations a budget leaves room for
        self.bar.initial = min(p.evaluated - p.new, p.total)  # replayed, not evaluated now
        self.bar.n = min(p.evaluated, p.total)
        best = "—" if p.best_error is None else f"{p.best_error:.4f}"
        gen = (f"gen {p.generation + 1}/{p.generations}" if p.generation < p.generations
               else f"extra gen {p.generation + 1 - p.generations}")
        left = "" if p.seconds_left is None else \
            f", budget left {tqdm.format_interval(p.seconds_left)}"
        self.bar.set_postfix_str(f"{gen}, best error {best}, frontier {p.frontier_size}, "
                                 f"new {p.new}{left}", refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def cmd_tune(args) -> int:
    if not Path(args.file).is_file():
        what = "it is a directory" if Path(args.file).is_dir() else "no such file"
        raise InputError(f"cannot read '{args.file}': {what}")
    width, height = parse_size(args.size)
    if width * height > MAX_FRAME_PIXELS:
        raise UsageError(f"--size {width}x{height}: a tune renders every variant and a "
                         f"{args.truth_samples}-sample ground truth on 6 frames; frames above "
                         f"{MAX_FRAME_PIXELS} pixels (1920x1080) would take days")
    for name, (low, high) in LIMITS.items():
        value = getattr(args, name)
        if not low <= value <= high:
            raise UsageError(f"--{name.replace('_', '-')} must be from {low} to {high}, "
                             f"got {value}")
    if args.minutes is not None and not args.minutes > 0:
        raise UsageError("--minutes must be a positive number")
    if not 0.0 <= args.dorn_share < 1.0:
        raise UsageError("--dorn-share must be in [0, 1)")
    if not args.variant_timeout > 0:
        raise UsageError("--variant-timeout must be positive")
    memory = _variant_memory(args.variant_memory)
    denoise = tuple(denoise_args.settings(args.denoise, args.denoise_coarse,
                                          args.denoise_levels))
    threads = args.threads or os.cpu_count() or 1
    if args.time_on == "glsl":
        gl.context()  # GlUnavailable (what to install) before anything is tuned

    config = TuneConfig(
        shader=args.file, geometry=args.scene, parallax=args.parallax,
        population=args.population, generations=args.generations, seed=args.seed,
        minutes=args.minutes, dorn_share=args.dorn_share, dorn=not args.no_dorn,
        tuning=TuningSet(width, height, args.points, args.truth_samples),
        frames=FrameSettings(width, height, truth_samples=args.truth_samples,
                             repeats=args.repeats, threads=threads, time_on=args.time_on),
        executor=args.executor, workers=args.workers, variant_timeout=args.variant_timeout,
        variant_memory=memory,
        denoise=denoise, search=not args.no_search, debug_nan=args.debug_nan,
        time_on=args.time_on,
        command=" ".join(["shd", "tune", *map(shlex.quote, sys.argv[2:])]))
    ui = BarUI(enabled=not args.quiet)
    try:
        result = tune(config, Path(args.output), ui)
    finally:
        ui.close()
    h = result["headline"]
    ours = {r["id"]: r for r in result["ours"]}
    star = ours.get(h["ours_star"])
    plain = result["plain"]
    print(f"plain: {_ms(plain['frame_ms'])}, error {_e(plain['error'])}")
    if star:
        print(f"Ours*: ours #{star['id']}: {_ms(star['frame_ms'])} ({star['ratio']:.2f}x plain), "
              f"error {_e(star['error'])}")
    if args.debug_nan:
        traced = [r for r in [plain, *result["supersampling"], *result["ours"], *result["dorn"]]
                  if r.get("nan_trace")]
        for r in traced:
            first = (r["nan_trace"]["origins"] or [{}])[0]
            print(f"debug-nan: {r['label']}: {r['nan_trace']['bad']} pixels, first produced "
                  f"by {first.get('op')} at {first.get('at')} (mask: {r['nan_trace']['mask']})")
        if not traced:
            print("debug-nan: no re-measured variant on the frontier has NaN or infinite pixels")
    print(f"frontier: {len(result['ours'])} of ours, {len(result['dorn'])} Dorn; report: "
          f"{Path(args.output) / 'report.html'}")
    return 0


MAX_FRAME_PIXELS = 1920 * 1080
LIMITS = {"population": (4, 10_000), "generations": (1, 100_000), "points": (1, 1_000_000),
          "truth_samples": (1, 100_000), "repeats": (1, 1000)}


def _variant_memory(gib: float | None) -> int | None:
    """Bytes for --variant-memory (default: half the machine's memory; 0: no limit)."""
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if gib is None:
        return total // 2
    if not (gib >= 0 and gib < 1e6):
        raise UsageError(f"--variant-memory must be a number of GiB >= 0, got {gib:g}")
    if gib == 0:
        return None
    if gib < 0.5:
        raise UsageError(f"--variant-memory {gib:g}: a measuring process needs at least 0.5 GiB")
    return int(gib * 2**30)


def _ms(v) -> str:
    return "—" if v is None else f"{v:.2f} ms"


def _e(v) -> str:
    return "—" if v is None else f"{v:.4f}"
