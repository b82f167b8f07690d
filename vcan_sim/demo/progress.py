"""The demo's progress on standard error: distance to goal, sim time, real-time factor,
elapsed wall time and an estimate of the wall time left.

On a terminal one line, redrawn in place at most ``redraw_s`` apart (wall clock)::

    fig13 [########............] 61.3 m to goal | sim 402 s | 8.4x real time | 48 s, ETA 72 s

Elsewhere (a log file, a pipe, systemd's journal) one such line every tenth of the way,
so a run that is not watched on a terminal still says how far it is.

The bar fills with the share of the initial distance to the goal covered; without a
distance (a mission item with no fixed goal) it fills with sim time over the time limit.
The ETA assumes the rest of the way goes as fast as the way so far.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import TextIO

BAR_WIDTH = 20
STEPS = 10
"""Not on a terminal: one line each time another 1/STEPS of the way is done."""


class ProgressBar:
    """Draws the line (see the module docstring); ``close`` ends it with a newline."""

    def __init__(
        self,
        label: str,
        *,
        time_limit_s: float,
        stream: TextIO | None = None,
        redraw_s: float = 0.2,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._stream = stream if stream is not None else sys.stderr
        self.terminal = self._stream.isatty()
        self._label = label
        self._time_limit_s = time_limit_s
        self._redraw_s = redraw_s
        self._clock = clock
        self._start_wall_s = clock()
        self._last_draw_s = float("-inf")
        self._initial_m: float | None = None
        self._drawn = False
        self._steps_written = 0

    def update(self, *, sim_s: float, distance_to_goal_m: float | None) -> None:
        """Note the state now; draw if it is time to."""
        if distance_to_goal_m is not None and self._initial_m is None and distance_to_goal_m > 0:
            self._initial_m = distance_to_goal_m
        now = self._clock()
        if not self.terminal:
            step = math.floor(self.fraction(sim_s, distance_to_goal_m) * STEPS + 1e-9)
            if step > self._steps_written:
                self._steps_written = step
                self._stream.write(self.line(sim_s=sim_s, distance_to_goal_m=distance_to_goal_m))
                self._stream.write("\n")
                self._stream.flush()
            return
        if now - self._last_draw_s < self._redraw_s:
            return
        self._last_draw_s = now
        self._stream.write("\r" + self.line(sim_s=sim_s, distance_to_goal_m=distance_to_goal_m))
        self._stream.flush()
        self._drawn = True

    def fraction(self, sim_s: float, distance_to_goal_m: float | None) -> float:
        """How much of the way is done, 0..1."""
        if distance_to_goal_m is not None and self._initial_m:
            done = 1.0 - distance_to_goal_m / self._initial_m
        else:
            done = sim_s / self._time_limit_s if self._time_limit_s > 0 else 0.0
        return min(max(done, 0.0), 1.0)

    def line(self, *, sim_s: float, distance_to_goal_m: float | None) -> str:
        """The text of the bar for this state (no carriage return)."""
        wall_s = self._clock() - self._start_wall_s
        fraction = self.fraction(sim_s, distance_to_goal_m)
        if distance_to_goal_m is not None and self._initial_m:
            where = f"{distance_to_goal_m:6.1f} m to goal"
        else:
            where = "no fixed goal"
        filled = round(fraction * BAR_WIDTH)
        bar = "#" * filled + "." * (BAR_WIDTH - filled)
        rtf = f"{sim_s / wall_s:5.1f}x real time" if wall_s > 0 else "  -  real time"
        eta = f"ETA {wall_s * (1.0 - fraction) / fraction:.0f} s" if fraction > 0 else "ETA -"
        return f"{self._label} [{bar}] {where} | sim {sim_s:5.0f} s | {rtf} | {wall_s:.0f} s, {eta}"

    def close(self) -> None:
        if self._drawn:
            self._stream.write("\n")
            self._stream.flush()


__all__ = ["ProgressBar"]
