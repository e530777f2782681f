"""The archive: every variant a search evaluated, with its fitness, kept on disk as JSON
lines so a tune can be resumed. Failures are records too (ok false, with the reason).

Appends are flushed line by line; a torn last line (a run killed mid-write) is dropped on
load, with a warning, rather than failing the resume.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

from shd_lang.fileio import atomic_write

from .pareto import frontier

FAIL_TIME, FAIL_ERROR = 1e6, 1e4


@dataclass(frozen=True)
class Fitness:
    time: float  # the time objective (the tuner's proxy: microseconds per point)
    error: float
    ok: bool = True
    reason: str | None = None
    nan: int = 0  # non-finite values in the outputs (counted as maximally wrong)
    program: str | None = None  # the variant's content key: one program is evaluated once
    # the time is the cost model's prediction, not a measurement (tuner/cost.py): the
    # variant could not reach the frontier, so it was not built; frontiers never hold one
    estimated: bool = False
    work: float | None = None  # the variant's static work per point (tuner/cost.py)

    @staticmethod
    def failed(reason: str, program: str | None = None) -> "Fitness":
        return Fitness(FAIL_TIME, FAIL_ERROR, False, reason, 0, program)


@dataclass(frozen=True)
class Record:
    search: str
    id: int
    genome: str
    generation: int
    fitness: Fitness

    def to_json(self) -> dict:
        d = asdict(self)
        f = d["fitness"]
        for k in ("time", "error"):  # JSON has no NaN or inf
            if not math.isfinite(f[k]):
                f[k] = None
        return d

    @staticmethod
    def from_json(d: dict) -> "Record":
        f = dict(d["fitness"])
        f.pop("c_hash", None)  # archives before the content key: identical C, re-evaluated
        for k in ("time", "error"):
            f[k] = math.nan if f[k] is None else float(f[k])
        return Record(d["search"], int(d["id"]), d["genome"], int(d["generation"]), Fitness(**f))


class Archive:
    def __init__(self, path: Path | None = None):
        self.path = Path(path) if path is not None else None
        self.records: list[Record] = []
        self._by_key: dict[tuple[str, str], Record] = {}
        self._count: dict[str, int] = {}
        self.warnings: list[str] = []
        if self.path is not None and self.path.exists():
            self._load()

    def _load(self) -> None:
        lines = self.path.read_text().splitlines()
        for k, line in enumerate(lines):
            if not line.strip():
                continue
            try:
                rec = Record.from_json(json.loads(line))
            except (ValueError, KeyError, TypeError) as exc:
                if k == len(lines) - 1:
                    self.warnings.append(f"{self.path}: dropped a torn last line ({exc})")
                    continue
                raise ValueError(f"{self.path}:{k + 1}: not an archive record ({exc})") from None
            self._index(rec)
        if self.warnings:  # rewrite without the torn line, so appends start on a fresh line
            atomic_write(self.path, "".join(json.dumps(r.to_json(), sort_keys=True) + "\n"
                                            for r in self.records))

    def _index(self, rec: Record) -> None:
        self.records.append(rec)
        self._by_key[(rec.search, rec.genome)] = rec
        self._count[rec.search] = max(self._count.get(rec.search, 0), rec.id + 1)

    def get(self, search: str, genome: str) -> Record | None:
        return self._by_key.get((search, genome))

    def add(self, search: str, genome: str, generation: int, fitness: Fitness) -> Record:
        rec = Record(search, self.next_id(search), genome, generation, fitness)
        self._index(rec)
        if self.path is not None:
            with self.path.open("a") as fh:
                fh.write(json.dumps(rec.to_json(), sort_keys=True) + "\n")
        return rec

    def next_id(self, search: str) -> int:
        return self._count.get(search, 0)

    def of(self, search: str) -> list[Record]:
        return [r for r in self.records if r.search == search]

    def frontier(self, search: str) -> list[Record]:
        """The search's frontier over every variant it measured (failures and estimated
        times excluded), fastest first."""
        recs = {r.id: r for r in self.of(search) if r.fitness.ok and not r.fitness.estimated}
        return [recs[i] for i in frontier([(r.fitness.time, r.fitness.error, r.id)
                                           for r in recs.values()])]
