"""Geometry transfer: schedules tuned on one geometry, measured on the others (the paper's
transfer experiment).

    .venv/bin/python bench/suite_transfer.py out/suite
    .venv/bin/python bench/suite_transfer.py out/suite --from plane --to sphere saddle --members 3

For every finished combination A in OUT (bench/suite.py's result directories) and every other
geometry B whose combination with the same shader and parallax is also finished, A's Ours* and
Dorn* (frontier.json's headline ids) and, with --members K, K evenly spaced other members of
each of A's two frontiers are mapped onto B's program, lowered there with B's tuning problem
(its sigmas and sampled-rho table, from B's own tuning set: the ground truth comes from the
cache B's tune filled) and measured on B's frames with B's frame settings, exactly like B's
own frontier was (frame time single-threaded at t = time_frame, error the mean over path 1's
held-out times, path 2 the transfer error). Results go to OUT/transfer/A-SLUG--to-B.json; the
measurements are cached in OUT/transfer/measured-B-SLUG.jsonl, so a rerun measures nothing.

Mapping a genome between programs. Node ids are structural hashes, so they differ between
geometries (the shader's nodes depend on other uv expressions). Genes are matched by where
their node comes from instead: each approximable node, in GeneSpace order, gets the key
(source file, line, column, op, occurrence), where the file is relative to the stdlib or the
repository (the scene driver `<scene GEOMETRY/PARALLAX>`, whose text is the same for every
geometry, is one file `<scene>`) and the occurrence counts earlier nodes with the same
location and op (lanes of a vector expression, inlined calls, unrolled loops). A target node
whose key exists in the source takes that source gene, re-canonicalised for the target node
(GeneSpace.canonical). Every other target node (the target geometry's own nodes, and nodes
that are constant on the source geometry) takes the gene the source genome used most on its
own unmatched nodes — what the source schedule did with its own geometry — or, when every
source node matched, its most common gene overall. The coverage
is matched genes / target genes; nodes without a source span never match.
"""
from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from suite_common import GEOMETRIES, ROOT, Combo, finished  # noqa: E402
from suite_metrics import best_at_time, frontier_star  # noqa: E402

from shd_backend_c.api import MeasurePool  # noqa: E402
from shd_lang.binding import Binding  # noqa: E402
from shd_lang.dag import Dag  # noqa: E402
from shd_lang.diagnostics import ShdError  # noqa: E402
from shd_lang.fileio import atomic_write  # noqa: E402
from shd_lang.loader import STDLIB  # noqa: E402
from shd_lang.scene import Scene, compile_scene  # noqa: E402
from shd_lang.variant import Choice, variant  # noqa: E402
from shd_render.truth import program_key  # noqa: E402
from shd_tuner.genome import (FAMILIES, Gene, GeneSpace, Genome, genome_key,  # noqa: E402
                              parse_genome)
from shd_tuner.machine import machine  # noqa: E402
from shd_tuner.problem import Problem, TuningSet  # noqa: E402
from shd_tuner.remeasure import FrameHarness, FrameSettings  # noqa: E402

PROG = "bench/suite_transfer.py"
TIMEOUT = 480.0  # seconds per measurement, shd tune's default --variant-timeout


class TransferError(Exception):
    """A problem with OUT or the arguments: reported in one line, exit status 2."""


# --- mapping genes between two programs by source location --------------------------------

def file_key(name: str) -> str:
    """A source file as the same string in every program and on every checkout."""
    if name.startswith("<scene "):
        return "<scene>"
    path = Path(name).resolve()
    for base, prefix in ((STDLIB, "stdlib/"), (ROOT, "")):
        if path.is_relative_to(base):
            return prefix + path.relative_to(base).as_posix()
    return path.as_posix()


def location_keys(dag: Dag, space: GeneSpace) -> list[tuple | None]:
    """(file, line, col, op, occurrence) of each gene's node, in GeneSpace order; None for a
    node without a span."""
    seen: Counter = Counter()
    keys: list[tuple | None] = []
    for nid, op in zip(space.nodes, space.ops):
        span = dag.spans.get(nid)
        if span is None:
            keys.append(None)
            continue
        where = (file_key(span.file), span.line, span.col, op)
        keys.append((*where, seen[where]))
        seen[where] += 1
    return keys


def default_gene(genome: Genome, own: list[int] | None = None) -> Gene:
    """What unmatched target nodes take: the gene the source genome used most on its own
    nodes that have no counterpart in the target (`own`: the source geometry's nodes, what
    the source did with its geometry), or on all its nodes when there are none; ties go to
    the earlier family in FAMILIES, then the first seen."""
    pool = [genome[i] for i in own] if own else list(genome)
    if not pool:
        return Gene("exact")
    counts = Counter(pool)
    return max(counts, key=lambda g: (counts[g], -FAMILIES.index(g.family)))  # ties: first


