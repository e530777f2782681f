"""shd_tuner: the genetic search over schedules for time–error Pareto frontiers (docs/benchmark.md
§9–§10), its evaluators, the re-measurement of frontiers on full frames, and the report."""
