"""The whole ``morca demo`` on fig13 with its default settings: the 100 m traverse.

More: ``docs/benchmarks.md`` (scripts.benches.bench_demo).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from scripts.benches.figure import Figure
from vcan_sim.demo.run import DemoOptions, run_demo
from vcan_sim.scenarios.reader import load_scenario


def run() -> list[Figure]:
    with tempfile.TemporaryDirectory(prefix="bench-demo-") as out:
        result = run_demo(DemoOptions(scenario=load_scenario("fig13"), out_dir=Path(out)))
    report = result.report
    note = "" if report["goal_reached"] else f" (goal NOT reached: {report['end_reason']})"
    return [
        Figure("fig13_wall_s", report["wall_s"], "s", target="<= 100 s" + note),
        Figure("fig13_rtf", report["rtf"], "x_real", target=">= 10x real time" + note),
        Figure("fig13_rtf_cpu", report["sim_s"] / report["cpu_s"], "x_cpu", target="(CPU time)"),
    ]
