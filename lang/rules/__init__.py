"""Smoothing rules, their registry, schedules and lower().

A rule maps its inputs' moments (mean and variance nodes) to its output's moments, built out
of primitive ops with `F` arithmetic: no C and no numpy inside a rule, so every rule runs
unchanged on the interpreter and on the C backend.
"""
