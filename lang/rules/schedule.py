"""Schedules: an immutable mapping from DAG node id to rule choice, with a default.

A `RuleChoice` is a rule name plus parameters, written `gaussian`, `gaussian:rho=affine` or
`mc:16` (the bare value is the rule's main parameter). A `Schedule` serialises to JSON with
sorted keys and has a content hash; missing node ids take the default choice. Node ids are
structural, so a saved schedule still applies after whitespace or comment edits.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

SCHEDULE_VERSION = 1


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
                key, value = "n" if name == "mc" else "value", key
            if not key or not value or key in params:
                raise ChoiceError(f"bad rule '{text}': parameter '{part}'")
            params[key.strip()] = value.strip()
        return RuleChoice(name, tuple(sorted(params.items())))

    def param(self, key: str, default: str | None = None) -> str | None:
        return dict(self.params).get(key, default)

    def __str__(self) -> str:
        if not self.params:
            return self.name
        if self.name == "mc" and [k for k, _ in self.params] == ["n"]:
            return f"mc:{self.params[0][1]}"
        return self.name + ":" + ",".join(f"{k}={v}" for k, v in self.params)


@dataclass(frozen=True)
class Schedule:
    default: RuleChoice = RuleChoice("gaussian")
    choices: Mapping[str, RuleChoice] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "choices", MappingProxyType(dict(sorted(self.choices.items()))))

    @staticmethod
    def uniform(rule: str | RuleChoice) -> "Schedule":
        return Schedule(rule if isinstance(rule, RuleChoice) else RuleChoice.parse(rule))

    def choice(self, nid: str) -> tuple[RuleChoice, bool]:
        """The choice for a node and whether it was given explicitly (not the default)."""
        if nid in self.choices:
            return self.choices[nid], True
        return self.default, False

    def with_choice(self, nid: str, choice: RuleChoice) -> "Schedule":
        return Schedule(self.default, {**self.choices, nid: choice})

    def to_json(self) -> dict:
        return {"version": SCHEDULE_VERSION, "default": str(self.default),
                "rules": {k: str(v) for k, v in self.choices.items()}}

    def dumps(self) -> str:
        return json.dumps(self.to_json(), sort_keys=True, indent=1)

    @staticmethod
    def from_json(data: object) -> "Schedule":
        if not isinstance(data, dict) or data.get("version") != SCHEDULE_VERSION:
            raise ChoiceError(f"not a version-{SCHEDULE_VERSION} shd schedule")
        rules = data.get("rules", {})
        if not isinstance(rules, dict) or not isinstance(data.get("default", "gaussian"), str):
            raise ChoiceError("a schedule has 'default' (a rule) and 'rules' (node id -> rule)")
        return Schedule(RuleChoice.parse(data.get("default", "gaussian")),
                        {str(k): RuleChoice.parse(str(v)) for k, v in rules.items()})

    def content_hash(self) -> str:
        text = json.dumps(self.to_json(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]
