"""The paper's final condition: the passed-goal monitor."""

from __future__ import annotations

import math
from typing import ClassVar

from pilot import events
from pilot.types import Event, EventSpec, EventValue, Pose2D


class PassedGoalMonitor:
    """The paper's *final condition*: the goal has been passed.

    Armed while the current goal (world frame) lies ahead of the rover (|bearing| < 90°);
    raises ``goal.passed`` when an armed goal comes abeam or behind it (|bearing| ≥ 90°)
    within ``radius_m`` — the rover went by the goal without reaching the command's
    arrival tolerance. ``enabled=False`` deactivates it, as in the paper's Fig. 11
    experiment: the fuzzy controller then turns the rover back to the overpassed goal.

    Recovery: the goal command is completed (deleted from the command queue as done) and
    the next command is dispatched.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (events.PASSED_GOAL,)

    def __init__(self, *, radius_m: float = 0.30, enabled: bool = True) -> None:
        if radius_m <= 0:
            raise ValueError(f"passed-goal monitor: radius_m must be > 0, got {radius_m}")
        self.radius_m = radius_m
        self.enabled = enabled
        self._goal: tuple[float, float] | None = None
        self._armed = False

    def update(
        self, now_s: float, pose: Pose2D, goal_xy: tuple[float, float] | None
    ) -> list[Event]:
        if goal_xy != self._goal:
            self._goal = goal_xy
            self._armed = False
        if goal_xy is None or not self.enabled:
            return []
        dx, dy = goal_xy[0] - pose.x_m, goal_xy[1] - pose.y_m
        bearing = math.atan2(dy, dx) - pose.heading_rad
        ahead = math.cos(bearing) > 0.0
        if ahead:
            self._armed = True
            return []
        if self._armed and math.hypot(dx, dy) <= self.radius_m:
            self._armed = False
            return [
                events.PASSED_GOAL.make(
                    now_s,
                    f"goal ({goal_xy[0]:.2f}, {goal_xy[1]:.2f}) m passed at "
                    f"{math.hypot(dx, dy):.2f} m",
                    goal_x_m=goal_xy[0],
                    goal_y_m=goal_xy[1],
                    distance_m=math.hypot(dx, dy),
                )
            ]
        return []

    def telemetry(self) -> dict[str, EventValue]:
        return {"enabled": self.enabled, "armed": self._armed}
