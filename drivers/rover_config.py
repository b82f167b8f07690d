"""Numbers of the Rocky 7 drives that the drivers need, with documented defaults.

The plant (``vcan_sim``) emulates its drives with the same defaults, so the pilot and the
plant agree without configuration. None of these are in the paper; they are assumptions
listed in ``docs/can-protocol.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

from pilot.geometry import ROCKY7


@dataclass(frozen=True, slots=True)
class RoverBusConfig:
    """Drive parameters and monitoring thresholds of the CAN side (why each default:
    ``docs/can-protocol.md``, "Drive numbers")."""

    encoder_ticks_per_wheel_rev: int = 9_600
    """Encoder counts per wheel revolution (one tick 0.65 mrad; the 32-bit count wraps after
    447 392 wheel turns)."""
    max_wheel_velocity_rad_s: float = 10.0
    """Wheel command saturation (the WHEEL_STATUS velocity signal reaches 10.235 rad/s)."""
    max_steer_angle_rad: float = ROCKY7.steer_limit_rad
    """Steering command saturation."""
    cycle_rate_hz: float = 50.0
    """The SYNC rate (10..100 Hz); heartbeats are timed against it."""
    silent_after_cycles: int = 3
    """A node that misses this many SYNC answers in a row is SILENT."""
    heartbeat_period_s: float = 0.2
    """Nodes send a HEARTBEAT this often."""
    heartbeat_timeout_s: float = 0.6
    """A node not heard (heartbeat or EMCY) for this long is SILENT."""
    command_timeout_s: float = 0.2
    """A drive with no valid command for this long stops and sends EMCY COMMAND_TIMEOUT
    (a drive-side number, here so that both sides share it)."""

    def __post_init__(self) -> None:
        if self.encoder_ticks_per_wheel_rev <= 0:
            raise ValueError("encoder_ticks_per_wheel_rev must be > 0")
        if not 10.0 <= self.cycle_rate_hz <= 100.0:
            raise ValueError("cycle_rate_hz must be within 10..100 Hz")
        if self.silent_after_cycles < 1:
            raise ValueError("silent_after_cycles must be >= 1")
        if not 0.0 < self.max_wheel_velocity_rad_s <= 10.235:
            raise ValueError("max_wheel_velocity_rad_s must be within (0, 10.235] rad/s")
        if not 0.0 < self.max_steer_angle_rad <= 1.6:
            raise ValueError("max_steer_angle_rad must be within (0, 1.6] rad")
        if self.heartbeat_timeout_s <= self.heartbeat_period_s:
            raise ValueError("heartbeat_timeout_s must exceed heartbeat_period_s")

    @property
    def heartbeat_timeout_cycles(self) -> int:
        """The heartbeat timeout in SYNC cycles (the same in wall and lockstep time)."""
        return max(1, round(self.heartbeat_timeout_s * self.cycle_rate_hz))
