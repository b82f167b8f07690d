"""The live Foxglove view beside a pilot in ``wall`` mode at 50 Hz: three clients, 60 s.

More: ``docs/benchmarks.md`` (scripts.benches.bench_viz_live).
"""

from __future__ import annotations

import os
import re
import select
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

from scripts.benches.bench_load import UNIT, not_machine, p99, quiet_journal, ticker
from scripts.benches.figure import Figure
from vcan_sim.harness.load import LoadProcess, LoadRig, Window, load_rig, unit_nice
from vcan_sim.harness.rig import RigError

DURATION_S = float(os.environ.get("MORCA_BENCH_VIZ_LIVE_S", "60"))
CLIENTS = 3
CRUISE_M_S = 0.1
WARMUP_S = 3.0
POSE = "telemetry/pose"


class Run(NamedTuple):
    quiet: Window
    live: Window
    clients: list[dict[str, Any]]
    published: dict[int, float]
    ticker_quiet: dict[str, Any]
    ticker_live: dict[str, Any]
    live_s: float
    loadavg: str
    nice: int


def probe_publications(rig: LoadRig) -> dict[int, float]:
    """``CLOCK_MONOTONIC`` of each ``telemetry/pose`` publication, by cycle."""
    link = rig.service.zenoh
    assert link is not None
    published: dict[int, float] = {}
    publish = link.publish_json

    def probed(suffix: str, message: Any) -> None:
        publish(suffix, message)
        if suffix == POSE:
            published[int(message["cycle"])] = time.monotonic()

    link.publish_json = probed  # type: ignore[method-assign]  # a probe
    return published


@contextmanager
def live_view(rig: LoadRig) -> Iterator[LoadProcess]:
    """``morca telemetry --foxglove`` and the clients (ready: each got a message)."""
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gateway.cli",
            "telemetry",
            "--connect",
            rig.zenoh_endpoint,
            "--foxglove",
            "127.0.0.1:0",
        ],
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    os.setpriority(os.PRIO_PROCESS, server.pid, 0)
    clients: LoadProcess | None = None
    try:
        assert server.stderr is not None
        url = None
        deadline = time.monotonic() + 60.0
        while url is None:
            if time.monotonic() > deadline or server.poll() is not None:
                raise RuntimeError("morca telemetry --foxglove did not start")
            if select.select([server.stderr], [], [], 0)[0]:
                found = re.search(r"ws://127\.0\.0\.1:\d+", server.stderr.readline())
                url = found.group(0) if found else None
            else:
                rig.gcs.step()
        clients = LoadProcess(
            "scripts.benches.viz_clients", "--url", url, "--clients", str(CLIENTS), outside=True
        )
        if clients.line(60.0, pump=rig.gcs.step) != "ready":
            raise RuntimeError("the live clients did not get ready")
        yield clients
    finally:
        if clients is not None:
            clients.kill()
        server.terminate()
        server.wait(30.0)
        if server.stderr is not None:
            server.stderr.close()


def drive(duration_s: float = DURATION_S) -> Run:
    goal_x_m = CRUISE_M_S * (WARMUP_S + 2 * duration_s + 30.0)
    with quiet_journal(), load_rig(nice=unit_nice(UNIT)) as rig:
        published = probe_publications(rig)
        rig.fly((goal_x_m, 0.0), speed_m_s=CRUISE_M_S)
        rig.window(WARMUP_S)
        with ticker(rig.nice, pump=rig.gcs.step) as bare:
            quiet = rig.window(duration_s)
            ticker_quiet = bare.finish()
        with live_view(rig) as clients, ticker(rig.nice, pump=rig.gcs.step) as bare:
            started = time.monotonic()
            live = rig.window(duration_s)
            ticker_live = bare.finish()
            received = clients.finish()
            live_s = time.monotonic() - started
        rig.check()
    return Run(
        quiet,
        live,
        received,
        published,
        ticker_quiet,
        ticker_live,
        live_s,
        Path("/proc/loadavg").read_text().strip(),
        rig.nice,
    )


def latencies_ms(run: Run) -> tuple[list[float], int]:
    """Every client's pose latencies (ms), and the poses a client missed in between."""
    out: list[float] = []
    missed = 0
    for client in run.clients:
        receipts = {int(k): float(v) for k, v in client["poses"].items()}
        if not receipts:
            continue
        first, last = min(receipts), max(receipts)
        for cycle, sent_s in run.published.items():
            if first <= cycle <= last:
                if cycle in receipts:
                    out.append((receipts[cycle] - sent_s) * 1e3)
                else:
                    missed += 1
    return out, missed


def figures(run: Run) -> list[Figure]:
    latency, missed = latencies_ms(run)
    per_s = [c["messages"] / run.live_s for c in run.clients]
    loadavg = run.loadavg.split()[0]
    return [
        Figure(
            "viz_live_cycle_overruns",
            float(run.live.overruns),
            "cycles",
            target=(
                f"0 in {run.live.cycles} cycles ({run.live.seconds:.0f} s, {CLIENTS} clients, "
                f"loadavg {loadavg}, service at nice {run.nice})"
            ),
            baseline=float(run.quiet.overruns),
            baseline_name=f"overruns of the quiet window ({run.quiet.cycles} cycles)",
        ),
        Figure(
            "viz_live_cycle_overruns_not_machine",
            float(not_machine(run.live, run.ticker_live)),
            "cycles",
            target=(
                "0: overruns with no stall of the machine within their span (a bare "
                "loop's wake-up > 5 ms late, or vCPU steal time)"
            ),
            baseline=float(not_machine(run.quiet, run.ticker_quiet)),
            baseline_name="the same in the quiet window",
        ),
        Figure(
            "viz_live_bare_loop_late_wakeups",
            float(run.ticker_live["late_over_ms"]["18"]),
            "ticks",
            target="a bare 50 Hz loop's wake-ups > 18 ms late, same window: the machine's share",
            baseline=float(run.ticker_quiet["late_over_ms"]["18"]),
            baseline_name="the same beside the quiet window",
        ),
        Figure(
            "viz_live_latency_ms_median",
            statistics.median(latency) if latency else float("nan"),
            "ms",
            target=f"<= 50 ms (pilot publish -> client, {len(latency)} poses)",
        ),
        Figure(
            "viz_live_latency_ms_p99",
            p99(latency),
            "ms",
            target="(same)",
        ),
        Figure("viz_live_poses_missed", float(missed), "msgs", target="0"),
        Figure(
            "viz_live_messages_per_s_per_client_min",
            min(per_s) if per_s else 0.0,
            "msg/s",
            target="every channel, each client",
        ),
        Figure(
            "viz_live_cycle_period_ms_p99",
            p99(run.live.periods_ms),
            "ms",
            target="20 ms",
            baseline=p99(run.quiet.periods_ms),
            baseline_name="quiet window",
        ),
    ]


def run() -> list[Figure]:
    """The figures, or none (saying why on stderr) where the rig cannot be built."""
    try:
        return figures(drive())
    except RigError as exc:
        print(f"# bench_viz_live: skipped: {exc}", file=sys.stderr)
        return []


if __name__ == "__main__":
    for figure in figures(drive()):
        print(figure)
