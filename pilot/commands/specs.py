"""Planner commands as the mission keeps them: frozen specs from the path planner (paper §2).

``MoveTo``, ``Follow``, ``Border``, ``Reach``, ``Climb``; ``pilot.commands.planner.build``
turns a spec into the queue item that executes it. Frames: goals and landmarks in the
world frame (m, heading rad CCW from world x). Cardinal directions follow the project's
convention (``gateway/mavlink/frames.py``): north is world +x, east is world −y (compass
bearings clockwise from north).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from pilot.commands.base import check_finite, check_positive, check_timeout
from pilot.forward import Side


class Cardinal(enum.Enum):
    """Cardinal and intercardinal directions; value = world heading in rad (N = world +x,
    headings counter-clockwise, so E = −π/2)."""

    N = 0.0
    NW = math.pi / 4
    W = math.pi / 2
    SW = 3 * math.pi / 4
    S = math.pi
    SE = -3 * math.pi / 4
    E = -math.pi / 2
    NE = -math.pi / 4


@dataclass(frozen=True, slots=True)
class Landmark:
    """A landmark as a circle in the world frame (a rock): centre and radius (m)."""

    x_m: float
    y_m: float
    radius_m: float
    name: str = ""

    def __post_init__(self) -> None:
        check_finite(self, self.x_m, self.y_m, self.radius_m)
        if self.radius_m < 0:
            raise ValueError(f"landmark radius must be >= 0: {self}")


@dataclass(frozen=True, slots=True)
class MoveTo:
    """MOVE_TO waypoint: go to (x, y) with "go to a waypoint"; done within ``tolerance_m``."""

    x_m: float
    y_m: float
    tolerance_m: float = 0.10
    seq: int | None = None
    timeout_s: float | None = None

    def __post_init__(self) -> None:
        check_timeout(self, self.timeout_s)
        check_finite(self, self.x_m, self.y_m, self.tolerance_m)
        check_positive(self, tolerance_m=self.tolerance_m)


@dataclass(frozen=True, slots=True)
class Follow:
    """FOLLOW direction: follow the line from the start point along ``heading_rad``
    (world frame; a ``Cardinal`` value for the paper's cardinal directions, see
    ``Follow.toward``). Uses "follow a Cartesian line"; done after ``distance_m`` of
    progress along it.
    """

    heading_rad: float
    distance_m: float
    seq: int | None = None
    timeout_s: float | None = None

    def __post_init__(self) -> None:
        check_timeout(self, self.timeout_s)
        check_finite(self, self.heading_rad, self.distance_m)
        check_positive(self, distance_m=self.distance_m)

    @classmethod
    def toward(
        cls,
        direction: Cardinal,
        distance_m: float,
        *,
        seq: int | None = None,
        timeout_s: float | None = None,
    ) -> Follow:
        """FOLLOW a cardinal direction, e.g. ``Follow.toward(Cardinal.N, 100.0)``."""
        return cls(direction.value, distance_m, seq=seq, timeout_s=timeout_s)

    @property
    def label(self) -> str:
        """The cardinal name when the heading is one, else degrees."""
        for direction in Cardinal:
            if math.isclose(
                math.remainder(self.heading_rad - direction.value, math.tau), 0.0, abs_tol=1e-9
            ):
                return direction.name
        return f"{math.degrees(self.heading_rad):.0f} deg"


@dataclass(frozen=True, slots=True)
class Border:
    """BORDER landmark: go around it at ``clearance_m`` with "border a rock".

    The landmark is kept on ``side``; done after sweeping ``sweep_rad`` around its centre.
    Obstacle avoidance is suppressed while bordering (the landmark itself fills the grid).
    """

    landmark: Landmark
    clearance_m: float = 0.50
    side: Side = Side.LEFT
    sweep_rad: float = math.pi
    seq: int | None = None
    timeout_s: float | None = None

    def __post_init__(self) -> None:
        check_timeout(self, self.timeout_s)
        check_finite(self, self.clearance_m, self.sweep_rad)
        check_positive(self, clearance_m=self.clearance_m, sweep_rad=self.sweep_rad)


@dataclass(frozen=True, slots=True)
class Reach:
    """REACH landmark: stop ``standoff_m`` from its edge, facing it ("go to a vector").

    The approach line is fixed at start (from the rover to the landmark's centre).
    Obstacle avoidance is suppressed within ``no_avoid_range_m`` of the landmark's edge,
    where the landmark itself is in the grid.
    """

    landmark: Landmark
    standoff_m: float = 0.30
    tolerance_m: float = 0.10
    no_avoid_range_m: float = 1.8
    seq: int | None = None
    timeout_s: float | None = None

    def __post_init__(self) -> None:
        check_timeout(self, self.timeout_s)
        check_finite(self, self.standoff_m, self.tolerance_m, self.no_avoid_range_m)
        check_positive(self, tolerance_m=self.tolerance_m)
        if self.standoff_m < 0:
            raise ValueError(f"standoff_m must be >= 0: {self}")


@dataclass(frozen=True, slots=True)
class Climb:
    """CLIMB slope: drive up along ``heading_rad`` (world) at ``speed_fraction`` of cruise.

    Uses "follow a Cartesian line" from the start point. Done after ``distance_m`` along
    it, or at the crest: once the pitch magnitude has exceeded ``slope_detect_rad`` and
    then fallen under ``level_rad``.
    """

    heading_rad: float
    distance_m: float
    speed_fraction: float = 0.5
    slope_detect_rad: float = math.radians(5.0)
    level_rad: float = math.radians(2.0)
    seq: int | None = None
    timeout_s: float | None = None

    def __post_init__(self) -> None:
        check_timeout(self, self.timeout_s)
        check_finite(self, self.heading_rad, self.distance_m, self.speed_fraction)
        check_positive(self, distance_m=self.distance_m, speed_fraction=self.speed_fraction)
        if not 0 < self.level_rad < self.slope_detect_rad:
            raise ValueError(f"need 0 < level_rad < slope_detect_rad: {self}")
        if self.speed_fraction > 1:
            raise ValueError(f"speed_fraction must be <= 1: {self}")


PlannerCommand = MoveTo | Follow | Border | Reach | Climb
"""A planner command spec, as a mission holds it."""
