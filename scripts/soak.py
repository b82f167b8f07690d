"""The soak: missions in a loop in wall mode for a set time, and what the service leaks.

``python -m scripts.soak --minutes 60 [--out soak.json]`` from the project root
(``scripts/soak`` does that). The rig is the load rig's (``vcan_sim.harness.load``):
``morca sim`` as a process in a private network namespace, the service on a thread of
this process in wall mode, a signed ground station, and beside them a bare 50 Hz loop
(``scripts.benches.load_ticker``) and a zenoh subscriber process on every key. Missions:
MOVE_TO the corners of a 1.5 m square in turn, at 0.3 m/s; each counts as completed when
MISSION_ITEM_REACHED arrives and the plant's truth is within 0.15 m of its goal.

At least two missions run, however short the time. A mission not done within 60 s of its
window is counted and left (on a starved machine wall mode cannot keep its 20 ms: the pilot
stops safely, and the soak's operator re-arms). Recorded: this process's RSS, open file
descriptors and threads every 10 s (the first sample after the first mission, once imports
and caches are warm; the rig's own recording is cut to its last rows after each mission, so
the growth is the service's), cycle overruns and those no stall of the bare loop explains
(``scripts.benches.bench_load.not_machine``), telemetry cycles the subscriber missed,
missions completed and where they ended. Targets (issue 18): RSS growth ≤ 2 MB per hour, fds
and threads flat, 0 overruns not attributable to the machine, 0 telemetry lost, every
mission completed at its true goal. The figures are measured and printed, never asserted
(``tests/e2e/test_soak.py`` runs a 30-second soak and checks what does not depend on the
machine's speed).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink.mission_codec import encode
from pilot.commands import MoveTo
from scripts.benches.bench_load import not_machine, telemetry_counts, ticker
from vcan_sim.harness.ground_station import AUTO_MODE
from vcan_sim.harness.load import ARM, LoadProcess, LoadRig, Window, load_rig
from vcan_sim.harness.rig import RigError

CORNERS = ((1.5, 0.0), (1.5, 1.5), (0.0, 1.5), (0.0, 0.0))
SPEED_M_S = 0.3
GOAL_TOLERANCE_M = 0.15
SAMPLE_EVERY_S = 10.0
ARM_TIMEOUT_S = 30.0
MIN_MISSIONS = 2
"""Missions a soak runs whatever its time: the samples are taken between missions."""


@dataclass
class Sample:
    """One look at this process (the service's): seconds since start, RSS, fds, threads."""

    t_s: float
    rss_kb: int
    fds: int
    threads: int


def sample(t_s: float) -> Sample:
    status = Path("/proc/self/status").read_text(encoding="ascii")
    fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
    return Sample(
        t_s=round(t_s, 1),
        rss_kb=int(fields["VmRSS"].split()[0]),
        fds=len(os.listdir("/proc/self/fd")),
        threads=int(fields["Threads"]),
    )


@dataclass
class Soak:
    """What ``run`` measured (see the module docstring)."""

    seconds: float = 0.0
    missions: int = 0
    reached: int = 0
    """Missions the pilot reported done (MISSION_ITEM_REACHED) in their window."""
    at_goal: int = 0
    """Of those, the ones whose truth was within ``GOAL_TOLERANCE_M`` of the goal."""
    worst_goal_error_m: float = 0.0
    reached_errors_m: list[float] = field(default_factory=list)
    """Truth to goal of each mission reported done."""
    cycles: int = 0
    overruns: int = 0
    overruns_not_machine: int = 0
    telemetry_received: int = 0
    telemetry_lost: int = 0
    resumes: int = 0
    samples: list[Sample] = field(default_factory=list)

    @property
    def rss_growth_mb_per_h(self) -> float:
        first, last = self.samples[0], self.samples[-1]
        hours = (last.t_s - first.t_s) / 3600.0
        return (last.rss_kb - first.rss_kb) / 1024.0 / hours if hours > 0 else math.nan

    def figures(self) -> dict[str, Any]:
        first, last = self.samples[0], self.samples[-1]
        return {
            "seconds": round(self.seconds, 1),
            "missions": self.missions,
            "missions_reached": self.reached,
            "missions_at_goal": self.at_goal,
            "worst_goal_error_m": round(self.worst_goal_error_m, 3),
            "reached_errors_m": [round(e, 3) for e in self.reached_errors_m],
            "cycles": self.cycles,
            "overruns": self.overruns,
            "overruns_not_machine": self.overruns_not_machine,
            "telemetry_received": self.telemetry_received,
            "telemetry_lost": self.telemetry_lost,
            "resumes_after_safe_stop": self.resumes,
            "rss_first_mb": round(first.rss_kb / 1024, 1),
            "rss_last_mb": round(last.rss_kb / 1024, 1),
            "rss_max_mb": round(max(s.rss_kb for s in self.samples) / 1024, 1),
            "rss_growth_mb_per_h": round(self.rss_growth_mb_per_h, 2),
            "fds_first_last_max": (first.fds, last.fds, max(s.fds for s in self.samples)),
            "threads_first_last_max": (
                first.threads,
                last.threads,
                max(s.threads for s in self.samples),
            ),
            "load_average": os.getloadavg(),
        }


def _arm(rig: LoadRig) -> None:
    """Arm, retried while the pilot refuses (nodes not yet answering again, say)."""
    deadline = time.monotonic() + ARM_TIMEOUT_S
    while True:
        result = rig.command(ARM, 1)
        if result.ack is not None and result.ack.result == mavlink.MAV_RESULT_ACCEPTED:
            return
        if time.monotonic() > deadline:
            raise RigError(f"arming refused for {ARM_TIMEOUT_S:g} s: {rig.gcs.texts[-1:]}")
        retry_at = time.monotonic() + 0.5
        while time.monotonic() < retry_at:
            rig.gcs.step()


def _mission(rig: LoadRig, goal: tuple[float, float], soak: Soak) -> Window:
    reached = len(rig.gcs.reached)
    rig.gcs.hello(timeout_s=10.0)
    if rig.gcs.upload([encode(MoveTo(*goal))]).type != mavlink.MAV_MISSION_ACCEPTED:
        raise RigError(f"mission MOVE_TO {goal} not accepted")
    rig.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, SPEED_M_S, -1)
    rig.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO_MODE)
    _arm(rig)
    window = rig.window(0.0, until=lambda: len(rig.gcs.reached) > reached)
    soak.missions += 1
    x_m, y_m = rig.position()
    error_m = math.hypot(x_m - goal[0], y_m - goal[1])
    soak.worst_goal_error_m = max(soak.worst_goal_error_m, error_m)
    if len(rig.gcs.reached) > reached:
        soak.reached += 1
        soak.reached_errors_m.append(error_m)
        soak.at_goal += error_m <= GOAL_TOLERANCE_M
    rig.command(ARM, 0)  # as an operator would before the next mission
    return window


