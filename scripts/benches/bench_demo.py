"""The whole ``morca demo`` on fig13 with its default settings: the 100 m traverse.

Plant (pybullet, nine ECUs, stereo rendered every 2 s of sim time), pilot service (CAN
drivers, the pilot, SGBM elevation maps), zenoh stereo and a signed MAVLink ground
station, in one process on a python-can ``virtual`` bus in lockstep at 50 Hz and 0.1 m/s
(``vcan_sim.demo.run.run_demo``, exactly what ``morca demo --scenario fig13`` runs).

- ``fig13_wall_s``: wall time from the first cycle to the goal (100, 0) m (about 1,000 s
  of sim time). Target: ≤ 100 s on this machine.
- ``fig13_rtf``: sim seconds per wall second over the same span.
- ``fig13_rtf_cpu``: sim seconds per second of the process's CPU time (all threads): less
  sensitive than the wall clock to the other work on a shared machine.

One run (it takes minutes); the set-up before the first cycle (~1 s) is not counted.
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
