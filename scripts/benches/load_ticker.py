"""The load benchmark's baseline for cycle timing: a bare 50 Hz loop in a process of its
own, at a given nice value, that does nothing but wake up on its schedule.

It wakes at ``start + k × period`` (a ``select`` on its standard input with the time left
as timeout, so it also notices when the parent closes the pipe) and records how late
each wake-up was. A wake-up later than ``period`` minus the service's cycle work is one
the service would have overrun on, whatever its code: what the machine's scheduling (and,
in a VM, the hypervisor's) costs a 50 Hz loop at that moment. The benchmark runs one beside
the service's quiet window and one beside its load window.

It runs until its standard input closes, then prints one JSON line: ``ticks``,
``nice``, ``late_ms_max``, ``late_ms_p99``, ``late_over_ms`` (wake-ups later than 5, 10
and 18 ms). It prints ``ready`` first.

    load_ticker.py [--rate 50] [--nice -10]
"""

from __future__ import annotations

import argparse
import json
import os
import select
import sys
import time

THRESHOLDS_MS = (5.0, 10.0, 18.0)


def run(rate_hz: float) -> list[float]:
    """Wake-up lateness (ms) of each tick until standard input closes."""
    period_s = 1.0 / rate_hz
    late_ms: list[float] = []
    start = time.monotonic()
    k = 1
    while True:
        due = start + k * period_s
        wait_s = max(0.0, due - time.monotonic())
        if select.select([sys.stdin], [], [], wait_s)[0]:
            return late_ms
        late_ms.append(max(0.0, time.monotonic() - due) * 1e3)
        k += 1


def summary(late_ms: list[float], *, nice: int) -> dict[str, object]:
    ordered = sorted(late_ms)
    p99 = ordered[int(0.99 * (len(ordered) - 1))] if ordered else 0.0
    return {
        "ticks": len(ordered),
        "nice": nice,
        "late_ms_max": ordered[-1] if ordered else 0.0,
        "late_ms_p99": p99,
        "late_over_ms": {f"{t:g}": sum(v > t for v in ordered) for t in THRESHOLDS_MS},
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
