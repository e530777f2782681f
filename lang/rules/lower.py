"""lower: (typed DAG, schedule, input sigmas) → smoothed DAG of primitive ops.

Assumes: `dag` comes from the type checker; `sigmas` gives a standard deviation per lane of
each random input (inputs not named, or with sigma 0, are uniforms). Guarantees: a pure
function of its arguments (the program DAG is never mutated); the result computes each
output lane's mean and, if asked, variance. Only what is needed is modelled: nodes that
depend on no random input keep their plain op and carry no variance, variances and
gradients exist only where a downstream rule reads them (everything else is pruned), and
constants fold. Per-node choices that do not apply to their node are located errors; the
schedule's default falls back (gaussian → box → exact) where it has no rule for an op.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import reduce
from typing import Mapping

import numpy as np

from .. import patterns
from ..binding import checked_sigmas, random_nodes
from ..dag import Dag, DagBuilder, Node, NodeId
from ..diagnostics import CompileError, Diagnostic, InternalError, Note
from ..frag import F, add, clip, fmax, fmin, mul, sqrt, where
from ..passes.ad import gradients
from ..passes.ranges import arithmetic_range, ranges
from . import registry
from .mc import build_region, mc_groups
from .sampled import estimate_correlations
from .schedule import MC, RuleChoice, Schedule
from .stat import NodeCtx, Stat

# A guarded rule's arguments with variances at most this count as deterministic (sigma below
# 1e-18: far below any footprint a shader meets). The same threshold holds in float32 (its
# smallest normal is 1.2e-38), so the GLSL backend takes the same branch as C; at 1e-300 a
# variance of 1e-43 was random in double and zero in float, and a Gaussian model of a
# nearly deterministic two-valued node (fire's sign) gave 0.5 where float gave the plain 1.
TINY_VAR = 1e-36


@dataclass(frozen=True)
class LowerConfig:
    want_variance: bool = True
    # Representative input values {name: array (lanes, J)} for rho=sampled estimation.
    sample_points: Mapping[str, np.ndarray] | None = None
    samples_per_point: int = 512
    # Or the estimate itself, {(node id, i, j): rho}, made once (the tuner lowers many
    # schedules of one program and estimates once: sampled.estimate_correlations).
    rho_table: Mapping[tuple, float] | None = None
    seed: int = 0  # Monte-Carlo streams: different seeds give independent samples
    pattern: str = patterns.DEFAULT  # how Monte-Carlo groups draw (lang/patterns.py)
    any_mc_size: bool = False  # allow mc:N for any N >= 1 (ground truth, supersampling)


@dataclass
class Smoothed:
    dag: Dag  # outputs: the mean lanes, then (if asked) the variance lanes
    means: tuple[NodeId, ...]
    variances: tuple[NodeId, ...] | None
    sigmas: dict[str, tuple[float, ...]]
    unpruned_nodes: int = 0
    rules_used: dict[str, int] = field(default_factory=dict)


def _choice_error(dag: Dag, nid: NodeId, message: str, *notes: Note) -> Diagnostic:
    return Diagnostic(message, dag.spans.get(nid), tuple(notes))


class Lowerer:
    def __init__(self, dag: Dag, schedule: Schedule, sigmas: Mapping[str, object],
                 config: LowerConfig):
        self.dag, self.schedule, self.config = dag, schedule, config
        self.b = DagBuilder()
        self.errors: list[Diagnostic] = []
        self.sigmas = checked_sigmas(dag, sigmas)
        self.random_lanes: list[tuple[str, int, float]] = [
            (name, i, s) for name, ss in self.sigmas.items() for i, s in enumerate(ss) if s > 0]
        self.stats: dict[NodeId, Stat] = {}
        self.rules_used: dict[str, int] = {}
        self._grads: dict[NodeId, tuple] = {}
        self._rho_cache: dict[tuple, float] | None = None
        self.regions: dict[str, Dag] = {}  # mc group bodies by region key
        self.ranges = ranges(dag)  # every node's static interval (lang/passes/ranges.py)

    # ---- choosing a rule -------------------------------------------------------------------
    def resolve(self, nid: NodeId, node: Node) -> tuple[RuleChoice, registry.RuleDef | None]:
        choice, explicit = self.schedule.choice(nid)
        if choice.name == MC and self.config.any_mc_size:
            n = choice.param("n", "8")
            if n.isdigit() and int(n) >= 1 and [k for k, _ in choice.params] in ([], ["n"]):
                return choice, registry.get(node.op, MC)
        names = [choice.name] if explicit else list(registry.fallbacks(choice.name))
        for name in names:
            rdef = registry.get(node.op, name)
            if rdef is None:
                continue
            params = {k: vals[0] for k, vals in rdef.params.items() if k != "n"}
            for k, v in choice.params:
                if k in rdef.params:
                    if v not in rdef.params[k]:
                        self.errors.append(_choice_error(
                            self.dag, nid, f"rule '{choice}': {k} must be one of "
                            f"{', '.join(rdef.params[k])}"))
                        return choice, None
                    params[k] = v
                elif explicit or k not in registry.params_of(choice.name):
                    self.errors.append(_choice_error(
                        self.dag, nid, f"rule '{choice}' has no parameter '{k}' for '{node.op}'"))
                    return choice, None
            return RuleChoice(name, tuple(sorted(params.items()))), rdef
        available = ", ".join(registry.rules_for(node.op))
        if choice.name not in registry.all_rule_names():
            msg = f"unknown rule '{choice.name}'"
        else:
            msg = f"rule '{choice.name}' does not apply to '{node.op}'"
        self.errors.append(_choice_error(self.dag, nid, msg,
                                         Note(f"rules for '{node.op}': {available}")))
        return choice, None

    # ---- correlations ------------------------------------------------------------------------
    def grad(self, nid: NodeId) -> tuple[F | float, ...]:
        """Forward-mode gradient of an unsmoothed node w.r.t. the random input lanes."""
        if nid not in self._grads:
            self._grads.update(gradients(self.dag, self.b, self.random_lanes, upto=nid,
                                         known=self._grads))
        return self._grads[nid]

    def covariance(self, ctx: NodeCtx, i: int, j: int, rho: str) -> F | float:
        a, b = ctx.node.args[i], ctx.node.args[j]
        return self.node_cov(a, ctx.args[i], b, ctx.args[j], rho, (ctx.nid, i, j))

    def node_cov(self, a: NodeId, sa: Stat, b: NodeId, sb: Stat, rho: str,
                 key: tuple | None) -> F | float:
        """Cov of nodes a and b (moments sa, sb) under `rho`: the same node is its variance;
        affine takes the correlation of the forward gradients, sampled the estimate stored
        under `key` (an operand pair: sampled.estimate_correlations), times the sigmas."""
        if not (sa.random and sb.random):
            return 0.0
        if a == b:
            return sa.var
        if rho == "zero":
            return 0.0
        if rho == "affine":
            ga, gb = self.grad(a), self.grad(b)
            s2 = [s * s for _, _, s in self.random_lanes]
            num = total([mul(mul(x, y), w) for x, y, w in zip(ga, gb, s2)])
            den = mul(total([mul(mul(x, x), w) for x, w in zip(ga, s2)]),
                      total([mul(mul(y, y), w) for y, w in zip(gb, s2)]))
            if isinstance(num, float) and num == 0.0:
                return 0.0
            if isinstance(den, float) and isinstance(num, float):
                r = num / math.sqrt(den) if den > 0 else 0.0
            else:
                den = den if isinstance(den, F) else F(self.b, self.b.const(den))
                r = where(den > 0.0, num / sqrt(fmax(den, 1e-300)), 0.0)
            return r * sa.sigma * sb.sigma
        if rho == "sampled":
            return self.sampled_rho(key) * sa.sigma * sb.sigma
        raise InternalError(f"unknown rho {rho!r}")

    def sampled_rho(self, key: tuple) -> float:
        if self._rho_cache is None:
            if self.config.rho_table is not None:
                self._rho_cache = dict(self.config.rho_table)
            elif self.config.sample_points is None:
                self.errors.append(_choice_error(
                    self.dag, key[0], "rho=sampled needs sample points "
                    "(representative input values) to estimate from"))
                self._rho_cache = {}
            else:
                self._rho_cache = estimate_correlations(self.dag, self.sigmas, self.config)
        return self._rho_cache.get(key, 0.0)

    # ---- the walk ----------------------------------------------------------------------------
    def run(self) -> Smoothed:
        dag, b = self.dag, self.b
        for nid, node in dag.nodes.items():  # the unsmoothed program, for plain values and AD
            b.add(node, dag.spans.get(nid))
        stale = sorted(set(self.schedule.choices) - set(dag.nodes))
        if stale:
            self.errors.append(Diagnostic(
                f"the schedule names {len(stale)} node id(s) that are not in this program "
                f"(e.g. {stale[0]}): was it saved for another program or entry?", None,
                (Note("'shd dag FILE' lists the node ids of a program"),)))
        random = random_nodes(dag, self.sigmas)
        chosen: dict[NodeId, tuple[RuleChoice, registry.RuleDef | None]] = {
            nid: self.resolve(nid, node) for nid, node in dag.nodes.items()
            if nid in random and node.op != "input"}
        if self.errors:
            raise CompileError(self.errors, dag.sources)
        mc_n = {nid: int(c.param("n", "8")) for nid, (c, d) in chosen.items() if c.name == MC}
        groups = mc_groups(dag, mc_n)
        for unit in self._units(groups):
            if isinstance(unit, int):
                self._lower_group(unit, groups)
                continue
            nid = unit
            node = dag.nodes[nid]
            if nid not in random:
                self.stats[nid] = Stat(F(b, nid), None)
            elif node.op == "input":
                name, lane = node.attrs
                s = self.sigmas[name][lane]
                self.stats[nid] = Stat(F(b, nid), F(b, b.const(s * s)))
            else:
                choice, rdef = chosen[nid]
                b.default_span = dag.spans.get(nid)  # rule-built nodes map to their node's line
                self.stats[nid] = self._apply(nid, node, choice, rdef)
                b.default_span = None
                self.rules_used[choice.name] = self.rules_used.get(choice.name, 0) + 1
        if self.errors:
            raise CompileError(self.errors, dag.sources)
        means = tuple(self.stats[o].mean.id for o in dag.outputs)
        variances = None
        outputs = means
        if self.config.want_variance:
            zero = b.const(0.0)
            variances = tuple((self.stats[o].var.id if self.stats[o].var is not None else zero)
                              for o in dag.outputs)
            outputs = means + variances
        unpruned = len(b.nodes)
        inputs = list(dag.inputs)
        smoothed = b.finish(inputs, outputs, dag.out_type, dag.entry, dag.sources,
                            regions=self.regions)
        return Smoothed(smoothed, means, variances, self.sigmas, unpruned, dict(self.rules_used))

    def _units(self, groups: dict[NodeId, int]):
        """Topological order of nodes, with each mc group as one unit (Kahn's algorithm)."""
        unit_of = {nid: groups.get(nid, nid) for nid in self.dag.nodes}
        deps: dict[object, set] = {}
        order: list[object] = []
        for nid, node in self.dag.nodes.items():
            u = unit_of[nid]
            if u not in deps:
                deps[u] = set()
                order.append(u)
            deps[u].update(unit_of[a] for a in node.args if unit_of[a] != u)
        users: dict[object, list] = {u: [] for u in order}
        for u in order:
            for d in deps[u]:
                users[d].append(u)
        pending = {u: len(deps[u]) for u in order}
        ready = [u for u in order if pending[u] == 0]
        ready.reverse()
        out = []
        while ready:
            u = ready.pop()
            out.append(u)
            for w in reversed(users[u]):
                pending[w] -= 1
                if pending[w] == 0:
                    ready.append(w)
        if len(out) != len(order):
            raise InternalError("mc groups are not convex")
        return out

    def _lower_group(self, g: int, groups: dict[NodeId, int]) -> None:
        members = [nid for nid in self.dag.nodes if groups.get(nid) == g]
        inside = set(members)
        users = {a for nid, node in self.dag.nodes.items() if nid not in inside for a in node.args}
        needed = [nid for nid in members if nid in users or nid in self.dag.outputs]
        random = {a for a in self.dag.nodes if a in self.stats and self.stats[a].random}
        body, externals, flags, key = build_region(self.dag, members, needed, random, self.ranges)
        n = int(self.schedule.choice(members[0])[0].param("n", "8"))
        b = self.b
        args = []
        for a, flag in zip(externals, flags):
            st = self.stats[a]
            args.append(st.mean.id)
            if flag == "r":
                args.append(st.var.id)
        args.append(b.input("#point", 0))
        self.regions[key] = body
        attrs = (key, n, self.config.seed, flags, self.config.pattern)
        gnode = b.add(Node("mc", tuple(args), "g", attrs))
        for k, nid in enumerate(needed):
            mean = b.add(Node("mc_mean", (gnode,), "f", (k,)))  # bools: probabilities
            var = b.add(Node("mc_var", (gnode,), "f", (k,)))
            self.stats[nid] = Stat(F(b, mean), F(b, var))
        self.rules_used[MC] = self.rules_used.get(MC, 0) + len(members)

    def _apply(self, nid: NodeId, node: Node, choice: RuleChoice, rdef) -> Stat:
        args = [self._as_float(self.stats[a]) for a in node.args]
        ctx = NodeCtx(self, nid, node, args, choice)
        out: Stat = self._in_range(nid, rdef.fn(ctx), args)
        if not rdef.guarded:
            return out
        var = fmax(out.v if isinstance(out.v, F) else F(self.b, self.b.const(out.v)), 0.0)
        small = None
        for s in args:
            if s.random:
                c = s.var <= TINY_VAR
                small = c if small is None else small.ap("and", c)
        plain = F(self.b, self.b.apply(node.op, [s.mean.id for s in args]))
        if self.b.node(plain.id).kind == "b":  # a smoothed bool is a float probability
            plain = where(plain, 1.0, 0.0)
        return Stat(where(small, plain, out.mean), where(small, 0.0, var))


    def _in_range(self, nid: NodeId, st: Stat, args: list[Stat]) -> Stat:
        """The node's true smoothed value is an average of values in its static range [lo, hi],
        so it lies there, and its variance is at most (hi - lo)^2 / 4: a rule's moments are
        projected onto those bounds (which can only bring them nearer the truth). A plain value
        is in range already; a NaN mean stays NaN (max and min keep their first operand).

        Not projected, because it cannot leave: an affine node (add, sub, neg, a product with
        or a quotient by a value that is not random) whose range is what interval arithmetic
        gives from its arguments' ranges. Every rule's mean of it is the same affine map of
        the arguments' means, which are in their ranges, and its variance at most
        (sd_a + sd_b)^2, within the cap (on zigzag's tuned variant the projection of such
        nodes was 29% of the frame time)."""
        lo, hi = self.ranges[nid]
        if (lo == -math.inf and hi == math.inf) or self.b.node(st.mean.id).kind == "b":
            return st
        node = self.dag.nodes[nid]
        if (node.op in ("add", "sub", "neg")
                or (node.op == "mul" and not (args[0].random and args[1].random))
                or (node.op == "div" and not args[1].random)) \
                and (lo, hi) == arithmetic_range(node, self.ranges):
            return st
        mean = st.mean if st.mean.id == nid else clip(st.mean, lo, hi)
        var = st.var
        if var is not None and lo > -math.inf and hi < math.inf:
            half = 0.5 * (hi - lo)
            var = fmin(var, half * half)
        return Stat(mean, var)

    def _as_float(self, s: Stat) -> Stat:
        """Rules see bools as floats: 0/1, or a probability once smoothed."""
        if self.b.node(s.mean.id).kind == "b":
            return Stat(where(s.mean, 1.0, 0.0), s.var)
        return s


def total(terms: list) -> F | float:
    """Sum of F values and floats; exact zeros build no node."""
    return reduce(add, terms, 0.0)


def lower(dag: Dag, schedule: Schedule, sigmas: Mapping[str, object],
          config: LowerConfig = LowerConfig()) -> Smoothed:
    """Smooth `dag` under `schedule`; `sigmas` names the random inputs (see module doc)."""
    return Lowerer(dag, schedule, sigmas, config).run()
