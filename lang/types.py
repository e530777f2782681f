"""The types of shd values. Vectors are float-only (GLSL's vec2/3/4); `int` exists only at
compile time (loop counters and constants) and never reaches the DAG."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Type:
    name: str
    lanes: int  # scalar lanes once scalarized; 0 for void and the error type

    def __str__(self) -> str:
        return self.name

    @property
    def is_vector(self) -> bool:
        return self.name.startswith("vec")


FLOAT = Type("float", 1)
BOOL = Type("bool", 1)
INT = Type("int", 1)
VEC2 = Type("vec2", 2)
VEC3 = Type("vec3", 3)
VEC4 = Type("vec4", 4)
VOID = Type("void", 0)
ERROR = Type("<error>", 0)  # poisoned value: suppresses cascades of follow-on errors

BY_NAME = {t.name: t for t in (FLOAT, BOOL, INT, VEC2, VEC3, VEC4, VOID)}


def vec_of(lanes: int) -> Type:
    return {1: FLOAT, 2: VEC2, 3: VEC3, 4: VEC4}[lanes]


def is_floaty(t: Type) -> bool:
    """float or a float vector: the types arithmetic builtins accept."""
    return t == FLOAT or t.is_vector


# Compile-time ints are 64-bit, like C's int64_t: a literal or a result outside this range is
# a located error, not an ever-growing Python int (nor one that float() cannot convert).
INT_MIN, INT_MAX = -(2**63), 2**63 - 1


def int_fits(k: int) -> bool:
    return INT_MIN <= k <= INT_MAX
