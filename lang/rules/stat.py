"""Moments of one value during lowering, and what a rule sees of its node."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..dag import Node, NodeId
from ..frag import F, sqrt

if TYPE_CHECKING:
    from .lower import Lowerer
    from .schedule import RuleChoice


@dataclass(frozen=True)
class Stat:
    """Mean and variance nodes; var None means the value is deterministic (variance 0)."""

    mean: F
    var: F | None

    @property
    def random(self) -> bool:
        return self.var is not None

    @property
    def v(self) -> F | float:
        return self.var if self.var is not None else 0.0

    @property
    def sigma(self) -> F | float:
        return sqrt(self.var) if self.var is not None else 0.0


@dataclass
class NodeCtx:
    """What a rule function gets: the original node, its inputs' moments, the choice."""

    lower: "Lowerer"
    nid: NodeId
    node: Node
    args: list[Stat]
    choice: "RuleChoice"

    @property
    def b(self):
        return self.lower.b

    def const(self, x: float) -> F:
        return F(self.lower.b, self.lower.b.const(float(x)))

    def param(self, key: str, default: str) -> str:
        return self.choice.param(key, default)

    def arg_const(self, i: int) -> float | None:
        """The value of argument i if it is a compile-time constant."""
        s = self.args[i]
        return s.mean.value if (s.var is None and s.mean.is_const) else None

    def plain_arg(self, i: int) -> bool:
        """Whether argument i's mean is the plain program's value of that argument (its own
        node: a random input, or exact nodes over them), so an op over plain arguments can be
        the plain program's node."""
        a = self.node.args[i]
        return self.lower.stats[a].mean.id == a

    def plain_args(self) -> bool:
        return all(self.plain_arg(i) for i in range(len(self.node.args)))

    def cov(self, i: int, j: int) -> F | float:
        """Cov(arg i, arg j) under the choice's `rho` parameter (zero, affine or sampled)."""
        return self.lower.covariance(self, i, j, self.param("rho", "zero"))
