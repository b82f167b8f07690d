"""The demo's progress bar on standard error: distance to goal, sim time, real-time factor.

One line, redrawn in place at most ``redraw_s`` apart (wall clock); nothing at all when the
stream is not a terminal (a log file or a test's pipe stays clean)::

    fig13 [########............] 61.3 m to goal | sim 402 s | 8.4x real time

The bar fills with the share of the initial distance to the goal covered; without a
distance (a mission item with no fixed goal) it fills with sim time over the time limit.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

BAR_WIDTH = 20


class ProgressBar:
    """Draws the line (see the module docstring); ``close`` ends it with a newline."""

    def __init__(
        self,
        label: str,
        *,
        time_limit_s: float,
        stream: TextIO | None = None,
        redraw_s: float = 0.2,
    ) -> None:
        self._stream = stream if stream is not None else sys.stderr
        self.enabled = self._stream.isatty()
        self._label = label
        self._time_limit_s = time_limit_s
        self._redraw_s = redraw_s
        self._start_wall_s = time.monotonic()
        self._last_draw_s = float("-inf")
        self._initial_m: float | None = None
        self._drawn = False

    def update(self, *, sim_s: float, distance_to_goal_m: float | None) -> None:
        """Note the state now; redraw if it is time to."""
        if distance_to_goal_m is not None and self._initial_m is None and distance_to_goal_m > 0:
            self._initial_m = distance_to_goal_m
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last_draw_s < self._redraw_s:
            return
        self._last_draw_s = now
        self._stream.write("\r" + self.line(sim_s=sim_s, distance_to_goal_m=distance_to_goal_m))
        self._stream.flush()
        self._drawn = True

    def line(self, *, sim_s: float, distance_to_goal_m: float | None) -> str:
        """The text of the bar for this state (no carriage return)."""
        wall_s = time.monotonic() - self._start_wall_s
        if distance_to_goal_m is not None and self._initial_m:
            fraction = 1.0 - distance_to_goal_m / self._initial_m
            where = f"{distance_to_goal_m:6.1f} m to goal"
        else:
            fraction = sim_s / self._time_limit_s if self._time_limit_s > 0 else 0.0
            where = "no fixed goal"
        filled = round(min(max(fraction, 0.0), 1.0) * BAR_WIDTH)
        bar = "#" * filled + "." * (BAR_WIDTH - filled)
        rtf = f"{sim_s / wall_s:5.1f}x real time" if wall_s > 0 else "  -  real time"
        return f"{self._label} [{bar}] {where} | sim {sim_s:5.0f} s | {rtf}"

    def close(self) -> None:
        if self._drawn:
            self._stream.write("\n")
            self._stream.flush()


__all__ = ["ProgressBar"]
