"""shd language core: parser, type checker, typed scalar DAG and reference interpreter.

Nothing in this package needs a C compiler; `shd_backend_c` builds on it, never the reverse.
"""
