""" "Go to a Cartesian vector": reach a point arriving along a given direction.

The controller is the paper's "go to a waypoint" (same Orientation sets and rules)
steering toward an *aim point* that slides along the arrival line:

    aim = goal - f * distance(reference point, goal) * (cos phi, sin phi)

with ``phi`` the arrival direction and ``f`` the aim fraction (0.5 by default). Far from
the goal the aim lies well behind it on the arrival line, so the rover swings onto the
line; as the rover closes in, the aim slides into the goal and the rover arrives along
``phi``. ``f >= 1`` would let the aim recede as fast as the rover approaches (it never
arrives); small ``f`` arrives sooner with a larger heading error.

Turning-circle guard: when the turn saturates toward an aim point that lies inside the
circle the rover would drive at full turn, turning cannot reach it (the rover would
orbit it); the rover drives straight instead until the aim leaves that circle.
No trajectory is generated: every cycle looks only at the current pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pilot.forward.controller import NavErrors
from pilot.forward.frames import reference_point_m, wrap_angle_rad
from pilot.forward.tunables import check_ranges, tunable
from pilot.forward.waypoint import ORIENTATION, TURN, orientation_rule_base
from pilot.fuzzy import WeightedAverage
from pilot.geometry import ROCKY7, RoverGeometry
from pilot.motion.body import BodyMotion
from pilot.motion.kinematics import curvature_limit_1_m
from pilot.types import Pose2D

_SATURATED = 0.999


@dataclass(frozen=True, slots=True)
class VectorParams:
    """Tunables of "go to a Cartesian vector"."""

    speed_m_s: float = tunable(0.10, lo=0.01, hi=0.5, unit="m/s", doc="driving speed")
    band_rad: float = tunable(
        math.radians(5.0),
        lo=math.radians(0.5),
        hi=math.radians(90.0),
        unit="rad",
        doc="proportional band of the Orientation sets L and R",
    )
    max_curvature_1_m: float = tunable(
        2.0, lo=0.1, hi=5.0, unit="1/m", doc="curvature at full turn (then clipped by steering)"
    )
    aim_fraction: float = tunable(
        0.5,
        lo=0.05,
        hi=0.8,
        unit="",
        doc="aim point's distance behind the goal, as a fraction of the distance to the goal",
    )

    def __post_init__(self) -> None:
        check_ranges(self)


class GoToVector:
    """Reach ``(x_m, y_m)`` heading along ``direction_rad`` (world frame, CCW from x)."""

    def __init__(
        self,
        *,
        x_m: float,
        y_m: float,
        direction_rad: float,
        params: VectorParams | None = None,
        geometry: RoverGeometry = ROCKY7,
    ) -> None:
        if not all(math.isfinite(v) for v in (x_m, y_m, direction_rad)):
            raise ValueError(f"vector must be finite, got ({x_m}, {y_m}, {direction_rad})")
        self.goal_m = (x_m, y_m)
        self.direction_rad = direction_rad
        self.params = params if params is not None else VectorParams()
        self._geometry = geometry
        self._engine = WeightedAverage(orientation_rule_base(self.params.band_rad))
        curvature = min(self.params.max_curvature_1_m, curvature_limit_1_m(geometry))
        self._turn_radius_m = 1.0 / curvature

    def aim_point_m(self, pose: Pose2D) -> tuple[float, float]:
        """The point on the arrival line the rover steers to now."""
        px, py = reference_point_m(pose, self._geometry)
        gx, gy = self.goal_m
        behind = self.params.aim_fraction * math.hypot(gx - px, gy - py)
        return gx - behind * math.cos(self.direction_rad), gy - behind * math.sin(
            self.direction_rad
        )

    def orientation_rad(self, pose: Pose2D) -> float:
        """Bearing of the aim point relative to the rover main axis."""
        px, py = reference_point_m(pose, self._geometry)
        ax, ay = self.aim_point_m(pose)
        return wrap_angle_rad(math.atan2(ay - py, ax - px) - pose.heading_rad)

    def turn(self, pose: Pose2D) -> float:
        """Normalised turn in [-1, 1]: the fuzzy controller, then the turning-circle guard."""
        turn = self._engine.infer({ORIENTATION: self.orientation_rad(pose)})[TURN]
        if abs(turn) >= _SATURATED:
            px, py = reference_point_m(pose, self._geometry)
            side = math.copysign(self._turn_radius_m, turn)
            cx = px - side * math.sin(pose.heading_rad)
            cy = py + side * math.cos(pose.heading_rad)
            ax, ay = self.aim_point_m(pose)
            if math.hypot(ax - cx, ay - cy) < self._turn_radius_m:
                return 0.0
        return turn

    def command(self, pose: Pose2D) -> BodyMotion:
        return BodyMotion(self.params.speed_m_s, self.turn(pose) * self.params.max_curvature_1_m)

    def nav_errors(self, pose: Pose2D) -> NavErrors:
        px, py = reference_point_m(pose, self._geometry)
        gx, gy = self.goal_m
        c, s = math.cos(self.direction_rad), math.sin(self.direction_rad)
        # Offset from the arrival line through the goal, positive when left of it.
        cross = -(px - gx) * s + (py - gy) * c
        return NavErrors(
            heading_error_rad=self.orientation_rad(pose),
            distance_m=math.hypot(gx - px, gy - py),
            cross_track_m=cross,
        )
