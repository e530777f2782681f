"""`shd tune`: tune one shader in one scene, with its baselines, into a result directory.

Steps: build the scene program and its tuning set (points, ground truth, sampled-rho
constants); run the Dorn-only search (rules exact and dorn), then ours starting from its
frontier, on the executor within the wall-clock budget (both get their generations before
ours gets extra ones); re-measure both tuning frontiers, the plain shader and
supersampling with 2..32 samples on full frames at the held-out times; recompute the
frontiers on those values; write frontier.json, the schedules, images, the plot, the
rule-usage statistics and report.html.

A result directory is never overwritten: an existing one is resumed (the searches replay
against its archive and continue; measurements already made are reused), and only when it
was made for the same program and settings. A directory that is not a tune is refused.
"""
from __future__ import annotations

import importlib.util
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Protocol

from shd_backend_c import api as backend
from shd_backend_glsl.api import source as glsl_source
from shd_backend_glsl.gl import renderer as gl_renderer
from shd_backend_glsl.emit import FRAME_FLAVORS
from shd_lang import patterns
from shd_lang.binding import Binding
from shd_lang.diagnostics import InputError
from shd_lang.fileio import atomic_write
from shd_lang.nan_report import lines, summary
from shd_lang.scene import Scene, compile_scene
from shd_lang.variant import Choice, variant
from shd_render.denoise import DenoiseUnavailable, require_denoiser
from shd_render.frame import Frame, variant_seed
from shd_render.images import write_image
from shd_render.nan_debug import bad_pixels, trace_frame
from shd_render.truth import program_key

from .archive import Archive
from .crops import write_crops
from .dirlock import LOCK_NAME, locked
from .evaluate import CEvaluator
from .executors import executor_workers, make_executor
from .genome import family_counts, parse_genome
from .machine import machine
from .pareto import frontier, frontier_time_at
from .problem import Problem, TuningSet
from .remeasure import FrameHarness, FrameSettings
from .report import write_report
from .search import Progress, SearchConfig, run_in_budget

STATE_VERSION = 1
SS_COUNTS = (2, 4, 8, 16, 32)
TRUTH_MARGIN = 5  # a ground truth's own error must be at most 1/5 of the smallest error shown
# the two kinds of supersampling measured: frontier.json key -> (pattern, label suffix)
SS_KINDS = {"supersampling": (patterns.DEFAULT, ""),
            "paper_supersampling": ("random", " paper-style")}


@dataclass(frozen=True)
class TuneConfig:
    shader: str
    geometry: str = "plane"
    parallax: str = "none"
    population: int = 40
    generations: int = 20
    seed: int = 2
    minutes: float | None = None  # wall-clock budget of both searches; None: no limit
    dorn_share: float = 0.3  # of the budget, for the Dorn-only search
    dorn: bool = True
    tuning: TuningSet = field(default_factory=TuningSet)
    frames: FrameSettings = field(default_factory=FrameSettings)
    executor: str | None = None
    workers: int | None = None
    variant_timeout: float = 480.0
    variant_memory: int | None = None  # bytes a measuring process may take; None: no limit
    command: str = ""
    # denoiser settings (render/denoise.Setting): denoised copies of our Monte-Carlo frontier
    # variants are offered as extra candidates; () for none
    denoise: tuple = ()
    search: bool = True  # False: re-measure an existing tune's frontiers without searching
    debug_nan: bool = False  # trace re-measured variants with NaN/infinite pixels to a node
    time_on: str = "c"  # "glsl": time variants as GLSL draws (docs/tuning.md#timing-on-a-gpu)

    def identity(self, key: str) -> dict:
        """What must match for a directory to be resumed: what the archive's fitnesses and the
        search's replay depend on (the re-measurements are cached by their own settings)."""
        return json.loads(json.dumps(
            {"program": key, "geometry": self.geometry, "parallax": self.parallax,
             "seed": self.seed, "population": self.population,
             "tuning": asdict(self.tuning),
             **({"time_on": self.time_on} if self.time_on != "c" else {})}))


class UI(Protocol):
    def note(self, text: str) -> None: ...
    def progress(self, p: Progress) -> None: ...
    def close(self) -> None: ...  # a search ended


class QuietUI:
    def note(self, text: str) -> None:
        pass

    def progress(self, p: Progress) -> None:
        pass

    def close(self) -> None:
        pass


