"""The service under load: ten telemetry subscribers and a MAVLink flood of 10,000
garbage datagrams a second while the rover drives, ``wall`` clock at 50 Hz.

More: ``docs/benchmarks.md`` (scripts.benches.bench_load).
"""

from __future__ import annotations

import logging
import math
import os
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

from scripts.benches.figure import Figure
from vcan_sim.harness.load import (
    RATE_HZ,
    RESEND_S,
    LoadProcess,
    Window,
    load,
    load_rig,
    unit_nice,
)
from vcan_sim.harness.rig import RigError

UNIT = Path(__file__).resolve().parents[1] / "morca-pilot.service"
DURATION_S = float(os.environ.get("MORCA_BENCH_LOAD_S", "60"))
SUBSCRIBERS = 10
FLOOD_RATE_PER_S = 10_000.0
CRUISE_M_S = 0.1
WARMUP_S = 3.0
FINISH_MARGIN_S = 6.0
"""The goal is placed so that the rover would reach it this long after the load window."""
TELEMETRY_TOPICS = ("telemetry/pose", "telemetry/wheels", "telemetry/imu", "telemetry/state")
TELEMETRY_EVERY = 5  # 10 Hz telemetry of a 50 Hz cycle


class Run(NamedTuple):
    """What ``drive`` measured (a NamedTuple: ``scripts/bench`` loads this module without
    registering it in ``sys.modules``, which a dataclass needs)."""

    quiet: Window
    load: Window
    flood: dict[str, Any]
    subscribers: list[dict[str, Any]]
    subscribed_s: float
    completed: bool
    loadavg: str
    nice: int
    ticker_quiet: dict[str, Any]
    ticker_load: dict[str, Any]
    plant_overruns: int | None
    """From ``morca sim``'s last line (None if it printed none)."""


@contextmanager
def quiet_journal() -> Iterator[None]:
    """The service journals every event; here they are counted, not printed."""
    logger = logging.getLogger("gateway")
    level = logger.level
    logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        logger.setLevel(level)


def drive(duration_s: float = DURATION_S) -> Run:
    """The run of the module docstring; ``duration_s`` is each window's length."""
    goal_x_m = CRUISE_M_S * (WARMUP_S + 2 * duration_s + FINISH_MARGIN_S)
    with (
        quiet_journal(),
        load_rig(nice=unit_nice(UNIT)) as rig,
    ):
        gcs = rig.gcs
        rig.fly((goal_x_m, 0.0), speed_m_s=CRUISE_M_S)
        rig.window(WARMUP_S)
        with ticker(rig.nice, pump=gcs.step) as bare:
            quiet = rig.window(duration_s)
            ticker_quiet = bare.finish()
        with (
            load(rig, subscribers=SUBSCRIBERS, flood_rate_per_s=FLOOD_RATE_PER_S) as (
                subs,
                flood,
            ),
            ticker(rig.nice, pump=gcs.step) as bare,
        ):
            subscribed_at = time.monotonic()
            loaded = rig.window(duration_s, until=lambda: 0 in gcs.reached)
            ticker_load = bare.finish()
            flood_result = flood.finish()
            subscribers = subs.finish()
            subscribed_s = time.monotonic() - subscribed_at
        rig.check()
        completed = 0 in gcs.reached
    return Run(
        quiet,
        loaded,
        flood_result,
        subscribers,
        subscribed_s,
        completed,
        Path("/proc/loadavg").read_text().strip(),
        rig.nice,
        ticker_quiet,
        ticker_load,
        rig.plant_overruns,
    )


@contextmanager
def ticker(nice: int, *, pump: Callable[[], None]) -> Iterator[LoadProcess]:
    """``load_ticker`` at ``nice`` (ready: ticking); killed if still running after."""
    bare = LoadProcess("scripts.benches.load_ticker", "--rate", str(RATE_HZ), "--nice", str(nice))
    try:
        if bare.line(30.0, pump=pump) != "ready":
            raise RuntimeError("the bare 50 Hz loop did not get ready")
        yield bare
    finally:
        bare.kill()


def p99(values: list[float]) -> float:
    return statistics.quantiles(values, n=100)[98] if len(values) > 1 else math.nan


