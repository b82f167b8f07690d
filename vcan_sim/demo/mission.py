"""The scenario's mission as the ground station uploads it, and the frame it is flown in.

The pilot's position estimate starts at its own origin: (0, 0), heading 0, wherever the
rover is put down. A scenario's mission is written in the world frame, so the ground
station (which knows where it put the rover) sends it in the *pilot frame*, the world
frame moved to the start pose; the demo turns the pilot's estimate back into the world
frame for the report and plots. For the shipped scenarios (all starting at the origin,
heading 0) both frames are the same.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from pilot.commands import Border, Climb, Follow, MoveTo, PlannerCommand, Reach
from vcan_sim.scenarios.model import StartPose


@dataclass(frozen=True, slots=True)
class PilotFrame:
    """The world frame moved to a start pose (x along the start heading)."""

    start: StartPose

    def to_pilot(self, x_m: float, y_m: float) -> tuple[float, float]:
        """World point to pilot frame."""
        dx, dy = x_m - self.start.x_m, y_m - self.start.y_m
        c, s = math.cos(self.start.heading_rad), math.sin(self.start.heading_rad)
        return c * dx + s * dy, -s * dx + c * dy

    def to_world(self, x_m: float, y_m: float) -> tuple[float, float]:
        """Pilot-frame point to world."""
        c, s = math.cos(self.start.heading_rad), math.sin(self.start.heading_rad)
        return self.start.x_m + c * x_m - s * y_m, self.start.y_m + s * x_m + c * y_m

    def heading_to_world(self, heading_rad: float) -> float:
        return heading_rad + self.start.heading_rad

    def command_to_pilot(self, command: PlannerCommand) -> PlannerCommand:
        """The same planner command with its positions and headings in the pilot frame."""
        match command:
            case MoveTo():
                x, y = self.to_pilot(command.x_m, command.y_m)
                return dataclasses.replace(command, x_m=x, y_m=y)
            case Follow() | Climb():
                heading = command.heading_rad - self.start.heading_rad
                return dataclasses.replace(command, heading_rad=heading)
            case Reach() | Border():
                mark = command.landmark
                x, y = self.to_pilot(mark.x_m, mark.y_m)
                return dataclasses.replace(
                    command, landmark=dataclasses.replace(mark, x_m=x, y_m=y)
                )


def final_goal_xy(mission: tuple[PlannerCommand, ...]) -> tuple[float, float] | None:
    """Where the mission ends, world frame: the last MOVE_TO's waypoint or REACH's
    landmark; None when the last command has no fixed goal (FOLLOW, BORDER, CLIMB)."""
    if not mission:
        return None
    last = mission[-1]
    if isinstance(last, MoveTo):
        return last.x_m, last.y_m
    if isinstance(last, Reach):
        return last.landmark.x_m, last.landmark.y_m
    return None


def goal_tolerance_m(mission: tuple[PlannerCommand, ...]) -> float | None:
    """The arrival tolerance of the mission's last command, when it has a goal."""
    last = mission[-1] if mission else None
    return last.tolerance_m if isinstance(last, MoveTo | Reach) else None


__all__ = ["PilotFrame", "final_goal_xy", "goal_tolerance_m"]