def _check_dir(out: Path, identity: dict) -> dict:
    """The directory's state (new or resumed); refuses foreign or mismatched directories.
    Nothing is written: the caller makes the directory once the tune starts."""
    state_path = out / "tune.json"
    if state_path.exists():
        try:
            state = json.loads(state_path.read_text())
        except ValueError:
            raise InputError(f"'{state_path}' is damaged (not JSON); not touching '{out}'") \
                from None
        old = state.get("identity", {})
        if state.get("version") != STATE_VERSION:
            raise InputError(f"'{out}' was written by another version of shd tune; use a new -o")
        diff = sorted(k for k in set(old) | set(identity) if old.get(k) != identity.get(k))
        if diff:
            what = "of another program (the shader, scene or stdlib changed)" \
                if "program" in diff else "with different " + ", ".join(diff)
            raise InputError(f"'{out}' holds a tune {what}; resume it with the same settings "
                             "or use a new -o DIRECTORY")
        return state
    if out.exists() and (not out.is_dir() or any(p.name != LOCK_NAME for p in out.iterdir())):
        raise InputError(f"'{out}' exists and is not a shd tune directory; not touching it "
                         "(choose a new -o DIRECTORY)")
    return {"version": STATE_VERSION, "identity": identity, "sessions": []}


def _write_json(path: Path, data) -> None:
    atomic_write(path, json.dumps(data, indent=1, sort_keys=True, allow_nan=False) + "\n")


def _require_report_tools() -> None:
    """Fail before hours of tuning, not after, when the report cannot be written."""
    for module, why, extra in (("matplotlib", "draws its time–error plot with matplotlib", "plot"),
                               ("OpenImageIO", "writes its images with OpenImageIO", "images")):
        if importlib.util.find_spec(module) is None:
            raise InputError(f"shd tune {why}: pip install 'shd-smooth[{extra}]'")


def tune(config: TuneConfig, out: Path, ui: UI = QuietUI()) -> dict:
    _require_report_tools()
    if config.minutes is not None and not config.minutes > 0:
        raise InputError("--minutes must be a positive number")
    out = Path(out)
    dag, binding = compile_scene(config.shader, Scene(config.geometry, config.parallax))
    key = program_key(dag)
    state = _check_dir(out, config.identity(key))
    if not config.search and not state["sessions"]:
        raise InputError(f"--no-search re-measures an existing tune, and {out} holds none yet")
    if config.denoise:
        try:
            require_denoiser()
        except DenoiseUnavailable as exc:
            raise InputError(f"shd tune --denoise: {exc}") from None
    with make_executor(config.executor, config.workers) as ex, locked(out):
        # read again under the lock: a tune that ran meanwhile may have added a session
        state = _check_dir(out, config.identity(key))
        outcomes, problem, archive, searches, evaluator = _search(
            config, out, dag, binding, key, state, ex, ui)
        ui.note("re-measuring the frontiers and the baselines on full frames")
        result = _remeasure(config, out, problem, archive, searches, ui)
        result["crops"] = _crops(out, result)
        result["search"] = _search_stats(state, archive, outcomes, searches)
        result["evaluation"] = evaluator.stats()
        result["version"] = STATE_VERSION
        result["command"] = config.command
        _write_json(out / "frontier.json", result)
        report = write_report(out)
    ui.note(f"report: {report}")
    return result


