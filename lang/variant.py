"""variant: (program, binding, choice, seed) → Variant, the one pipeline from a typed program
to what a backend runs.

    program (typed DAG) ─┐
    binding (what varies,├─▶ variant() ─▶ Variant: lowered DAG + input layout + content key
      what is random)    │                   ├─▶ interpreter (lang/interp.py, the definition)
    choice (plain, a     │                   └─▶ backend_c (emit → gcc → ctypes; timing)
      schedule, or N-    ┘
      sample supersampling)

Every command and every measurement builds its programs here: render and the ground truth,
the tuner's evaluation and re-measurement, `shd eval`, `emit-c`, `dag` and the REPL. The
choice is plain (the program as written), `smooth` (a schedule of rules: a uniform rule is a
schedule with only a default) or `supersample` (the whole program as one Monte-Carlo group
of N samples, what a renderer's supersampling computes). Monte-Carlo groups draw from
`choice.pattern` (lang/patterns.py) on streams keyed by `seed` (a schedule that carries its
own seed keeps it: it rebuilds the variant it was measured as).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from . import patterns, presample
from .binding import Binding, Layout
from .dag import Dag
from .ops import OPS
from .diagnostics import InternalError
from .rules.lower import LowerConfig, lower
from .rules.schedule import MC, RuleChoice, Schedule

MODES = ("plain", "smooth", "supersample")


@dataclass(frozen=True)
class Choice:
    """What a variant computes from its program (see the module doc)."""

    mode: str = "plain"
    schedule: Schedule | None = None  # mode "smooth"
    samples: int = 0  # mode "supersample"
    pattern: str = patterns.DEFAULT

    def __post_init__(self):
        if self.mode not in MODES or (self.mode == "smooth") != (self.schedule is not None) \
                or (self.mode == "supersample") != (self.samples >= 1):
            raise InternalError(f"inconsistent variant choice {self!r}")

    @staticmethod
    def plain() -> "Choice":
        return Choice()

    @staticmethod
    def smooth(schedule: Schedule | str, pattern: str = patterns.DEFAULT) -> "Choice":
        """Under a schedule, or a uniform rule given as text ('gaussian', 'mc:8')."""
        if isinstance(schedule, str):
            schedule = Schedule.uniform(schedule)
        return Choice("smooth", schedule, 0, pattern)

    @staticmethod
    def supersample(samples: int, pattern: str = patterns.DEFAULT) -> "Choice":
        return Choice("supersample", None, samples, pattern)

    def label(self) -> str:
        if self.mode == "smooth":
            return f"smoothed ({self.schedule.default if not self.schedule.choices else 'schedule'})"
        if self.mode == "supersample":
            return f"supersampled, {self.samples} samples, {self.pattern} pattern"
        return "plain"


@dataclass(frozen=True)
class Variant:
    """A program made ready for a backend: `dag` is what runs (the program itself when plain;
    its outputs are the mean lanes, then the variance lanes when asked for), `layout` the
    order its entry point takes the input lanes in."""

    program: Dag
    binding: Binding
    choice: Choice
    seed: int
    dag: Dag
    layout: Layout
    means: int  # output lanes that are means; the rest (if any) are variances

    @property
    def key(self) -> str:
        """A content key: equal keys run the same code on the same input layout."""
        text = "|".join((",".join(self.dag.nodes), ",".join(self.dag.outputs),
                         repr(self.layout)))
        return hashlib.blake2b(text.encode(), digest_size=12).hexdigest()

    @property
    def samples(self) -> int:
        """Draws per point of its largest Monte-Carlo group (1 without any): how much work a
        point costs, which decides how many points a backend call takes at once."""
        return max([nd.attrs[1] for nd in self.dag.nodes.values() if OPS[nd.op].group] or [1])

    def pack(self, values: Mapping[str, object], n: int | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
        """Input values by name (uniforms as numbers) as the entry point's arrays."""
        return self.layout.pack(self.dag, values, n)


def variant(program: Dag, binding: Binding, choice: Choice = Choice(), seed: int = 0, *,
            variance: bool = False, rho_table: Mapping[tuple, float] | None = None,
            sample_points: Mapping[str, np.ndarray] | None = None) -> Variant:
    """`program` under `choice`, its random lanes and per-point inputs given by `binding`.
    `variance`: a smoothed variant also outputs each lane's variance (a supersampled one: the
    variance of f over its samples). `rho_table` or
    `sample_points`: the constants of rho=sampled choices, or representative input values
    to estimate them from (a schedule's own `rho` takes precedence). CompileError for a
    schedule that does not fit the program."""
    binding.checked(program)
    sigmas = binding.sigma_map()
    if choice.mode == "plain":
        dag, means = program, len(program.outputs)
    elif choice.mode == "supersample":
        cfg = LowerConfig(want_variance=variance, seed=seed, any_mc_size=True,
                          pattern=choice.pattern)
        whole = Schedule(RuleChoice(MC, (("n", str(choice.samples)),)))
        sm = lower(program, whole, sigmas, cfg)
        dag, means = sm.dag, len(sm.means)
    else:
        schedule = choice.schedule
        if schedule.seed is not None:
            seed = schedule.seed
        if schedule.rho:
            rho_table = schedule.rho
        cfg = LowerConfig(want_variance=variance, seed=seed, pattern=choice.pattern,
                          rho_table=rho_table, sample_points=sample_points)
        pre = schedule.presample
        inner, outer = (sigmas, None) if pre is None else presample.split_sigmas(sigmas, pre[1])
        sm = lower(program, schedule, inner, cfg)
        dag, means = sm.dag, len(sm.means)
        if outer is not None:  # smoothed at part of the footprint, sampled over the rest
            dag = presample.presampled(dag, outer, pre[0], seed, choice.pattern, means)
    return Variant(program, binding, choice, seed, dag, binding.layout(dag), means)

