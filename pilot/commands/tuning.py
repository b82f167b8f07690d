"""``ForwardTuning``: the tunables the planner commands build their fuzzy controllers with."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pilot.forward import (
    BorderParams,
    TrackingParams,
    VectorParams,
    WaypointParams,
    describe,
    reference_point_m,
)
from pilot.geometry import ROCKY7, RoverGeometry
from pilot.types import Pose2D

_CLEARANCE_RANGE_M = next(i for i in describe(BorderParams) if i.name == "clearance_m")


@dataclass(frozen=True, slots=True, kw_only=True)
class ForwardTuning:
    """The tunables the planner commands build their fuzzy controllers with.

    ``waypoint`` drives MOVE_TO, ``vector`` REACH, ``tracking`` FOLLOW and CLIMB,
    ``border`` BORDER (whose clearance comes from each BORDER spec, raised to at least
    ``min_border_clearance_m``: a live floor for every BORDER, default 0.25 m, the least
    the controller holds). The controllers steer the body *reference point*
    (``pilot.forward.reference_point_m``, on the line of centres of rotation), so goals
    and progress are measured there too. ``front_x_m`` is the body x of the rover's front
    edge (REACH's stand-off is measured from it; Rocky 7 is 60 cm long). The
    controllers' own speeds are replaced by the pilot's cruise speed each cycle (their
    curvature does not depend on speed), so their ``speed_m_s`` is not used here.

    ``PilotingLayer.retune`` replaces the tuning while the pilot runs (``docs/piloting.md`` §7).
    """

    waypoint: WaypointParams = field(default_factory=WaypointParams)
    vector: VectorParams = field(default_factory=VectorParams)
    tracking: TrackingParams = field(default_factory=TrackingParams)
    border: BorderParams = field(default_factory=BorderParams)
    min_border_clearance_m: float = _CLEARANCE_RANGE_M.lo
    geometry: RoverGeometry = ROCKY7
    front_x_m: float = 0.30

    def __post_init__(self) -> None:
        lo, hi = _CLEARANCE_RANGE_M.lo, _CLEARANCE_RANGE_M.hi
        floor = self.min_border_clearance_m
        if not (math.isfinite(floor) and lo <= floor <= hi):
            raise ValueError(f"min_border_clearance_m = {floor!r} outside [{lo:g}, {hi:g}] m")
        if not (math.isfinite(self.front_x_m) and self.front_x_m > self.geometry.pivot_x_m):
            raise ValueError(
                f"front_x_m = {self.front_x_m!r} must be finite and ahead of the pivot line "
                f"({self.geometry.pivot_x_m} m)"
            )

    def reference_xy(self, pose: Pose2D) -> tuple[float, float]:
        """World position of the reference point of the rover at ``pose``."""
        return reference_point_m(pose, self.geometry)
