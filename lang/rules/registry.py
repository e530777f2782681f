"""The rule registry: (op, rule name) → RuleDef. Rule names are stable: they appear in saved
schedules. `mc` is structural (lower() evaluates groups of mc nodes by sampling), so it is
registered for every language op without a function."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from ..ops import OPS
from .schedule import MC, ChoiceError

LANGUAGE_OPS = [n for n, o in OPS.items() if o.fn is not None and not o.internal]
RHO = ("zero", "affine", "sampled")
MC_SIZES = ("2", "4", "8", "16", "32")
# What a schedule's default rule becomes at an op that does not have it, in order.
FALLBACK = {"gaussian": ("gaussian", "box", "exact"), "dorn": ("dorn", "exact"),
            "box": ("box", "gaussian", "exact"), "tent": ("tent", "box", "gaussian", "exact"),
            "truncated": ("truncated", "tent", "box", "gaussian", "exact")}


# The rules one can name for a whole program (--rule, the REPL's table), in the order listed.
UNIFORM_RULES = ("exact", "dorn", "gaussian", "box", "tent", "truncated", MC)


def fallbacks(name: str) -> tuple[str, ...]:
    """The rules tried, in order, where a default of `name` applies."""
    return FALLBACK.get(name, (name,))


@dataclass(frozen=True)
class RuleDef:
    name: str
    op: str
    fn: Callable | None  # fn(ctx: NodeCtx) -> Stat (lang/rules/stat.py); None for mc
    doc: str
    params: dict[str, tuple[str, ...]] = field(default_factory=dict)  # allowed, default first
    guarded: bool = True  # lower() gives the plain op where every random argument's variance is ~0


RULES: dict[tuple[str, str], RuleDef] = {}
# Monte Carlo applies to every language op: lower() evaluates each group of mc nodes by
# sampling, so the rule has no function; the other rules register from their modules
# (imported by this package's __init__).
for _op in LANGUAGE_OPS:
    RULES[(_op, MC)] = RuleDef(MC, _op, None, "Monte Carlo on n samples of the group's "
                                 "inputs", {"n": MC_SIZES}, guarded=False)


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
    return sorted(name for (o, name) in RULES if o == op)


def get(op: str, name: str) -> RuleDef | None:
    return RULES.get((op, name))


def all_rule_names() -> list[str]:
    return sorted({name for _, name in RULES})


def check_choice(choice) -> None:
    """ChoiceError unless some op has the rule `choice` names, with these parameter values
    (a schedule's default applies to every op that has its rule; the others fall back)."""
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
    out: dict[str, set[str]] = {}
    for (_, n), d in RULES.items():
        if n == name:
            for k, vals in d.params.items():
                out.setdefault(k, set()).update(vals)
    return out
