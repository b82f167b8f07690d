"""Planner commands at run time: the queue items that execute the mission's specs.

``build`` turns a spec (``pilot.commands.specs``) into a fresh ``QueuedPlannerCommand``
steered by a fuzzy forward controller built from the ``ForwardTuning``;
``QueuedPlannerCommand.retune`` swaps that tuning while the command runs, keeping its
progress.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

from pilot.commands.base import CommandContext, CommandKind, ObstacleGate, QueuedCommand, Status
from pilot.commands.specs import Border, Climb, Follow, MoveTo, PlannerCommand, Reach
from pilot.commands.tuning import ForwardTuning
from pilot.forward import (
    BorderRock,
    FollowLine,
    ForwardController,
    GoToVector,
    GoToWaypoint,
    wrap_angle_rad,
)
from pilot.motion import BodyMotion
from pilot.types import Pose2D


class QueuedPlannerCommand(QueuedCommand):
    """A planner command at run time, steered by a fuzzy controller built from a
    ``ForwardTuning``.

    The controller is derived data: ``controller_for(tuning)`` rebuilds it from the
    command's own state (its spec, and what ``start`` fixed: a FOLLOW's or CLIMB's start
    point, a REACH's stand-off point and approach line), so ``retune`` swaps the tuning
    while the command runs without losing its progress — the start time and timeout, the
    start point, a BORDER's swept angle, the goal. Commands whose controller is built at
    ``start`` have none before it (``controller_for`` gives None); they are built with
    the tuning current then.
    """

    kind = CommandKind.PLANNER

    def __init__(self, tuning: ForwardTuning, *, seq: int | None, timeout_s: float | None) -> None:
        super().__init__(seq=seq, timeout_s=timeout_s)
        self.tuning = tuning
        """The forward tuning the controller was built with."""
        self.controller: ForwardController | None = None
        """The fuzzy controller of this cycle (None until built)."""

    def controller_for(self, tuning: ForwardTuning) -> ForwardController | None:
        """The controller this command would run with ``tuning``; changes nothing.

        ValueError when it cannot run with it: another rover geometry (the start point
        and progress are measured on this one), or a controller parameter the command's
        own values make invalid.
        """
        if tuning.geometry != self.tuning.geometry:
            raise ValueError(f"{self.describe()}: the rover geometry cannot change while queued")
        return self._controller_for(tuning)

    def check_tuning(self, tuning: ForwardTuning) -> None:
        self.controller_for(tuning)

    def retune(self, tuning: ForwardTuning) -> None:
        """Run with ``tuning`` from the next ``motion`` on, keeping progress; on
        ValueError (see ``controller_for``) nothing changed."""
        controller = self.controller_for(tuning)
        self.tuning = tuning
        self.controller = controller

    @abc.abstractmethod
    def _controller_for(self, tuning: ForwardTuning) -> ForwardController | None:
        """Hook: the controller from this command's state and ``tuning``."""

    def _speed_m_s(self, ctx: CommandContext) -> float:
        """Hook: this cycle's speed (the cruise speed unless the command says otherwise)."""
        return ctx.cruise_speed_m_s

    def _motion(self, ctx: CommandContext) -> BodyMotion:
        assert self.controller is not None  # built at construction or by _start
        motion = self.controller.command(ctx.pose)
        return BodyMotion(self._speed_m_s(ctx), motion.curvature_1_m)


class MoveToCommand(QueuedPlannerCommand):
    """MOVE_TO at run time: "go to a waypoint" until the reference point is within
    ``tolerance_m`` of the goal (the passed-goal monitor may also complete it). Both are
    the paper's final condition; without it the command runs on (the controller keeps
    bringing the rover back to the goal)."""

    def __init__(self, spec: MoveTo, tuning: ForwardTuning) -> None:
        super().__init__(tuning, seq=spec.seq, timeout_s=spec.timeout_s)
        self.spec = spec
        self.controller = self.controller_for(tuning)

    @property
    def goal_xy(self) -> tuple[float, float]:
        return (self.spec.x_m, self.spec.y_m)

    def describe(self) -> str:
        return f"MOVE_TO ({self.spec.x_m:.2f}, {self.spec.y_m:.2f}) m"

    def obstacle_gate(self) -> ObstacleGate:
        """Goal-seeking past remembered obstacles: eased, or turned away from them."""
        return ObstacleGate(turn_away=True)

    def _controller_for(self, tuning: ForwardTuning) -> GoToWaypoint:
        return GoToWaypoint(
            x_m=self.spec.x_m, y_m=self.spec.y_m, params=tuning.waypoint, geometry=tuning.geometry
        )

    def _verify(self, ctx: CommandContext) -> Status:
        px, py = self.tuning.reference_xy(ctx.pose)
        dist = math.hypot(self.spec.x_m - px, self.spec.y_m - py)
        arrived = ctx.final_condition and dist <= self.spec.tolerance_m
        return Status.DONE if arrived else Status.RUNNING


