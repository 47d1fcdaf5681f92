"""Command-line tools over the core and the simulator (evaluation, experiments, benchmarks)."""
