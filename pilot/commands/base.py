"""The queued-item base: what every item of the command queue is and answers.

Every item follows ArduPilot's mission-item pattern: ``start(ctx)`` once when it reaches
the front of the queue, then each cycle ``verify(ctx)`` says RUNNING, DONE or FAILED and
``motion(ctx)`` gives this cycle's body motion (speed along body x, curvature positive to
the left). The public methods guard (started once, timeout); subclasses write only the
``_start`` / ``_verify`` / ``_motion`` hooks. The other methods are the questions the
pilot asks an item instead of testing its type: may avoidance interrupt it, how is its
turn gated by the remembered obstacles, which cells cut it short, can it take a tuning.
"""

from __future__ import annotations

import abc
import enum
import math
from dataclasses import dataclass
from typing import ClassVar

from pilot.commands.tuning import ForwardTuning
from pilot.motion import BodyMotion
from pilot.types import Pose2D


class Status(enum.Enum):
    """What ``verify`` concluded this cycle."""

    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"


class CommandKind(enum.Enum):
    """The kind of a queued item; it names the FSM state that executes it."""

    PLANNER = "planner"
    AVOIDANCE = "avoidance"
    RECOVERY = "recovery"
    COOLING = "cooling"

    @property
    def dispatch_trigger(self) -> str:
        """The FSM trigger that starts an item of this kind (see ``pilot.reaction_table``)."""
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


@dataclass(frozen=True, slots=True, kw_only=True)
class ObstacleGate:
    """How the pilot gates an item's turn by the remembered obstacles
    (``pilot.avoidance.clearance.gated_curvature_1_m``).

    The turn is eased down to ``min_fraction`` of it and, with ``turn_away``, turned the
    other way when it would sweep the rover into a remembered obstacle. When no
    candidate is clear the item keeps its own motion, or with ``give_up_when_blocked``
    is completed and the rover drives straight on.
    """

    min_fraction: float = 0.0
    turn_away: bool = False
    give_up_when_blocked: bool = False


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

    def obstacle_gate(self) -> ObstacleGate | None:
        """How its turn is gated by the remembered obstacles (None: not gated)."""
        return None

    def danger_cells(self) -> tuple[str, ...]:
        """Grid cells (``pilot.avoidance.grid``) where a very close obstacle cuts this
        running manoeuvre short (none: it runs to its end)."""
        return ()

    def on_back_down(self) -> None:  # noqa: B027 - an optional hook
        """The tilt recovery backs the rover down in front of this command (nothing by
        default)."""

    def check_tuning(self, tuning: ForwardTuning) -> None:  # noqa: B027 - an optional hook
        """Raise ``ValueError`` when this item cannot run with ``tuning`` (nothing to check
        by default: only planner commands are tuned)."""

    def retune(self, tuning: ForwardTuning) -> None:  # noqa: B027 - an optional hook
        """Run with ``tuning`` from the next cycle (nothing by default)."""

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


def check_finite(spec: object, *values: float) -> None:
    """``ValueError`` naming ``spec`` unless every value is finite."""
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{type(spec).__name__}: values must be finite: {spec}")


def check_timeout(spec: object, timeout_s: float | None) -> None:
    """``ValueError`` naming ``spec`` unless ``timeout_s`` is None or finite and > 0."""
    if timeout_s is not None and not (math.isfinite(timeout_s) and timeout_s > 0):
        raise ValueError(f"{type(spec).__name__}: timeout_s must be > 0, got {timeout_s}")


def check_positive(spec: object, **values: float) -> None:
    """``ValueError`` naming ``spec`` and the value unless every value is > 0."""
    for name, value in values.items():
        if value <= 0:
            raise ValueError(f"{type(spec).__name__}: {name} must be > 0, got {value}")
