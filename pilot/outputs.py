"""What the pilot gives out: its operator mode, telemetry, cycle output and replies."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from pilot.estimation import EstimatorOutput
from pilot.motion import BodyMotion
from pilot.reaction_table import ReactionState
from pilot.types import Event, EventValue, Pose2D, Setpoints


class Mode(enum.Enum):
    """Operator modes (MAVLink edge): HOLD runs nothing, AUTO the mission, GUIDED a target."""

    HOLD = "HOLD"
    AUTO = "AUTO"
    GUIDED = "GUIDED"


@dataclass(frozen=True, slots=True, kw_only=True)
class RoverStatus:
    """The rover at a glance, as the links report it to ground stations (the MAVLink
    streams).

    ``pose`` in the world frame; ``speed_m_s`` measured along the heading (+ forward);
    ``healthy`` False in a safe stop; ``mission_index`` the mission item being executed
    (None: none); ``distance_to_goal_m`` from the reference point to the current goal.
    """

    mode: Mode
    armed: bool
    pose: Pose2D
    healthy: bool = True
    speed_m_s: float = 0.0
    mission_index: int | None = None
    distance_to_goal_m: float | None = None


@dataclass(frozen=True, slots=True)
class QueueTelemetry:
    """Length, capacity and overflow counter of one queue (F Prime ComQueue style)."""

    length: int
    capacity: int
    overflows: int
    high_water: int


@dataclass(frozen=True, slots=True, kw_only=True)
class Telemetry:
    """The pilot's state after one cycle (the service maps it to Zenoh and MAVLink).

    ``command`` describes the planner command being executed (the first planner command
    of the active queue, even while a manoeuvre runs in front of it) and ``activity`` the
    item at the front; ``mission_index`` is that planner command's mission item number.
    ``occupancy`` is the last elevation map's grid (None before the first map);
    ``estimate`` the estimator's output of this cycle (speed, gyro bias, excluded wheels).
    """

    cycle: int
    stamp_s: float
    pose: Pose2D
    odometer_m: float
    armed: bool
    mode: Mode
    fsm_state: ReactionState
    command: str | None
    activity: str | None
    mission_index: int | None
    mission_count: int
    distance_to_goal_m: float | None
    cruise_speed_m_s: float
    motion: BodyMotion
    occupancy: dict[str, bool] | None
    nearest_obstacle_m: float | None
    queues: dict[str, QueueTelemetry]
    monitors: dict[str, dict[str, EventValue]]
    estimate: EstimatorOutput | None


@dataclass(frozen=True, slots=True)
class CycleOutput:
    """What one step returns: the setpoints to send, telemetry, and this cycle's events."""

    setpoints: Setpoints
    telemetry: Telemetry
    events: tuple[Event, ...]


@dataclass(frozen=True, slots=True)
class Reply:
    """The answer to an operator input (the MAVLink edge turns it into COMMAND_ACK)."""

    accepted: bool
    reason: str = ""
