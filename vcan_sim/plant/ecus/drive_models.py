"""Pure behaviour models of a wheel drive's electronics: no bus, no physics engine, no clock.

More: ``docs/plant.md`` (vcan_sim.plant.ecus.drive_models).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from drivers.protocol import WheelMode

ENCODER_MODULUS = 1 << 32
"""The encoder position counter is 32 bits wide and wraps (DBC WHEEL_STATUS position)."""


@dataclass(frozen=True, slots=True)
class WheelActuation:
    """What the drive asks of its wheel motor for one physics period.

    ``target_rad_s`` is the wheel angular velocity the motor servoes to (positive rolls
    the rover forward); ``max_torque_nm`` the most torque at the wheel it may apply to get
    there (0 lets the wheel coast: power stage off).
    """

    target_rad_s: float
    max_torque_nm: float


class VelocityLoop:
    """Setpoint side of the drive's velocity loop: mode, acceleration ramp, torque limit.

    - ``VELOCITY``: the setpoint ramps to the commanded velocity at ``accel_limit_rad_s2``
      and the motor may use up to ``max_torque_nm``.
    - ``HOLD`` (and a stop): the setpoint ramps to zero with full torque, so the wheel
      brakes and then holds (a velocity loop at zero resists motion).
    - ``IDLE`` (or the power stage disabled): no motor torque; the gearbox's drag
      (``idle_drag_nm``) resists the wheel turning, as back-driving a gearhead does.
    """

    def __init__(
        self, *, max_torque_nm: float, accel_limit_rad_s2: float, idle_drag_nm: float = 0.0
    ) -> None:
        if max_torque_nm <= 0 or accel_limit_rad_s2 <= 0 or idle_drag_nm < 0:
            raise ValueError(
                "max_torque_nm and accel_limit_rad_s2 must be positive, idle_drag_nm >= 0"
            )
        self._max_torque_nm = max_torque_nm
        self._idle_drag_nm = idle_drag_nm
        self._accel_limit_rad_s2 = accel_limit_rad_s2
        self._setpoint_rad_s = 0.0

    @property
    def setpoint_rad_s(self) -> float:
        """The ramped velocity setpoint of the last update."""
        return self._setpoint_rad_s

    def update(
        self, *, mode: WheelMode, target_rad_s: float, powered: bool, dt_s: float
    ) -> WheelActuation:
        """Advance the ramp by ``dt_s`` and return the actuation for the next period."""
        if not powered or mode is WheelMode.IDLE:
            self._setpoint_rad_s = 0.0
            return WheelActuation(target_rad_s=0.0, max_torque_nm=self._idle_drag_nm)
        goal_rad_s = target_rad_s if mode is WheelMode.VELOCITY else 0.0
        step_rad_s = self._accel_limit_rad_s2 * dt_s
        delta_rad_s = min(max(goal_rad_s - self._setpoint_rad_s, -step_rad_s), step_rad_s)
        self._setpoint_rad_s += delta_rad_s
        return WheelActuation(target_rad_s=self._setpoint_rad_s, max_torque_nm=self._max_torque_nm)

    def is_current_limited(self, applied_torque_nm: float) -> bool:
        """True when the motor is at its torque limit (it cannot follow the setpoint)."""
        return abs(applied_torque_nm) >= 0.95 * self._max_torque_nm


class Encoder:
    """Incremental wheel encoder: quantised to ticks, a 32-bit counter that wraps.

    ``ticks_per_rev`` counts per wheel revolution (after the gearbox); ``offset_ticks`` is
    the counter value at wheel angle 0 (a drive powers up anywhere, so the pilot must
    handle the wrap). A stuck encoder keeps reporting its last count.
    """

    def __init__(self, *, ticks_per_rev: int, offset_ticks: int = 0) -> None:
        if ticks_per_rev <= 0:
            raise ValueError("ticks_per_rev must be positive")
        self._ticks_per_rad = ticks_per_rev / (2.0 * math.pi)
        self._offset_ticks = offset_ticks % ENCODER_MODULUS
        self._last_ticks: int | None = None
        self.stuck = False

    @property
    def rad_per_tick(self) -> float:
        return 1.0 / self._ticks_per_rad

    def sample(self, angle_rad: float) -> int:
        """The counter for wheel angle ``angle_rad`` (unbounded, positive forward)."""
        if self.stuck and self._last_ticks is not None:
            return self._last_ticks
        ticks = (self._offset_ticks + math.floor(angle_rad * self._ticks_per_rad)) % (
            ENCODER_MODULUS
        )
        self._last_ticks = ticks
        return ticks

    @staticmethod
    def delta_ticks(new_ticks: int, old_ticks: int) -> int:
        """Signed difference of two counter values across the 32-bit wrap."""
        delta = (new_ticks - old_ticks) % ENCODER_MODULUS
        return delta - ENCODER_MODULUS if delta >= ENCODER_MODULUS // 2 else delta


class VelocityEstimator:
    """Measured velocity as a drive computes it: encoder ticks counted over the period."""

    def __init__(self, *, rad_per_tick: float) -> None:
        self._rad_per_tick = rad_per_tick
        self._last_ticks: int | None = None

    def update(self, ticks: int, dt_s: float) -> float:
        """Velocity in rad/s from the tick count since the previous call."""
        last, self._last_ticks = self._last_ticks, ticks
        if last is None or dt_s <= 0:
            return 0.0
        return Encoder.delta_ticks(ticks, last) * self._rad_per_tick / dt_s


class ThermalModel:
    """First-order winding temperature: heated by I²R, cooled to ambient through R_th.

    ``C dT/dt = I² R + P_extra − (T − T_amb) / R_th`` with the time constant
    ``τ = R_th · C``, integrated exactly over each step
    (the solution of a linear ODE with constant input), so any ``dt_s`` is stable.
    ``extra_heat_w`` is heat from elsewhere (a failing bearing, the overheating fault).
    """

    def __init__(
        self,
        *,
        ambient_c: float,
        thermal_resistance_k_w: float,
        time_constant_s: float,
        winding_resistance_ohm: float,
    ) -> None:
        if thermal_resistance_k_w <= 0 or time_constant_s <= 0:
            raise ValueError("thermal resistance and time constant must be positive")
        self._ambient_c = ambient_c
        self._r_th_k_w = thermal_resistance_k_w
        self._tau_s = time_constant_s
        self._r_ohm = winding_resistance_ohm
        self.temperature_c = ambient_c
        self.extra_heat_w = 0.0

    def step(self, current_a: float, dt_s: float) -> float:
        """Advance by ``dt_s`` with ``current_a`` flowing; returns the new temperature."""
        power_w = current_a * current_a * self._r_ohm + self.extra_heat_w
        steady_c = self._ambient_c + power_w * self._r_th_k_w
        decay = math.exp(-dt_s / self._tau_s)
        self.temperature_c = steady_c + (self.temperature_c - steady_c) * decay
        return self.temperature_c

    def steady_state_c(self, current_a: float) -> float:
        """The temperature the winding settles at with ``current_a`` flowing forever."""
        return self._ambient_c + (current_a**2 * self._r_ohm + self.extra_heat_w) * self._r_th_k_w


class CommandWatchdog:
    """Command timeout: expires when no valid command was fed for ``timeout_s``.

    Armed only while the drive may move (``arm``); disarming forgets the deadline.
    """

    def __init__(self, *, timeout_s: float) -> None:
        if timeout_s <= 0:
            raise ValueError("timeout_s must be positive")
        self.timeout_s = timeout_s
        self._last_feed_s: float | None = None

    @property
    def armed(self) -> bool:
        return self._last_feed_s is not None

    def arm(self, now_s: float) -> None:
        """Start counting from ``now_s`` (the drive was just enabled)."""
        self._last_feed_s = now_s

    def disarm(self) -> None:
        self._last_feed_s = None

    def feed(self, now_s: float) -> None:
        """A valid command arrived at ``now_s``."""
        self._last_feed_s = now_s

    def expired(self, now_s: float) -> bool:
        """True once ``timeout_s`` has passed since the last feed (when armed)."""
        # A tolerance of 1 µs keeps 10 cycles of 20 ms equal to 200 ms in floating point.
        return self._last_feed_s is not None and now_s - self._last_feed_s >= self.timeout_s - 1e-6