def run(duration_s: float, *, progress: bool = False) -> Soak:
    """Soak for ``duration_s`` of wall time (the last mission is finished)."""
    soak = Soak()
    spans: list[tuple[float, float]] = []
    with load_rig() as rig, ticker(rig.nice, pump=rig.gcs.step) as bare:
        subscriber = LoadProcess(
            "vcan_sim.harness.zenoh_subscribers",
            *("--connect", rig.zenoh_endpoint, "--sessions", "1"),
            outside=True,
        )
        try:
            if subscriber.line(60.0, pump=rig.gcs.step) != "ready":
                raise RuntimeError("the zenoh subscriber did not get ready")
            t0 = time.monotonic()
            next_sample = 0.0
            k = 0
            while True:
                window = _mission(rig, CORNERS[k % len(CORNERS)], soak)
                rig.forget_recorded()  # what is left to grow is the service's
                k += 1
                soak.cycles += window.cycles
                soak.overruns += window.overruns
                spans += window.overrun_spans
                soak.resumes += window.resumes
                elapsed = time.monotonic() - t0
                if elapsed >= next_sample:
                    soak.samples.append(sample(elapsed))
                    next_sample = elapsed + SAMPLE_EVERY_S
                    if progress:
                        print(json.dumps(asdict(soak.samples[-1])), file=sys.stderr, flush=True)
                if elapsed >= duration_s and k >= MIN_MISSIONS:
                    break
            soak.seconds = time.monotonic() - t0
            soak.samples.append(sample(soak.seconds))
            summary = subscriber.finish()
        finally:
            subscriber.kill()
        soak.telemetry_received, soak.telemetry_lost = telemetry_counts(summary[0])
        soak.overruns_not_machine = not_machine(Window(overrun_spans=spans), bare.finish())
    return soak


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=60.0, help="how long to soak")
    parser.add_argument("--out", type=Path, help="write the figures as JSON to this file")
    args = parser.parse_args()
    soak = run(args.minutes * 60.0, progress=True)
    figures = soak.figures()
    for name, value in figures.items():
        print(f"{name:28} {value}")
    if args.out:
        args.out.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
