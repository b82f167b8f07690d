"""Drives that do not obey: the obedience monitor."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import ClassVar

from pilot import events
from pilot.types import Event, EventSpec, EventValue, SteerSample, WheelSample


class ObedienceMonitor:
    """Drives that do not obey: a wheel or steering drive moving against its command.

    Wheels: a model of the drive's velocity ramp follows the commands (the setpoint moves
    towards the last command at ``accel_rad_s2``, the drive model's ramp); a measured
    velocity is obeying while it lies between zero, the model's setpoint and the command
    (a drive may ramp faster than the model), widened by ``tolerance_rad_s`` (and on the
    fast side by a quarter of the setpoint too): a wheel held back by a rock or slipping
    is slower, never reversed or much faster. Outside that band — the wrong sign or
    too fast — for longer than ``timeout_s`` raises ``drive.disobeyed``. Steering: the
    measured angle moving away from its command by more than ``tolerance_rad`` in all
    (any motion towards it starts the sum again; a jammed drive that does not move is
    the steering-jam monitor's). Drives disabled, or a missing or invalid sample, reset the
    wheel's or steer's state; the model's setpoint starts at the first measured velocity
    after the drives are enabled (re-armed while a released wheel still coasts, the drive
    ramps it down from there: obeying).

    Detection bound, a wheel reversed from ``w`` rad/s: the time its ramp needs to cross
    ``tolerance_rad_s`` on the other side, ``(w + tolerance_rad_s) / accel_rad_s2``,
    plus ``timeout_s`` and a cycle or two of measurement lag: 0.25 s at the paper's
    0.1 m/s (1.54 rad/s), 0.43 s at 0.3 m/s (``docs/faults.md``).

    Recovery: safe stop with the drives released at once (``Setpoints.release_now``):
    commands the drives do not obey cannot brake them.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (events.DRIVES_DISOBEY,)

    def __init__(
        self,
        *,
        accel_rad_s2: float = 15.0,
        tolerance_rad_s: float = 0.5,
        tolerance_rad: float = math.radians(10.0),
        timeout_s: float = 0.06,
    ) -> None:
        if min(accel_rad_s2, tolerance_rad_s, tolerance_rad) <= 0 or timeout_s < 0:
            raise ValueError(
                "obedience monitor: need accel_rad_s2, tolerance_rad_s, tolerance_rad > 0 "
                "and timeout_s >= 0"
            )
        self.accel_rad_s2 = accel_rad_s2
        self.tolerance_rad_s = tolerance_rad_s
        self.tolerance_rad = tolerance_rad
        self.timeout_s = timeout_s
        self.disobeyed = False
        self._last_s: float | None = None
        self._setpoint_rad_s: dict[int, float] = {}
        self._since_s: dict[int, float] = {}
        self._steer_last_rad: dict[int, float] = {}
        self._steer_away_rad: dict[int, float] = {}

    def update(
        self,
        now_s: float,
        *,
        wheel_cmd_rad_s: Sequence[float],
        wheels: Sequence[WheelSample],
        steer_cmd_rad: Sequence[float],
        steers: Sequence[SteerSample],
        drive_enabled: bool,
        wheel_names: Sequence[str],
        steer_names: Sequence[str],
    ) -> list[Event]:
        dt_s = 0.0 if self._last_s is None else max(0.0, now_s - self._last_s)
        self._last_s = now_s
        if not drive_enabled:
            self._setpoint_rad_s.clear()
            self._since_s.clear()
            self._steer_last_rad.clear()
            self._steer_away_rad.clear()
            self.disobeyed = False
            return []
        out: list[Event] = []
        for i, (cmd, wheel) in enumerate(zip(wheel_cmd_rad_s, wheels, strict=False)):
            text = self._wheel(now_s, i, cmd, wheel, dt_s=dt_s)
            if text:
                out.append(self._event(now_s, f"wheel {wheel_names[i]} {text}", wheel_names[i]))
        for i, (cmd, steer) in enumerate(zip(steer_cmd_rad, steers, strict=False)):
            text = self._steer(i, cmd, steer, steer_names)
            if text:
                out.append(self._event(now_s, text, steer_names[i]))
        if out and self.disobeyed:
            return []  # one event per episode of the rover
        self.disobeyed = self.disobeyed or bool(out)
        return out[:1]

    def _wheel(
        self, now_s: float, i: int, cmd_rad_s: float, wheel: WheelSample, *, dt_s: float
    ) -> str:
        setpoint = self._setpoint_rad_s.get(i)
        if setpoint is None:  # enabled (again): the drive's ramp starts where the wheel is
            setpoint = wheel.velocity_rad_s if wheel.valid else 0.0
        step = self.accel_rad_s2 * dt_s
        setpoint += min(max(cmd_rad_s - setpoint, -step), step)
        self._setpoint_rad_s[i] = setpoint
        if not wheel.valid:
            self._since_s.pop(i, None)
            return ""
        low = min(0.0, setpoint, cmd_rad_s) - self.tolerance_rad_s
        high = max(0.0, setpoint, cmd_rad_s) + self.tolerance_rad_s + 0.25 * abs(setpoint)
        measured = wheel.velocity_rad_s
        if low <= measured <= high:
            self._since_s.pop(i, None)
            return ""
        since = self._since_s.setdefault(i, now_s)
        if now_s - since < self.timeout_s:
            return ""
        return (
            f"at {measured:.2f} rad/s, commanded {cmd_rad_s:.2f} "
            f"(model {setpoint:.2f}): the drive does not obey"
        )

    def _steer(self, i: int, cmd_rad: float, steer: SteerSample, names: Sequence[str]) -> str:
        last = self._steer_last_rad.get(i)
        if not steer.valid:
            self._steer_last_rad.pop(i, None)
            self._steer_away_rad.pop(i, None)
            return ""
        self._steer_last_rad[i] = steer.angle_rad
        if last is None:
            return ""
        # Motion away from the command adds up; any motion towards it starts again.
        moved_away = abs(steer.angle_rad - cmd_rad) - abs(last - cmd_rad)
        away = max(0.0, self._steer_away_rad.get(i, 0.0) + moved_away)
        self._steer_away_rad[i] = away
        if away <= self.tolerance_rad:
            return ""
        return (
            f"steering {names[i]} at {math.degrees(steer.angle_rad):.1f} deg, moved "
            f"{math.degrees(away):.1f} deg away from its command {math.degrees(cmd_rad):.1f} "
            "deg: the drive does not obey"
        )

    @staticmethod
    def _event(now_s: float, text: str, drive: str) -> Event:
        return events.DRIVES_DISOBEY.make(now_s, text, drive=drive)

    def telemetry(self) -> dict[str, EventValue]:
        return {"disobeyed": self.disobeyed}
