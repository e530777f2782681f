"""Smoothing rules, their registry, schedules and lower().

A rule maps its inputs' moments (mean and variance nodes) to its output's moments, built out
of primitive ops with `F` arithmetic: no C and no numpy inside a rule, so every rule runs
unchanged on the interpreter and on the C backend.

Importing the package registers every rule (each rule module registers its own in
registry.RULES), so `registry` is complete wherever it is used.
"""
from . import registry  # noqa: F401  (first: the rule modules register into it)
from . import (compact, dorn, exact, gabor, gaussian_arith, gaussian_piecewise,  # noqa: F401
               gaussian_unary)
