"""The whole ``morca demo`` on fig13 with its default settings: the 100 m traverse.

More: ``docs/benchmarks.md`` (scripts.benches.bench_demo).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from scripts.benches.figure import Figure
from vcan_sim.demo.command import DEFAULT_LATENCY_S
from vcan_sim.demo.run import DemoOptions, run_demo
from vcan_sim.scenarios.reader import load_scenario

OLD_LATENCY_S = 0.04
"""The two cycles of latency before the latency model: the baseline of the same run."""


def _fig13(latency_s: float) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="bench-demo-") as out:
        options = DemoOptions(
            scenario=load_scenario("fig13"), out_dir=Path(out), latency_s=latency_s
        )
        return run_demo(options).report


def run() -> list[Figure]:
    old = _fig13(OLD_LATENCY_S)
    report = _fig13(DEFAULT_LATENCY_S)
    note = "" if report["clean"] else f" (NOT clean: {report['failure_cause']})"
    return [
        Figure(
            "fig13_wall_s",
            report["wall_s"],
            "s",
            target="<= 100 s on 2 cores" + note,
            baseline=old["wall_s"],
            baseline_name=f"latency {OLD_LATENCY_S:g} s",
        ),
        Figure("fig13_rtf", report["rtf"], "x_real", target=">= 10x real time" + note),
        Figure("fig13_rtf_cpu", report["sim_s"] / report["cpu_s"], "x_cpu", target="(CPU time)"),
        Figure(
            "fig13_cpu_s_per_sim_s",
            report["cpu_s"] / report["sim_s"],
            "s/sim_s",
            target="(the demo process's CPU, all threads, beside the wall time)",
            baseline=old["cpu_s"] / old["sim_s"],
            baseline_name=f"latency {OLD_LATENCY_S:g} s",
        ),
    ]