def _search(config: TuneConfig, out: Path, dag, binding: Binding, key: str, state: dict, ex,
            ui: UI):
    resumed = bool(state["sessions"])
    session = {"started": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "command": config.command,
               "wall_seconds": {}, "new": {}}
    state["sessions"].append(session)
    _write_json(out / "tune.json", state)
    ui.note(("resuming" if resumed else "tuning") + f" {config.shader} on {config.geometry}/"
            f"{config.parallax}: program {key}, results in {out}")
    ui.note(f"tuning set: {config.tuning.points} points, ground truth of "
            f"{config.tuning.truth_samples} samples each")
    problem = Problem.build(dag, binding, config.tuning)
    ui.note(f"  {len(problem.space)} approximable nodes; ground truth "
            + ("from the cache" if problem.truth_cached else f"in {problem.truth_seconds:.1f} s"))
    archive = Archive(out / "archive.jsonl")
    for w in archive.warnings:
        ui.note("warning: " + w)
    # The Dorn-only search runs first; ours then starts from its frontier (our rules include
    # Dorn's), so what the baseline found is where our search begins, not what it must
    # rediscover. Both get their generations before ours gets more (search.run_in_budget).
    budget = config.minutes * 60.0 if config.minutes is not None else None
    searches = [SearchConfig("ours", population=config.population,
                             generations=config.generations, seed=config.seed)]
    if config.dorn:
        searches.insert(0, SearchConfig("dorn", families=("exact", "dorn"), rhos=("zero",),
                                        population=config.population,
                                        generations=config.generations, seed=config.seed))
    evaluator = CEvaluator(problem, ex, timeout=config.variant_timeout,
                           memory=config.variant_memory, time_on=config.time_on)
    for r in archive.records:  # one program is evaluated once, across sessions too
        if r.fitness.program:
            evaluator.known.setdefault(r.fitness.program, r.fitness)
            if r.fitness.ok and not r.fitness.estimated and r.fitness.work:
                evaluator.model.observe(r.fitness.work, r.fitness.time * 1e-6)
    ui.note(f"searching on {executor_workers(ex)} worker(s)"
            + (f", {config.minutes:g} min budget" if budget else ""))

    def done(sc: SearchConfig, oc, again: bool, seconds: float, share: float) -> None:
        ui.close()
        extra = max(0, oc.generations_done - sc.generations)
        ui.note(f"{sc.name}{' (continued)' if again else ''}: {oc.generations_done} "
                "generation(s)" + (f" ({sc.generations} + {extra} extra)" if extra else "")
                + f", {oc.evaluated} variants ({oc.new} new)"
                + ("" if oc.complete else ", not searched (--no-search)"
                   if not config.search else ", stopped at its share of the budget"
                   if share < 1.0 else ", stopped by the time budget")
                + (f"; built and timed {evaluator.measured}, screened {evaluator.screened} "
                   "so far" if config.search else ""))
        session["wall_seconds"][sc.name] = session["wall_seconds"].get(sc.name, 0.0) + seconds
        session["new"][sc.name] = oc.new
        _write_json(out / "tune.json", state)

    outcomes = run_in_budget(
        problem.space, searches, evaluator, archive, budget if config.search else 0.0,
        config.dorn_share if config.dorn else 1.0, progress=ui.progress, done=done,
        seeds=lambda: [parse_genome(r.genome) for r in archive.frontier("dorn")]
        if config.dorn else [])
    return outcomes, problem, archive, searches, evaluator


def _crops(out: Path, result: dict) -> dict | None:
    """The report's zoomed crops: plain, Ours*, SS* (of about Ours*'s time), ground truth."""
    h = result["headline"]
    star = next((r for r in result["ours"] if r["id"] == h["ours_star"]), None)
    ss = next((r for r in result["supersampling"] if r["samples"] == h["ss_star"]), None)
    truth = next(iter(result["truth_images"].values()))
    return write_crops(out, truth, {"plain": result["plain"], "ours_star": star, "ss_star": ss})


def _search_stats(state: dict, archive: Archive, outcomes: dict,
                  searches: list[SearchConfig]) -> dict:
    stats = {}
    configs = {sc.name: sc for sc in searches}
    for name, oc in outcomes.items():
        recs = archive.of(name)
        wall = sum(s["wall_seconds"].get(name, 0.0) for s in state["sessions"])
        new = sum(s["new"].get(name, 0) for s in state["sessions"])
        stats[name] = {"evaluated": len(recs),
                       "unique": len({r.fitness.program for r in recs if r.fitness.program}),
                       "timed": len({r.fitness.program for r in recs if r.fitness.program
                                     and r.fitness.ok and not r.fitness.estimated}),
                       "estimated": sum(1 for r in recs if r.fitness.estimated),
                       "failures": sum(1 for r in recs if not r.fitness.ok),
                       "generations": oc.generations_done, "complete": oc.complete,
                       "population": configs[name].population,
                       "configured_generations": configs[name].generations,
                       "wall_seconds": wall,
                       "per_minute": new / (wall / 60.0) if wall > 0 else None}
    return stats


def _write_glsl(v, glsl_dir: Path, stem: str) -> dict[str, str]:
    """The variant in every GLSL flavor (docs/backend_glsl.md), by flavor: paths relative to
    the tune's directory. The Shadertoy one fits the scene's view to the canvas."""
    view = (Frame().width, Frame().height)
    out = {}
    for flavor in FRAME_FLAVORS:
        atomic_write(glsl_dir / f"{stem}.{flavor}.glsl",
                     glsl_source(v, flavor, view if flavor == "shadertoy" else None))
        out[flavor] = f"glsl/{stem}.{flavor}.glsl"
    return out


