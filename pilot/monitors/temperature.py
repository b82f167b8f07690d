"""Motor over-temperature: the temperature monitor."""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

from pilot import events
from pilot.types import Event, EventSpec, EventValue, WheelSample


class OverTemperatureMonitor:
    """Motor over-temperature: a wheel's winding temperature above ``hot_c`` (°C).

    Raises ``motor.overtemp`` when the first wheel goes over ``hot_c`` and
    ``motor.cooled`` once every wheel with a known temperature is at or under
    ``resume_c``. Wheels without a diagnostics frame yet (temperature None) are ignored.

    Recovery: pause — a WAIT_COOL directive inserted in front of the current command holds
    zero speed with the drives enabled (no current, so the windings cool; the rover holds
    on a slope) until ``motor.cooled``; then the command resumes.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (events.MOTOR_OVERTEMP, events.MOTOR_COOLED)

    def __init__(self, *, hot_c: float = 70.0, resume_c: float = 55.0) -> None:
        if not resume_c < hot_c:
            raise ValueError(f"temperature monitor: need resume_c < hot_c, got {resume_c}, {hot_c}")
        self.hot_c = hot_c
        self.resume_c = resume_c
        self.hot = False
        self.max_temperature_c: float | None = None

    def update(
        self, now_s: float, wheels: Sequence[WheelSample], *, names: Sequence[str]
    ) -> list[Event]:
        known = [
            (n, w.temperature_c)
            for n, w in zip(names, wheels, strict=True)
            if w.temperature_c is not None
        ]
        if not known:
            return []
        name, hottest = max(known, key=lambda pair: pair[1])
        self.max_temperature_c = hottest
        if not self.hot and hottest > self.hot_c:
            self.hot = True
            return [
                events.MOTOR_OVERTEMP.make(
                    now_s,
                    f"wheel {name} motor at {hottest:.0f} C (limit {self.hot_c:.0f} C): pausing",
                    wheel=name,
                    temperature_c=hottest,
                )
            ]
        if self.hot and hottest <= self.resume_c:
            self.hot = False
            return [
                events.MOTOR_COOLED.make(
                    now_s, f"motors cooled to {hottest:.0f} C: resuming", temperature_c=hottest
                )
            ]
        return []

    def telemetry(self) -> dict[str, EventValue]:
        out: dict[str, EventValue] = {"hot": self.hot}
        if self.max_temperature_c is not None:
            out["max_temperature_c"] = self.max_temperature_c
        return out
