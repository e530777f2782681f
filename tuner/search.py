"""The genetic search over schedules (docs/benchmark.md#the-genetic-search-in-brief).

Assumes an `Evaluator` that turns a batch of genomes into fitnesses (time, error). Guarantees:
one seeded generator drives every random choice, so given the same fitness values a run is
the same run; every evaluated genome goes into the archive (failures included); genomes
already in the archive are not evaluated again, which is how a tune resumes — the search is
replayed from the start against the archive and picks up where the archive ends. A
wall-clock deadline is checked between evaluation batches; the frontier is always taken from
the archive, so a search stopped early still has one.
"""
from __future__ import annotations

import random
import time
from dataclasses import dataclass, replace
from typing import Callable, Protocol, Sequence

from .archive import Archive, Fitness, Record
from .genome import FAMILIES, MC_COUNTS, RHOS, Gene, Genome, GeneSpace, genome_key
from .pareto import ranks


class Evaluator(Protocol):
    def evaluate(self, genomes: Sequence[Genome],
                 front: Sequence[tuple[float, float]] = ()) -> list[Fitness]:
        """Fitnesses of the genomes; `front` is the search's measured frontier as (time,
        error) points, which an evaluator may use to skip building hopeless variants."""


@dataclass(frozen=True)
class SearchConfig:
    name: str = "ours"
    families: tuple[str, ...] = FAMILIES
    rhos: tuple[str, ...] = RHOS
    counts: tuple[int, ...] = MC_COUNTS
    population: int = 40
    generations: int = 20
    seed: int = 2
    tries: int = 100  # draws for an unseen genome before a seen one is accepted
    batch: int = 8  # genomes per evaluator call; the deadline is checked between calls
    # after the configured generations, go on generation after generation until the
    # deadline (there must be one): a budget left over keeps improving the frontier
    extra: bool = False

    def check(self) -> None:
        bad = [f for f in self.families if f not in FAMILIES]
        if bad or not self.families:
            raise ValueError(f"rule families must be among {', '.join(FAMILIES)}")
        if self.population < 4 or self.generations < 1:
            raise ValueError("the population needs at least 4 and the generations at least 1")


@dataclass
class Progress:
    search: str
    generation: int  # the one being evaluated, 0-based
    generations: int
    evaluated: int  # archive records of this search
    new: int  # of which evaluated in this run (not replayed)
    best_error: float | None
    frontier_size: int
    total: int  # evaluations a complete search makes (the elites are not evaluated again)
    seconds_left: float | None = None  # until the search's deadline; None: no deadline


@dataclass
class Outcome:
    generations_done: int  # extra generations included
    complete: bool  # all configured generations ran (not stopped by the deadline)
    evaluated: int
    new: int


class OutOfTime(Exception):
    pass


