"""Planner commands and recovery directives: what the command queue holds.

Every queued item follows ArduPilot's mission-item pattern: ``start(ctx)`` once when it
reaches the front of the queue, then each cycle ``verify(ctx)`` says RUNNING, DONE or
FAILED and ``motion(ctx)`` gives this cycle's body motion (speed along body x, curvature
positive to the left). The public methods guard (started once, timeout); subclasses
write only the ``_start`` / ``_verify`` / ``_motion`` hooks.

Planner commands (paper §2, from the path planner) are frozen *specs* — ``MoveTo``,
``Follow``, ``Border``, ``Reach``, ``Climb`` — that the mission keeps; ``build`` turns a
spec into a fresh runtime command (a ``TunedCommand``) steered by a forward controller
built from the ``ForwardTuning``; ``TunedCommand.retune`` swaps that tuning while the
command runs, keeping its progress. Recovery directives
(``Backup``, ``ArcTurn``, ``WaitCool``) are made by the reasoning and inserted in front
of the current command.

Frames: poses, goals and landmarks are in the world frame (m, heading rad CCW from world
x). Cardinal directions follow the project's convention (``gateway/mavlink/frames.py``):
north is world +x, east is world −y (compass bearings clockwise from north).
"""

from __future__ import annotations

import abc
import dataclasses
import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

from pilot.forward import (
    BorderParams,
    BorderRock,
    FollowLine,
    ForwardController,
    GoToVector,
    GoToWaypoint,
    Side,
    TrackingParams,
    VectorParams,
    WaypointParams,
    describe,
    reference_point_m,
    wrap_angle_rad,
)
from pilot.geometry import ROCKY7, RoverGeometry
from pilot.motion import BodyMotion
from pilot.types import Pose2D

# --- context and status ----------------------------------------------------------------


class Status(enum.Enum):
    """What ``verify`` concluded this cycle."""

    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"


class CommandKind(enum.Enum):
    """The kind of a queued item; it names the FSM state that executes it."""

    PLANNER = "command"
    AVOIDANCE = "avoidance"
    RECOVERY = "recovery"
    COOLING = "cooling"

    @property
    def dispatch_trigger(self) -> str:
        """The FSM trigger that starts an item of this kind (see ``pilot.fsm``)."""
        return f"dispatch_{self.value}"


@dataclass(frozen=True, slots=True, kw_only=True)
class CommandContext:
    """What a command sees each cycle.

    ``odometer_m`` is the path length driven since the pilot started (forward and
    backward both count, from the estimator); ``pitch_rad`` positive nose down.
    ``final_condition`` False deactivates the paper's final-condition detector: goal
    commands (MOVE_TO, REACH) then never verify done by arrival (Fig. 11's experiment).
    """

    now_s: float
    pose: Pose2D
    odometer_m: float
    roll_rad: float
    pitch_rad: float
    cruise_speed_m_s: float
    motors_hot: bool
    final_condition: bool = True


# --- forward controllers ----------------------------------------------------------------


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

    ``Pilot.retune`` replaces the tuning while the pilot runs (``docs/piloting.md`` §7).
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


def _at_speed(motion: BodyMotion, speed_m_s: float) -> BodyMotion:
    return BodyMotion(speed_m_s, motion.curvature_1_m)


# --- the queued-item base ----------------------------------------------------------------


