"""The body-motion command every forward controller and manoeuvre produces.

Reference point: ``P = (geometry.pivot_x_m, 0)`` in the body frame (x forward, y left),
the point of the rover's centre line on the lateral line that holds every centre of
rotation (the non-steered middle and rear wheels fix it). ``speed_m_s`` is P's forward
speed (negative: reversing); ``curvature_1_m`` is ``1 / R`` where ``R`` is the signed
distance from P to the centre of rotation along body y (positive: centre on the left,
front wheels steered left; 0: straight). The yaw rate is ``speed * curvature``, so a
left curvature while reversing turns the rover clockwise, as a car does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class BodyMotion:
    """Speed (m/s) and curvature (1/m) of the body reference point; see the module doc.

    >>> BodyMotion(0.1, 2.0).yaw_rate_rad_s
    0.2
    """

    speed_m_s: float
    curvature_1_m: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed_m_s) and math.isfinite(self.curvature_1_m)):
            raise ValueError(
                f"body motion must be finite: speed {self.speed_m_s} m/s, "
                f"curvature {self.curvature_1_m} 1/m"
            )

    @property
    def yaw_rate_rad_s(self) -> float:
        """Yaw rate (rad/s, counter-clockwise positive) implied by speed and curvature."""
        return self.speed_m_s * self.curvature_1_m

    @staticmethod
    def stop() -> BodyMotion:
        """Standing still with the wheels straight."""
        return BodyMotion(0.0, 0.0)
