"""Values that cross the boundary of the pilot: what one cycle reads and what it writes.

Units are SI and in the names; frames and wheel order are those of ``pilot.geometry``.
The drivers fill ``Samples`` from the CAN answers to one SYNC; the pilot returns
``Setpoints`` that the drivers turn into command frames.
"""

from __future__ import annotations

import enum
import re
from dataclasses import dataclass, field
from typing import Generic, TypeVar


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
    node_late: frozenset[str] = frozenset()
    """Of the SILENT nodes, those whose answers do arrive, after the deadline (*late*)."""


@dataclass(frozen=True, slots=True)
class Setpoints:
    """What the pilot commands for one cycle.

    ``wheel_velocity_rad_s`` in wheel order, ``steer_angle_rad`` in steering order.
    ``drive_enabled`` False means: command zero and de-energise the drives (braked to
    rest first); ``release_now`` with it: de-energise at once, without braking by
    command (the drives do not obey their commands).
    """

    wheel_velocity_rad_s: tuple[float, ...]
    steer_angle_rad: tuple[float, ...]
    drive_enabled: bool
    release_now: bool = False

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


EventValue = float | int | str | bool
"""A value of an event's ``data``: flat scalars, as they go on the wire."""

_KIND = re.compile(r"^[a-z][a-z0-9_]*\.[a-z][a-z0-9_]*$")
P = TypeVar("P")


@dataclass(frozen=True, slots=True)
class EventSpec:
    """The declaration of one event kind (F Prime style): its name, severity, meaning and
    routing. ``make`` is the only way to build an ``Event``.

    ``kind`` is ``component.kind``. ``trigger`` names the reaction FSM trigger that
    diagnoses the event (a non-nominal event, through the event LIFO); None: a report.
    ``texted_by_endpoint``: the MAVLink endpoint has already sent it to the operators as
    a STATUSTEXT of its own.
    """

    kind: str
    severity: Severity
    description: str
    trigger: str | None = None
    texted_by_endpoint: bool = False

    def __post_init__(self) -> None:
        if not _KIND.match(self.kind):
            raise ValueError(f"event kind {self.kind!r} is not component.kind (a-z, 0-9, _)")

    def make(self, now_s: float, message: str, **data: EventValue) -> Event:
        """An ``Event`` of this kind at time ``now_s`` (s)."""
        return Event(self, now_s, message, dict(data))


@dataclass(frozen=True, slots=True)
class PayloadEventSpec(EventSpec, Generic[P]):
    """An event kind whose events also carry a typed ``payload`` for the pilot's own
    reactions (the wire sees only ``data``)."""

    payload_type: type[P] = field(kw_only=True)

    def make_with(self, now_s: float, message: str, payload: P, **data: EventValue) -> Event:
        """An ``Event`` of this kind carrying ``payload``."""
        return Event(self, now_s, message, dict(data), payload)

    def payload(self, event: Event) -> P:
        """The payload of ``event``, an event of this kind (``TypeError`` otherwise)."""
        value = event.payload
        if event.spec is not self or not isinstance(value, self.payload_type):
            raise TypeError(f"{event.kind} is not a {self.kind} event with its payload")
        return value


@dataclass(frozen=True, slots=True, repr=False)
class Event:
    """A non-nominal or notable event, as reported to telemetry and STATUSTEXT."""

    spec: EventSpec
    time_s: float
    message: str
    data: dict[str, EventValue] = field(default_factory=dict)
    payload: object = None

    @property
    def kind(self) -> str:
        return self.spec.kind

    @property
    def severity(self) -> Severity:
        return self.spec.severity

    def __repr__(self) -> str:
        return (
            f"Event(kind={self.kind!r}, severity={self.severity!r}, time_s={self.time_s!r}, "
            f"message={self.message!r}, data={self.data!r})"
        )
