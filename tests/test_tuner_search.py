"""The genetic search with a fake evaluator (no gcc): genome, operators, Pareto ranks,
determinism, the archive and resuming."""
import json
import math

import pytest

from shd_lang.compile import compile_source
from shd_lang.rules.lower import LowerConfig, lower
from shd_lang.binding import Binding
from shd_tuner.archive import Archive, Fitness
from shd_tuner.genome import FAMILIES, Gene, GeneSpace, genome_key, parse_genome
from shd_tuner.pareto import frontier, ranks
from shd_tuner.search import Search, SearchConfig, run_in_budget

SRC = """
float main(float x, float y, float t) {
  float a = sin(x * 3.0 + t) * y;
  float b = fract(a / (y * y + 1.0));
  float c = select(b < 0.5, floor(x), abs(y - x));
  return sqrt(c * c + 1.0) + b * exp(-a * a) + cos(t);
}
"""


@pytest.fixture(scope="module")
def dag():
    return compile_source(SRC)


@pytest.fixture(scope="module")
def space(dag):
    return GeneSpace.of(dag, Binding.pixels())


class FakeEvaluator:
    """A deterministic cost model: time grows with rule cost, error shrinks with it, with a
    per-node weight so positions matter. Genes whose family name is in `fail` fail."""

    COST = {"exact": 1.0, "dorn": 2.0, "gaussian": 4.0}
    ERR = {"exact": 1.0, "dorn": 0.6, "gaussian": 0.25}

    def __init__(self, fail: str | None = None):
        self.calls: list[str] = []
        self.fail = fail

    def evaluate(self, genomes, front=()):
        out = []
        for g in genomes:
            key = genome_key(g)
            self.calls.append(key)
            if self.fail and any(x.family == self.fail for x in g[:2]):
                out.append(Fitness.failed("fake build error"))
                continue
            t = e = 0.0
            for i, x in enumerate(g):
                w = 1.0 + (i * 7919 % 13) / 13.0
                cost = x.n * 0.6 if x.family == "mc" else self.COST[x.family]
                err = 0.5 / math.sqrt(x.n) if x.family == "mc" else self.ERR[x.family]
                err *= {"zero": 1.0, "affine": 0.9, "sampled": 0.95}[x.rho]
                t += cost * w
                e += err * w
            out.append(Fitness(t, e / len(g)))
        return out


def run(space, archive=None, evaluator=None, **kw):
    cfg = SearchConfig(**{"population": 12, "generations": 5, "seed": 7, **kw})
    ev = evaluator or FakeEvaluator()
    s = Search(space, cfg, ev, archive if archive is not None else Archive())
    return s, s.run(), ev


def test_gene_space_is_post_order_and_skips_constant_nodes(dag, space):
    index = {nid: i for i, nid in enumerate(space.nodes)}
    for i, nid in enumerate(space.nodes):
        for k in space.children[i]:
            assert k < i  # children first
        assert dag.nodes[nid].op != "input"
    # cos(t) depends on no random input: it carries no gene
    cos = [nid for nid, n in dag.nodes.items() if n.op == "cos"]
    assert cos and all(nid not in index for nid in cos)
    assert len(space) > 10


def test_genes_round_trip_and_are_canonical(space):
    for fam in FAMILIES:
        for rho in ("zero", "affine", "sampled"):
            g = space.uniform(Gene(fam, rho, 8 if fam == "mc" else 0))
            assert parse_genome(genome_key(g)) == g
            for i, gene in enumerate(g):
                if fam not in space.takes_rho[i]:
                    assert gene.rho == "zero"
    assert space.canonical(0, Gene("exact", "zero", 16)).n == 0
    with pytest.raises(ValueError):
        Gene.parse("q")


def test_every_schedule_the_operators_make_lowers(dag, space):
    s = Search(space, SearchConfig(population=8, generations=2, seed=3), FakeEvaluator(), Archive())
    pts = {"x": [[1.0, 2.0]], "y": [[0.5, -1.0]], "t": [[0.1, 0.2]]}
    cfg = LowerConfig(sample_points=pts, samples_per_point=64)
    made = [space.uniform(Gene(f, "affine", 4)) for f in FAMILIES]
    for _ in range(20):
        made.append(s.crossover(s.rng.choice(made), s.rng.choice(made)))
        made.append(s.mutate(s.rng.choice(made)))
    for g in made:
        assert len(g) == len(space)
        assert all(space.canonical(i, x) == x for i, x in enumerate(g))
        lower(dag, space.schedule(g), {"x": 0.5, "y": 0.5}, cfg)  # raises on a bad choice