class Search:
    def __init__(self, space: GeneSpace, config: SearchConfig, evaluator: Evaluator,
                 archive: Archive, deadline: float | None = None,
                 progress: Callable[[Progress], None] | None = None,
                 clock: Callable[[], float] = time.monotonic, seeds: Sequence[Genome] = (),
                 late_seeds: Callable[[], Sequence[Genome]] | None = None):
        config.check()
        self.space, self.config, self.evaluator, self.archive = space, config, evaluator, archive
        self.deadline, self.progress, self.clock = deadline, progress, clock
        self.rng = random.Random(config.seed)
        self.seen: set[str] = set()
        self.new = 0
        self.generation = 0
        self.uniforms = self._uniforms()
        self.pool = self._pool()
        self.seeds = self._spread(list(dict.fromkeys(seeds)), config.population // 2)
        # genomes to take in when the extra generations begin (the Dorn search's frontier as
        # it is then: the baseline may have gone on after this search's first population)
        self.late_seeds = late_seeds

    # ---- the initial population ---------------------------------------------------------------
    def _uniforms(self) -> list[Genome]:
        out: list[Genome] = []
        for fam in self.config.families:
            for n in (self.config.counts if fam == "mc" else (0,)):
                g = self.space.uniform(Gene(fam, "zero", n))
                if g not in out:
                    out.append(g)
        return out

    @staticmethod
    def _spread(items: list, k: int) -> list:
        """At most k items, evenly spaced along the list (its ends included)."""
        if len(items) <= k:
            return items
        if k <= 1:
            return items[:k]
        return [items[round(i * (len(items) - 1) / (k - 1))] for i in range(k)]

    def _pool(self) -> list[Genome]:
        """Initial guesses weighted so each family is equally likely: x5, or x1 per mc count."""
        pool = []
        for fam in self.config.families:
            if fam == "mc":
                pool += [self.space.uniform(Gene("mc", "zero", n)) for n in self.config.counts]
            else:
                pool += [self.space.uniform(Gene(fam))] * 5
        return pool

    # ---- operators ------------------------------------------------------------------------------
    def crossover(self, a: Genome, b: Genome) -> Genome:
        if self.rng.random() < 0.5:
            a, b = b, a
        n = len(a)
        if n < 2:
            return b
        lo, hi = sorted(self.rng.sample(range(n), 2))
        return a[:lo] + b[lo:hi + 1] + a[hi + 1:]

    def mutate(self, a: Genome) -> Genome:
        n = len(a)
        if n == 0:
            return a
        c = self.config
        fresh = Gene(self.rng.choice(c.families), self.rng.choice(c.rhos),
                     self.rng.choice(c.counts))
        if self.rng.random() < 0.5:
            where = self.space.subtree(self.rng.randrange(n))
        else:
            width = min(self.rng.choice((1, 2, 4)), n)
            start = self.rng.randrange(n - width + 1)
            where = range(start, start + width)
        out = list(a)
        for i in where:
            out[i] = self.space.canonical(i, fresh)
        return tuple(out)

    def tournament(self, population: list[Genome], rank: dict[int, int]) -> Genome:
        picks = self.rng.sample(range(len(population)), min(4, len(population)))
        best = min(rank[i] for i in picks)
        return population[self.rng.choice([i for i in picks if rank[i] == best])]

    def _unseen(self, make: Callable[[], Genome], taken: set[str]) -> Genome:
        g = make()
        for _ in range(self.config.tries - 1):
            if genome_key(g) not in self.seen and genome_key(g) not in taken:
                break
            g = make()
        taken.add(genome_key(g))
        return g

    def _take_in(self, genomes: Sequence[Genome], elite: list[Genome],
                 children: list[Genome]) -> list[Genome]:
        """`children` with up to a quarter of the population replaced, from the end, by
        those of `genomes` this search has not seen (evenly spread along them)."""
        have = self.seen | {genome_key(g) for g in elite + children}
        new = [g for g in dict.fromkeys(genomes) if genome_key(g) not in have]
        new = self._spread(new, min(len(children), self.config.population // 4))
        return children[:len(children) - len(new)] + new

    # ---- evaluation -----------------------------------------------------------------------------
    def _evaluate(self, genomes: list[Genome]) -> list[Fitness]:
        keys = [genome_key(g) for g in genomes]
        todo = [k for k in dict.fromkeys(keys) if self.archive.get(self.config.name, k) is None]
        by_key = {k: g for k, g in zip(keys, genomes)}
        self._report()
        for start in range(0, len(todo), self.config.batch):
            if self.deadline is not None and self.clock() >= self.deadline:
                raise OutOfTime
            chunk = todo[start:start + self.config.batch]
            front = [(r.fitness.time, r.fitness.error) for r in self.frontier_records()]
            for k, fit in zip(chunk, self.evaluator.evaluate([by_key[k] for k in chunk], front)):
                self.archive.add(self.config.name, k, self.generation, fit)
                self.new += 1
            self._report()
        self.seen.update(keys)
        return [self.archive.get(self.config.name, k).fitness for k in keys]

    def records(self) -> list[Record]:
        return self.archive.of(self.config.name)

    def frontier_records(self) -> list[Record]:
        return self.archive.frontier(self.config.name)

    def _report(self) -> None:
        if self.progress is None:
            return
        recs = self.records()
        front = self.frontier_records()
        ok = [r.fitness.error for r in recs if r.fitness.ok]
        c = self.config
        total = c.population + (c.population - round(0.25 * c.population)) * (c.generations - 1)
        left = None if self.deadline is None else max(0.0, self.deadline - self.clock())
        self.progress(Progress(c.name, self.generation, c.generations, len(recs), self.new,
                               min(ok) if ok else None, len(front), max(total, len(recs)),
                               left))

    # ---- the loop -------------------------------------------------------------------------------
    def run(self) -> Outcome:
        c = self.config
        done = 0
        try:
            population = list(self.uniforms[:c.population])
            taken = {genome_key(g) for g in population}
            for g in self.seeds:  # e.g. the Dorn search's frontier: start where it ended
                if len(population) < c.population and genome_key(g) not in taken:
                    population.append(g)
                    taken.add(genome_key(g))
            while len(population) < c.population:
                population.append(self._unseen(lambda: self.crossover(
                    self.rng.choice(self.pool), self.rng.choice(self.pool)), taken))
            fits = self._evaluate(population)
            done = 1
            n_elite = round(0.25 * c.population)
            n_cross = round(0.2 * c.population)
            n_guess = round(0.2 * c.population)
            n_mut = c.population - n_elite - n_cross - n_guess
            gen = 1
            while gen < c.generations or (c.extra and self.deadline is not None
                                          and self.clock() < self.deadline):
                self.generation = gen
                pts = [(f.time, f.error, i) for i, f in enumerate(fits)]
                rank = ranks(pts)
                tie = [self.rng.random() for _ in population]
                order = sorted(range(len(population)), key=lambda i: (rank[i], tie[i]))
                elite = [population[i] for i in order[:n_elite]]
                taken = {genome_key(g) for g in elite}
                children = []
                for _ in range(n_cross):
                    children.append(self._unseen(lambda: self.crossover(
                        self.tournament(population, rank), self.tournament(population, rank)),
                        taken))
                for _ in range(n_guess):
                    children.append(self._unseen(lambda: self.crossover(
                        self.tournament(population, rank), self.rng.choice(self.pool)), taken))
                for _ in range(n_mut):
                    children.append(self._unseen(
                        lambda: self.mutate(self.tournament(population, rank)), taken))
                if gen == c.generations and self.late_seeds is not None:
                    children = self._take_in(self.late_seeds(), elite, children)
                population = elite + children
                fits = self._evaluate(population)
                done = gen + 1
                gen += 1
        except OutOfTime:
            self._report()
            return Outcome(done, done >= c.generations, len(self.records()), self.new)
        self._report()
        return Outcome(done, True, len(self.records()), self.new)


def run_in_budget(space: GeneSpace, searches: Sequence[SearchConfig], evaluator: Evaluator,
                  archive: Archive, budget: float | None, first_share: float = 1.0, *,
                  clock: Callable[[], float] = time.monotonic,
                  progress: Callable[[Progress], None] | None = None,
                  seeds: Callable[[], Sequence[Genome]] = lambda: (),
                  done: Callable[[SearchConfig, Outcome, bool, float, float], None]
                  | None = None) -> dict[str, Outcome]:
    """Run `searches` (the last one is ours; a first one, the baseline, gets `first_share`
    of the budget) so that every search gets its generations before ours gets more: each in
    order until its deadline, then, within the `budget` (seconds from now; None: no limit),
    the earlier ones again if they stopped at their share, then ours with extra generations
    until the budget ends. A search run again replays its archive and goes on where it
    stopped. `seeds()`, called once before ours first runs, is its first population's seeds
    (fixed, so that running it again replays it); called again when ours's extra generations
    begin, what it gives then joins the population (the baseline's frontier as it ended).
    `done(config, outcome, again, seconds, share)` after each run. The outcomes by search
    name, `new` summed over the runs."""
    start = clock()
    last = searches[-1]
    plan = [(sc, first_share if sc is not last else 1.0) for sc in searches]
    if budget is not None:
        plan += [(sc, 1.0) for sc in searches[:-1]]
        plan.append((replace(last, extra=True), 1.0))
    outcomes: dict[str, Outcome] = {}
    ours_seeds: Sequence[Genome] | None = None
    for sc, share in plan:
        deadline = None if budget is None else start + budget * share
        again = sc.name in outcomes
        if again and (clock() >= deadline or (outcomes[sc.name].complete and not sc.extra)):
            continue
        if sc.name == last.name and ours_seeds is None:
            ours_seeds = list(seeds())
        t0 = clock()
        oc = Search(space, sc, evaluator, archive, deadline, progress, clock,
                    seeds=ours_seeds if sc.name == last.name else (),
                    late_seeds=seeds if sc.extra and len(searches) > 1 else None).run()
        if again:
            oc = replace(oc, new=oc.new + outcomes[sc.name].new)
        outcomes[sc.name] = oc
        if done is not None:
            done(sc, oc, again, clock() - t0, share)
    return outcomes
