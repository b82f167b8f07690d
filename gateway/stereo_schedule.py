"""When the plant takes a stereo pair: the schedule the plant follows and the pilot expects.

Physics advances in steps of ``dt_s``. A pair is taken after the first step whose sim time
reaches each multiple of the stereo period (0, P, 2P …), so the first step takes one. In
lockstep, step n is the answer to SYNC n - 1 and the pair is tagged with that counter.

>>> [n for n in range(1, 12) if frame_taken(n, dt_s=0.02, period_s=0.1)]
[1, 5, 10]
"""

from __future__ import annotations

_TOLERANCE_S = 1e-9
"""Sim time this close to a multiple of the period counts as reaching it."""


def frames_taken(steps: int, *, dt_s: float, period_s: float) -> int:
    """Stereo pairs taken after ``steps`` physics steps of ``dt_s`` (stereo every ``period_s``)."""
    if steps <= 0:
        return 0
    return int((steps * dt_s + _TOLERANCE_S) // period_s) + 1


def frame_taken(step: int, *, dt_s: float, period_s: float) -> bool:
    """Whether a stereo pair is taken after physics step ``step`` (the first step is 1)."""
    return frames_taken(step, dt_s=dt_s, period_s=period_s) > frames_taken(
        step - 1, dt_s=dt_s, period_s=period_s
    )


def frame_taken_at_sync(cycle: int, *, dt_s: float, period_s: float) -> bool:
    """Lockstep: whether the plant takes a pair at SYNC ``cycle`` (counted from 0)."""
    return frame_taken(cycle + 1, dt_s=dt_s, period_s=period_s)
