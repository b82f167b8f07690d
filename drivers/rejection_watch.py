"""Junk on the bus reported, not just counted: the rejection rate against a threshold.

``RejectionWatch.update`` reads a ``BusStats``'s rejections by reason once a cycle; when
more than ``threshold_per_s`` frames a second were rejected over the last ``window_s``
it raises ``can.junk`` (WARNING: the journal, a STATUSTEXT, zenoh ``events``) with the
reasons, again at most every ``repeat_s`` while the rate stays up, and
``can.junk_cleared`` once the rate is back under half the threshold.

>>> from drivers.bus_stats import BusStats
>>> from drivers.codec import Rejection, RejectReason
>>> stats, watch = BusStats(), RejectionWatch(threshold_per_s=5.0)
>>> watch.update(stats, now_s=0.0)
[]
>>> for _ in range(8):
...     stats.record_rejection(Rejection(RejectReason.BAD_CRC, 0x181, None, "", 0.0))
>>> [e.message for e in watch.update(stats, now_s=0.5)]
['8 frames rejected in 0.5 s (16/s, threshold 5/s): bad_crc 8']
>>> [e.kind for e in watch.update(stats, now_s=2.0)]
['can.junk_cleared']
"""

from __future__ import annotations

from collections import deque

from drivers import events as driver_events
from drivers.bus_stats import BusStats
from pilot.types import Event, EventSpec


class RejectionWatch:
    """Rate of rejected frames of one bus, with rate-limited events (module docstring)."""

    EMITS: tuple[EventSpec, ...] = (driver_events.JUNK, driver_events.JUNK_CLEARED)

    def __init__(
        self, *, threshold_per_s: float = 10.0, window_s: float = 1.0, repeat_s: float = 10.0
    ) -> None:
        if threshold_per_s <= 0 or window_s <= 0 or repeat_s <= 0:
            raise ValueError("threshold_per_s, window_s and repeat_s must be > 0")
        self.threshold_per_s = threshold_per_s
        self.window_s = window_s
        self.repeat_s = repeat_s
        self.alarmed = False
        self.rate_per_s = 0.0
        self._history: deque[tuple[float, dict[str, int]]] = deque()
        self._last_event_s = -float("inf")

    def update(self, stats: BusStats, *, now_s: float) -> list[Event]:
        counts = {reason.value: n for reason, n in stats.rejected_by_reason.items()}
        history = self._history
        history.append((now_s, counts))
        while len(history) > 1 and history[1][0] <= now_s - self.window_s:
            history.popleft()
        start_s, before = history[0]
        span_s = max(now_s - start_s, 1e-9)
        new = {r: n - before.get(r, 0) for r, n in counts.items() if n > before.get(r, 0)}
        total = sum(new.values())
        self.rate_per_s = total / max(span_s, self.window_s / 2)
        if self.rate_per_s > self.threshold_per_s:
            if self.alarmed and now_s - self._last_event_s < self.repeat_s:
                return []
            self.alarmed = True
            self._last_event_s = now_s
            reasons = ", ".join(f"{r} {n}" for r, n in sorted(new.items(), key=lambda i: -i[1]))
            return [
                driver_events.JUNK.make(
                    now_s,
                    f"{total} frames rejected in {span_s:.1f} s ({self.rate_per_s:.0f}/s, "
                    f"threshold {self.threshold_per_s:.0f}/s): {reasons}",
                    rate_per_s=self.rate_per_s,
                    **{f"rejected_{r}": n for r, n in new.items()},
                )
            ]
        if self.alarmed and self.rate_per_s < self.threshold_per_s / 2:
            self.alarmed = False
            return [
                driver_events.JUNK_CLEARED.make(
                    now_s,
                    f"rejections back to {self.rate_per_s:.1f}/s",
                    rate_per_s=self.rate_per_s,
                )
            ]
        return []
