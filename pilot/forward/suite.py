"""The four controllers behind one object, targets given per call (``pilot.commands``' seam).

``FuzzyForwardControllers`` implements the ``ForwardControllers`` protocol that planner
commands call each cycle. It keeps the controller built for the current target and
rebuilds it only when the target changes. The caller's ``speed_m_s`` (the cruise speed,
DO_CHANGE_SPEED) replaces the parameters' speed: the controllers' curvature depends only
on geometry, never on speed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Hashable
from typing import TypeVar

from pilot.forward.controller import ForwardController
from pilot.forward.line import FollowLine
from pilot.forward.rock import BorderParams, BorderRock, Side
from pilot.forward.tracking import TrackingParams
from pilot.forward.vector import GoToVector, VectorParams
from pilot.forward.waypoint import GoToWaypoint, WaypointParams
from pilot.geometry import ROCKY7, RoverGeometry
from pilot.motion.body import BodyMotion
from pilot.types import Pose2D

_C = TypeVar("_C", bound=ForwardController)


class FuzzyForwardControllers:
    """Go to a waypoint / a vector, follow a line, border a rock, with the given tunables."""

    def __init__(
        self,
        *,
        waypoint: WaypointParams | None = None,
        vector: VectorParams | None = None,
        line: TrackingParams | None = None,
        border: BorderParams | None = None,
        geometry: RoverGeometry = ROCKY7,
    ) -> None:
        self.waypoint = waypoint if waypoint is not None else WaypointParams()
        self.vector = vector if vector is not None else VectorParams()
        self.line = line if line is not None else TrackingParams()
        self.border = border if border is not None else BorderParams()
        self._geometry = geometry
        self._current: dict[str, tuple[Hashable, ForwardController]] = {}

    def _controller(self, kind: str, key: Hashable, build: Callable[[], _C]) -> _C:
        held = self._current.get(kind)
        if held is None or held[0] != key:
            held = (key, build())
            self._current[kind] = held
        controller = held[1]
        return controller  # type: ignore[return-value]  # built by ``build`` for this kind

    def go_to_waypoint(
        self, pose: Pose2D, *, goal_xy: tuple[float, float], speed_m_s: float
    ) -> BodyMotion:
        controller = self._controller(
            "waypoint",
            goal_xy,
            lambda: GoToWaypoint(
                x_m=goal_xy[0], y_m=goal_xy[1], params=self.waypoint, geometry=self._geometry
            ),
        )
        return _at_speed(controller.command(pose), speed_m_s)

    def go_to_vector(
        self,
        pose: Pose2D,
        *,
        goal_xy: tuple[float, float],
        heading_rad: float,
        speed_m_s: float,
    ) -> BodyMotion:
        controller = self._controller(
            "vector",
            (goal_xy, heading_rad),
            lambda: GoToVector(
                x_m=goal_xy[0],
                y_m=goal_xy[1],
                direction_rad=heading_rad,
                params=self.vector,
                geometry=self._geometry,
            ),
        )
        return _at_speed(controller.command(pose), speed_m_s)

    def follow_line(
        self,
        pose: Pose2D,
        *,
        origin_xy: tuple[float, float],
        heading_rad: float,
        speed_m_s: float,
    ) -> BodyMotion:
        controller = self._controller(
            "line",
            (origin_xy, heading_rad),
            lambda: FollowLine(
                x_m=origin_xy[0],
                y_m=origin_xy[1],
                direction_rad=heading_rad,
                params=self.line,
                geometry=self._geometry,
            ),
        )
        return _at_speed(controller.command(pose), speed_m_s)

    def border_rock(
        self,
        pose: Pose2D,
        *,
        center_xy: tuple[float, float],
        radius_m: float,
        clearance_m: float,
        side: int,
        speed_m_s: float,
    ) -> BodyMotion:
        """``side`` +1 keeps the rock on the rover's left, -1 on its right."""
        controller = self._controller(
            "border",
            (center_xy, radius_m, clearance_m, side),
            lambda: BorderRock(
                x_m=center_xy[0],
                y_m=center_xy[1],
                radius_m=radius_m,
                side=Side(side),
                params=dataclasses.replace(self.border, clearance_m=clearance_m),
                geometry=self._geometry,
            ),
        )
        return _at_speed(controller.command(pose), speed_m_s)


def _at_speed(motion: BodyMotion, speed_m_s: float) -> BodyMotion:
    return BodyMotion(speed_m_s, motion.curvature_1_m)
