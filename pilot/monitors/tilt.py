"""Large tilt: the tilt monitor."""

from __future__ import annotations

import math
from typing import ClassVar

from pilot import events
from pilot.types import Event, EventSpec, EventValue, ImuSample


class TiltMonitor:
    """Large tilt: |roll| or |pitch| above ``limit_rad``.

    Raises ``tilt.large`` when the tilt goes over ``limit_rad`` and ``tilt.cleared`` when
    both come back under ``clear_rad`` (hysteresis). An IMU sample that is missing or
    invalid changes nothing (a silent IMU is the node monitor's business).

    Recovery: stop and back down (``back_down_m`` straight backwards, inserted in front of
    the current command); a second large tilt on the same planner command holds the
    mission for the operator.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (events.LARGE_TILT, events.TILT_CLEARED)

    def __init__(
        self, *, limit_rad: float = math.radians(25.0), clear_rad: float = math.radians(20.0)
    ) -> None:
        if not 0 < clear_rad <= limit_rad < math.pi / 2:
            raise ValueError(
                "tilt monitor: need 0 < clear_rad <= limit_rad < pi/2, "
                f"got {clear_rad}, {limit_rad}"
            )
        self.limit_rad = limit_rad
        self.clear_rad = clear_rad
        self.tilted = False
        self.roll_rad = 0.0
        self.pitch_rad = 0.0

    def update(self, now_s: float, imu: ImuSample | None) -> list[Event]:
        if imu is None or not imu.valid:
            return []
        self.roll_rad, self.pitch_rad = imu.roll_rad, imu.pitch_rad
        tilt = max(abs(imu.roll_rad), abs(imu.pitch_rad))
        if not self.tilted and tilt > self.limit_rad:
            self.tilted = True
            return [
                events.LARGE_TILT.make(
                    now_s,
                    f"large tilt: roll {math.degrees(imu.roll_rad):.1f} deg, "
                    f"pitch {math.degrees(imu.pitch_rad):.1f} deg",
                    roll_rad=imu.roll_rad,
                    pitch_rad=imu.pitch_rad,
                )
            ]
        if self.tilted and tilt < self.clear_rad:
            self.tilted = False
            return [events.TILT_CLEARED.make(now_s, "tilt back under the limit")]
        return []

    def telemetry(self) -> dict[str, EventValue]:
        return {"tilted": self.tilted, "roll_rad": self.roll_rad, "pitch_rad": self.pitch_rad}
