"""Stuck-encoder monitor: a wheel whose encoder stops agreeing with the others is excluded.

Per wheel, the distance it rolled (its encoder) and the distance the fused motion of the
*other* wheels says it should have rolled are summed over windows of ``stuck_window_m`` of
predicted travel. A window whose measured/predicted ratio is below ``stuck_ratio`` means the
encoder is frozen (or the wheel is dragged without turning): the wheel is latched as stuck,
excluded from the fusion and one event is raised. A latched wheel is taken back after
``recovery_windows`` windows in a row within ``recovery_tolerance`` of the prediction. A
slipping wheel reads *more* than predicted and is handled cycle by cycle by the fusion's
outlier vote, not here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from pilot.estimation.params import EstimatorParams


@dataclass(slots=True)
class _Window:
    measured_m: float = 0.0
    predicted_m: float = 0.0


@dataclass(frozen=True, slots=True)
class StuckChange:
    """A wheel latched as stuck (``stuck`` True) or taken back (False); ``ratio`` is the
    measured/predicted ratio of the window that decided it."""

    wheel: int
    stuck: bool
    ratio: float


@dataclass(slots=True)
class StuckWheelMonitor:
    """Windows of measured vs predicted travel per wheel; see the module docstring."""

    params: EstimatorParams
    stuck: set[int] = field(default_factory=set)
    _windows: list[_Window] = field(default_factory=lambda: [_Window() for _ in range(6)])
    _good_windows: list[int] = field(default_factory=lambda: [0] * 6)

    def clear(self) -> None:
        """Forget every latch and window."""
        self.stuck.clear()
        self._windows = [_Window() for _ in range(6)]
        self._good_windows = [0] * 6

    def update(
        self, measured_m: Sequence[float | None], predicted_m: Sequence[float | None]
    ) -> list[StuckChange]:
        """Add one cycle; return the wheels whose state changed."""
        changes: list[StuckChange] = []
        p = self.params
        for wheel, (measured, predicted) in enumerate(zip(measured_m, predicted_m, strict=True)):
            if measured is None or predicted is None:
                continue
            window = self._windows[wheel]
            window.measured_m += measured
            window.predicted_m += predicted
            if abs(window.predicted_m) < p.stuck_window_m:
                continue
            ratio = window.measured_m / window.predicted_m
            self._windows[wheel] = _Window()
            if wheel not in self.stuck:
                if ratio < p.stuck_ratio:
                    self.stuck.add(wheel)
                    self._good_windows[wheel] = 0
                    changes.append(StuckChange(wheel, True, ratio))
                continue
            if abs(ratio - 1.0) <= p.recovery_tolerance:
                self._good_windows[wheel] += 1
                if self._good_windows[wheel] >= p.recovery_windows:
                    self.stuck.discard(wheel)
                    changes.append(StuckChange(wheel, False, ratio))
            else:
                self._good_windows[wheel] = 0
        return changes
