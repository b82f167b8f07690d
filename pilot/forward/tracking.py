"""The path-tracking rule base shared by "follow a Cartesian line" and "border a rock".

Two inputs, both measured at the reference point:

- ``heading_error_rad`` = wrap(path direction - heading): positive when the path runs
  to the left of the rover's main axis. Five sets over -180 ... 180 deg with ``a`` the
  approach angle: NB (left shoulder -2a..-a), N (triangle -2a, -a, 0), Z (triangle
  -a, 0, a), P (triangle 0, a, 2a), PB (right shoulder a..2a).
- ``offset_m``: signed distance from the path, positive when the rover is left of it.
  Three sets with ``b`` the offset band: N (left shoulder -b..0), Z (triangle -b, 0, b),
  P (right shoulder 0..b).

Fifteen rules, one per pair, conclude ``turn IS left | straight | right`` by the sign of
``s_h - s_o`` (``s`` = -2..2 for NB..PB, -1..1 for N..P, clamped to one step):

    offset:        N         Z         P
    heading NB   right     right     right
    heading N    straight  right     right
    heading Z    left      straight  right
    heading P    left      left      straight
    heading PB   left      left      left

So near the path the turn is about ``h / a - o / b`` (a PD-like law whose damping ratio is
``sqrt(k b) / (2 a)`` for the full-turn curvature ``k``), far from it the rover holds
the approach angle ``a`` toward the path, and a heading error beyond ``2a`` always turns
it round: no plateau where the rover would drive away.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from pilot.forward.tunables import check_ranges, tunable
from pilot.forward.waypoint import TURN, turn_variable
from pilot.fuzzy import (
    Is,
    Rule,
    RuleBase,
    Variable,
    WeightedAverage,
    left_shoulder,
    right_shoulder,
    triangle,
)

HEADING_ERROR = "heading_error_rad"
OFFSET = "offset_m"
_HEADING_TERMS = {"NB": -2, "N": -1, "Z": 0, "P": 1, "PB": 2}
_OFFSET_TERMS = {"N": -1, "Z": 0, "P": 1}
_TURN_BY_SIGN = {-1: "right", 0: "straight", 1: "left"}


def tracking_rule_base(approach_angle_rad: float, offset_band_m: float) -> RuleBase:
    """The 15-rule tracking base for approach angle ``a`` and offset band ``b``."""
    a, b = approach_angle_rad, offset_band_m
    heading = Variable(
        HEADING_ERROR,
        (-math.pi, math.pi),
        {
            "NB": left_shoulder(-2.0 * a, -a),
            "N": triangle(-2.0 * a, -a, 0.0),
            "Z": triangle(-a, 0.0, a),
            "P": triangle(0.0, a, 2.0 * a),
            "PB": right_shoulder(a, 2.0 * a),
        },
    )
    offset = Variable(
        OFFSET,
        (-4.0 * b, 4.0 * b),
        {"N": left_shoulder(-b, 0.0), "Z": triangle(-b, 0.0, b), "P": right_shoulder(0.0, b)},
    )
    rules = []
    for (h, s_h), (o, s_o) in itertools.product(_HEADING_TERMS.items(), _OFFSET_TERMS.items()):
        sign = max(-1, min(1, s_h - s_o))
        rules.append(Rule(Is(HEADING_ERROR, h) & Is(OFFSET, o), {TURN: _TURN_BY_SIGN[sign]}))
    return RuleBase(inputs=(heading, offset), outputs=(turn_variable(),), rules=tuple(rules))


@dataclass(frozen=True, slots=True)
class TrackingParams:
    """Tunables of the path-tracking controllers ("follow a line", "border a rock")."""

    speed_m_s: float = tunable(0.10, lo=0.01, hi=0.5, unit="m/s", doc="driving speed")
    approach_angle_rad: float = tunable(
        math.radians(45.0),
        lo=math.radians(5.0),
        hi=math.radians(90.0),
        unit="rad",
        doc="heading toward the path held when far from it (the a of the heading sets)",
    )
    offset_band_m: float = tunable(
        0.5,
        lo=0.05,
        hi=5.0,
        unit="m",
        doc="offset from the path where the full approach angle is used",
    )
    max_curvature_1_m: float = tunable(
        2.0,
        lo=0.1,
        hi=5.0,
        unit="1/m",
        doc="curvature of a full fuzzy turn, added to the path's",
    )

    def __post_init__(self) -> None:
        check_ranges(self)


class Tracker:
    """The tracking fuzzy controller: (heading error, offset) -> normalised turn."""

    def __init__(self, params: TrackingParams) -> None:
        self.params = params
        self._engine = WeightedAverage(
            tracking_rule_base(params.approach_angle_rad, params.offset_band_m)
        )

    def turn(self, heading_error_rad: float, offset_m: float) -> float:
        """Normalised turn in [-1, 1] (positive: left)."""
        return self._engine.infer({HEADING_ERROR: heading_error_rad, OFFSET: offset_m})[TURN]
