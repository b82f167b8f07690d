"""``DrivenTrack``: the path the rover has just driven, for a backup to retrace."""

from __future__ import annotations

import itertools
import math
from collections import deque


class DrivenTrack:
    """The last ``length_m`` of the path the rover's reference point drove forward over
    (world x, y, m), one point every ``spacing_m``: ground its body has just covered, so a
    backup that retraces it backs into nothing (the cameras look ahead only; a straight
    backup after a turn leaves the path and can meet a rock it passed, beside the turn).

    ``update`` each cycle with the reference point (the point at ``pivot_x_m`` that moves
    along the body axis), heading and signed speed: driving forward adds points; backing
    up removes those it has passed (they are ahead of the reference point again), so a
    second backup continues along the older path rather than toward where the first one
    began.
    """

    def __init__(self, *, spacing_m: float = 0.02, length_m: float = 3.0) -> None:
        if spacing_m <= 0 or length_m < spacing_m:
            raise ValueError(f"need 0 < spacing_m <= length_m, got {spacing_m}, {length_m}")
        self.spacing_m = spacing_m
        self._points: deque[tuple[float, float]] = deque(maxlen=math.ceil(length_m / spacing_m) + 1)

    def clear(self) -> None:
        """Forget the path (the rover may have been moved while disarmed)."""
        self._points.clear()

    def update(self, ref_xy: tuple[float, float], heading_rad: float, speed_m_s: float) -> None:
        """One cycle: the reference point (world, m), heading (rad), signed speed (m/s)."""
        x, y = ref_xy
        if speed_m_s > 0.0:
            last = self._points[-1] if self._points else None
            if last is None or math.hypot(x - last[0], y - last[1]) >= self.spacing_m:
                self._points.append((x, y))
        elif speed_m_s < 0.0:
            c, s = math.cos(heading_rad), math.sin(heading_rad)
            while self._points:
                px, py = self._points[-1]
                if c * (px - x) + s * (py - y) <= 0.0:
                    break
                self._points.pop()

    def behind(self, ref_xy: tuple[float, float]) -> tuple[tuple[float, float], ...]:
        """The path from ``ref_xy`` back: the reference point, then the track's points,
        nearest (newest) first."""
        return (ref_xy, *reversed(self._points))

    def length_m(self, ref_xy: tuple[float, float]) -> float:
        """Path length from ``ref_xy`` back to the track's oldest point (0 when empty)."""
        path = self.behind(ref_xy)
        return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(path))