class QueuedCommand(abc.ABC):
    """One item of the command queue (a planner command or a recovery directive)."""

    kind: ClassVar[CommandKind]

    def __init__(self, *, seq: int | None = None, timeout_s: float | None = None) -> None:
        if timeout_s is not None and timeout_s <= 0:
            raise ValueError(f"{type(self).__name__}: timeout_s must be > 0, got {timeout_s}")
        self.seq = seq
        """Mission item number (planner commands from a mission), else None."""
        self.timeout_s = timeout_s
        self.started_s: float | None = None
        self.start_pose: Pose2D | None = None
        self.start_odometer_m = 0.0
        self.failure = ""
        """Why ``verify`` said FAILED (empty otherwise)."""

    @property
    def started(self) -> bool:
        return self.started_s is not None

    @property
    def goal_xy(self) -> tuple[float, float] | None:
        """The point this command drives to (world frame), for the passed-goal monitor."""
        return None

    def avoids_obstacles(self, ctx: CommandContext) -> bool:
        """Whether obstacle avoidance may interrupt this command now (default: yes)."""
        return True

    @abc.abstractmethod
    def describe(self) -> str:
        """A short operator-facing text, e.g. ``MOVE_TO (1.00, 1.00) m``."""

    def start(self, ctx: CommandContext) -> None:
        """Begin the command; a second call (resume after a hold) changes nothing."""
        if self.started:
            return
        self.started_s = ctx.now_s
        self.start_pose = ctx.pose
        self.start_odometer_m = ctx.odometer_m
        self._start(ctx)

    def verify(self, ctx: CommandContext) -> Status:
        """DONE, FAILED (reason in ``failure``) or RUNNING; only after ``start``."""
        if self.started_s is None:
            raise RuntimeError(f"verify before start: {self.describe()}")
        if self.timeout_s is not None and ctx.now_s - self.started_s > self.timeout_s:
            self.failure = f"timeout after {self.timeout_s:.1f} s"
            return Status.FAILED
        return self._verify(ctx)

    def motion(self, ctx: CommandContext) -> BodyMotion:
        """This cycle's body motion; only after ``start``."""
        if self.started_s is None:
            raise RuntimeError(f"motion before start: {self.describe()}")
        return self._motion(ctx)

    def _start(self, ctx: CommandContext) -> None:  # noqa: B027 - an optional hook
        """Hook: extra start work (nothing by default)."""

    @abc.abstractmethod
    def _verify(self, ctx: CommandContext) -> Status: ...

    @abc.abstractmethod
    def _motion(self, ctx: CommandContext) -> BodyMotion: ...

    def __repr__(self) -> str:
        return f"<{self.describe()}>"


# --- planner command specs -----------------------------------------------------------------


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
        _finite(self, self.x_m, self.y_m, self.radius_m)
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
        _timeout(self, self.timeout_s)
        _finite(self, self.x_m, self.y_m, self.tolerance_m)
        _positive(self, tolerance_m=self.tolerance_m)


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
        _timeout(self, self.timeout_s)
        _finite(self, self.heading_rad, self.distance_m)
        _positive(self, distance_m=self.distance_m)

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
        _timeout(self, self.timeout_s)
        _finite(self, self.clearance_m, self.sweep_rad)
        _positive(self, clearance_m=self.clearance_m, sweep_rad=self.sweep_rad)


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
        _timeout(self, self.timeout_s)
        _finite(self, self.standoff_m, self.tolerance_m, self.no_avoid_range_m)
        _positive(self, tolerance_m=self.tolerance_m)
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
        _timeout(self, self.timeout_s)
        _finite(self, self.heading_rad, self.distance_m, self.speed_fraction)
        _positive(self, distance_m=self.distance_m, speed_fraction=self.speed_fraction)
        if not 0 < self.level_rad < self.slope_detect_rad:
            raise ValueError(f"need 0 < level_rad < slope_detect_rad: {self}")
        if self.speed_fraction > 1:
            raise ValueError(f"speed_fraction must be <= 1: {self}")


PlannerCommand = MoveTo | Follow | Border | Reach | Climb
"""A planner command spec, as a mission holds it."""