def _remeasure(config: TuneConfig, out: Path, problem: Problem, archive: Archive,
               searches: list[SearchConfig], ui: UI) -> dict:
    s = config.frames
    dag, binding = problem.dag, problem.binding
    images = out / "images"
    sched_dir = out / "schedules"
    c_dir = out / "c"
    glsl_dir = out / "glsl"
    for d in (images, sched_dir, c_dir, glsl_dir):
        d.mkdir(exist_ok=True)
    failures = [{"search": r.search, "id": r.id, "reason": r.fitness.reason, "genome": r.genome}
                for r in archive.records if not r.fitness.ok]
    with backend.MeasurePool(timeout=config.variant_timeout,
                             memory_limit=config.variant_memory) as pool:
        h = FrameHarness(dag, binding, s, pool, out / "measured.jsonl", config.variant_timeout,
                         ui.note)
        truth = h.truth(s.time_frame, s.paths[0])
        write_image(images / f"truth-t{s.time_frame:g}.png", truth)
        for t in s.times:  # all ground truths first: each can take minutes, show it up front
            for p in s.paths:
                h.truth(t, p)

        tuning_fronts = {sc.name: archive.frontier(sc.name) for sc in searches}
        with_mc = [r for r in tuning_fronts.get("ours", [])
                   if family_counts(parse_genome(r.genome), problem.space)[0].get("mc")]
        total = (1 + len(SS_KINDS) * len(SS_COUNTS) + sum(map(len, tuning_fronts.values()))
                 + (len(with_mc) if config.denoise else 0))
        count = iter(range(1, total + 1))

        timed: list[tuple[dict, object]] = []  # (row, variant): timed side by side at the end

        def measured(label: str, slug: str, v, **fields) -> dict:
            ui.note(f"  [{next(count)}/{total}] {label}")
            png = images / f"{slug}.png"
            m, image = h.measure(v, need_image=not png.exists())
            row = {"label": label, **m.to_json(), "image": None, **fields}
            if m.ok:
                timed.append((row, v))
            if image is not None:
                write_image(png, image)
            if m.ok:
                row["image"] = f"images/{slug}.png"
                if config.debug_nan and m.nan:
                    row["nan_trace"] = _trace_nan(h, v, dag, images / f"{slug}-nan.png",
                                                  label, ui)
            else:
                failures.append({"search": "re-measure", "id": None, "reason": m.reason,
                                 "genome": label})
            return row

        v_plain = variant(dag, binding)
        plain = measured("plain", "plain", v_plain, glsl=_write_glsl(v_plain, glsl_dir, "plain"))
        ss = {kind: [] for kind in SS_KINDS}
        main_frame = s.frame(s.time_frame, s.paths[0])
        for kind, (pattern, suffix) in SS_KINDS.items():
            for n in SS_COUNTS:
                choice = Choice.supersample(n, pattern)
                v = variant(dag, binding, choice, variant_seed(choice, main_frame))
                glsl = {} if pattern == "random" else _write_glsl(v, glsl_dir, f"ss{n}-{pattern}")
                ss[kind].append(measured(f"SS{n}{suffix}", f"ss{n}-{pattern}", v, samples=n,
                                         pattern=pattern, glsl=glsl))
        fronts = {}
        programs = {}
        for name, front in tuning_fronts.items():
            rows = []
            for r in front:
                rid = r.id
                genome = parse_genome(r.genome)
                schedule = problem.schedule(genome)
                atomic_write(sched_dir / f"{name}-{rid}.json", schedule.dumps() + "\n")
                v = variant(dag, binding, Choice.smooth(schedule))
                atomic_write(c_dir / f"{name}-{rid}.c", backend.standalone(backend.source(v)))
                glsl = _write_glsl(v, glsl_dir, f"{name}-{rid}")
                programs[(name, rid)] = v
                fams, rhos = family_counts(genome, problem.space)
                rows.append(measured(f"{name} #{rid}", f"{name}-{rid}", v, id=rid,
                                     schedule=f"schedules/{name}-{rid}.json",
                                     c=f"c/{name}-{rid}.c", glsl=glsl,
                                     tuning={"time_us": r.fitness.time, "error": r.fitness.error},
                                     genes=fams, rho=rhos))
            fronts[name] = rows
        denoised = []
        for row in [r for r in fronts.get("ours", []) if config.denoise and r["ok"]
                    and r["genes"].get("mc")]:
            ui.note(f"  [{next(count)}/{total}] {row['label']} + denoise "
                    f"({len(config.denoise)} setting{'s' * (len(config.denoise) != 1)})")
            pngs = {st: images / f"ours-{row['id']}-{st.slug()}.png" for st in config.denoise}
            results = h.measure_denoised(programs[("ours", row["id"])], list(config.denoise),
                                         need_image=lambda st: not pngs[st].exists())
            for st, (m, dn_ms, image) in zip(config.denoise, results):
                if image is not None:
                    write_image(pngs[st], image)
                if not m.ok:
                    failures.append({"search": "denoise", "id": row["id"], "reason": m.reason,
                                     "genome": pngs[st].stem})
                    continue
                denoised.append({**row, **m.to_json(),
                                 "label": f"{row['label']} + denoise {st.label()}",
                                 "id": f"{row['id']}+{st.slug()}", "base_id": row["id"],
                                 "denoise": {**st.to_json(), "ms": dn_ms},
                                 "image": f"images/{pngs[st].name}"})
        ui.note(f"timing {len(timed)} variants side by side ({s.repeats} rounds, 1 and "
                f"{s.threads} threads)")
        for (row, _), t in zip(timed, h.time([v for _, v in timed])):
            if isinstance(t, str):
                row.update(ok=False, reason=t)
                failures.append({"search": "re-measure", "id": row.get("id"), "reason": t,
                                 "genome": row["label"]})
                continue
            row.update(t)
        for row in denoised:
            base_row = next(b for b in fronts["ours"] if b["id"] == row["base_id"])
            for k in ("frame_ms", "frame_ms_threads"):
                row[k] = base_row[k] + row["denoise"]["ms"] if base_row[k] is not None else None
        sizes = {k: len(v) for k, v in fronts.items()}
        if denoised:
            fronts["ours"] = fronts["ours"] + denoised
    base = plain["frame_ms"]
    every = [plain, *ss["supersampling"], *ss["paper_supersampling"], *fronts.get("ours", []),
             *fronts.get("dorn", [])]
    for row in every:
        row["ratio"] = row["frame_ms"] / base if row["frame_ms"] and base else None
    truth_rmse = {f"p{p} t{t:g}": v for (t, p), v in sorted(h.truth_rmse.items())}
    smallest = min((r["error"] for r in every if r["ok"] and r["error"] is not None),
                   default=None)
    worst = max(truth_rmse.values(), default=None)
    if worst is not None and smallest is not None and worst > smallest / TRUTH_MARGIN:
        ui.note(f"warning: the ground truth's own error ({worst:.2g}) is more than 1/"
                f"{TRUTH_MARGIN} of the smallest error reported ({smallest:.2g}); errors that "
                f"small are not resolved: use more --truth-samples (now {s.truth_samples})")
    final = {name: _final_frontier(rows) for name, rows in fronts.items()}
    return {"shader": config.shader,
            "scene": {"geometry": config.geometry, "parallax": config.parallax},
            "frame": {"width": s.width, "height": s.height, "times": list(s.times),
                      "time_frame": s.time_frame, "paths": list(s.paths),
                      "truth_samples": s.truth_samples, "repeats": s.repeats,
                      "truth_pattern": patterns.DEFAULT, "truth_rmse": truth_rmse,
                      "smallest_error": smallest,
                      "truth_resolves": None if worst is None or smallest is None
                      else worst <= smallest / TRUTH_MARGIN},
            "tuning_set": {"points": config.tuning.points,
                           "truth_samples": config.tuning.truth_samples,
                           "truth_rmse": problem.truth_rmse,
                           "approximable_nodes": len(problem.space)},
            "machine": machine(), "threads": s.threads, "time_on": config.time_on,
            **({"gl_renderer": gl_renderer()} if config.time_on == "glsl" else {}),
            "truth_images": {f"{s.time_frame:g}": f"images/truth-t{s.time_frame:g}.png"},
            "plain": plain, **ss,
            "ours": final.get("ours", []), "dorn": final.get("dorn", []),
            "tuning_frontier_sizes": sizes,
            "denoised": [{"id": r["id"], "base_id": r["base_id"], "h": r["denoise"]["h"],
                          "h_coarse": r["denoise"]["h_coarse"],
                          "levels": r["denoise"]["levels"], "denoise_ms": r["denoise"]["ms"], "frame_ms": r["frame_ms"],
                          "error": r["error"], "ratio": r.get("ratio"),
                          "base_frame_ms": next(b["frame_ms"] for b in fronts["ours"]
                                                if b["id"] == r["base_id"]),
                          "base_error": next(b["error"] for b in fronts["ours"]
                                             if b["id"] == r["base_id"])}
                         for r in fronts.get("ours", []) if "denoise" in r],
            "failures": failures,
            "headline": headline(final.get("ours", []), final.get("dorn", []),
                                 ss["supersampling"], ss["paper_supersampling"])}


