"""Trap: a reactive pilot boxed in — driving without getting nearer the goal.

A monitor like those of ``pilot.monitors`` (edge-triggered, ``EMITS``, ``telemetry``):
each cycle it is given the reference point, the goal of the current planner command and
the odometer (path driven, forward and back). Over the last ``TrapParams.window_m`` of
path it compares how much nearer the goal the rover got: less than
``TrapParams.min_progress_m`` while more than ``TrapParams.near_goal_m`` from it raises
``trap.detected``, once; the window then starts again. While an escape runs, or without
a goal, the window is empty. ``docs/piloting.md`` §5a gives the reasons and the numbers.

Recovery: follow the boundary of the obstacle memory (``pilot.avoidance.escape``),
inserted in front of the planner command, then the command's own goal-seeking resumes.
"""

from __future__ import annotations

import math
from collections import deque
from typing import ClassVar

from pilot import events
from pilot.avoidance.params import TrapParams
from pilot.types import Event, EventSpec, EventValue


class TrapMonitor:
    """Progress toward the goal against path driven, over a sliding window of path."""

    EMITS: ClassVar[tuple[EventSpec, ...]] = (events.TRAP_DETECTED,)

    SPACING_M = 0.1
    """Path between two remembered samples of (odometer, distance to goal)."""

    def __init__(self, params: TrapParams | None = None) -> None:
        self.params = params or TrapParams()
        self.detections = 0
        self._goal: tuple[float, float] | None = None
        self._samples: deque[tuple[float, float]] = deque()
        self._progress_m: float | None = None

    def reset(self) -> None:
        """Start the window again (an escape began or ended; the goal changed)."""
        self._samples.clear()
        self._progress_m = None

    def update(
        self,
        now_s: float,
        *,
        reference_xy: tuple[float, float],
        goal_xy: tuple[float, float] | None,
        odometer_m: float,
        escaping: bool,
    ) -> list[Event]:
        """One cycle: the reference point and goal (world, m), the odometer (m), and
        whether an escape runs now."""
        p = self.params
        if goal_xy != self._goal:
            self._goal = goal_xy
            self.reset()
        if goal_xy is None or escaping or not p.enabled:
            self.reset()
            return []
        distance_m = math.hypot(goal_xy[0] - reference_xy[0], goal_xy[1] - reference_xy[1])
        samples = self._samples
        if not samples or odometer_m - samples[-1][0] >= self.SPACING_M:
            samples.append((odometer_m, distance_m))
        while len(samples) > 1 and odometer_m - samples[1][0] >= p.window_m:
            samples.popleft()
        driven_m = odometer_m - samples[0][0]
        if driven_m < p.window_m:
            self._progress_m = None
            return []
        progress_m = samples[0][1] - distance_m
        self._progress_m = progress_m
        if progress_m >= p.min_progress_m or distance_m <= p.near_goal_m:
            return []
        self.detections += 1
        self.reset()
        return [
            events.TRAP_DETECTED.make(
                now_s,
                f"trapped: {progress_m:.2f} m nearer the goal over {driven_m:.1f} m driven, "
                f"{distance_m:.1f} m from it",
                progress_m=progress_m,
                driven_m=driven_m,
                distance_m=distance_m,
            )
        ]

    def telemetry(self) -> dict[str, EventValue]:
        out: dict[str, EventValue] = {"detections": self.detections}
        if self._progress_m is not None:
            out["progress_m"] = self._progress_m
        return out


__all__ = ["TrapMonitor"]