def _finite(spec: object, *values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{type(spec).__name__}: values must be finite: {spec}")


def _timeout(spec: object, timeout_s: float | None) -> None:
    if timeout_s is not None and not (math.isfinite(timeout_s) and timeout_s > 0):
        raise ValueError(f"{type(spec).__name__}: timeout_s must be > 0, got {timeout_s}")


def _positive(spec: object, **values: float) -> None:
    for name, value in values.items():
        if value <= 0:
            raise ValueError(f"{type(spec).__name__}: {name} must be > 0, got {value}")


# --- planner commands at run time ---------------------------------------------------------


class TunedCommand(QueuedCommand):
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
        return _at_speed(self.controller.command(ctx.pose), self._speed_m_s(ctx))


class MoveToCommand(TunedCommand):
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

    def _controller_for(self, tuning: ForwardTuning) -> GoToWaypoint:
        return GoToWaypoint(
            x_m=self.spec.x_m, y_m=self.spec.y_m, params=tuning.waypoint, geometry=tuning.geometry
        )

    def _verify(self, ctx: CommandContext) -> Status:
        px, py = self.tuning.reference_xy(ctx.pose)
        dist = math.hypot(self.spec.x_m - px, self.spec.y_m - py)
        arrived = ctx.final_condition and dist <= self.spec.tolerance_m
        return Status.DONE if arrived else Status.RUNNING


class _AlongLine(TunedCommand):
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

    def _verify(self, ctx: CommandContext) -> Status:
        if abs(ctx.pitch_rad) > self.spec.slope_detect_rad:
            self.on_slope = True
        if self.on_slope and abs(ctx.pitch_rad) < self.spec.level_rad:
            return Status.DONE
        return Status.DONE if self.progress_m(ctx.pose) >= self.distance_m else Status.RUNNING

    def _speed_m_s(self, ctx: CommandContext) -> float:
        return ctx.cruise_speed_m_s * self.spec.speed_fraction


class BorderCommand(TunedCommand):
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


class ReachCommand(TunedCommand):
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


def build(spec: PlannerCommand, tuning: ForwardTuning) -> TunedCommand:
    """A fresh runtime command for a planner command spec (ValueError if it cannot run)."""
    if isinstance(spec, MoveTo):
        return MoveToCommand(spec, tuning)
    if isinstance(spec, Follow):
        return FollowCommand(spec, tuning)
    if isinstance(spec, Border):
        return BorderCommand(spec, tuning)
    if isinstance(spec, Reach):
        return ReachCommand(spec, tuning)
    return ClimbCommand(spec, tuning)


# --- recovery directives ----------------------------------------------------------------


def _directive_timeout_s(path_m: float, speed_m_s: float) -> float:
    """Three times the nominal duration plus 5 s: a directive that takes longer is stuck."""
    return 3.0 * path_m / max(speed_m_s, 1e-3) + 5.0


class Backup(QueuedCommand):
    """Drive backwards ``distance_m`` at ``speed_fraction`` of cruise (rule 1).

    Straight back, done when the estimated position is ``distance_m`` from where it
    started; or, given ``track_xy`` (world x, y of the reference point at ``pivot_x_m``
    along the path the rover drove forward to where it is, the nearest point first, every
    few cm), back along that path — ground the rover has just covered, hence free — done
    after ``distance_m`` of travel. The path is followed by pure pursuit of the point
    ``lookahead_m`` back along it, and straight on along its last direction beyond its end.
    """

    kind = CommandKind.AVOIDANCE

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
        _positive(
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

    def describe(self) -> str:
        how = " along the track" if self.track_xy else ""
        return f"BACKUP {self.distance_m:.2f} m{how}"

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


class BackDown(Backup):
    """The large-tilt recovery: the same straight backward drive, as a RECOVERY item."""

    kind = CommandKind.RECOVERY

    def describe(self) -> str:
        return f"BACK_DOWN {self.distance_m:.2f} m"


class ArcTurn(QueuedCommand):
    """Drive forward on an arc of ``curvature_1_m`` (+ left) until the heading reaches
    ``target_heading_rad`` (world); one of the two turns of the avoidance manoeuvre."""

    kind = CommandKind.AVOIDANCE

    def __init__(
        self,
        *,
        target_heading_rad: float,
        curvature_1_m: float,
        speed_fraction: float,
        cruise_speed_m_s: float,
        turn_rad: float,
    ) -> None:
        if curvature_1_m == 0:
            raise ValueError("ArcTurn: curvature must not be 0")
        _positive(self, speed_fraction=speed_fraction)
        super().__init__(
            timeout_s=_directive_timeout_s(
                abs(turn_rad / curvature_1_m), speed_fraction * cruise_speed_m_s
            )
        )
        self.target_heading_rad = target_heading_rad
        self.curvature_1_m = curvature_1_m
        self.speed_fraction = speed_fraction

    def describe(self) -> str:
        side = "left" if self.curvature_1_m > 0 else "right"
        return f"TURN {side} to {math.degrees(self.target_heading_rad):.0f} deg"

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
