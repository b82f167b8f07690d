"""Driving blind: the perception monitor."""

from __future__ import annotations

import math
from typing import ClassVar

from pilot import events
from pilot.types import Event, EventSpec, EventValue


class PerceptionMonitor:
    """Driving blind: no new elevation map for longer than ``max_map_age_s`` while driving.

    While driving (armed, in AUTO or GUIDED) with no new map for longer than
    ``max_map_age_s`` — counted from the later of the last map and the start of driving —
    raises ``perception.stale``; the next map raises ``perception.restored``.
    ``max_map_age_s`` 0 disables it.

    Recovery: the mission is held (mode HOLD); the operator resumes with AUTO or GUIDED.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (
        events.PERCEPTION_STALE,
        events.PERCEPTION_RESTORED,
    )

    def __init__(self, *, max_map_age_s: float = 0.0) -> None:
        if not (math.isfinite(max_map_age_s) and max_map_age_s >= 0):
            raise ValueError(f"perception monitor: max_map_age_s must be >= 0, got {max_map_age_s}")
        self.max_map_age_s = max_map_age_s
        self.stale = False
        self._map_seen_s = -math.inf
        self._driving_since_s: float | None = None

    def update(self, now_s: float, *, new_map: bool, driving: bool) -> list[Event]:
        out: list[Event] = []
        if new_map:
            self._map_seen_s = now_s
            if self.stale:
                self.stale = False
                out.append(
                    events.PERCEPTION_RESTORED.make(
                        now_s, "elevation maps arrive again; resume with AUTO or GUIDED"
                    )
                )
        max_age_s = self.max_map_age_s
        if max_age_s <= 0 or not driving:
            self._driving_since_s = None
            return out
        if self._driving_since_s is None:
            self._driving_since_s = now_s
        age_s = now_s - max(self._map_seen_s, self._driving_since_s)
        if age_s > max_age_s and not self.stale:
            self.stale = True
            out.append(
                events.PERCEPTION_STALE.make(
                    now_s,
                    f"no map for {age_s:.1f} s: holding, blind",
                    age_s=age_s,
                    max_map_age_s=max_age_s,
                )
            )
        return out

    def telemetry(self) -> dict[str, EventValue]:
        return {"stale": self.stale, "max_map_age_s": self.max_map_age_s}
