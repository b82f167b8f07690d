"""Recovery directives: what the reasoning inserts in front of the current command.

``ObstacleBackup`` and the two ``ArcTurn``s of the avoidance manoeuvre
(``pilot.avoidance.manoeuvre``), ``SlopeBackDown`` after a large tilt, ``WaitCool``
while the motors are hot (``pilot.reactions``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from pilot.commands.base import (
    CommandContext,
    CommandKind,
    ObstacleGate,
    QueuedCommand,
    Status,
    check_positive,
)
from pilot.forward import wrap_angle_rad
from pilot.motion import BodyMotion
from pilot.types import Pose2D


def _directive_timeout_s(path_m: float, speed_m_s: float) -> float:
    """Three times the nominal duration plus 5 s: a directive that takes longer is stuck."""
    return 3.0 * path_m / max(speed_m_s, 1e-3) + 5.0


class BackwardDrive(QueuedCommand):
    """Drive backwards ``distance_m`` at ``speed_fraction`` of cruise.

    Straight back, done when the estimated position is ``distance_m`` from where it
    started; or, given ``track_xy`` (world x, y of the reference point at ``pivot_x_m``
    along the path the rover drove forward to where it is, the nearest point first, every
    few cm), back along that path — ground the rover has just covered, hence free — done
    after ``distance_m`` of travel. The path is followed by pure pursuit of the point
    ``lookahead_m`` back along it, and straight on along its last direction beyond its end.
    ``ObstacleBackup`` and ``SlopeBackDown`` are its two uses.
    """

    def __init__(
        self,
        *,
        distance_m: float,
        speed_fraction: float,
        cruise_speed_m_s: float,
        track_xy: Sequence[tuple[float, float]] = (),
        pivot_x_m: float = 0.0,
        lookahead_m: float = 0.2,
        max_curvature_1_m: float = 2.5,
    ) -> None:
        check_positive(
            self,
            distance_m=distance_m,
            speed_fraction=speed_fraction,
            lookahead_m=lookahead_m,
            max_curvature_1_m=max_curvature_1_m,
        )
        if not all(math.isfinite(v) for xy in track_xy for v in xy) or not math.isfinite(pivot_x_m):
            raise ValueError(f"{type(self).__name__}: the track must be finite")
        super().__init__(
            timeout_s=_directive_timeout_s(distance_m, speed_fraction * cruise_speed_m_s)
        )
        self.distance_m = distance_m
        self.speed_fraction = speed_fraction
        self.track_xy = tuple((float(x), float(y)) for x, y in track_xy)
        self.pivot_x_m = pivot_x_m
        self.lookahead_m = lookahead_m
        self.max_curvature_1_m = max_curvature_1_m
        self._start_odometer_m = 0.0
        self._index = 0

    def _start(self, ctx: CommandContext) -> None:
        self._start_odometer_m = ctx.odometer_m
        self._index = 0

    def _verify(self, ctx: CommandContext) -> Status:
        assert self.start_pose is not None
        if self.track_xy:
            moved = ctx.odometer_m - self._start_odometer_m
        else:
            start = self.start_pose
            moved = math.hypot(ctx.pose.x_m - start.x_m, ctx.pose.y_m - start.y_m)
        return Status.DONE if moved >= self.distance_m else Status.RUNNING

    def _motion(self, ctx: CommandContext) -> BodyMotion:
        speed_m_s = -ctx.cruise_speed_m_s * self.speed_fraction
        if not self.track_xy:
            return BodyMotion(speed_m_s, 0.0)
        return BodyMotion(speed_m_s, self._pursuit_curvature_1_m(ctx.pose))

    def _pursuit_curvature_1_m(self, pose: Pose2D) -> float:
        """The curvature of the arc from the reference point, tangent to the body axis,
        through the point ``lookahead_m`` back along the track (+ left, as for driving
        forward: the same arc is retraced)."""
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        ref_x, ref_y = pose.x_m + self.pivot_x_m * c, pose.y_m + self.pivot_x_m * s
        track = self.track_xy
        while self._index < len(track) - 1:
            x, y = track[self._index]
            ahead = c * (x - ref_x) + s * (y - ref_y) > 0.0  # passed going back
            if not ahead and math.hypot(x - ref_x, y - ref_y) >= self.lookahead_m:
                break
            self._index += 1
        target_x, target_y = track[self._index]
        if self._index == len(track) - 1:
            # Beyond the track's end: straight on along its last direction.
            before_x, before_y = track[-2] if len(track) > 1 else (ref_x, ref_y)
            dx, dy = target_x - before_x, target_y - before_y
            norm = math.hypot(dx, dy)
            if norm > 1e-9:
                target_x += self.lookahead_m * dx / norm
                target_y += self.lookahead_m * dy / norm
        dx, dy = target_x - ref_x, target_y - ref_y
        along, across = c * dx + s * dy, -s * dx + c * dy
        distance_sq = along * along + across * across
        if distance_sq < 1e-9:
            return 0.0
        curvature = 2.0 * across / distance_sq
        return max(-self.max_curvature_1_m, min(self.max_curvature_1_m, curvature))


class ObstacleBackup(BackwardDrive):
    """Rule 1 of the avoidance expert system: back up a bit (along the driven track when
    there is one)."""

    kind = CommandKind.AVOIDANCE

    def describe(self) -> str:
        how = " along the track" if self.track_xy else ""
        return f"BACKUP {self.distance_m:.2f} m{how}"


class SlopeBackDown(BackwardDrive):
    """The large-tilt recovery: back straight down off the slope."""

    kind = CommandKind.RECOVERY

    def describe(self) -> str:
        return f"BACK_DOWN {self.distance_m:.2f} m"


class ArcTurn(QueuedCommand):
    """Drive forward on an arc of ``curvature_1_m`` (+ left) until the heading reaches
    ``target_heading_rad`` (world); one of the two turns of the avoidance manoeuvre.
    ``returning`` marks the second one, the arc back to the heading the manoeuvre
    started from."""

    kind = CommandKind.AVOIDANCE

    def __init__(
        self,
        *,
        target_heading_rad: float,
        curvature_1_m: float,
        speed_fraction: float,
        cruise_speed_m_s: float,
        turn_rad: float,
        returning: bool = False,
    ) -> None:
        if curvature_1_m == 0:
            raise ValueError("ArcTurn: curvature must not be 0")
        check_positive(self, speed_fraction=speed_fraction)
        super().__init__(
            timeout_s=_directive_timeout_s(
                abs(turn_rad / curvature_1_m), speed_fraction * cruise_speed_m_s
            )
        )
        self.target_heading_rad = target_heading_rad
        self.curvature_1_m = curvature_1_m
        self.speed_fraction = speed_fraction
        self.returning = returning

    def describe(self) -> str:
        side = "left" if self.curvature_1_m > 0 else "right"
        return f"TURN {side} to {math.degrees(self.target_heading_rad):.0f} deg"

    def obstacle_gate(self) -> ObstacleGate | None:
        """The return arc is eased (to a third of it at least) where it would swing the
        rover into a remembered obstacle, and given up when even that is blocked."""
        if not self.returning:
            return None
        return ObstacleGate(min_fraction=1.0 / 3.0, give_up_when_blocked=True)

    def danger_cells(self) -> tuple[str, ...]:
        """The close cells the arc sweeps the rover's front across: ahead and on its side."""
        return ("CF", "CL") if self.curvature_1_m > 0 else ("CF", "CR")

    def remaining_rad(self, pose: Pose2D) -> float:
        """Heading still to turn in the arc's direction (≤ 0 once reached or passed)."""
        error = wrap_angle_rad(self.target_heading_rad - pose.heading_rad)
        return error if self.curvature_1_m > 0 else -error

    def _verify(self, ctx: CommandContext) -> Status:
        return Status.DONE if self.remaining_rad(ctx.pose) <= 0.0 else Status.RUNNING

    def _motion(self, ctx: CommandContext) -> BodyMotion:
        return BodyMotion(ctx.cruise_speed_m_s * self.speed_fraction, self.curvature_1_m)


class WaitCool(QueuedCommand):
    """Hold zero speed (drives enabled) until the motors have cooled; fails after
    ``timeout_s`` (the pilot then holds the mission for the operator)."""

    kind = CommandKind.COOLING

    def __init__(self, *, timeout_s: float = 900.0) -> None:
        super().__init__(timeout_s=timeout_s)

    def describe(self) -> str:
        return "WAIT_COOL"

    def _verify(self, ctx: CommandContext) -> Status:
        return Status.RUNNING if ctx.motors_hot else Status.DONE

    def _motion(self, ctx: CommandContext) -> BodyMotion:
        return BodyMotion(0.0, 0.0)
