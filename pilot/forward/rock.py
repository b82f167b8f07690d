""" "Border a rock": keep a set clearance around a circular landmark on a given side.

The path is the circle of radius ``R = radius + clearance`` around the rock's centre,
run counter-clockwise when the rock is kept on the rover's left (``Side.LEFT``) and
clockwise for ``Side.RIGHT``. At the reference point the path direction is the radial
direction plus or minus 90 deg, and the offset is positive when the rover is left of the
path (inside the circle for LEFT, outside for RIGHT). The tracking rule base corrects the
path's own curvature ``+-1/R`` (feed-forward), so on the circle the fuzzy turn is zero.
Clearance is measured from the reference point to the rock's edge.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from pilot.forward.controller import NavErrors
from pilot.forward.frames import reference_point_m, wrap_angle_rad
from pilot.forward.tracking import Tracker, TrackingParams
from pilot.forward.tunables import tunable
from pilot.geometry import ROCKY7, RoverGeometry
from pilot.motion.body import BodyMotion
from pilot.types import Pose2D


class Side(enum.Enum):
    """Which side of the rover the rock stays on."""

    LEFT = 1
    RIGHT = -1


@dataclass(frozen=True, slots=True)
class BorderParams(TrackingParams):
    """Tunables of "border a rock": those of the tracking rule base plus the clearance."""

    clearance_m: float = tunable(
        0.5,
        lo=0.25,
        hi=5.0,
        unit="m",
        doc="set distance from the reference point to the rock's edge (> half the body width)",
    )


class BorderRock:
    """Circle the rock at ``(x_m, y_m)`` of ``radius_m`` on ``side``; never stops by itself."""

    def __init__(
        self,
        *,
        x_m: float,
        y_m: float,
        radius_m: float,
        side: Side,
        params: BorderParams | None = None,
        geometry: RoverGeometry = ROCKY7,
    ) -> None:
        if not all(math.isfinite(v) for v in (x_m, y_m, radius_m)) or radius_m < 0.0:
            raise ValueError(f"rock must be finite, radius >= 0: ({x_m}, {y_m}, {radius_m})")
        self.centre_m = (x_m, y_m)
        self.radius_m = radius_m
        self.side = side
        self.params = params if params is not None else BorderParams()
        self._geometry = geometry
        self._tracker = Tracker(self.params)
        self._path_radius_m = radius_m + self.params.clearance_m

    def clearance_m(self, pose: Pose2D) -> float:
        """Distance from the reference point to the rock's edge."""
        px, py = reference_point_m(pose, self._geometry)
        return math.hypot(px - self.centre_m[0], py - self.centre_m[1]) - self.radius_m

    def errors(self, pose: Pose2D) -> tuple[float, float]:
        """(heading error rad, offset m) of the reference point relative to the circle."""
        px, py = reference_point_m(pose, self._geometry)
        dx, dy = px - self.centre_m[0], py - self.centre_m[1]
        sign = self.side.value
        direction = math.atan2(dy, dx) + sign * math.pi / 2.0
        offset = sign * (self._path_radius_m - math.hypot(dx, dy))
        return wrap_angle_rad(direction - pose.heading_rad), offset

    def command(self, pose: Pose2D) -> BodyMotion:
        heading_error, offset = self.errors(pose)
        turn = self._tracker.turn(heading_error, offset)
        curvature = self.side.value / self._path_radius_m + turn * self.params.max_curvature_1_m
        return BodyMotion(self.params.speed_m_s, curvature)

    def nav_errors(self, pose: Pose2D) -> NavErrors:
        heading_error, offset = self.errors(pose)
        px, py = reference_point_m(pose, self._geometry)
        distance = math.hypot(px - self.centre_m[0], py - self.centre_m[1])
        return NavErrors(heading_error_rad=heading_error, distance_m=distance, cross_track_m=offset)
