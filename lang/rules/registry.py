"""The rule registry: (op, rule name) → RuleDef. Rule names are stable: they appear in saved
schedules. `mc` is structural (lower() evaluates groups of mc nodes by sampling), so it is
registered for every language op without a function."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from ..ops import OPS

LANGUAGE_OPS = [n for n, o in OPS.items() if o.fn is not None and not o.internal]
RHO = ("zero", "affine", "sampled")
MC_SIZES = ("2", "4", "8", "16", "32")


@dataclass(frozen=True)
class RuleDef:
    name: str
    op: str
    fn: Callable | None  # fn(ctx: NodeCtx) -> Stat (lang/rules/stat.py); None for mc
    doc: str
    params: dict[str, tuple[str, ...]] = field(default_factory=dict)  # allowed, default first
    guarded: bool = True  # lower() gives the plain op where every random argument's variance is ~0


RULES: dict[tuple[str, str], RuleDef] = {}


def rule(name: str, *ops: str, params: dict[str, tuple[str, ...]] | None = None,
         guarded: bool = True):
    """Register `fn(ctx: NodeCtx) -> Stat` as rule `name` for each of `ops`. Its docstring is
    the rule's doc; `params` maps each parameter to its allowed values, the default first;
    `guarded` rules give way to the plain op where every random argument's variance is ~0."""
    def register(fn):
        for op in ops:
            if op not in OPS:
                raise KeyError(f"rule {name} names unknown op {op}")
            if (op, name) in RULES:
                raise KeyError(f"rule {name} registered twice for {op}")
            RULES[(op, name)] = RuleDef(name, op, fn, (fn.__doc__ or "").strip(),
                                        dict(params or {}), guarded)
        return fn
    return register


def rules_for(op: str) -> list[str]:
    _load()
    return sorted(name for (o, name) in RULES if o == op)


def get(op: str, name: str) -> RuleDef | None:
    _load()
    return RULES.get((op, name))


def all_rule_names() -> list[str]:
    _load()
    return sorted({name for _, name in RULES})


def check_choice(choice) -> None:
    """ChoiceError unless some op has the rule `choice` names, with these parameter values
    (a schedule's default applies to every op that has its rule; the others fall back)."""
    from .schedule import ChoiceError

    names = all_rule_names()
    if choice.name not in names:
        raise ChoiceError(f"unknown rule '{choice.name}' (rules: {', '.join(names)})")
    allowed = params_of(choice.name)
    for key, value in choice.params:
        if key not in allowed:
            raise ChoiceError(f"rule '{choice.name}' has no parameter '{key}'"
                              + (f" (its parameters: {', '.join(sorted(allowed))})"
                                 if allowed else ""))
        if value not in allowed[key]:
            raise ChoiceError(f"rule '{choice}': {key} must be one of "
                              f"{', '.join(sorted(allowed[key], key=_natural))}")


def _natural(v: str):
    return (0, int(v), "") if v.isdigit() else (1, 0, v)


def params_of(name: str) -> dict[str, set[str]]:
    """Every parameter any op's `name` rule accepts, with the allowed values."""
    _load()
    out: dict[str, set[str]] = {}
    for (_, n), d in RULES.items():
        if n == name:
            for k, vals in d.params.items():
                out.setdefault(k, set()).update(vals)
    return out


_loaded = False


def _load() -> None:
    """Import the rule modules (they register themselves) on first use."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    from . import (compact, dorn, exact, gabor, gaussian_arith, gaussian_piecewise,  # noqa: F401
                   gaussian_unary)
    for op in LANGUAGE_OPS:
        RULES[(op, "mc")] = RuleDef("mc", op, None, "Monte Carlo on n samples of the group's "
                                    "inputs", {"n": MC_SIZES}, guarded=False)