@dataclass(frozen=True)
class GeneMap:
    """For each gene of the target program, the source gene it takes (None: unmatched)."""

    source_index: tuple[int | None, ...]
    files: tuple[str | None, ...]  # each target gene's file key, for the coverage by file
    source_len: int
    target: GeneSpace

    @staticmethod
    def between(src_dag: Dag, src_space: GeneSpace, dst_dag: Dag,
                dst_space: GeneSpace) -> "GeneMap":
        where = {k: i for i, k in enumerate(location_keys(src_dag, src_space)) if k is not None}
        keys = location_keys(dst_dag, dst_space)
        return GeneMap(tuple(None if k is None else where.get(k) for k in keys),
                       tuple(None if k is None else k[0] for k in keys), len(src_space), dst_space)

    @property
    def matched(self) -> int:
        return sum(i is not None for i in self.source_index)

    def coverage(self) -> dict:
        by_file: dict[str, list[int]] = {}
        for f, i in zip(self.files, self.source_index):
            counts = by_file.setdefault(f or "<no span>", [0, 0])
            counts[0] += i is not None
            counts[1] += 1
        n = len(self.source_index)
        return {"matched": self.matched, "genes": n, "value": self.matched / n if n else 0.0,
                "by_file": dict(sorted(by_file.items()))}

    def apply(self, genome: Genome) -> tuple[Genome, Gene]:
        """The target genome, and the gene the unmatched nodes took."""
        if len(genome) != self.source_len:
            raise ValueError(f"genome has {len(genome)} genes, the source program "
                             f"{self.source_len}")
        used = set(i for i in self.source_index if i is not None)
        fill = default_gene(genome, [i for i in range(len(genome)) if i not in used])
        return tuple(self.target.canonical(j, fill if i is None else genome[i])
                     for j, i in enumerate(self.source_index)), fill


# --- the combinations: programs, frontiers, genomes, frame settings -------------------------

@dataclass
class Tuned:
    """One finished combination and its program as compiled now."""

    combo: Combo
    dir: Path
    data: dict
    dag: Dag
    binding: Binding
    space: GeneSpace
    identity: dict = field(default_factory=dict)  # tune.json's identity, when present


def load_tuned(out: Path, combo: Combo, data: dict) -> Tuned:
    d = out / combo.slug
    dag, binding = compile_scene(combo.source, Scene(combo.geometry, combo.parallax))
    state = d / "tune.json"
    identity = json.loads(state.read_text()).get("identity", {}) if state.is_file() else {}
    if identity.get("program") not in (None, program_key(dag)):
        raise TransferError(f"{d} was tuned on another version of {combo.name}'s program (the "
                            "shader, scene or stdlib changed since); its schedules do not apply")
    return Tuned(combo, d, data, dag, binding, GeneSpace.of(dag, binding), identity)


def archive_genomes(d: Path) -> dict[tuple[str, int], str]:
    """(search, id) -> genome text, read without touching the file (a finished tune's
    archive has no torn line; a bad line is skipped)."""
    out = {}
    path = d / "archive.jsonl"
    for line in path.read_text().splitlines() if path.is_file() else []:
        try:
            rec = json.loads(line)
            out[(rec["search"], int(rec["id"]))] = rec["genome"]
        except (ValueError, KeyError, TypeError):
            continue
    return out


