"""Forward control: the pilot's fuzzy controllers, one per kind of planner goal.

Every controller maps the current pose (no trajectory generator, no state, no time) to a
``pilot.motion.BodyMotion`` and reports ``NavErrors``. See ``docs/fuzzy-control.md``.
"""

from pilot.forward.controller import ForwardController, NavErrors
from pilot.forward.frames import reference_point_m, wrap_angle_rad
from pilot.forward.line import FollowLine
from pilot.forward.rock import BorderParams, BorderRock, Side
from pilot.forward.tracking import TrackingParams, tracking_rule_base
from pilot.forward.tunables import TunableInfo, describe
from pilot.forward.vector import GoToVector, VectorParams
from pilot.forward.waypoint import GoToWaypoint, WaypointParams, orientation_rule_base

__all__ = [
    "BorderParams",
    "BorderRock",
    "FollowLine",
    "ForwardController",
    "GoToVector",
    "GoToWaypoint",
    "NavErrors",
    "Side",
    "TrackingParams",
    "TunableInfo",
    "VectorParams",
    "WaypointParams",
    "describe",
    "orientation_rule_base",
    "reference_point_m",
    "tracking_rule_base",
    "wrap_angle_rad",
]
