"""The way out of a trap: follow the boundary of the obstacle memory, bug-style.

``BoundaryEscape`` is the recovery directive the reaction to ``trap.detected`` inserts
in front of the planner command (``pilot.reactions``). Each cycle it borders the
nearest remembered obstacle point (within ``REACH_M``) with the "border a rock"
controller (``pilot.forward.BorderRock``: a rock of radius 0 at that point, at
``TrapParams.clearance_m``) on its ``side``, so the rover runs along the boundary of
what it has seen, round its ends and corners; only points on ``side`` of the rover's
axis (or about on it) are bordered, so a narrow passage's other wall is not. The points
come from ``ObstacleMemory`` and are kept by the escape itself from its start on (one
per ``KEEP_CELL_M`` cell): the memory forgets by travel, and shunting along a wall is
travel. When a remembered point
is close ahead of the front it backs up ``BACK_M`` on an arc that turns its heading away
from ``side``, then drives as far forward turning away from it (a corner, or the end of
a dead end: the rover turns round in a few such shunts); each half on the sharpest of
``BACK_CURVATURE_1_M``, half of it or straight that sweeps no remembered point.
With no point near, it turns toward ``side`` to find the boundary again.

It is done (bug-style) when the goal's direction is free of remembered points for
``TrapParams.free_m`` and the reference point is ``TrapParams.leave_gain_m`` nearer the
goal than where the escape began; or, given up, after ``TrapParams.max_escape_m`` of
path. Then the planner command's goal-seeking resumes. ``docs/piloting.md`` §5a.

``choose_side`` picks the side: around the nearer end of what the memory holds.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from pilot.avoidance.clearance import arc_clearance_m
from pilot.avoidance.memory import ObstacleMemory
from pilot.avoidance.params import AvoidanceParams, TrapParams
from pilot.commands import BackwardDrive, CommandContext, CommandKind, QueuedCommand, Status
from pilot.forward import BorderParams, BorderRock, Side
from pilot.geometry import RoverGeometry
from pilot.motion import BodyMotion
from pilot.types import Pose2D

REACH_M = 2.0
"""Remembered points farther than this from the reference point are not bordered."""
STOP_M = 0.12
"""A remembered point this close ahead of the front (within the body's width) backs the
rover up."""
BACK_M = 0.30
"""How far the rover backs up from a point close ahead."""
SIDE_SLACK_M = 0.10
"""Points this far on the other side of the rover's axis still count as the boundary's
(a wall straight ahead)."""
TURN_ROOM_M = 0.8
"""Walls nearer the axis than this on both sides leave no room to turn round (the body's
outer front corner sweeps ~0.63 m about a centre 0.21 m to the side)."""
WALL_SPAN_M = 0.5
"""How far along the axis a wall's points must spread to count as a wall beside."""
KEEP_CELL_M = 0.05
"""The grid the escape keeps the points it has seen on (one point per cell)."""
BACK_CURVATURE_1_M = 2.0
"""The curvature of that backup (0.6 rad of heading over ``BACK_M``)."""


class BoundaryEscape(QueuedCommand):
    """Follow the boundary of ``memory``'s points keeping them on ``side`` (LEFT: round
    them counter-clockwise, as ``BorderRock``), until the way to ``goal_xy`` (world, m)
    is free and nearer than at the start."""

    kind = CommandKind.RECOVERY

    def __init__(
        self,
        *,
        memory: ObstacleMemory,
        goal_xy: tuple[float, float],
        side: Side,
        params: TrapParams,
        avoidance: AvoidanceParams,
        border: BorderParams,
        geometry: RoverGeometry,
    ) -> None:
        super().__init__()
        self.memory = memory
        self._goal_xy = goal_xy
        self.side = side
        self.params = params
        self.avoidance = avoidance
        self.border = dataclasses.replace(border, clearance_m=params.clearance_m)
        self.geometry = geometry
        self.start_distance_m = math.inf
        self._back_until_m: float | None = None
        self._rock: BorderRock | None = None
        self._kept: dict[tuple[int, int], tuple[float, float]] = {}
        self._points = np.zeros((0, 2))
        self._version = -1
        self._turn_until_m: float | None = None
        self._shunt_1_m = 0.0

    def points(self) -> npt.NDArray[np.float64]:
        """The remembered points seen since the escape began (world, N × 2, m)."""
        if self.memory.version == self._version:
            return self._points
        self._version = self.memory.version
        fresh = self.memory.points()
        if len(fresh):
            keys = np.floor(fresh / KEEP_CELL_M).astype(np.int64)
            before = len(self._kept)
            for (i, j), (x, y) in zip(keys.tolist(), fresh.tolist(), strict=True):
                self._kept.setdefault((i, j), (x, y))
            if len(self._kept) != before:
                self._points = np.array(list(self._kept.values()), dtype=np.float64)
        return self._points

    def describe(self) -> str:
        return f"ESCAPE along the boundary on the {self.side.name.lower()}"

    def avoids_obstacles(self, ctx: CommandContext) -> bool:
        return False  # it keeps its own clearance from the boundary, as BORDER does

    def _reference_xy(self, pose: Pose2D) -> tuple[float, float]:
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        return pose.x_m + self.geometry.pivot_x_m * c, pose.y_m + self.geometry.pivot_x_m * s

    def _goal_distance_m(self, pose: Pose2D) -> float:
        x, y = self._reference_xy(pose)
        return math.hypot(self._goal_xy[0] - x, self._goal_xy[1] - y)

    def _start(self, ctx: CommandContext) -> None:
        self.start_distance_m = self._goal_distance_m(ctx.pose)

    def _verify(self, ctx: CommandContext) -> Status:
        p = self.params
        driven_m = ctx.odometer_m - self.start_odometer_m
        if driven_m >= p.max_escape_m:
            return Status.DONE
        if self._back_until_m is not None:
            return Status.RUNNING
        nearer = self._goal_distance_m(ctx.pose) <= self.start_distance_m - p.leave_gain_m
        return Status.DONE if nearer and self.goal_is_free(ctx.pose) else Status.RUNNING

    def goal_is_free(self, pose: Pose2D) -> bool:
        """Whether the body, turned toward the goal, drives ``free_m`` toward it with
        ``gate_clearance_m`` from every remembered point."""
        x, y = self._reference_xy(pose)
        bearing = math.atan2(self._goal_xy[1] - y, self._goal_xy[0] - x)
        clearance_m = arc_clearance_m(
            0.0,
            self.params.free_m,
            pose_xyh=(pose.x_m, pose.y_m, bearing),
            points=self.points(),
            params=self.avoidance,
            pivot_x_m=self.geometry.pivot_x_m,
        )
        return clearance_m >= self.avoidance.gate_clearance_m

    def _shunt_curvature_1_m(self, pose: Pose2D, *, backwards: bool) -> float:
        """The curvature of one half of a shunt: of those turning the heading away from
        the boundary (``BACK_CURVATURE_1_M``, then half of it, then straight), the first
        whose ``BACK_M`` keeps the footprint ``sweep_clearance_m`` off every remembered
        point, else the one keeping the most. Backing with a left curvature turns the
        heading right, so the backward half turns toward ``side``."""
        away = self.side.value * (1.0 if backwards else -1.0)
        candidates = [away * BACK_CURVATURE_1_M * f for f in (1.0, 0.5, 0.0)]
        # Backing along an arc is driving the flipped body forward along the mirrored one.
        heading = pose.heading_rad + (math.pi if backwards else 0.0)
        pivot_x_m = -self.geometry.pivot_x_m if backwards else self.geometry.pivot_x_m
        clearances = []
        for curvature in candidates:
            clearance_m = arc_clearance_m(
                -curvature if backwards else curvature,
                BACK_M,
                pose_xyh=(pose.x_m, pose.y_m, heading),
                points=self.points(),
                params=self.avoidance,
                pivot_x_m=pivot_x_m,
            )
            if clearance_m >= self.avoidance.sweep_clearance_m:
                return curvature
            clearances.append(clearance_m)
        return candidates[int(np.argmax(clearances))]

    def _motion(self, ctx: CommandContext) -> BodyMotion:
        speed_m_s = ctx.cruise_speed_m_s
        pose = ctx.pose
        if self._back_until_m is not None:
            if ctx.odometer_m < self._back_until_m:
                return BodyMotion(-speed_m_s, self._shunt_1_m)
            self._back_until_m = None
            self._turn_until_m = ctx.odometer_m + BACK_M
            self._shunt_1_m = self._shunt_curvature_1_m(pose, backwards=False)
        points = self.points()
        if _blocked_ahead(points, pose, self.avoidance):
            self._back_until_m = ctx.odometer_m + BACK_M
            self._turn_until_m = None
            self._shunt_1_m = self._shunt_curvature_1_m(pose, backwards=True)
            return BodyMotion(-speed_m_s, self._shunt_1_m)
        if self._turn_until_m is not None and ctx.odometer_m < self._turn_until_m:
            # The second half of the shunt: forward, turning away from the boundary.
            return BodyMotion(speed_m_s, self._shunt_1_m)
        self._turn_until_m = None
        nearest = _nearest(_on_side(points, pose, self.side), self._reference_xy(pose))
        if nearest is None:
            # Nothing near: turn toward the side the boundary was on to find it again.
            return BodyMotion(speed_m_s, self.side.value / (2.0 * self.params.clearance_m))
        rock = self._rock
        if rock is None or math.dist(rock.centre_m, nearest) > 1e-3:
            rock = BorderRock(
                x_m=nearest[0],
                y_m=nearest[1],
                radius_m=0.0,
                side=self.side,
                params=self.border,
                geometry=self.geometry,
            )
            self._rock = rock
        return BodyMotion(speed_m_s, rock.command(pose).curvature_1_m)


class TrapRetrace(BackwardDrive):
    """Back out of a passage too narrow to turn round in, along the path the rover drove
    in (ground just covered: free), before the boundary is followed."""

    kind = CommandKind.RECOVERY

    def describe(self) -> str:
        return f"RETRACE {self.distance_m:.2f} m along the track"


def is_narrow(
    points: npt.NDArray[np.float64], pose: Pose2D, *, half_length_m: float, half_width_m: float
) -> bool:
    """Whether walls run along both sides of the rover within ``TURN_ROOM_M`` of its axis:
    on each side, remembered points beside the body or up to ``REACH_M`` ahead of its
    origin, at least ``half_width_m`` and at most ``TURN_ROOM_M`` off the axis, spread
    over at least ``WALL_SPAN_M`` along it. A passage the rover cannot turn round in (a
    dead end); a wall across the way ahead is not one (its points do not spread along)."""
    if not len(points):
        return False
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    dx, dy = points[:, 0] - pose.x_m, points[:, 1] - pose.y_m
    along, across = c * dx + s * dy, -s * dx + c * dy
    band = (along >= -half_length_m) & (along <= REACH_M)
    for side in (1.0, -1.0):
        off = side * across
        wall = along[band & (off >= half_width_m) & (off <= TURN_ROOM_M)]
        if not len(wall) or float(wall.max() - wall.min()) < WALL_SPAN_M:
            return False
    return True


def choose_side(
    points: npt.NDArray[np.float64], pose: Pose2D, goal_xy: tuple[float, float]
) -> Side:
    """The side to keep the boundary on: go round the end of the remembered points
    (within ``REACH_M`` + 1 m) that reaches less far across the line to the goal; LEFT
    (going round the right end) on a tie. Keeping them on the RIGHT goes round the left
    end."""
    x0, y0 = pose.x_m, pose.y_m
    bearing = math.atan2(goal_xy[1] - y0, goal_xy[0] - x0)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    pts = pts[np.hypot(pts[:, 0] - x0, pts[:, 1] - y0) <= REACH_M + 1.0]
    if not len(pts):
        return Side.LEFT
    across = -math.sin(bearing) * (pts[:, 0] - x0) + math.cos(bearing) * (pts[:, 1] - y0)
    left_reach, right_reach = max(float(across.max()), 0.0), max(float(-across.min()), 0.0)
    return Side.RIGHT if left_reach < right_reach else Side.LEFT


def _on_side(points: npt.NDArray[np.float64], pose: Pose2D, side: Side) -> npt.NDArray[np.float64]:
    """The points on ``side`` of the rover's axis, or within ``SIDE_SLACK_M`` of it: in a
    passage narrower than twice the clearance the other wall is not the boundary."""
    if not len(points):
        return points
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    across = -s * (points[:, 0] - pose.x_m) + c * (points[:, 1] - pose.y_m)
    kept: npt.NDArray[np.float64] = points[side.value * across >= -SIDE_SLACK_M]
    return kept


def _nearest(
    points: npt.NDArray[np.float64], xy: tuple[float, float]
) -> tuple[float, float] | None:
    if not len(points):
        return None
    distance = np.hypot(points[:, 0] - xy[0], points[:, 1] - xy[1])
    i = int(np.argmin(distance))
    if distance[i] > REACH_M:
        return None
    return float(points[i, 0]), float(points[i, 1])


def _blocked_ahead(points: npt.NDArray[np.float64], pose: Pose2D, params: AvoidanceParams) -> bool:
    """A point within ``STOP_M`` ahead of the front, within the body's width (grown by
    the gate clearance)."""
    if not len(points):
        return False
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    dx, dy = points[:, 0] - pose.x_m, points[:, 1] - pose.y_m
    along, across = c * dx + s * dy, -s * dx + c * dy
    front = params.body_half_length_m
    ahead = (along > front - 0.05) & (along <= front + STOP_M)
    beside = np.abs(across) <= params.body_half_width_m + params.gate_clearance_m
    return bool((ahead & beside).any())


__all__ = [
    "BACK_M",
    "REACH_M",
    "STOP_M",
    "BoundaryEscape",
    "TrapRetrace",
    "choose_side",
    "is_narrow",
]
