"""``InMemoryVehicle``: a ``VehicleModel`` with no pilot behind it, for the MAVLink endpoint.

It keeps the state a ground station can change (mode, armed, mission, speed, guided
target, parameters) and answers with the rules the real model (``gateway.pilot_vehicle``)
also follows, so the endpoint runs end to end over real sockets without a pilot (tests,
``bench_mavlink``). It does not drive: the pose changes only when its owner sets ``pose``.

Rules: a mission cannot be replaced while armed in AUTO (TEMPORARILY_REJECTED); AUTO
makes a loaded mission ACTIVE, leaving AUTO pauses it; MISSION_START needs a mission and
switches to AUTO; a guided target needs GUIDED
(DENIED otherwise); ``set_speed(None)`` restores the CRUISE_SPEED default; origin and
home are taken as given; re-localizing is refused while armed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from gateway.geodesy import GeoOrigin
from gateway.mavlink.mission_codec import MissionCommand
from gateway.mavlink.model import ACCEPTED, MissionState, Outcome, ParamSpec, Result, Snapshot
from pilot.outputs import Mode, RoverStatus
from pilot.types import Pose2D

EXAMPLE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("CRUISE_SPEED", 0.1, 0.01, 0.5, "m/s", "nominal driving speed"),
    ParamSpec("WP_RADIUS", 0.2, 0.05, 5.0, "m", "waypoint reached within this distance"),
    ParamSpec("FZ_HEAD_PROP", 0.0873, 0.01, 0.5, "rad", "heading error of full steering"),
    ParamSpec("TILT_MAX", 0.35, 0.05, 0.8, "rad", "tilt that stops the rover"),
    ParamSpec("OBST_COUNT", 12.0, 1.0, 500.0, "", "high points that make a cell occupied"),
)
"""Tunables of the shape the pilot exposes (names, SI units, ranges)."""


@dataclass
class InMemoryVehicle:
    """A ``VehicleModel`` holding its state in memory; ``calls`` records every request."""

    specs: Sequence[ParamSpec] = EXAMPLE_PARAMS
    pose: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))
    mode: Mode = Mode.HOLD
    armed: bool = False
    mission: tuple[MissionCommand, ...] = ()
    mission_index: int = 0
    mission_state: MissionState = MissionState.NO_MISSION
    speed_m_s: float | None = None
    guided_target: tuple[float, float] | None = None
    values: dict[str, float] = field(default_factory=dict)
    origin: GeoOrigin | None = None
    home: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))
    held: bool = False
    calls: list[tuple[str, object]] = field(default_factory=list)

    def __post_init__(self) -> None:
        for spec in self.specs:
            self.values.setdefault(spec.name, spec.default)

    def snapshot(self) -> Snapshot:
        goal = self.guided_target if self.mode is Mode.GUIDED else None
        distance = None
        if goal is not None:
            distance = ((goal[0] - self.pose.x_m) ** 2 + (goal[1] - self.pose.y_m) ** 2) ** 0.5
        status = RoverStatus(
            mode=self.mode,
            armed=self.armed,
            pose=self.pose,
            mission_index=self.mission_index if self.mission else None,
            distance_to_goal_m=distance,
        )
        return Snapshot(
            status=status, mission_state=self.mission_state, origin=self.origin, home=self.home
        )

    def arm(self, armed: bool) -> Outcome:
        self.calls.append(("arm", armed))
        self.armed = armed
        return ACCEPTED

    def set_mode(self, mode: Mode) -> Outcome:
        self.calls.append(("set_mode", mode))
        self.mode = mode
        if self.mission and mode is Mode.AUTO:
            self.mission_state = MissionState.ACTIVE
        elif self.mission_state is MissionState.ACTIVE:
            self.mission_state = MissionState.PAUSED
        return ACCEPTED

    def load_mission(self, commands: Sequence[MissionCommand]) -> Outcome:
        self.calls.append(("load_mission", tuple(commands)))
        if self.armed and self.mode is Mode.AUTO:
            return Outcome(Result.TEMPORARILY_REJECTED, "disarm or leave AUTO first")
        self.mission = tuple(commands)
        self.mission_index = 0
        self.mission_state = MissionState.NOT_STARTED if commands else MissionState.NO_MISSION
        return ACCEPTED

    def start_mission(self, first_index: int) -> Outcome:
        self.calls.append(("start_mission", first_index))
        if not 0 <= first_index < len(self.mission):
            return Outcome(Result.FAILED, "no such mission item")
        self.mode = Mode.AUTO
        self.mission_index = first_index
        self.mission_state = MissionState.ACTIVE
        return ACCEPTED

    def set_current_index(self, index: int) -> Outcome:
        self.calls.append(("set_current_index", index))
        if not 0 <= index < len(self.mission):
            return Outcome(Result.DENIED, "no such mission item")
        self.mission_index = index
        return ACCEPTED

    def set_speed(self, speed_m_s: float | None) -> Outcome:
        self.calls.append(("set_speed", speed_m_s))
        self.speed_m_s = speed_m_s if speed_m_s is not None else self.values.get("CRUISE_SPEED")
        return ACCEPTED

    def set_guided_target(self, x_m: float, y_m: float) -> Outcome:
        self.calls.append(("set_guided_target", (x_m, y_m)))
        if self.mode is not Mode.GUIDED:
            return Outcome(Result.DENIED, "not in GUIDED")
        self.guided_target = (x_m, y_m)
        return ACCEPTED

    def set_origin(self, origin: GeoOrigin) -> Outcome:
        self.calls.append(("set_origin", origin))
        self.origin = origin
        return ACCEPTED

    def set_home(self, x_m: float, y_m: float) -> Outcome:
        self.calls.append(("set_home", (x_m, y_m)))
        self.home = Pose2D(x_m, y_m, 0.0)
        return ACCEPTED

    def confirm_pose(self) -> Outcome:
        self.calls.append(("confirm_pose", None))
        self.held = False
        return ACCEPTED

    def relocalize(self, pose: Pose2D) -> Outcome:
        self.calls.append(("relocalize", pose))
        if self.armed:
            return Outcome(Result.TEMPORARILY_REJECTED, "disarm before re-localizing")
        self.pose = pose
        self.held = False
        return ACCEPTED

    def parameters(self) -> Sequence[ParamSpec]:
        return self.specs

    def get_param(self, name: str) -> float:
        return self.values[name]

    def set_param(self, name: str, value: float) -> Outcome:
        self.calls.append(("set_param", (name, value)))
        self.values[name] = value
        return ACCEPTED
