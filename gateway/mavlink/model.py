"""The boundary between the MAVLink endpoint and the rest of ``morca pilot``.

The endpoint (``MavlinkVehicle``) speaks MAVLink; everything it asks of the rover goes
through the ``VehicleModel`` protocol below, which the service runtime implements on top
of the pilot. Values here are in the world frame of ``pilot.geometry`` (x forward at the
start, y left, z up, heading counter-clockwise from world x, radians) and SI units; the
MAVLink frames and degrees exist only inside ``gateway/mavlink``. The rover's mode and
status are the pilot's own types (``pilot.outputs.Mode``, ``RoverStatus``).

The endpoint never decides whether the rover may do something: it decodes, validates the
wire values, asks the model, and reports the model's ``Outcome`` on the wire.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from gateway.geodesy import GeoOrigin
from gateway.mavlink.mission_codec import MissionCommand
from pilot.outputs import Mode, RoverStatus
from pilot.types import ImuSample, Pose2D


class Result(enum.IntEnum):
    """What the model answers to a request; numbers follow MAVLink MAV_RESULT."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    FAILED = 4


@dataclass(frozen=True, slots=True)
class Outcome:
    """The model's answer: a result and, when not accepted, a reason for the operator."""

    result: Result
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.result is Result.ACCEPTED


ACCEPTED = Outcome(Result.ACCEPTED)


class MissionState(enum.IntEnum):
    """Progress of the mission; numbers follow MAVLink MISSION_STATE."""

    NO_MISSION = 1
    NOT_STARTED = 2
    ACTIVE = 3
    PAUSED = 4
    COMPLETE = 5


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """A tunable the model exposes through the PARAM protocol.

    ``name`` is the MAVLink param id: at most 16 characters of ``A-Z 0-9 _``. Values
    are floats in SI units (``unit`` names them for the operator); the endpoint refuses
    values outside [``min_value``, ``max_value``] before asking the model.
    """

    name: str
    default: float
    min_value: float
    max_value: float
    unit: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        if not 1 <= len(self.name) <= 16:
            raise ValueError(f"param name {self.name!r}: 1 to 16 characters, not {len(self.name)}")
        if not all(c.isascii() and (c.isupper() or c.isdigit() or c == "_") for c in self.name):
            raise ValueError(f"param name {self.name!r}: only A-Z, 0-9 and _ are allowed")
        values = (self.default, self.min_value, self.max_value)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"param {self.name}: default and limits must be finite")
        if not self.min_value <= self.default <= self.max_value:
            raise ValueError(
                f"param {self.name}: default {self.default} outside "
                f"[{self.min_value}, {self.max_value}]"
            )


@dataclass(frozen=True, slots=True)
class SensorState:
    """One of the rover's subsystems as SYS_STATUS reports it."""

    present: bool = False
    enabled: bool = False
    healthy: bool = False


@dataclass(frozen=True, slots=True, kw_only=True)
class Sensors:
    """The subsystems SYS_STATUS has bits for: the gyro (IMU), the wheel and steering
    drives, the stereo perception (obstacle avoidance), the battery (bus voltage) and the
    pre-arm check (whether arming would be accepted now)."""

    gyro: SensorState = SensorState()
    drives: SensorState = SensorState()
    stereo: SensorState = SensorState()
    battery: SensorState = SensorState()
    prearm: SensorState = SensorState(True, True, True)


@dataclass(frozen=True, slots=True, kw_only=True)
class Snapshot:
    """One snapshot of the rover for the MAVLink streams: the pilot's ``RoverStatus``,
    the last IMU sample (attitude and body rates, ``pilot.types.ImuSample``; None: zeros)
    and what only the model knows: the mission's progress, the bus voltage, the fraction
    of the control cycle in use (``load``, 0..1; None when unknown), the subsystems'
    health, the geodetic ``origin`` of the world frame (None: none known) and ``home``
    (world frame: where NAV_RETURN_TO_LAUNCH drives).
    """

    status: RoverStatus
    imu: ImuSample | None = None
    mission_state: MissionState = MissionState.NO_MISSION
    battery_voltage_v: float | None = None
    load: float | None = None
    sensors: Sensors = Sensors()
    origin: GeoOrigin | None = None
    home: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))


class VehicleModel(Protocol):
    """What the MAVLink endpoint needs from the rover; the service runtime implements it.

    Every call comes from the thread that calls ``MavlinkVehicle.poll`` and must return
    promptly (no blocking I/O). Requests answer with an ``Outcome``; an accepted request
    has taken effect when the call returns (the next ``snapshot()`` shows it).
    """

    def snapshot(self) -> Snapshot:
        """The current state for the streams (mode and armed state included)."""
        ...

    def arm(self, armed: bool) -> Outcome:
        """Arm (energise the drives) or disarm."""
        ...

    def set_mode(self, mode: Mode) -> Outcome:
        """Switch driving mode. AUTO runs the loaded mission from its current item (so
        MAVProxy's ``mode AUTO`` + ``arm throttle`` drives it, as with ArduPilot)."""
        ...

    def load_mission(self, commands: Sequence[MissionCommand]) -> Outcome:
        """Replace the whole mission (an empty sequence clears it); each command has the
        ``seq`` of its item."""
        ...

    def start_mission(self, first_index: int) -> Outcome:
        """Start (or restart) the loaded mission at ``first_index`` in AUTO."""
        ...

    def set_current_index(self, index: int) -> Outcome:
        """Make mission item ``index`` the current one."""
        ...

    def set_speed(self, speed_m_s: float | None) -> Outcome:
        """Set the cruise speed; None restores the configured default."""
        ...

    def set_guided_target(self, x_m: float, y_m: float) -> Outcome:
        """Drive to (x_m, y_m), world frame, in GUIDED."""
        ...

    def set_origin(self, origin: GeoOrigin) -> Outcome:
        """Place the world frame on the Earth at ``origin`` (SET_GPS_GLOBAL_ORIGIN)."""
        ...

    def set_home(self, x_m: float, y_m: float) -> Outcome:
        """Make (x_m, y_m), world frame, home (MAV_CMD_DO_SET_HOME)."""
        ...

    def confirm_pose(self) -> Outcome:
        """The operator accepts the pose restored after a restart as it is."""
        ...

    def relocalize(self, pose: Pose2D) -> Outcome:
        """The operator tells where the rover is (world frame); ends a restart's hold."""
        ...

    def parameters(self) -> Sequence[ParamSpec]:
        """The tunables, in a fixed order (read once, when the endpoint starts)."""
        ...

    def get_param(self, name: str) -> float:
        """The live value of tunable ``name`` (one of ``parameters()``)."""
        ...

    def set_param(self, name: str, value: float) -> Outcome:
        """Change tunable ``name``; the value is already range-checked."""
        ...
