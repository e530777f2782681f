"""Schedules: an immutable mapping from DAG node id to rule choice, with a default.

A `RuleChoice` is a rule name plus parameters, written `gaussian`, `gaussian:rho=affine` or
`mc:16` (the bare value is the rule's main parameter). A `Schedule` serialises to JSON with
sorted keys and has a content hash; missing node ids take the default choice. Node ids are
structural, so a saved schedule still applies after whitespace or comment edits.

A schedule may also carry the constants its lowering used, so that a saved one rebuilds the
very variant it was measured as: the Monte-Carlo `seed` of its mc groups, and the `rho`
correlations that its `rho=sampled` choices were given (estimated by the tuner on its
tuning points), keyed "NODE-ID i j" for the arguments i, j of that node. And it may presample:
`presample` (n, share) smooths at a part of the footprint and averages n samples of the rest
(lang/presample.py).
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

SCHEDULE_VERSION = 1
MC = "mc"  # the Monte-Carlo rule's name; its main parameter is n, the samples of a group


class ChoiceError(ValueError):
    """A rule choice that cannot be parsed (the CLI turns it into a usage error)."""


@dataclass(frozen=True, order=True)
class RuleChoice:
    name: str
    params: tuple[tuple[str, str], ...] = ()

    @staticmethod
    def parse(text: str) -> "RuleChoice":
        text = text.strip()
        name, _, rest = text.partition(":")
        if not name or not name.replace("_", "").isalnum():
            raise ChoiceError(f"bad rule '{text}': expected NAME or NAME:PARAM=VALUE,...")
        params: dict[str, str] = {}
        for part in filter(None, (p.strip() for p in rest.split(","))):
            key, eq, value = part.partition("=")
            if not eq:
                key, value = "n" if name == MC else "value", key
            if not key or not value or key in params:
                raise ChoiceError(f"bad rule '{text}': parameter '{part}'")
            params[key.strip()] = value.strip()
        return RuleChoice(name, tuple(sorted(params.items())))

    def param(self, key: str, default: str | None = None) -> str | None:
        return dict(self.params).get(key, default)

    def __str__(self) -> str:
        if not self.params:
            return self.name
        if self.name == MC and [k for k, _ in self.params] == ["n"]:
            return f"mc:{self.params[0][1]}"
        return self.name + ":" + ",".join(f"{k}={v}" for k, v in self.params)


@dataclass(frozen=True)
class Schedule:
    default: RuleChoice = RuleChoice("gaussian")
    choices: Mapping[str, RuleChoice] = field(default_factory=dict)
    seed: int | None = None  # the Monte-Carlo seed it was measured with (None: the caller's)
    rho: Mapping[tuple[str, int, int], float] = field(default_factory=dict)  # sampled rho
    # (n, share): smooth at the footprint's variance times 1 - share, and average that over n
    # pattern samples at the variance times share (lang/presample.py); None: smooth it all
    presample: tuple[int, float] | None = None

    def __post_init__(self):
        object.__setattr__(self, "choices", MappingProxyType(dict(sorted(self.choices.items()))))
        object.__setattr__(self, "rho", MappingProxyType(dict(sorted(self.rho.items()))))
        if self.presample is not None:
            n, share = self.presample
            if not (isinstance(n, int) and n >= 1 and 0.0 < float(share) < 1.0):
                raise ChoiceError("presampling takes n >= 1 samples and a share in (0, 1), "
                                  f"got {n} and {share}")
            object.__setattr__(self, "presample", (n, float(share)))

    def with_presample(self, presample: tuple[int, float] | None) -> "Schedule":
        return Schedule(self.default, self.choices, self.seed, self.rho, presample)

    @staticmethod
    def uniform(rule: str | RuleChoice) -> "Schedule":
        return Schedule(rule if isinstance(rule, RuleChoice) else RuleChoice.parse(rule))

    def choice(self, nid: str) -> tuple[RuleChoice, bool]:
        """The choice for a node and whether it was given explicitly (not the default)."""
        if nid in self.choices:
            return self.choices[nid], True
        return self.default, False

    def with_choice(self, nid: str, choice: RuleChoice) -> "Schedule":
        return Schedule(self.default, {**self.choices, nid: choice}, self.seed, self.rho,
                        self.presample)

    def with_constants(self, seed: int | None, rho_table: Mapping[tuple, float]) -> "Schedule":
        """This schedule carrying `seed` and the entries of `rho_table` that its rho=sampled
        choices read (a table of every node's estimates shrinks to what is used)."""
        sampled = {nid for nid, c in self.choices.items() if c.param("rho") == "sampled"}
        if self.default.param("rho") == "sampled":
            sampled = None  # every node may read one
        rho = {k: float(v) for k, v in rho_table.items() if sampled is None or k[0] in sampled}
        return Schedule(self.default, self.choices, seed, rho, self.presample)

    def to_json(self) -> dict:
        out = {"version": SCHEDULE_VERSION, "default": str(self.default),
               "rules": {k: str(v) for k, v in self.choices.items()}}
        if self.seed is not None:
            out["seed"] = self.seed
        if self.rho:
            out["rho"] = {f"{n} {i} {j}": v for (n, i, j), v in self.rho.items()}
        if self.presample is not None:
            out["presample"] = {"n": self.presample[0], "share": self.presample[1]}
        return out

    def dumps(self) -> str:
        return json.dumps(self.to_json(), sort_keys=True, indent=1)

    @staticmethod
    def from_json(data: object) -> "Schedule":
        if not isinstance(data, dict) or data.get("version") != SCHEDULE_VERSION:
            raise ChoiceError(f"not a version-{SCHEDULE_VERSION} shd schedule")
        rules = data.get("rules", {})
        if not isinstance(rules, dict) or not isinstance(data.get("default", "gaussian"), str):
            raise ChoiceError("a schedule has 'default' (a rule) and 'rules' (node id -> rule)")
        seed, rho = data.get("seed"), data.get("rho", {})
        if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)
                                 or seed < 0):
            raise ChoiceError("a schedule's 'seed' is a whole number >= 0")
        if not isinstance(rho, dict):
            raise ChoiceError("a schedule's 'rho' maps \"NODE-ID i j\" to a correlation")
        table = {}
        for k, v in rho.items():
            parts = str(k).split()
            if (len(parts) != 3 or not parts[1].isdigit() or not parts[2].isdigit()
                    or isinstance(v, bool) or not isinstance(v, (int, float))
                    or not -1.0 <= v <= 1.0):
                raise ChoiceError(f"a schedule's 'rho' entry '{k}': expected \"NODE-ID i j\" "
                                  "and a correlation in [-1, 1]")
            table[(parts[0], int(parts[1]), int(parts[2]))] = float(v)
        pre = data.get("presample")
        if pre is not None:
            if not (isinstance(pre, dict) and set(pre) == {"n", "share"}
                    and isinstance(pre["n"], int) and not isinstance(pre["n"], bool)
                    and isinstance(pre["share"], (int, float))
                    and not isinstance(pre["share"], bool)):
                raise ChoiceError("a schedule's 'presample' is {\"n\": SAMPLES, \"share\": S}")
            pre = (pre["n"], pre["share"])
        return Schedule(RuleChoice.parse(data.get("default", "gaussian")),
                        {str(k): RuleChoice.parse(str(v)) for k, v in rules.items()}, seed,
                        table, pre)

    def content_hash(self) -> str:
        text = json.dumps(self.to_json(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]
