"""Drive power: the drives are energised while the setpoints ask for it, braked before release.

An idle (de-energised) drive holds its wheel only by the gearbox's drag, so when the
setpoints stop asking for power (disarm, SAFE_STOP) the drives first get zero velocity
with power on, until every wheel that answers has rested for ``BRAKE_HOLD_S`` (or
``BRAKE_TIMEOUT_S`` has passed), and only then are they released
(``RoverBus.deactivate``). Setpoints with ``release_now`` (the drives do not obey)
release them at once. Wheels found turning while the
drives are idle at start (a pilot restarted while the rover rolled on) are braked the
same way.
"""

from __future__ import annotations

import logging
import time

from drivers.lifecycle import LifecycleState
from drivers.rover_interface import RoverBusInterface
from pilot.types import Samples, Setpoints

log = logging.getLogger(__name__)

WHEEL_REST_RAD_S = 0.05
"""A wheel turning slower than this (about 3 mm/s at the rim) counts as stopped."""
BRAKE_HOLD_S = 0.2
"""How long every answering wheel must stay at rest before the drives are de-energised."""
BRAKE_TIMEOUT_S = 2.0
"""Longest braking (cycle time) before the drives are de-energised anyway."""


class DrivePower:
    """Energises, brakes and releases the drives of ``rover`` (the cycle's thread only)."""

    def __init__(self, rover: RoverBusInterface) -> None:
        self._rover = rover
        self._braking_since_s: float | None = None
        self._at_rest_since_s: float | None = None
        self._last_steer_rad: tuple[float, ...] = (0.0,) * len(rover.steers)
        self._ever_active = False
        """Whether this service energised the drives yet (coasting wheels are braked only
        before: afterwards a release is this service's own, braked already)."""

    def setpoints(self, wanted: Setpoints, samples: Samples, now_s: float) -> Setpoints | None:
        """The setpoints to send this cycle, energising or braking the drives as needed.

        None when the drives were just de-energised (``deactivate`` sent the idle
        commands itself).
        """
        rover = self._rover
        active = rover.state is LifecycleState.ACTIVE
        if wanted.drive_enabled:
            self._braking_since_s = self._at_rest_since_s = None
            if not active:
                rover.activate()
                self._ever_active = True
            self._last_steer_rad = wanted.steer_angle_rad
            return wanted
        if not active:
            coasting = not (self._ever_active or wanted.release_now) and any(
                w.valid and abs(w.velocity_rad_s) >= WHEEL_REST_RAD_S for w in samples.wheels
            )
            if not coasting:
                return wanted
            rover.activate()  # idle at start, wheels turning (a restart mid-drive): brake them
            self._ever_active = True
            self._last_steer_rad = tuple(  # steering held where it is
                st.angle_rad if st.valid else last
                for st, last in zip(samples.steers, self._last_steer_rad, strict=True)
            )
        if wanted.release_now:  # commands are not obeyed: braking by command cannot work
            self._braking_since_s = self._at_rest_since_s = None
            rover.deactivate()
            return None
        if self._braking_since_s is None:
            self._braking_since_s = now_s
        answered = any(w.valid for w in samples.wheels)
        turning = any(w.valid and abs(w.velocity_rad_s) >= WHEEL_REST_RAD_S for w in samples.wheels)
        if not answered or turning:
            self._at_rest_since_s = None
        elif self._at_rest_since_s is None:
            self._at_rest_since_s = now_s
        held = self._at_rest_since_s is not None and now_s - self._at_rest_since_s >= BRAKE_HOLD_S
        if held or now_s - self._braking_since_s >= BRAKE_TIMEOUT_S:
            self._braking_since_s = self._at_rest_since_s = None
            rover.deactivate()
            return None
        return Setpoints(  # brake: zero velocity, drives on, steering held where it was
            (0.0,) * len(wanted.wheel_velocity_rad_s), self._last_steer_rad, drive_enabled=True
        )

    def brake_to_rest(
        self, *, period_s: float, answer_timeout_s: float, timeout_s: float, pace: bool
    ) -> None:
        """Cycle SYNC, answers and zero velocity with the drives on until the wheels rest.

        For a stop outside the cycle (after a failed cycle, or at ``max_cycles``). Bounded
        by ``timeout_s`` of monotonic time whatever the bus does; ``pace`` sleeps a
        ``period_s`` between SYNCs (wall clock). Any failure ends the braking; the caller
        then releases the drives.
        """
        rover = self._rover
        hold = Setpoints((0.0,) * len(rover.wheels), self._last_steer_rad, drive_enabled=True)
        hold_cycles = max(1, round(BRAKE_HOLD_S / period_s))
        deadline_s = time.monotonic() + timeout_s
        at_rest = 0
        try:
            while at_rest < hold_cycles and (remaining := deadline_s - time.monotonic()) > 0:
                k = rover.send_sync()
                samples = rover.collect(k, timeout_s=min(answer_timeout_s, remaining))
                rover.send_setpoints(hold)
                wheels = [w for w in samples.wheels if w.valid]
                still = bool(wheels) and all(
                    abs(w.velocity_rad_s) < WHEEL_REST_RAD_S for w in wheels
                )
                at_rest = at_rest + 1 if still else 0
                if pace:
                    time.sleep(period_s)  # pace the SYNCs; the answers bound nothing
        except Exception:
            log.exception("braking before stop failed; releasing the drives")
