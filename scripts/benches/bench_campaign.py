"""Campaign throughput: evaluation-like runs per CPU-hour at 0.1 m/s, with the perception
latency model (0.3 s) beside the same runs at 0.04 s (the two cycles of before).

More: ``docs/benchmarks.md`` (scripts.benches.bench_campaign).
"""

from __future__ import annotations

import resource
import tempfile
from pathlib import Path

from scripts.benches.figure import Figure
from vcan_sim.demo.campaign import CampaignOptions, run_campaign
from vcan_sim.demo.command import DEFAULT_LATENCY_S

SEEDS = (1, 2)
"""Tuning seeds: a benchmark never runs the evaluation set."""
JOBS = 2
OLD_LATENCY_S = 0.04


def _runs_per_cpu_hour(latency_s: float) -> float:
    """Runs per CPU-hour of the runs' processes: marsyard SEEDS at 0.1 m/s."""
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        options = CampaignOptions(
            scenarios=("marsyard",),
            seeds=SEEDS,
            speeds_m_s=(0.1,),
            out_dir=Path(out),
            jobs=JOBS,
            latency_s=latency_s,
        )
        result = run_campaign(options, log=lambda _line: None)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_s = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return len(result.ran) / (cpu_s / 3600.0)


def run() -> list[Figure]:
    old = _runs_per_cpu_hour(OLD_LATENCY_S)
    new = _runs_per_cpu_hour(DEFAULT_LATENCY_S)
    return [
        Figure(
            "campaign_runs_per_cpu_hour",
            new,
            "runs/CPUh",
            target=">= the 0.04 s latency's (marsyard seeds 1-2, 0.1 m/s, 2 jobs; all the "
            "runs' processes, render workers included)",
            baseline=old,
            baseline_name="latency 0.04 s",
        ),
    ]
