"""Values that cross the boundary of the pilot: what one cycle reads and what it writes.

Units are SI and in the names; frames and wheel order are those of ``pilot.geometry``.
The drivers fill ``Samples`` from the CAN answers to one SYNC; the pilot returns
``Setpoints`` that the drivers turn into command frames.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class Pose2D:
    """Planar pose in the world frame: position (m) and heading (rad, CCW from world x)."""

    x_m: float
    y_m: float
    heading_rad: float


@dataclass(frozen=True, slots=True)
class WheelSample:
    """One wheel drive's answer to a SYNC.

    ``position_rad`` is the wheel angle unwrapped by the driver (encoder wrap-around
    removed), positive when the wheel rolls the rover forward. ``valid`` is False when the
    drive did not answer this SYNC (the other fields then hold its last good values).
    ``current_a`` and ``temperature_c`` come from the slower diagnostics frame and are
    None until the first one arrives.
    """

    position_rad: float
    velocity_rad_s: float
    valid: bool = True
    enabled: bool = True
    fault: bool = False
    current_a: float | None = None
    temperature_c: float | None = None


@dataclass(frozen=True, slots=True)
class SteerSample:
    """One steering drive's answer to a SYNC; angle positive to the left."""

    angle_rad: float
    valid: bool = True
    enabled: bool = True
    fault: bool = False


@dataclass(frozen=True, slots=True)
class ImuSample:
    """Gyro rates (body frame, rad/s) and tilt from gravity (rad).

    Roll is positive right side down, pitch positive nose down. ``tilt_valid`` is False
    while the accelerometer saturates (roll and pitch then hold their last trusted
    values); ``valid`` is False when the IMU did not answer this SYNC.
    """

    rate_x_rad_s: float
    rate_y_rad_s: float
    rate_z_rad_s: float
    roll_rad: float
    pitch_rad: float
    valid: bool = True
    tilt_valid: bool = True


class NodeHealth(enum.Enum):
    """What the node monitor concluded about a CAN node this cycle."""

    OK = "ok"
    SILENT = "silent"
    FAULT = "fault"


@dataclass(frozen=True, slots=True)
class Samples:
    """Everything the pilot gets for cycle ``cycle`` (the extended SYNC counter)."""

    cycle: int
    wheels: tuple[WheelSample, ...]
    steers: tuple[SteerSample, ...]
    imu: ImuSample | None
    node_health: dict[str, NodeHealth] = field(default_factory=dict)
    node_faults: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Setpoints:
    """What the pilot commands for one cycle.

    ``wheel_velocity_rad_s`` in wheel order, ``steer_angle_rad`` in steering order.
    ``drive_enabled`` False means: command zero and de-energise the drives.
    """

    wheel_velocity_rad_s: tuple[float, ...]
    steer_angle_rad: tuple[float, ...]
    drive_enabled: bool

    @staticmethod
    def stop(n_wheels: int = 6, n_steers: int = 2) -> Setpoints:
        """Zero velocity, steering straight, drives disabled: the safe output."""
        return Setpoints((0.0,) * n_wheels, (0.0,) * n_steers, drive_enabled=False)


class Severity(enum.IntEnum):
    """Event severity; the numbers follow MAVLink MAV_SEVERITY so the edge maps 1:1."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


@dataclass(frozen=True, slots=True)
class Event:
    """A non-nominal or notable event, as reported to telemetry and STATUSTEXT."""

    kind: str
    severity: Severity
    time_s: float
    message: str
    data: dict[str, float | int | str | bool] = field(default_factory=dict)
