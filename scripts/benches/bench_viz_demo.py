"""What recording costs the demo: fig13 with ``run.mcap`` beside the same run without.

More: ``docs/benchmarks.md`` (scripts.benches.bench_viz_demo).
"""

from __future__ import annotations

import os
import statistics
import tempfile
from pathlib import Path
from typing import Any

from scripts.benches.figure import Figure
from vcan_sim.demo.run import DemoOptions, run_demo
from vcan_sim.demo.view import MCAP_FILE
from vcan_sim.scenarios.reader import load_scenario

PAIRS = int(os.environ.get("MORCA_BENCH_VIZ_PAIRS", "1"))


def fly(*, record: bool) -> tuple[dict[str, Any], float, float]:
    """(report, MB of run.mcap, CPU s of the view's worker thread; 0 without)."""
    with tempfile.TemporaryDirectory(prefix="bench-viz-demo-") as out:
        result = run_demo(
            DemoOptions(scenario=load_scenario("fig13"), out_dir=Path(out), record_mcap=record)
        )
        path = Path(out) / MCAP_FILE
        size_mb = path.stat().st_size / 1e6 if path.exists() else 0.0
    worker_s = result.view_stats.worker_cpu_s if result.view_stats is not None else 0.0
    return result.report, size_mb, worker_s


def run() -> list[Figure]:
    walls: dict[bool, list[float]] = {False: [], True: []}
    cpus: dict[bool, list[float]] = {False: [], True: []}
    sizes: list[float] = []
    workers: list[float] = []
    reached = True
    for _ in range(PAIRS):
        for record in (False, True):
            report, size_mb, worker_s = fly(record=record)
            reached = reached and bool(report["goal_reached"])
            walls[record].append(report["wall_s"])
            cpus[record].append(report["cpu_s"])
            if record:
                sizes.append(size_mb)
                workers.append(worker_s)
    wall_off, wall_on = statistics.median(walls[False]), statistics.median(walls[True])
    cpu_off, cpu_on = statistics.median(cpus[False]), statistics.median(cpus[True])
    note = "" if reached else " (goal NOT reached in a run)"
    return [
        Figure("fig13_wall_s_no_recording", wall_off, "s", target="(baseline)" + note),
        Figure(
            "fig13_wall_s_recording",
            wall_on,
            "s",
            baseline=wall_off,
            baseline_name="fig13_wall_s_no_recording",
        ),
        Figure(
            "fig13_recording_overhead_pct",
            100.0 * (wall_on - wall_off) / wall_off,
            "%",
            target=f"<= 5 % ({PAIRS} pair(s), medians)",
        ),
        Figure(
            "fig13_recording_cpu_overhead_pct",
            100.0 * (cpu_on - cpu_off) / cpu_off,
            "%",
            target=f"(CPU time: {cpu_off:.0f} s without)",
        ),
        Figure(
            "fig13_view_worker_cpu_s",
            statistics.median(workers),
            "s",
            target="the recorder's own thread (decoding, encoding, logging)",
            baseline=cpu_off,
            baseline_name="the run's CPU time without recording",
        ),
        Figure("fig13_mcap_mb", statistics.median(sizes), "MB", target="<= 50 MB"),
    ]


if __name__ == "__main__":
    for figure in run():
        print(figure)
