"""One wheel drive (WD_LF .. WD_RR): status in, velocity commands out.

Encoder: WHEEL_STATUS ``position`` is a 32-bit count that wraps 2^32 -> 0. The driver
unwraps it (each step is taken as the shortest signed difference, so the wheel must turn
less than half the count range between two answers, i.e. 2^31 ticks) and turns it into
the wheel angle in rad, positive when the wheel rolls the rover forward. The first count
seen is read as a signed 32-bit number, so an encoder near its wrap point starts near 0.
"""

from __future__ import annotations

import math

import can

from drivers.codec import Codec, Frame
from drivers.lifecycle import Lifecycle
from drivers.protocol import (
    DriveState,
    WheelMode,
    wheel_cmd_name,
    wheel_diag_name,
    wheel_status_name,
)
from drivers.rover_config import RoverBusConfig
from pilot.types import WheelSample

ENCODER_MODULUS = 2**32
_HALF = 2**31


def unwrap_step(previous_ticks: int, ticks: int) -> int:
    """Signed tick difference from ``previous_ticks`` to ``ticks`` across the 2^32 wrap.

    >>> unwrap_step(2**32 - 10, 5)
    15
    >>> unwrap_step(5, 2**32 - 10)
    -15
    """
    step = (ticks - previous_ticks) % ENCODER_MODULUS
    return step - ENCODER_MODULUS if step >= _HALF else step


class WheelDrive(Lifecycle):
    """Driver of one wheel drive node. Not thread-safe; the RoverBus owns it."""

    def __init__(self, node: str, codec: Codec, *, config: RoverBusConfig) -> None:
        super().__init__(node)
        self.node = node
        self._codec = codec
        self._config = config
        self.status_name = wheel_status_name(node)
        self.diag_name = wheel_diag_name(node)
        self.cmd_name = wheel_cmd_name(node)
        self._rad_per_tick = 2.0 * math.pi / config.encoder_ticks_per_wheel_rev
        self._counter = 0
        self._raw_ticks: int | None = None
        self._ticks = 0
        self.velocity_rad_s = 0.0
        self.drive_state = DriveState.DISABLED
        self.current_limited = False
        self.overtemp_warning = False
        self.current_a: float | None = None
        self.temperature_c: float | None = None
        self.bus_voltage_v: float | None = None
        self.diag_faults: tuple[str, ...] = ()
        self.saturated_commands = 0
        """Velocity commands clipped to ``max_wheel_velocity_rad_s``."""

    @property
    def position_ticks(self) -> int:
        """Unwrapped encoder count (no wrap-around)."""
        return self._ticks

    @property
    def position_rad(self) -> float:
        """Unwrapped wheel angle, positive forward."""
        return self._ticks * self._rad_per_tick

    def on_status(self, frame: Frame) -> None:
        """A WHEEL_STATUS answer of the current cycle."""
        signals = frame.signals
        raw = int(signals["position"])
        if self._raw_ticks is None:
            self._ticks = raw - ENCODER_MODULUS if raw >= _HALF else raw
        else:
            self._ticks += unwrap_step(self._raw_ticks, raw)
        self._raw_ticks = raw
        self.velocity_rad_s = float(signals["velocity"])
        self.drive_state = DriveState(int(signals["state"]))
        self.current_limited = bool(signals["current_limited"])
        self.overtemp_warning = bool(signals["overtemp_warning"])

    def on_diag(self, frame: Frame) -> None:
        """A WHEEL_DIAG answer (every 10th SYNC)."""
        signals = frame.signals
        self.current_a = float(signals["current"])
        self.temperature_c = float(signals["temperature"])
        self.bus_voltage_v = float(signals["bus_voltage"])
        self.diag_faults = tuple(
            name.removeprefix("fault_")
            for name in (
                "fault_overcurrent",
                "fault_overtemp",
                "fault_encoder",
                "fault_undervoltage",
                "fault_cmd_timeout",
            )
            if signals[name]
        )

    @property
    def fault(self) -> bool:
        """The drive reports FAULT or TIMEOUT, or its last diagnostics had a fault bit."""
        return self.drive_state in (DriveState.FAULT, DriveState.TIMEOUT) or bool(self.diag_faults)

    def sample(self, *, valid: bool) -> WheelSample:
        return WheelSample(
            position_rad=self.position_rad,
            velocity_rad_s=self.velocity_rad_s,
            valid=valid,
            enabled=self.drive_state is DriveState.ENABLED,
            fault=self.fault,
            current_a=self.current_a,
            temperature_c=self.temperature_c,
        )

    def _command(self, mode: WheelMode, velocity_rad_s: float) -> can.Message:
        msg = self._codec.encode(
            self.cmd_name,
            {"mode": int(mode), "velocity_target": velocity_rad_s},
            sequence=self._counter,
        )
        self._counter = (self._counter + 1) % 16
        return msg

    def velocity_command(self, velocity_rad_s: float) -> can.Message:
        """WHEEL_CMD in VELOCITY mode (rad/s, positive forward), clipped to the limit.

        Raises ``NotActiveError`` unless ACTIVE and ``ValueError`` for a non-finite value.
        """
        self.require_active("velocity command")
        if not math.isfinite(velocity_rad_s):
            raise ValueError(f"{self.node}: wheel velocity {velocity_rad_s} is not finite")
        limit = self._config.max_wheel_velocity_rad_s
        if abs(velocity_rad_s) > limit:
            self.saturated_commands += 1
            velocity_rad_s = math.copysign(limit, velocity_rad_s)
        return self._command(WheelMode.VELOCITY, velocity_rad_s)

    def idle_command(self) -> can.Message:
        """WHEEL_CMD in IDLE mode with zero velocity: motor de-energised (INACTIVE is enough)."""
        self.require_configured("idle command")
        return self._command(WheelMode.IDLE, 0.0)
