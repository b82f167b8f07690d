"""Planar geometry shared by the forward controllers (world frame of ``pilot.geometry``)."""

from __future__ import annotations

import math

from pilot.geometry import RoverGeometry
from pilot.types import Pose2D


def wrap_angle_rad(angle_rad: float) -> float:
    """``angle_rad`` wrapped into [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def reference_point_m(pose: Pose2D, geometry: RoverGeometry) -> tuple[float, float]:
    """World position of the body reference point ``(pivot_x_m, 0)``.

    Controllers steer this point: it lies on the line of centres of rotation, so it
    moves along the rover's main axis without side-slip (``pilot.motion.body``).
    """
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    return pose.x_m + geometry.pivot_x_m * c, pose.y_m + geometry.pivot_x_m * s
