"""Benchmarks run by ``scripts/bench``; one module per area, each with ``run()``."""
