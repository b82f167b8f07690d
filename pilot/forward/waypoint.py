""" "Go to a waypoint": the paper's fuzzy controller (Figs. 6 and 7).

Input "Orientation": the bearing of the goal relative to the rover main axis, over
-180 deg ... 180 deg (positive: goal to the left). Two fuzzy sets partition it:

- ``L`` (goal to the left): a right shoulder, 0 up to -b, rising to 1 at +b, 1 beyond;
- ``R`` (goal to the right): a left shoulder, 1 up to -b, falling to 0 at +b, 0 beyond;

with ``b`` the proportional band (5 deg by default), so ``L + R = 1`` everywhere. Two rules:

    IF Orientation IS L THEN turn IS left
    IF Orientation IS R THEN turn IS right

With ``left`` and ``right`` centred on +1 and -1, the weighted average gives
``turn = L - R = Orientation / b`` inside +-b and +-1 outside: a proportional controller
within +-5 deg, saturated beyond, as the paper says. The turn is scaled to a curvature
by ``max_curvature_1_m``; the speed is constant (continuous driving, no trajectory
generator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pilot.forward.controller import NavErrors
from pilot.forward.frames import reference_point_m, wrap_angle_rad
from pilot.forward.tunables import check_ranges, tunable
from pilot.fuzzy import (
    Is,
    Rule,
    RuleBase,
    Variable,
    WeightedAverage,
    left_shoulder,
    right_shoulder,
    triangle,
)
from pilot.geometry import ROCKY7, RoverGeometry
from pilot.motion.body import BodyMotion
from pilot.types import Pose2D

ORIENTATION = "orientation_rad"
TURN = "turn"


def turn_variable() -> Variable:
    """The normalised turn output shared by the controllers: -1 hard right ... +1 hard left."""
    return Variable(
        TURN,
        (-1.0, 1.0),
        {
            "right": triangle(-1.0, -1.0, 0.0),
            "straight": triangle(-1.0, 0.0, 1.0),
            "left": triangle(0.0, 1.0, 1.0),
        },
    )


def orientation_rule_base(band_rad: float) -> RuleBase:
    """The paper's two-rule base over Orientation, proportional within +-``band_rad``."""
    orientation = Variable(
        ORIENTATION,
        (-math.pi, math.pi),
        {"L": right_shoulder(-band_rad, band_rad), "R": left_shoulder(-band_rad, band_rad)},
    )
    return RuleBase(
        inputs=(orientation,),
        outputs=(turn_variable(),),
        rules=(
            Rule(Is(ORIENTATION, "L"), {TURN: "left"}),
            Rule(Is(ORIENTATION, "R"), {TURN: "right"}),
        ),
    )


@dataclass(frozen=True, slots=True)
class WaypointParams:
    """Tunables of "go to a waypoint"."""

    speed_m_s: float = tunable(
        0.10, lo=0.01, hi=0.5, unit="m/s", doc="driving speed (the paper drove at 10 cm/s)"
    )
    band_rad: float = tunable(
        math.radians(5.0),
        lo=math.radians(0.5),
        hi=math.radians(90.0),
        unit="rad",
        doc="proportional band: the turn is Orientation/band inside +-band, saturated outside",
    )
    max_curvature_1_m: float = tunable(
        2.0, lo=0.1, hi=5.0, unit="1/m", doc="curvature at full turn (then clipped by steering)"
    )

    def __post_init__(self) -> None:
        check_ranges(self)


class GoToWaypoint:
    """Steer the reference point to ``(x_m, y_m)`` (world frame). Never stops by itself:
    the "passed goal" / final-condition monitor decides when the goal is reached."""

    def __init__(
        self,
        *,
        x_m: float,
        y_m: float,
        params: WaypointParams | None = None,
        geometry: RoverGeometry = ROCKY7,
    ) -> None:
        if not (math.isfinite(x_m) and math.isfinite(y_m)):
            raise ValueError(f"waypoint must be finite, got ({x_m}, {y_m})")
        self.goal_m = (x_m, y_m)
        self.params = params if params is not None else WaypointParams()
        self._geometry = geometry
        self._engine = WeightedAverage(orientation_rule_base(self.params.band_rad))

    def orientation_rad(self, pose: Pose2D) -> float:
        """Bearing of the goal relative to the rover main axis, in [-pi, pi)."""
        px, py = reference_point_m(pose, self._geometry)
        bearing = math.atan2(self.goal_m[1] - py, self.goal_m[0] - px)
        return wrap_angle_rad(bearing - pose.heading_rad)

    def turn(self, orientation_rad: float) -> float:
        """The fuzzy controller itself: normalised turn in [-1, 1] for an Orientation."""
        return self._engine.infer({ORIENTATION: orientation_rad})[TURN]

    def command(self, pose: Pose2D) -> BodyMotion:
        turn = self.turn(self.orientation_rad(pose))
        return BodyMotion(self.params.speed_m_s, turn * self.params.max_curvature_1_m)

    def nav_errors(self, pose: Pose2D) -> NavErrors:
        px, py = reference_point_m(pose, self._geometry)
        distance = math.hypot(self.goal_m[0] - px, self.goal_m[1] - py)
        return NavErrors(heading_error_rad=self.orientation_rad(pose), distance_m=distance)
