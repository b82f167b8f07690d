"""``AvoidanceParams``: the tunables of obstacle avoidance; ``TrapParams``: of trap
detection (``pilot.monitors.trap``) and the escape (``pilot.avoidance.escape``)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True, kw_only=True)
class AvoidanceParams:
    """Tunables of the avoidance manoeuvres (m, m/s, rad).

    - ``very_close_m``: nearest obstacle distance (as the elevation map measures it, along
      body x from the grid's near edge, the rover's front) at or under which rule 1 fires.
    - ``backup_m``: how far rule 1 backs up ("a bit": Fig. 13 shows 0.4 m).
    - ``turn_radius_m``: radius of both arcs of the two-turn manoeuvre.
    - ``grid_width_m``: width of the 3×3 grid (the cells are a third of it).
    - ``speed_fraction``: manoeuvre speed as a fraction of the cruise speed.
    - ``body_half_length_m`` × ``body_half_width_m``: the rover's footprint around the body
      origin, grown by ``sweep_clearance_m`` for the sweep check of a manoeuvre and by
      ``gate_clearance_m`` for the goal-seeking gate (``docs/piloting.md`` §4 says why
      2 cm and 5 cm).
    """

    very_close_m: float = 0.30
    backup_m: float = 0.40
    turn_radius_m: float = 0.50
    grid_width_m: float = 1.0
    speed_fraction: float = 1.0
    body_half_length_m: float = 0.32
    body_half_width_m: float = 0.21
    sweep_clearance_m: float = 0.02
    gate_clearance_m: float = 0.05

    def __post_init__(self) -> None:
        if self.very_close_m < 0 or self.backup_m <= 0 or self.grid_width_m <= 0:
            raise ValueError(f"avoidance: distances must be positive: {self}")
        if not 0 < self.speed_fraction <= 1:
            raise ValueError(f"avoidance: speed_fraction must be in (0, 1]: {self}")
        if min(self.body_half_length_m, self.body_half_width_m) <= 0 or (
            min(self.sweep_clearance_m, self.gate_clearance_m) < 0
        ):
            raise ValueError(f"avoidance: the footprint must be positive: {self}")
        # The largest shift is two cell widths; two arcs of radius r shift at most 2 r.
        if self.turn_radius_m < self.grid_width_m / 3.0:
            raise ValueError(
                "avoidance: turn_radius_m must be at least grid_width_m / 3 "
                f"so that two arcs can shift two cells sideways: {self}"
            )


@dataclass(frozen=True, slots=True, kw_only=True)
class TrapParams:
    """Tunables of trap detection and escape (m).

    - ``window_m``: path driven over which progress toward the goal is measured.
    - ``min_progress_m``: less progress than this over the window is a trap.
    - ``near_goal_m``: within this of the goal nothing is a trap (the rover circles a goal
      it overpassed when the final condition is off, as in Fig. 11).
    - ``clearance_m``: how far the escape keeps the reference point from the nearest
      remembered obstacle point.
    - ``leave_gain_m``: the escape ends when the goal's direction is free and the rover is
      this much nearer the goal than where the escape began (bug-style).
    - ``free_m``: how far along the goal's direction it must be free.
    - ``max_escape_m``: an escape longer than this is given up (the goal-seeking resumes;
      the next detection follows the boundary the other way).
    - ``enabled``: False: no detection.
    """

    window_m: float = 8.0
    min_progress_m: float = 1.0
    near_goal_m: float = 2.0
    clearance_m: float = 0.55
    leave_gain_m: float = 0.25
    free_m: float = 1.5
    max_escape_m: float = 40.0
    enabled: bool = True

    def __post_init__(self) -> None:
        values = (self.window_m, self.min_progress_m, self.near_goal_m, self.clearance_m)
        more = (self.leave_gain_m, self.free_m, self.max_escape_m)
        if not all(math.isfinite(v) and v > 0 for v in (*values, *more)):
            raise ValueError(f"trap: every distance must be finite and > 0: {self}")
        if self.min_progress_m >= self.window_m:
            raise ValueError(f"trap: min_progress_m must be under window_m: {self}")