class _AlongLine(QueuedPlannerCommand):
    """Shared by FOLLOW and CLIMB: "follow a line" from the start point along a heading."""

    def __init__(
        self,
        tuning: ForwardTuning,
        *,
        heading_rad: float,
        distance_m: float,
        seq: int | None,
        timeout_s: float | None,
    ) -> None:
        super().__init__(tuning, seq=seq, timeout_s=timeout_s)
        self.heading_rad = heading_rad
        self.distance_m = distance_m
        self.origin_xy = (0.0, 0.0)
        """The reference point at start (world frame): the line passes through it."""

    def _start(self, ctx: CommandContext) -> None:
        self.origin_xy = self.tuning.reference_xy(ctx.pose)
        self.controller = self.controller_for(self.tuning)

    def _controller_for(self, tuning: ForwardTuning) -> FollowLine | None:
        if not self.started:
            return None  # the line starts where the rover is at start
        return FollowLine(
            x_m=self.origin_xy[0],
            y_m=self.origin_xy[1],
            direction_rad=self.heading_rad,
            params=tuning.tracking,
            geometry=tuning.geometry,
        )

    def progress_m(self, pose: Pose2D) -> float:
        """Distance of the reference point along the line from the start point."""
        px, py = self.tuning.reference_xy(pose)
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return (px - self.origin_xy[0]) * c + (py - self.origin_xy[1]) * s


class FollowCommand(_AlongLine):
    """FOLLOW at run time: done after ``distance_m`` of progress along the line."""

    def __init__(self, spec: Follow, tuning: ForwardTuning) -> None:
        super().__init__(
            tuning,
            heading_rad=spec.heading_rad,
            distance_m=spec.distance_m,
            seq=spec.seq,
            timeout_s=spec.timeout_s,
        )
        self.spec = spec

    def describe(self) -> str:
        return f"FOLLOW {self.spec.label} {self.spec.distance_m:.1f} m"

    def _verify(self, ctx: CommandContext) -> Status:
        return Status.DONE if self.progress_m(ctx.pose) >= self.distance_m else Status.RUNNING


class ClimbCommand(_AlongLine):
    """CLIMB at run time: done at the crest or after ``distance_m`` along the line."""

    def __init__(self, spec: Climb, tuning: ForwardTuning) -> None:
        super().__init__(
            tuning,
            heading_rad=spec.heading_rad,
            distance_m=spec.distance_m,
            seq=spec.seq,
            timeout_s=spec.timeout_s,
        )
        self.spec = spec
        self.on_slope = False

    def describe(self) -> str:
        return f"CLIMB {math.degrees(self.heading_rad):.0f} deg {self.distance_m:.1f} m"

    def on_back_down(self) -> None:
        """Backing down off the slope levels the rover, which is not the crest: the
        climb must see the slope again before it can be done."""
        self.on_slope = False

    def _verify(self, ctx: CommandContext) -> Status:
        if abs(ctx.pitch_rad) > self.spec.slope_detect_rad:
            self.on_slope = True
        if self.on_slope and abs(ctx.pitch_rad) < self.spec.level_rad:
            return Status.DONE
        return Status.DONE if self.progress_m(ctx.pose) >= self.distance_m else Status.RUNNING

    def _speed_m_s(self, ctx: CommandContext) -> float:
        return ctx.cruise_speed_m_s * self.spec.speed_fraction


