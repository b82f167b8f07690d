"""Jammed steering: the steering-jam monitor."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import ClassVar

from pilot import events
from pilot.types import Event, EventSpec, EventValue, SteerSample


class SteeringJamMonitor:
    """Jammed steering: a steering drive away from its command for too long.

    A steering drive whose measured angle stays more than ``tolerance_rad`` from the
    angle commanded on the previous cycle for longer than ``timeout_s`` (the drive's
    slew time is well under it) raises ``steering.jammed``, once per episode; a missing or
    invalid sample, or drives disabled, resets the timer.

    Recovery: safe stop, as for a faulty node (the rover cannot steer where it must).
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (events.STEERING_JAM,)

    def __init__(
        self, *, tolerance_rad: float = math.radians(10.0), timeout_s: float = 1.0
    ) -> None:
        if tolerance_rad <= 0 or timeout_s <= 0:
            raise ValueError("steering monitor: tolerance_rad and timeout_s must be > 0")
        self.tolerance_rad = tolerance_rad
        self.timeout_s = timeout_s
        self._since_s: dict[int, float] = {}
        self._jammed: set[int] = set()

    def update(
        self,
        now_s: float,
        *,
        commanded_rad: Sequence[float],
        steers: Sequence[SteerSample],
        drive_enabled: bool,
        names: Sequence[str],
    ) -> list[Event]:
        out: list[Event] = []
        for i, (cmd, sample) in enumerate(zip(commanded_rad, steers, strict=False)):
            off = (
                sample.valid and drive_enabled and abs(sample.angle_rad - cmd) > self.tolerance_rad
            )
            if not off:
                self._since_s.pop(i, None)
                self._jammed.discard(i)
                continue
            since = self._since_s.setdefault(i, now_s)
            if now_s - since > self.timeout_s and i not in self._jammed:
                self._jammed.add(i)
                name = names[i] if i < len(names) else str(i)
                out.append(
                    events.STEERING_JAM.make(
                        now_s,
                        f"steering {name} at {math.degrees(sample.angle_rad):.1f} deg, "
                        f"commanded {math.degrees(cmd):.1f} deg",
                        steer=name,
                        angle_rad=sample.angle_rad,
                        commanded_rad=cmd,
                    )
                )
        return out

    def telemetry(self) -> dict[str, EventValue]:
        return {"jammed": len(self._jammed)}
