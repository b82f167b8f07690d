"""The load benchmark's baseline for cycle timing: a bare 50 Hz loop in a process of its
own, at a given nice value, that does nothing but wake up on its schedule.

More: ``docs/benchmarks.md`` (scripts.benches.load_ticker).
"""

from __future__ import annotations

import argparse
import json
import os
import select
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

THRESHOLDS_MS = (5.0, 10.0, 18.0)
STALL_LATE_MS = 5.0
"""A wake-up this late is a stall (a quiet machine wakes a 50 Hz loop within ~1 ms)."""
PROC_STAT = Path("/proc/stat")


def steal_ms() -> float:
    """Steal time of all vCPUs so far (``/proc/stat``'s 8th field, in USER_HZ ticks)."""
    fields = PROC_STAT.read_text().split("\n", 1)[0].split()
    return int(fields[8]) * 1e3 / os.sysconf("SC_CLK_TCK") if len(fields) > 8 else 0.0


@dataclass
class Ticks:
    """What ``run`` recorded."""

    late_ms: list[float] = field(default_factory=list)
    stalls: list[tuple[float, float, float]] = field(default_factory=list)
    steal_ms: float = 0.0


def run(rate_hz: float) -> Ticks:
    """Wake-up lateness (ms) of each tick and the stalls, until standard input closes."""
    period_s = 1.0 / rate_hz
    ticks = Ticks()
    first_steal = last_steal = steal_ms()
    start = time.monotonic()
    k = 1
    while True:
        due = start + k * period_s
        wait_s = max(0.0, due - time.monotonic())
        if select.select([sys.stdin], [], [], wait_s)[0]:
            ticks.steal_ms = last_steal - first_steal
            return ticks
        now = time.monotonic()
        late = max(0.0, now - due) * 1e3
        steal = steal_ms()
        ticks.late_ms.append(late)
        if late > STALL_LATE_MS or steal > last_steal:
            ticks.stalls.append((round(now, 4), round(late, 2), steal - last_steal))
        last_steal = steal
        k += 1


def summary(ticks: Ticks, *, nice: int) -> dict[str, object]:
    ordered = sorted(ticks.late_ms)
    p99 = ordered[int(0.99 * (len(ordered) - 1))] if ordered else 0.0
    return {
        "ticks": len(ordered),
        "nice": nice,
        "late_ms_max": ordered[-1] if ordered else 0.0,
        "late_ms_p99": p99,
        "late_over_ms": {f"{t:g}": sum(v > t for v in ordered) for t in THRESHOLDS_MS},
        "steal_ms": ticks.steal_ms,
        "stalls": ticks.stalls,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=50.0, help="wake-ups per second")
    parser.add_argument("--nice", type=int, default=None, help="run at this nice value")
    args = parser.parse_args()
    if args.nice is not None:
        try:
            os.setpriority(os.PRIO_PROCESS, 0, args.nice)
        except PermissionError:
            print(f"load_ticker: may not set nice {args.nice}", file=sys.stderr)
    nice = os.getpriority(os.PRIO_PROCESS, 0)
    print("ready", flush=True)
    print(json.dumps(summary(run(args.rate), nice=nice)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