def evenly_spaced(rows: list[dict], k: int) -> list[dict]:
    """k rows spread over `rows` from the first to the last (the middle one for k = 1)."""
    if k <= 0 or not rows:
        return []
    if k >= len(rows):
        return list(rows)
    if k == 1:
        return [rows[len(rows) // 2]]
    return [rows[round(i * (len(rows) - 1) / (k - 1))] for i in range(k)]


@dataclass(frozen=True)
class Pick:
    label: str  # "Ours* #412", "dorn #7"
    search: str
    row: dict  # the source frontier's row


def picks(data: dict, members: int) -> list[Pick]:
    """A's Ours* and Dorn*, then `members` evenly spaced other members of each frontier."""
    out = []
    for search, name in (("ours", "Ours*"), ("dorn", "Dorn*")):
        s = frontier_star(data, search)
        if s is not None:
            out.append(Pick(f"{name} #{s['id']}", search, s))
    for search in ("ours", "dorn"):
        s = frontier_star(data, search)
        others = [r for r in data.get(search, []) if s is None or r["id"] != s["id"]]
        out += [Pick(f"{search} #{r['id']}", search, r) for r in evenly_spaced(others, members)]
    return out


def frame_settings(tuned: Tuned):
    """B's FrameSettings as its tune built them (cli/tune.py): frontier.json's frame and
    threads; the repeats from the frame when recorded there, else from the settings in the
    keys of B's measured.jsonl, else shd tune's default."""
    f, threads = tuned.data["frame"], tuned.data["threads"]
    base = [f["width"], f["height"], list(f["times"]), f["time_frame"], list(f["paths"]),
            f["truth_samples"]]
    repeats = f.get("repeats") or _cached_repeats(tuned.dir / "measured.jsonl", base, threads)
    return FrameSettings(f["width"], f["height"], tuple(f["times"]), f["time_frame"],
                         tuple(f["paths"]), f["truth_samples"],
                         repeats or FrameSettings.repeats, threads)


def _cached_repeats(path: Path, base: list, threads: int) -> int | None:
    for line in path.read_text().splitlines() if path.is_file() else []:
        try:
            s = json.loads(json.loads(line)["key"].split("|", 1)[1])
        except (ValueError, KeyError, IndexError, TypeError):
            continue
        if len(s) == 8 and s[:6] == base and s[7] == threads:
            return int(s[6])
    return None


def tuning_set(tuned: Tuned):
    """B's TuningSet: tune.json records all of it; else what shd tune builds from frontier.json."""
    if "tuning" in tuned.identity:
        return TuningSet(**tuned.identity["tuning"])
    t, f = tuned.data["tuning_set"], tuned.data["frame"]
    return TuningSet(f["width"], f["height"], t["points"], t["truth_samples"])


# --- planning and measuring ---------------------------------------------------------------

@dataclass
class Pair:
    source: Tuned
    target: Tuned
    gene_map: GeneMap
    picks: list[Pick]
    genomes: dict[tuple[str, int], str]

    @property
    def filename(self) -> str:
        return f"{self.source.combo.slug}--to-{self.target.combo.geometry}.json"


def plan(out: Path, sources: list[str] | None, targets: list[str] | None,
         members: int) -> list[Pair]:
    done = finished(out)
    by_combo = {c: d for c, d in done}
    loaded: dict[Combo, Tuned] = {}

    def get(c: Combo) -> Tuned:
        if c not in loaded:
            loaded[c] = load_tuned(out, c, by_combo[c])
        return loaded[c]

    pairs = []
    for a, data in done:
        if sources and a.geometry not in sources:
            continue
        for geometry in GEOMETRIES:
            b = Combo(a.shader, a.parallax, geometry)
            if geometry == a.geometry or b not in by_combo or (targets and geometry not in targets):
                continue
            chosen = picks(data, members)
            if not chosen:
                warn(f"{a.name} has no Ours* or Dorn* to transfer; skipped")
                continue
            src, dst = get(a), get(b)
            pairs.append(Pair(src, dst, GeneMap.between(src.dag, src.space, dst.dag, dst.space),
                              chosen, archive_genomes(src.dir)))
    if not pairs:
        what = f"{len(done)} finished combination(s)" if done else "no finished combination"
        raise TransferError(f"nothing to transfer: {out} has {what} and no two of them share a "
                            "shader and parallax on different geometries"
                            + (" (with the --from/--to given)" if sources or targets else ""))
    return pairs


@dataclass
class Bench:
    """B's measuring side: its tuning problem, frame settings and harness, built once."""

    problem: object
    harness: object


def open_bench(tuned: Tuned, out: Path, pool) -> Bench:
    problem = Problem.build(tuned.dag, tuned.binding, tuning_set(tuned))
    if not problem.truth_cached:
        warn(f"{tuned.combo.name}: the tuning-set ground truth was not in the cache; computed it "
             f"in {problem.truth_seconds:.1f} s")
    cache = out / "transfer" / f"measured-{tuned.combo.slug}.jsonl"
    harness = FrameHarness(tuned.dag, tuned.binding, frame_settings(tuned), pool, cache,
                           TIMEOUT, lambda s: None)
    return Bench(problem, harness)


def brief(row: dict | None) -> dict | None:
    return None if row is None else {"id": row["id"], "frame_ms": row["frame_ms"],
                                     "error": row["error"]}


def transfer_one(pair: Pair, pick: Pick, bench: Bench) -> dict:
    row = {"label": pick.label, "search": pick.search, "source_id": pick.row["id"],
           "source": {"frame_ms": pick.row.get("frame_ms"), "error": pick.row.get("error")}}
    text = pair.genomes.get((pick.search, pick.row["id"]))
    if text is None:
        return {**row, "ok": False, "reason": f"{pick.search} #{pick.row['id']} is not in "
                f"{pair.source.dir / 'archive.jsonl'}", "frame_ms": None, "error": None}
    try:
        genome, fill = pair.gene_map.apply(parse_genome(text))
    except ValueError as e:
        return {**row, "ok": False, "reason": str(e), "frame_ms": None, "error": None}
    p = bench.problem
    v = variant(pair.target.dag, pair.target.binding, Choice.smooth(p.schedule(genome)))
    m, _ = bench.harness.measure(v, need_image=False)
    row.update(m.to_json())
    if m.ok:  # timed side by side with the target's plain shader, for the ratio
        plain = variant(pair.target.dag, pair.target.binding)
        timed, plain_timed = bench.harness.time([v, plain])
        if isinstance(timed, str):
            row.update(ok=False, reason=timed)
        else:
            row.update(timed)
            if not isinstance(plain_timed, str):
                row["plain_frame_ms"] = plain_timed["frame_ms"]
    frame_ms, plain_ms = row["frame_ms"], row.get("plain_frame_ms")
    row["ratio"] = frame_ms / plain_ms if frame_ms and plain_ms else None
    row["default_gene"] = str(fill)
    row["genome"] = genome_key(genome)
    data = pair.target.data
    best = best_at_time(data["ours"], frame_ms) if frame_ms else None
    row["native_best_error_at_time"] = None if best is None else best["error"]
    row["native_best_id_at_time"] = None if best is None else best["id"]
    row["native_ours_star"] = brief(frontier_star(data, "ours"))
    row["native_dorn_star"] = brief(frontier_star(data, "dorn"))
    return row


def combo_json(t: Tuned) -> dict:
    return {"combo": t.combo.name, "slug": t.combo.slug, "geometry": t.combo.geometry,
            "plain": {k: t.data["plain"].get(k) for k in ("frame_ms", "error")}}


def write_result(out: Path, pair: Pair, rows: list[dict], command: str, machine: dict) -> Path:
    result = {"source": combo_json(pair.source), "target": combo_json(pair.target),
              "coverage": pair.gene_map.coverage(),
              "frame": asdict(frame_settings(pair.target)), "rows": rows,
              "command": command, "machine": machine,
              "date": time.strftime("%Y-%m-%d %H:%M:%S %Z")}
    path = out / "transfer" / pair.filename
    atomic_write(path,
                 json.dumps(finite(result), indent=1, sort_keys=True, allow_nan=False) + "\n")
    return path


def finite(value):
    """JSON has no NaN or inf: they become null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value


def progress(i: int, total: int, pair: Pair, pick: Pick, row: dict) -> str:
    head = f"[{i}/{total}] {pair.source.combo.name} {pick.label} → {pair.target.combo.geometry}"
    if not row.get("ok"):
        return f"{head}: FAILED ({row.get('reason')})"
    return f"{head}: {row['frame_ms']:.1f} ms, error {row['error']:.4f}"


def run(out: Path, pairs: list[Pair], command: str) -> list[Path]:
    (out / "transfer").mkdir(exist_ok=True)
    total = sum(len(p.picks) for p in pairs)
    mach, benches, written, i = machine(), {}, [], 0
    with MeasurePool(timeout=TIMEOUT) as pool:
        for pair in pairs:
            c = pair.target.combo
            print(f"{pair.source.combo.name} → {c.geometry}: coverage {pair.gene_map.matched}/"
                  f"{len(pair.gene_map.source_index)} genes", flush=True)
            if c not in benches:
                benches[c] = open_bench(pair.target, out, pool)
            rows = []
            for pick in pair.picks:
                i += 1
                rows.append(transfer_one(pair, pick, benches[c]))
                print(progress(i, total, pair, pick, rows[-1]), flush=True)
            written.append(write_result(out, pair, rows, command, mach))
    return written


# --- command line ---------------------------------------------------------------------------

def warn(text: str) -> None:
    print(f"{PROG}: warning: {text}", file=sys.stderr, flush=True)


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("out", metavar="OUT", help="the suite's output directory (bench/suite.py -o)")
    p.add_argument("--from", dest="sources", nargs="+", action="extend", choices=GEOMETRIES,
                   metavar="GEOM", help="transfer only schedules tuned on these geometries")
    p.add_argument("--to", dest="targets", nargs="+", action="extend", choices=GEOMETRIES,
                   metavar="GEOM", help="transfer only onto these geometries")
    p.add_argument("--members", type=int, default=0, metavar="K",
                   help="also K evenly spaced other members of each frontier (default: 0)")
    args = p.parse_args(argv)
    if args.members < 0:
        p.error("--members must be at least 0")
    return args


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(argv)
    out = Path(args.out)
    try:
        if not out.is_dir():
            raise TransferError(f"'{out}' is not a directory (run bench/suite.py -o {out} first)")
        pairs = plan(out, args.sources, args.targets, args.members)
        written = run(out, pairs, " ".join(["python", PROG, *map(shlex.quote, argv)]))
    except TransferError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    except ShdError as e:  # a shader of OUT that no longer compiles
        print(f"{PROG}: error: {e.render()}", file=sys.stderr)
        return 2
    print(f"wrote {len(written)} file(s) to {out / 'transfer'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