def test_crossover_copies_a_window_of_the_other_parent(space):
    s = Search(space, SearchConfig(population=8, generations=2, seed=1), FakeEvaluator(), Archive())
    a, b = space.uniform(Gene("exact")), space.uniform(Gene("dorn"))
    for _ in range(30):
        child = s.crossover(a, b)
        fams = "".join("a" if x == a[0] else "b" for x in child)
        # one contiguous run of one parent inside the other
        inner = fams.strip(fams[0])
        assert len(set(inner)) <= 1 and fams[0] != (inner[:1] or "?")


def test_mutation_changes_a_window_or_a_subtree(space):
    s = Search(space, SearchConfig(population=8, generations=2, seed=5), FakeEvaluator(), Archive())
    a = space.uniform(Gene("exact"))
    for _ in range(40):
        m = s.mutate(a)
        changed = [i for i in range(len(a)) if m[i] != a[i]]
        if not changed:
            continue  # the fresh gene may equal the old one
        contiguous = changed == list(range(changed[0], changed[-1] + 1)) and len(changed) <= 4
        subtree = any(set(changed) <= set(space.subtree(i)) for i in range(len(space)))
        assert contiguous or subtree


def test_frontier_and_ranks_follow_the_spec():
    pts = [(1.0, 5.0, 0), (2.0, 3.0, 1), (2.0, 4.0, 2), (3.0, 3.0, 3), (0.5, math.nan, 4),
           (4.0, 1.0, 5)]
    assert frontier(pts) == [0, 1, 5]
    r = ranks(pts)
    assert r[0] == r[1] == r[5] == 0 and r[2] == 1 and r[3] == 1 and r[4] == 2


def test_search_is_reproducible_under_a_seed(space):
    _, out1, ev1 = run(space)
    _, out2, ev2 = run(space)
    assert ev1.calls == ev2.calls and out1.complete and out1.generations_done == 5
    _, _, ev3 = run(space, seed=8)
    assert ev3.calls != ev1.calls


def test_initial_population_holds_the_uniform_individuals(space):
    s, _, ev = run(space, population=12, generations=1)
    first = [parse_genome(k) for k in ev.calls[:8]]
    assert first[:3] == [space.uniform(Gene(f)) for f in ("exact", "dorn", "gaussian")]
    assert first[3:8] == [space.uniform(Gene("mc", "zero", n)) for n in (2, 4, 8, 16, 32)]
    assert len(set(ev.calls)) == len(ev.calls) == 12


def test_seeds_join_the_first_generation_after_the_uniform_ones(space):
    # what the Dorn search ends with is where ours starts: seeds follow the uniform
    # individuals, at most half the population, spread evenly along the list given
    dorn, _, _ = run(space, families=("exact", "dorn"), rhos=("zero",), name="dorn")
    seeds = [parse_genome(r.genome) for r in dorn.frontier_records()]
    assert len(seeds) > 1
    ev = FakeEvaluator()
    s = Search(space, SearchConfig(population=12, generations=2, seed=3), ev, Archive(),
               seeds=seeds)
    s.run()
    first = [parse_genome(k) for k in ev.calls[:12]]
    picked = Search._spread(list(dict.fromkeys(seeds)), 6)
    new = [g for g in picked if g not in first[:8]]
    assert first[8:8 + len(new)] == new[:4]
    assert len(picked) == min(6, len(set(seeds))) and picked[0] == seeds[0]
    assert Search._spread(list(range(10)), 4) == [0, 3, 6, 9]


def test_the_archive_frontier_never_gets_worse(space):
    seen = []

    def progress(p):
        seen.append((p.evaluated, p.best_error))

    s = Search(space, SearchConfig(population=12, generations=6, seed=4), FakeEvaluator(),
               Archive(), progress=progress)
    s.run()
    bests = [b for _, b in seen if b is not None]
    assert bests == sorted(bests, reverse=True)
    # every earlier frontier point is dominated by (or on) the final frontier
    final = [(r.fitness.time, r.fitness.error) for r in s.frontier_records()]
    for r in s.records():
        assert any(t <= r.fitness.time and e <= r.fitness.error for t, e in final)


def test_failures_are_archived_with_their_reason(space):
    s, _, _ = run(space, evaluator=FakeEvaluator(fail="dorn"))
    failed = [r for r in s.records() if not r.fitness.ok]
    assert failed and all(r.fitness.reason == "fake build error" for r in failed)
    assert all(not r.fitness.ok or r.fitness.time < 1e6 for r in s.frontier_records())


def test_restricted_rules_stay_restricted(space):
    s, _, ev = run(space, families=("exact", "dorn"), rhos=("zero",), name="dorn")
    for k in ev.calls:
        assert {g.family for g in parse_genome(k)} <= {"exact", "dorn"}


