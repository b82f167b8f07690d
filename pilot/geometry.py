"""Rocky 7 geometry as the pilot sees it (wheel coordination needs it; the plant must agree).

Frames (used everywhere in Morca):
- body frame: origin at the centre of the body footprint on the ground plane, x forward,
  y left, z up (right-handed);
- world frame: local, origin at the start, x along the start heading unless the scenario
  says otherwise, y to the left, z up; heading is counter-clockwise from world x, in rad.

Wheel order is LF, LM, LR, RF, RM, RR (index 0..5); steering order is LF, RF (0..1).
The numbers below are assumptions where the paper is silent; ``docs/parameters.md`` lists
their sources and the plant's parameter file uses the same values.
"""

from __future__ import annotations

from dataclasses import dataclass

WHEEL_NAMES: tuple[str, ...] = ("LF", "LM", "LR", "RF", "RM", "RR")
STEER_NAMES: tuple[str, ...] = ("LF", "RF")


@dataclass(frozen=True, slots=True)
class RoverGeometry:
    """Kinematic geometry of a six-wheel rocker-bogie with two steerable front wheels.

    ``wheel_x_m`` holds the body-frame x of the front, middle and rear wheel axles;
    ``track_m`` is the lateral distance between left and right wheel centres. The
    non-steered middle and rear wheels fix the centre of rotation on the lateral line
    ``x = pivot_x_m`` (between them, under the bogie pivot); the front wheels steer so
    that their axles point at it.
    """

    wheel_radius_m: float = 0.065
    track_m: float = 0.36
    wheel_x_m: tuple[float, float, float] = (0.25, -0.05, -0.25)
    pivot_x_m: float = -0.15
    steer_limit_rad: float = 1.5

    def wheel_position_m(self, index: int) -> tuple[float, float]:
        """Body-frame (x, y) of wheel ``index`` in LF, LM, LR, RF, RM, RR order."""
        x = self.wheel_x_m[index % 3]
        y = self.track_m / 2.0 if index < 3 else -self.track_m / 2.0
        return x, y


ROCKY7 = RoverGeometry()
