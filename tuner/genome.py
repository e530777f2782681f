"""The genome of the search (docs/benchmark.md#the-genetic-search-in-brief): one gene per approximable node.

A node is approximable when it depends on a random input (the pixel position) and is not an
input itself; nodes computed from constants and uniforms alone carry no gene. Genes are
ordered by a depth-first post-order walk from the outputs (children first), the order the
crossover windows and mutation windows use.

A gene is (rule family, rho mode, Monte-Carlo count). Families map to the op's rules: `exact`,
`dorn` (or `exact` where the op has no Dorn rule), `gaussian` (the op's adaptive Gaussian rule,
or its default compact kernel, or `exact`) and `mc(n)`. Genes are canonical per node: rho is
kept only where the chosen rule takes a rho parameter and n only for `mc`, so two genomes
that mean the same schedule compare equal and the search does not count them as new.
"""
from __future__ import annotations

from dataclasses import dataclass

from shd_lang.binding import Binding, random_nodes
from shd_lang.dag import Dag, NodeId
from shd_lang.rules import registry
from shd_lang.rules.schedule import RuleChoice, Schedule

FAMILIES = ("exact", "dorn", "gaussian", "mc")
RHOS = registry.RHO
MC_COUNTS = tuple(int(n) for n in registry.MC_SIZES)
_FAMILY_RULES = {"exact": ("exact",), "dorn": registry.fallbacks("dorn"),
                 "gaussian": registry.fallbacks("gaussian"), "mc": ("mc",)}
_ABBREV = {"exact": "e", "dorn": "d", "gaussian": "g", "mc": "m"}
_RHO_ABBREV = {"zero": "", "affine": "a", "sampled": "s"}


@dataclass(frozen=True, order=True)
class Gene:
    family: str
    rho: str = "zero"
    n: int = 0

    def __str__(self) -> str:
        return _ABBREV[self.family] + (str(self.n) if self.family == "mc" else "") + \
            _RHO_ABBREV[self.rho]

    @staticmethod
    def parse(text: str) -> "Gene":
        fam = {v: k for k, v in _ABBREV.items()}.get(text[:1])
        rest = text[1:]
        rho = "zero"
        if rest[-1:] in ("a", "s"):
            rho, rest = {"a": "affine", "s": "sampled"}[rest[-1]], rest[:-1]
        if fam is None or (fam == "mc") != bool(rest) or (rest and not rest.isdigit()):
            raise ValueError(f"bad gene '{text}'")
        return Gene(fam, rho, int(rest) if rest else 0)


Genome = tuple[Gene, ...]


def genome_key(genome: Genome) -> str:
    return ",".join(map(str, genome))


def parse_genome(text: str) -> Genome:
    return tuple(Gene.parse(t) for t in text.split(",")) if text else ()


@dataclass(frozen=True)
class GeneSpace:
    """The approximable nodes of one program, in post-order, with what each can take."""

    nodes: tuple[NodeId, ...]
    ops: tuple[str, ...]
    children: tuple[tuple[int, ...], ...]  # approximable direct descendants, by gene index
    takes_rho: tuple[frozenset[str], ...]  # families whose rule takes rho at this node

    @staticmethod
    def of(dag: Dag, binding: Binding) -> "GeneSpace":
        random = random_nodes(dag, binding.sigma_map())
        approx = {nid for nid in random if dag.nodes[nid].op != "input"}
        order: list[NodeId] = []
        seen: set[NodeId] = set()
        for out in dag.outputs:  # iterative depth-first post-order
            stack = [(out, iter(dag.nodes[out].args))]
            if out in seen:
                continue
            seen.add(out)
            while stack:
                nid, it = stack[-1]
                for a in it:
                    if a not in seen:
                        seen.add(a)
                        stack.append((a, iter(dag.nodes[a].args)))
                        break
                else:
                    stack.pop()
                    if nid in approx:
                        order.append(nid)
        index = {nid: i for i, nid in enumerate(order)}
        children = []
        for nid in order:
            kids, todo, visited = set(), list(dag.nodes[nid].args), set()
            while todo:  # nearest approximable descendants through non-approximable nodes
                a = todo.pop()
                if a in visited:
                    continue
                visited.add(a)
                if a in index:
                    kids.add(index[a])
                elif a in random:
                    todo.extend(dag.nodes[a].args)
            children.append(tuple(sorted(kids)))
        ops = tuple(dag.nodes[nid].op for nid in order)
        takes = tuple(frozenset(f for f in FAMILIES if "rho" in _rule_params(op, f)) for op in ops)
        return GeneSpace(tuple(order), ops, tuple(children), takes)

    def __len__(self) -> int:
        return len(self.nodes)

    def canonical(self, i: int, gene: Gene) -> Gene:
        rho = gene.rho if gene.family in self.takes_rho[i] else "zero"
        return Gene(gene.family, rho, gene.n if gene.family == "mc" else 0)

    def uniform(self, gene: Gene) -> Genome:
        return tuple(self.canonical(i, gene) for i in range(len(self)))

    def subtree(self, i: int) -> list[int]:
        """Gene indices of node i and every approximable node it depends on."""
        out, todo = set(), [i]
        while todo:
            k = todo.pop()
            if k not in out:
                out.add(k)
                todo.extend(self.children[k])
        return sorted(out)

    def schedule(self, genome: Genome) -> Schedule:
        if len(genome) != len(self):
            raise ValueError(f"genome has {len(genome)} genes, the program {len(self)}")
        return Schedule(RuleChoice("exact"), {
            nid: _choice(op, gene) for nid, op, gene in zip(self.nodes, self.ops, genome)})


def _rule_for(op: str, family: str) -> str:
    for name in _FAMILY_RULES[family]:
        if registry.get(op, name) is not None:
            return name
    return "exact"


def _rule_params(op: str, family: str) -> dict:
    rdef = registry.get(op, _rule_for(op, family))
    return rdef.params if rdef is not None else {}


def _choice(op: str, gene: Gene) -> RuleChoice:
    name = _rule_for(op, gene.family)
    if name == "mc":
        return RuleChoice("mc", (("n", str(gene.n)),))
    if "rho" in _rule_params(op, gene.family):
        return RuleChoice(name, (("rho", gene.rho),))
    return RuleChoice(name)


def family_counts(genome: Genome, space: GeneSpace) -> tuple[dict[str, int], dict[str, int]]:
    """Genes per family, and rho modes at the genes where rho matters (rule-usage tables)."""
    fams = {f: 0 for f in FAMILIES}
    rhos = {r: 0 for r in RHOS}
    for i, g in enumerate(genome):
        fams[g.family] += 1
        if g.family in space.takes_rho[i] and space.ops[i] in ("add", "sub", "mul", "div"):
            rhos[g.rho] += 1
    return fams, rhos