def test_archive_resume_replays_and_continues(space, tmp_path):
    path = tmp_path / "archive.jsonl"
    _, full, ev_full = run(space, archive=Archive(tmp_path / "full.jsonl"))
    # an interrupted run: the clock runs out after three batches
    ticks = iter(range(1000))
    s = Search(space, SearchConfig(population=12, generations=5, seed=7), FakeEvaluator(),
               Archive(path), deadline=3, clock=lambda: next(ticks))
    part = s.run()
    assert not part.complete and 0 < part.evaluated < full.evaluated
    # resume from the file: nothing evaluated twice, and the same run in the end
    ev = FakeEvaluator()
    resumed = Search(space, SearchConfig(population=12, generations=5, seed=7), ev, Archive(path))
    out = resumed.run()
    assert out.complete and out.new == full.evaluated - part.evaluated
    assert ev.calls == ev_full.calls[part.evaluated:]
    assert [r.genome for r in Archive(path).records] == ev_full.calls


def test_archive_drops_a_torn_last_line(tmp_path):
    path = tmp_path / "a.jsonl"
    a = Archive(path)
    a.add("ours", "e,e", 0, Fitness(1.0, 0.5))
    a.add("ours", "d,d", 0, Fitness.failed("boom"))
    with path.open("a") as fh:
        fh.write('{"search": "ours", "id": 2, "gen')
    b = Archive(path)
    assert [r.genome for r in b.records] == ["e,e", "d,d"] and b.warnings
    assert not b.get("ours", "d,d").fitness.ok and b.get("ours", "d,d").fitness.reason == "boom"
    b.add("ours", "g,g", 1, Fitness(2.0, 0.1))
    assert [json.loads(x)["genome"] for x in path.read_text().splitlines()] == ["e,e", "d,d", "g,g"]


def test_out_of_time_is_not_raised_to_the_caller(space):
    s = Search(space, SearchConfig(population=8, generations=3), FakeEvaluator(), Archive(),
               deadline=0.0, clock=lambda: 1.0)
    out = s.run()
    assert out.evaluated == 0 and not out.complete


def test_both_searches_get_their_generations_before_ours_gets_more(space):
    """run_in_budget: the baseline stops at its share, ours runs its generations, the
    baseline goes on where it stopped (the same run as without the stop), and ours's extra
    generations take what is left; the seeds of ours are fixed once, and the baseline's
    frontier as it ended joins ours when the extra generations begin."""
    now = [0.0]

    class Ticking(FakeEvaluator):  # one batch takes one second
        def evaluate(self, genomes, front=()):
            now[0] += 1.0
            return super().evaluate(genomes, front)

    def configs():
        return [SearchConfig("dorn", families=("exact", "dorn"), rhos=("zero",), population=12,
                             generations=5, seed=7),
                SearchConfig("ours", population=12, generations=5, seed=7)]

    archive, ev, seeded, runs = Archive(), Ticking(), [], []

    def seeds():
        seeded.append(({r.genome for r in archive.of("ours")},
                       [r.genome for r in archive.frontier("dorn")]))
        return [parse_genome(g) for g in seeded[-1][1]]

    outcomes = run_in_budget(space, configs(), ev, archive, 60.0, 0.1, clock=lambda: now[0],
                             seeds=seeds,
                             done=lambda sc, oc, again, s, share: runs.append(
                                 (sc.name, again, oc.complete)))
    assert runs == [("dorn", False, False), ("ours", False, True), ("dorn", True, True),
                    ("ours", True, True)]
    assert len(seeded) == 2  # before ours's first run, and when its extra generations begin
    before, late = seeded[1]
    unseen = [g for g in late if g not in before]
    ours = {r.genome for r in archive.of("ours")}
    assert unseen and sum(g in ours for g in unseen) == min(len(unseen), 12 // 4)
    assert outcomes["dorn"].complete and outcomes["dorn"].generations_done == 5
    assert outcomes["ours"].generations_done > 5 and 58.0 <= now[0] <= 61.0
    # the baseline stopped and continued is the run it would have been in one go
    alone = Archive()
    Search(space, configs()[0], FakeEvaluator(), alone).run()
    assert [r.genome for r in archive.of("dorn")] == [r.genome for r in alone.of("dorn")]
    assert outcomes["dorn"].new == len(alone.of("dorn"))
    # without a budget each search runs once, with its configured generations only
    now[0] = 0.0
    once = run_in_budget(space, configs(), Ticking(), Archive(), None, 0.1, clock=lambda: now[0])
    assert {k: (o.complete, o.generations_done) for k, o in once.items()} == \
        {"dorn": (True, 5), "ours": (True, 5)}