def _trace_nan(harness: FrameHarness, v, source, mask_path: Path, label: str,
               ui: UI) -> dict | None:
    """--debug-nan: the first held-out frame of the variant with NaN or infinite pixels,
    traced to the nodes that produced them; its mask is written beside the image."""
    s = harness.s
    for path in s.paths:
        for time in (s.time_frame, *[t for t in s.times if t != s.time_frame]):
            image = harness.frame_image(v, time, path)
            if image is None or not len(bad_pixels(image)):
                continue
            ft = trace_frame(v.dag, s.frame(time, path), image)
            write_image(mask_path, ft.mask())
            ui.note(f"  {label}: frame t = {time:g}, path {path}")
            for line in lines(ft.trace, ft.total, "pixels", ft.where, ft.backend_only, source):
                ui.note(f"    {line}")
            return {"time": time, "path": path, "mask": f"images/{mask_path.name}",
                    **summary(ft.trace, "pixels", ft.backend_only, source)}
    return None


def _final_frontier(rows: list[dict]) -> list[dict]:
    """The frontier recomputed on the re-measured (frame time, mean error)."""
    ok = [r for r in rows if r["ok"] and r["frame_ms"] is not None and r["error"] is not None]
    keep = set(frontier([(r["frame_ms"], r["error"], r["id"]) for r in ok]))
    return sorted((r for r in ok if r["id"] in keep), key=lambda r: r["frame_ms"])


