"""The one clock of ``morca pilot`` (DESIGN §3), with its two sources.

- ``WallClock``: SYNC on a monotonic timer at the configured rate (the rover, real-time
  HIL). A cycle whose work overruns its period is counted, and the schedule skips ahead
  to the next period boundary instead of bursting to catch up.
- ``LockstepClock``: the next SYNC goes out as soon as the cycle's commands are out; time
  is ``cycle × period`` exactly, so a lockstep run is deterministic.

Both hand out the same ``Tick`` (cycle index, ``now_s``, ``dt_s``), so the code path of
the service is the same for both.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Tick:
    """One cycle: its index (from 0), its time ``now_s`` and the period ``dt_s``."""

    cycle: int
    now_s: float
    dt_s: float


class LockstepClock:
    """Simulated time: cycle k is at ``k × period``; never waits."""

    def __init__(self, rate_hz: float) -> None:
        self.period_s = 1.0 / rate_hz
        self._cycle = 0
        self.overruns = 0

    def next_tick(self) -> Tick:
        tick = Tick(self._cycle, self._cycle * self.period_s, self.period_s)
        self._cycle += 1
        return tick


class WallClock:
    """Monotonic time, paced at ``rate_hz``; counts overruns and never bursts.

    ``now_s`` is the measured time since the first tick and ``dt_s`` the measured time
    since the previous one, so the pilot integrates what really elapsed.
    """

    def __init__(
        self,
        rate_hz: float,
        *,
        monotonic: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.period_s = 1.0 / rate_hz
        self._monotonic = monotonic
        self._sleep = sleep
        self._start_s: float | None = None
        self._last_s: float | None = None
        self._cycle = 0
        self.overruns = 0

    def next_tick(self) -> Tick:
        """Wait for the next period boundary and return its tick.

        Called after a cycle's work: if that work ran past the boundary, the cycle
        overran; it is counted, the whole periods it swallowed are skipped, and the next
        cycle starts at once (no burst of catch-up cycles).
        """
        now = self._monotonic()
        if self._start_s is None:
            self._start_s = now
        due = self._start_s + self._cycle * self.period_s
        if now > due:
            self.overruns += 1
            self._cycle += int((now - due) / self.period_s)
        else:
            self._sleep(due - now)
            now = self._monotonic()
        now_s = now - self._start_s
        dt_s = self.period_s if self._last_s is None else now_s - self._last_s
        self._last_s = now_s
        tick = Tick(self._cycle, now_s, dt_s)
        self._cycle += 1
        return tick