def telemetry_counts(summary: dict[str, Any]) -> tuple[int, int]:
    """(messages received on every key, telemetry cycles missing) of one subscriber."""
    received = sum(int(counts["count"]) for counts in summary["topics"].values())
    missing = 0
    for topic in TELEMETRY_TOPICS:
        counts = summary["topics"].get(topic, {"count": 0, "steps": {}})
        missing += sum(
            (int(step) // TELEMETRY_EVERY - 1) * n
            for step, n in counts["steps"].items()
            if int(step) > TELEMETRY_EVERY
        )
    return received, missing


def _median_ms(window: Window) -> float:
    answered = [p.round_trip_ms for p in window.answered]
    return statistics.median(answered) if answered else math.nan


def _max_attempts(window: Window) -> float:
    return float(max((p.attempts for p in window.answered), default=0))


def not_machine(window: Window, bare: dict[str, Any]) -> int:
    """Overruns of ``window`` with no stall of the bare loop (``load_ticker.py``) within
    their span: the ones the machine does not explain.

    An overrun's span runs from one period before the overrunning cycle's tick (its due
    time, or earlier when it woke late) to the moment the clock counted it. A stalled
    tick at ``t`` covers ``[t - period - late, t]``: it woke ``late`` after its due time,
    and steal time seen at ``t`` accrued since the previous tick."""
    period_s = 1.0 / RATE_HZ
    stalls = [(t - period_s - late_ms / 1e3, t) for t, late_ms, _ in bare["stalls"]]
    return sum(
        not any(lo <= end and hi >= start - period_s for lo, hi in stalls)
        for start, end in window.overrun_spans
    )


def figures(run: Run) -> list[Figure]:
    quiet, load = run.quiet, run.load
    per_subscriber = [telemetry_counts(s) for s in run.subscribers]
    received_per_s = [r / run.subscribed_s for r, _ in per_subscriber]
    published_per_s = load.published / load.seconds if load.seconds else math.nan
    garbage = sum(
        load.link[k]
        for k in (
            "bad_packets",
            "unknown_messages",
            "not_for_us",
            "dropped_unauthenticated",
            "refused_unauthenticated",
        )
    )
    sent = int(run.flood["sent"])
    unanswered = len(load.probes) - len(load.answered)
    loadavg = run.loadavg.split()[0]
    return [
        Figure(
            "cycle_overruns_under_load",
            float(load.overruns),
            "cycles",
            target=(
                f"0 in {load.cycles} cycles ({load.seconds:.0f} s, loadavg {loadavg}, "
                f"service at nice {run.nice})"
            ),
            baseline=float(quiet.overruns),
            baseline_name=f"overruns of the quiet window ({quiet.cycles} cycles)",
        ),
        Figure(
            "cycle_overruns_not_machine_under_load",
            float(not_machine(load, run.ticker_load)),
            "cycles",
            target=(
                "0: overruns with no stall of the machine within their span (a bare "
                "loop's wake-up > 5 ms late, or vCPU steal time)"
            ),
            baseline=float(not_machine(quiet, run.ticker_quiet)),
            baseline_name="the same in the quiet window",
        ),
        Figure(
            "vcpu_steal_ms_under_load",
            float(run.ticker_load["steal_ms"]),
            "ms",
            target="time the hypervisor took from this machine's vCPUs in the window",
            baseline=float(run.ticker_quiet["steal_ms"]),
            baseline_name="the same in the quiet window",
        ),
        Figure(
            "bare_loop_late_wakeups_under_load",
            float(run.ticker_load["late_over_ms"]["18"]),
            "ticks",
            target=(
                f"wake-ups > 18 ms late of a bare 50 Hz loop at nice {run.ticker_load['nice']} "
                f"in its own process, same window ({run.ticker_load['ticks']} ticks): "
                "what the machine costs any 50 Hz loop"
            ),
            baseline=float(run.ticker_quiet["late_over_ms"]["18"]),
            baseline_name="the same beside the quiet window",
        ),
        Figure(
            "bare_loop_late_ms_max_under_load",
            float(run.ticker_load["late_ms_max"]),
            "ms",
            target="the bare loop's latest wake-up",
            baseline=float(run.ticker_quiet["late_ms_max"]),
            baseline_name="the same beside the quiet window",
        ),
        Figure(
            "cycle_period_ms_p99_under_load",
            p99(load.periods_ms),
            "ms",
            target="20 ms",
            baseline=p99(quiet.periods_ms),
            baseline_name="quiet window",
        ),
        Figure(
            "cycle_period_ms_max_under_load",
            max(load.periods_ms),
            "ms",
            target="< 40 ms (no period skipped)",
            baseline=max(quiet.periods_ms),
            baseline_name="quiet window",
        ),
        Figure(
            "cycle_work_ms_p99_under_load",
            p99(load.works_ms),
            "ms",
            target="under 20 ms",
            baseline=p99(quiet.works_ms),
            baseline_name="quiet window",
        ),
        Figure(
            "service_cpu_ms_per_cycle_under_load",
            load.thread_cpu_s * 1e3 / load.cycles,
            "ms",
            target="the cycle's own cost (thread CPU time)",
            baseline=quiet.thread_cpu_s * 1e3 / quiet.cycles,
            baseline_name="quiet window",
        ),
        Figure(
            "mavlink_poll_ms_p99_under_load",
            p99(load.polls_ms),
            "ms",
            target="<= 2 ms receive budget + sending",
            baseline=p99(quiet.polls_ms),
            baseline_name="quiet window",
        ),
        Figure(
            "plant_overruns_whole_run",
            math.nan if run.plant_overruns is None else float(run.plant_overruns),
            "steps",
            target="0: the plant (its own process) kept its 50 Hz physics",
        ),
        Figure(
            "telemetry_received_per_s_per_subscriber_min",
            min(received_per_s),
            "msg/s",
            target=f"= published, each of {SUBSCRIBERS} subscribers",
            baseline=published_per_s,
            baseline_name="zenoh messages the service published per second",
        ),
        Figure(
            "telemetry_cycles_missing_all_subscribers",
            float(sum(m for _, m in per_subscriber)),
            "msgs",
            target="0",
        ),
        Figure("flood_datagrams_per_s", float(run.flood["rate_per_s"]), "dgram/s", "10000"),
        Figure(
            "flood_dropped_by_kernel_fraction",
            load.kernel_drops / sent if sent else math.nan,
            "",
            target="0: the service reads up to 256 datagrams (2 ms) a cycle",
        ),
        Figure(
            "flood_datagrams_read",
            float(load.link["datagrams"]),
            "dgrams",
            target="= sent",
            baseline=float(sent),
            baseline_name="flood datagrams sent",
        ),
        Figure(
            "flood_bad_packets_counted",
            float(garbage),
            "packets",
            target=">= datagrams read (a datagram can hold several)",
            baseline=float(load.link["datagrams"]),
            baseline_name="datagrams the service read",
        ),
        Figure(
            "command_ack_ms_median_under_load",
            _median_ms(load),
            "ms",
            target=f"answered ({unanswered} of {len(load.probes)} never)",
            baseline=_median_ms(quiet),
            baseline_name="quiet window",
        ),
        Figure(
            "command_attempts_max_under_load",
            _max_attempts(load),
            "sends",
            target=f"resent every {RESEND_S} s until answered",
            baseline=_max_attempts(quiet),
            baseline_name="quiet window",
        ),
        Figure(
            "operator_resumes_under_load",
            float(load.resumes),
            "re-arms",
            target="0 (a safe stop from silent nodes)",
            baseline=float(quiet.resumes),
            baseline_name="quiet window",
        ),
        Figure(
            "driven_m_under_load",
            load.driven_m,
            "m",
            target=f"{CRUISE_M_S * load.seconds:.1f} m at {CRUISE_M_S} m/s",
            baseline=quiet.driven_m * load.seconds / quiet.seconds,
            baseline_name="quiet window, scaled to the load window's length",
        ),
        Figure(
            "mission_completed_under_load",
            float(run.completed),
            "bool",
            target="1",
        ),
    ]


def run() -> list[Figure]:
    """The figures, or none (saying why on stderr) where the rig cannot be built."""
    try:
        return figures(drive())
    except RigError as exc:
        print(f"# bench_load: skipped: {exc}", file=sys.stderr)
        return []


if __name__ == "__main__":
    result = drive()
    print(f"# loadavg {result.loadavg}; flood {result.flood}", file=sys.stderr)
    for name, window, bare in (
        ("quiet", result.quiet, result.ticker_quiet),
        ("load", result.load, result.ticker_load),
    ):
        spans = [f"{a:.3f}-{b:.3f}" for a, b in window.overrun_spans]
        print(f"# {name}: overruns at {spans}; bare-loop stalls {bare['stalls']}", file=sys.stderr)
    for figure in figures(result):
        base = "" if figure.baseline is None else f"  (baseline {figure.baseline:.4g})"
        print(f"{figure.name:44} {figure.value:10.4g} {figure.unit}{base}")
