"""Errors of the command line itself."""


class UsageError(Exception):
    """A command-line argument that cannot be understood (exit code 2)."""
