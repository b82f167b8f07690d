"""A run judged by the plant's truth: goal reached, clean, and the cause of a failure.

Definitions and thresholds (``docs/experiments.md``, "Judged by the truth"):

- **goal reached** (truth): the true position of the pilot's reference point ends within
  the mission's acceptance radius (the last item's tolerance) plus ``ARRIVAL_SLACK`` (2 %)
  of the true distance driven. The pilot's own arrival (its *estimate* within the
  tolerance) is reported beside it as ``estimate_arrived``.
- **clean**: goal reached (truth), the pilot said it arrived, no collision.
- **failure cause**, the first that applies, in this order:
  ``tilt`` (the pilot's tilt event, or true roll or pitch above ``TILT_LIMIT_DEG``),
  ``contact`` (a collision: a rock taller than the pilot's obstacle height touched),
  ``shuttling`` (not arrived, and ``SHUTTLE_BACKUPS`` backups or more, or a path over
  ``SHUTTLE_PATH_RATIO`` times the straight start-to-goal distance),
  ``time_limit`` (the run's time limit), ``estimator_drift`` (the pilot said it arrived
  but the truth is outside the radius), ``stopped`` (any other end: a safe stop, a rig
  error).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

ARRIVAL_SLACK = 0.02
"""The acceptance radius grows by this fraction of the true distance driven."""
TILT_LIMIT_DEG = 30.0
"""True roll or pitch above this counts as a tilt failure (the pilot's own limit is lower)."""
SHUTTLE_BACKUPS = 10
SHUTTLE_PATH_RATIO = 3.0
TIME_LIMIT = "time_limit"
TILT_EVENT = "tilt.large"
CAUSES = ("tilt", "contact", "shuttling", "time_limit", "estimator_drift", "stopped")
WILSON_Z = 1.959963984540054
"""The normal quantile of a two-sided 95 % interval."""


def acceptance_m(tolerance_m: float | None, distance_m: float) -> float | None:
    """The radius the true final position must be within (None: no goal to reach)."""
    if tolerance_m is None:
        return None
    return tolerance_m + ARRIVAL_SLACK * distance_m


def failure_cause(report: dict[str, Any], *, straight_m: float | None) -> str | None:
    """The cause class of a run that is not clean (None when clean); see the module doc."""
    if report["clean"]:
        return None
    max_tilt = report.get("max_tilt_deg")
    tilted = any(e["kind"] == TILT_EVENT for e in report.get("events", ()))
    if tilted or (max_tilt is not None and max_tilt > TILT_LIMIT_DEG):
        return "tilt"
    if report["collisions"] > 0:
        return "contact"
    if not report["estimate_arrived"]:
        long_path = straight_m is not None and report["distance_m"] > (
            SHUTTLE_PATH_RATIO * straight_m
        )
        if report["backups"] >= SHUTTLE_BACKUPS or long_path:
            return "shuttling"
        if report["end_reason"] == TIME_LIMIT:
            return "time_limit"
        return "stopped"
    return "estimator_drift"


def wilson_interval(successes: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """The Wilson score interval of a proportion (95 % by default); (0, 1) when n is 0."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def max_tilt_deg(roll_rad: Sequence[float], pitch_rad: Sequence[float]) -> float | None:
    """The largest true |roll| or |pitch| of the run, in degrees."""
    values = [abs(v) for v in (*roll_rad, *pitch_rad)]
    return math.degrees(max(values)) if values else None


__all__ = [
    "ARRIVAL_SLACK",
    "CAUSES",
    "SHUTTLE_BACKUPS",
    "SHUTTLE_PATH_RATIO",
    "TILT_LIMIT_DEG",
    "acceptance_m",
    "failure_cause",
    "max_tilt_deg",
    "wilson_interval",
]
