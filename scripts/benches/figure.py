"""One measured figure of the benchmark report."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Figure:
    """A value with its unit; ``baseline`` is a reference measured in the same run."""

    name: str
    value: float
    unit: str
    target: str = ""
    baseline: float | None = None
    baseline_name: str = ""

    @property
    def ratio(self) -> float | None:
        """``baseline / value`` (how many times faster than the baseline), if any."""
        if self.baseline is None or self.value == 0:
            return None
        return self.baseline / self.value

    def as_json(self) -> dict[str, float | str | None]:
        return {
            "value": self.value,
            "unit": self.unit,
            "target": self.target,
            "baseline": self.baseline,
            "baseline_name": self.baseline_name,
            "ratio": self.ratio,
        }


def median_ms(
    name: str,
    samples_ms: Sequence[float],
    *,
    target: str,
    baseline_ms: Sequence[float],
    baseline_name: str,
) -> Figure:
    """The median of ``samples_ms`` against the median of a baseline timed in the same run."""
    return Figure(
        name=name,
        value=statistics.median(samples_ms),
        unit="ms",
        target=target,
        baseline=statistics.median(baseline_ms),
        baseline_name=baseline_name,
    )