def headline(ours: list[dict], dorn: list[dict], ss: list[dict],
             paper_ss: list[dict] = ()) -> dict:
    """docs/benchmark.md#frontiers-and-headline-rows: Ours*, Dorn*, SS* and the matched-error speed-ups.
    `speedups[N]`: at the error E of the pattern's SS_N, the time of the supersampling
    frontier at E (the faster kind of supersampling there, each curve interpolated log-log:
    pareto.frontier_time_at) over the time of the fastest of ours with error at most E.
    `paper_speedups[N]`: paper-style (random) SS_N's time over ours at its error."""
    out = {"ours_star": None, "dorn_star": None, "ss_star": None,
           "speedups": {str(r["samples"]): None for r in ss},
           "paper_speedups": {str(r["samples"]): None for r in paper_ss}}
    curves = [[(r["frame_ms"], r["error"], r["samples"]) for r in rows if r["ok"]
               and r["frame_ms"] is not None and r["error"] is not None]
              for rows in (ss, paper_ss)]
    if ours:
        low = min(r["error"] for r in ours)
        star = min((r for r in ours if r["error"] <= 1.25 * low), key=lambda r: r["frame_ms"])
        out["ours_star"] = star["id"]
        timed = [r for r in ss if r["ok"] and r["frame_ms"] is not None]
        if timed:
            out["ss_star"] = min(timed, key=lambda r: abs(r["frame_ms"] - star["frame_ms"]))[
                "samples"]
    if dorn:
        out["dorn_star"] = min(dorn, key=lambda r: r["error"])["id"]

    def ours_at(error: float) -> float | None:
        good = [o["frame_ms"] for o in ours if o["error"] <= error]
        return min(good) if good else None

    for key, rows in (("speedups", ss), ("paper_speedups", paper_ss)):
        for r in rows:
            if not r["ok"] or r["error"] is None or ours_at(r["error"]) is None:
                continue
            base = r["frame_ms"] if key == "paper_speedups" else \
                frontier_time_at(r["error"], curves)[0]
            out[key][str(r["samples"])] = base / ours_at(r["error"])
    return out