class BorderCommand(QueuedPlannerCommand):
    """BORDER at run time: "border a rock" until ``sweep_rad`` has been swept around it.

    The clearance held is the spec's, raised to the tuning's ``min_border_clearance_m``.
    """

    def __init__(self, spec: Border, tuning: ForwardTuning) -> None:
        super().__init__(tuning, seq=spec.seq, timeout_s=spec.timeout_s)
        self.spec = spec
        self.swept_rad = 0.0
        """Angle swept around the landmark's centre so far (rad, in the bordering sense)."""
        self._last_angle = 0.0
        self.controller = self.controller_for(tuning)

    @property
    def clearance_m(self) -> float:
        """The clearance held now (reference point to the landmark's edge, m)."""
        return max(self.spec.clearance_m, self.tuning.min_border_clearance_m)

    def describe(self) -> str:
        lm = self.spec.landmark
        side = self.spec.side.name.lower()
        return f"BORDER {lm.name or 'landmark'} ({lm.x_m:.2f}, {lm.y_m:.2f}) m on the {side}"

    def avoids_obstacles(self, ctx: CommandContext) -> bool:
        return False

    def _controller_for(self, tuning: ForwardTuning) -> BorderRock:
        # The spec's own clearance must be one the controller holds, floor or not.
        params = dataclasses.replace(tuning.border, clearance_m=self.spec.clearance_m)
        if tuning.min_border_clearance_m > params.clearance_m:
            params = dataclasses.replace(params, clearance_m=tuning.min_border_clearance_m)
        lm = self.spec.landmark
        return BorderRock(
            x_m=lm.x_m,
            y_m=lm.y_m,
            radius_m=lm.radius_m,
            side=self.spec.side,
            params=params,
            geometry=tuning.geometry,
        )

    def _angle(self, pose: Pose2D) -> float:
        lm = self.spec.landmark
        px, py = self.tuning.reference_xy(pose)
        return math.atan2(py - lm.y_m, px - lm.x_m)

    def _start(self, ctx: CommandContext) -> None:
        self._last_angle = self._angle(ctx.pose)

    def _verify(self, ctx: CommandContext) -> Status:
        angle = self._angle(ctx.pose)
        # Keeping the landmark on the left means going counter-clockwise around it.
        self.swept_rad += wrap_angle_rad(angle - self._last_angle) * self.spec.side.value
        self._last_angle = angle
        return Status.DONE if self.swept_rad >= self.spec.sweep_rad else Status.RUNNING


class ReachCommand(QueuedPlannerCommand):
    """REACH at run time: "go to a vector" to the stand-off point, facing the landmark.

    The stand-off point and the approach line are fixed at start (from the rover's
    reference point to the landmark's centre) and kept through a retune.
    """

    def __init__(self, spec: Reach, tuning: ForwardTuning) -> None:
        super().__init__(tuning, seq=spec.seq, timeout_s=spec.timeout_s)
        self.spec = spec
        self._goal_xy = (spec.landmark.x_m, spec.landmark.y_m)
        self.approach_rad = 0.0
        """World heading of the approach line (set at start)."""

    @property
    def goal_xy(self) -> tuple[float, float]:
        return self._goal_xy

    def describe(self) -> str:
        lm = self.spec.landmark
        return f"REACH {lm.name or 'landmark'} ({lm.x_m:.2f}, {lm.y_m:.2f}) m"

    def front_range_m(self, pose: Pose2D) -> float:
        """Distance from the rover's front edge (on its axis) to the landmark's edge."""
        lm = self.spec.landmark
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        fx = pose.x_m + self.tuning.front_x_m * c
        fy = pose.y_m + self.tuning.front_x_m * s
        return math.hypot(lm.x_m - fx, lm.y_m - fy) - lm.radius_m

    def avoids_obstacles(self, ctx: CommandContext) -> bool:
        return self.front_range_m(ctx.pose) > self.spec.no_avoid_range_m

    def _start(self, ctx: CommandContext) -> None:
        lm = self.spec.landmark
        px, py = self.tuning.reference_xy(ctx.pose)
        self.approach_rad = math.atan2(lm.y_m - py, lm.x_m - px)
        # The reference point stops (front - pivot) behind the front edge.
        back = (
            lm.radius_m
            + self.spec.standoff_m
            + self.tuning.front_x_m
            - self.tuning.geometry.pivot_x_m
        )
        self._goal_xy = (
            lm.x_m - back * math.cos(self.approach_rad),
            lm.y_m - back * math.sin(self.approach_rad),
        )
        self.controller = self.controller_for(self.tuning)

    def _controller_for(self, tuning: ForwardTuning) -> GoToVector | None:
        if not self.started:
            return None  # the approach line starts where the rover is at start
        return GoToVector(
            x_m=self._goal_xy[0],
            y_m=self._goal_xy[1],
            direction_rad=self.approach_rad,
            params=tuning.vector,
            geometry=tuning.geometry,
        )

    def _verify(self, ctx: CommandContext) -> Status:
        near = self.front_range_m(ctx.pose) <= self.spec.standoff_m + self.spec.tolerance_m
        return Status.DONE if near and ctx.final_condition else Status.RUNNING


_RUNTIME: Mapping[type, Callable[[Any, ForwardTuning], QueuedPlannerCommand]] = {
    MoveTo: MoveToCommand,
    Follow: FollowCommand,
    Border: BorderCommand,
    Reach: ReachCommand,
    Climb: ClimbCommand,
}


def build(spec: PlannerCommand, tuning: ForwardTuning) -> QueuedPlannerCommand:
    """A fresh queue item for a planner command spec (ValueError if it cannot run,
    TypeError for what is not a spec)."""
    runtime = _RUNTIME.get(type(spec))
    if runtime is None:
        raise TypeError(f"not a planner command: {spec!r}")
    return runtime(spec, tuning)
