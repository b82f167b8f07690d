""" "Follow a Cartesian line": the tracking rule base on a straight path.

The line passes through ``(x_m, y_m)`` with direction ``direction_rad`` (world frame,
travel along the direction). Cross-track error: the reference point's signed distance
from the line, positive to its left; heading error: wrap(direction - heading). The
planner's FOLLOW cardinal direction is this line through the start point.
"""

from __future__ import annotations

import math

from pilot.forward.controller import NavErrors
from pilot.forward.frames import reference_point_m, wrap_angle_rad
from pilot.forward.tracking import Tracker, TrackingParams
from pilot.geometry import ROCKY7, RoverGeometry
from pilot.motion.body import BodyMotion
from pilot.types import Pose2D


class FollowLine:
    """Converge onto and drive along a line; never stops by itself."""

    def __init__(
        self,
        *,
        x_m: float,
        y_m: float,
        direction_rad: float,
        params: TrackingParams | None = None,
        geometry: RoverGeometry = ROCKY7,
    ) -> None:
        if not all(math.isfinite(v) for v in (x_m, y_m, direction_rad)):
            raise ValueError(f"line must be finite, got ({x_m}, {y_m}, {direction_rad})")
        self.point_m = (x_m, y_m)
        self.direction_rad = direction_rad
        self.params = params if params is not None else TrackingParams()
        self._geometry = geometry
        self._tracker = Tracker(self.params)

    def errors(self, pose: Pose2D) -> tuple[float, float]:
        """(heading error rad, cross-track m) of the reference point."""
        px, py = reference_point_m(pose, self._geometry)
        c, s = math.cos(self.direction_rad), math.sin(self.direction_rad)
        cross = -(px - self.point_m[0]) * s + (py - self.point_m[1]) * c
        return wrap_angle_rad(self.direction_rad - pose.heading_rad), cross

    def command(self, pose: Pose2D) -> BodyMotion:
        heading_error, cross = self.errors(pose)
        turn = self._tracker.turn(heading_error, cross)
        return BodyMotion(self.params.speed_m_s, turn * self.params.max_curvature_1_m)

    def nav_errors(self, pose: Pose2D) -> NavErrors:
        heading_error, cross = self.errors(pose)
        return NavErrors(heading_error_rad=heading_error, cross_track_m=cross)
