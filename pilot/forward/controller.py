"""What every forward controller is: pose in, body motion out, plus what it tracks."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from pilot.motion.body import BodyMotion
from pilot.types import Pose2D


@dataclass(frozen=True, slots=True)
class NavErrors:
    """Telemetry a forward controller emits each cycle (for NAV_CONTROLLER_OUTPUT).

    ``heading_error_rad``: the angle the controller is turning toward (its orientation or
    heading-error input), positive to the left. ``distance_m``: from the reference point
    to the target point, when there is one. ``cross_track_m``: signed distance of the
    reference point from the path, positive when the rover is left of it, when there is
    a path.
    """

    heading_error_rad: float
    distance_m: float | None = None
    cross_track_m: float | None = None


class ForwardController(Protocol):
    """A fuzzy forward controller for one planner command. Stateless: no time needed."""

    def command(self, pose: Pose2D) -> BodyMotion:
        """The body motion for the rover at ``pose`` (body origin, world frame)."""
        ...

    def nav_errors(self, pose: Pose2D) -> NavErrors:
        """What the controller tracks at ``pose``."""
        ...
