"""Tunables of the position estimator, with their defaults and why (``docs/estimator.md``).

SI units in the names; rates in rad/s (the thresholds quote °/s in the docstrings only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

HeadingSource = Literal["blend", "odometry", "gyro"]


@dataclass(frozen=True, slots=True, kw_only=True)
class EstimatorParams:
    """Everything the position estimator can be tuned with (SI; the defaults are the design).

    - Distance (``wheel_odometry``): ``min_coefficient_ratio``, ``outlier_rel_tolerance``,
      ``outlier_abs_tolerance_m``, ``min_wheels``, ``turn_from_wheel_difference``.
    - Stuck encoders (``stuck_wheels``): ``stuck_window_m``, ``stuck_ratio``,
      ``recovery_tolerance``, ``recovery_windows``.
    - Heading (``heading``): ``slow_turn_rate_rad_s``, ``fast_turn_rate_rad_s``,
      ``turn_rate_filter_s``, ``heading_source`` (``"blend"``, ``"odometry"``, ``"gyro"``).
    - Gyro bias (``gyro_bias``): ``rest_speed_m_s``, ``rest_settle_s``,
      ``rest_time_constant_s``, ``straight_steer_rad``, ``straight_settle_s``,
      ``straight_time_constant_s``, ``bias_gate_rad_s``, ``turn_skid_fraction``,
      ``bias_reacquire_s``, ``bias_reacquire_moving_s``, ``update_bias_while_straight``.
    - Wheel slip (``slip``): ``slip_filter_s``, ``slip_rate_low_rad_s``,
      ``slip_rate_high_rad_s``, ``slip_agree_rad_s``, ``slip_max_s`` (0: slip ignored).
    - Events: ``event_debounce_cycles`` consecutive cycles in a new condition raise it.

    ``docs/estimator.md`` §7 gives each one's meaning and default, §2–§5 the reasons.
    """

    min_coefficient_ratio: float = 0.25
    outlier_rel_tolerance: float = 0.05
    outlier_abs_tolerance_m: float = 1.0e-4
    min_wheels: int = 3
    turn_from_wheel_difference: bool = True

    stuck_window_m: float = 0.05
    stuck_ratio: float = 0.2
    recovery_tolerance: float = 0.2
    recovery_windows: int = 3

    slow_turn_rate_rad_s: float = math.radians(2.0)
    fast_turn_rate_rad_s: float = math.radians(4.0)
    turn_rate_filter_s: float = 0.5
    heading_source: HeadingSource = "blend"

    rest_speed_m_s: float = 0.005
    rest_settle_s: float = 0.5
    rest_time_constant_s: float = 20.0
    straight_steer_rad: float = math.radians(0.5)
    straight_settle_s: float = 1.0
    straight_time_constant_s: float = 45.0
    bias_gate_rad_s: float = math.radians(3.0)
    turn_skid_fraction: float = 0.2
    bias_reacquire_s: float = 0.5
    bias_reacquire_moving_s: float = 3.0
    update_bias_while_straight: bool = True

    slip_filter_s: float = 0.1
    slip_rate_low_rad_s: float = math.radians(1.0)
    slip_rate_high_rad_s: float = math.radians(2.0)
    slip_agree_rad_s: float = math.radians(0.5)
    slip_max_s: float = 6.0

    event_debounce_cycles: int = 5

    def __post_init__(self) -> None:
        checks = {
            "min_coefficient_ratio": 0.0 <= self.min_coefficient_ratio < 1.0,
            "outlier_rel_tolerance": self.outlier_rel_tolerance > 0.0,
            "outlier_abs_tolerance_m": self.outlier_abs_tolerance_m >= 0.0,
            "min_wheels": 1 <= self.min_wheels <= 6,
            "stuck_window_m": self.stuck_window_m > 0.0,
            "stuck_ratio": 0.0 < self.stuck_ratio < 1.0,
            "recovery_tolerance": 0.0 < self.recovery_tolerance < 1.0,
            "recovery_windows": self.recovery_windows >= 1,
            "slow_turn_rate_rad_s": self.slow_turn_rate_rad_s >= 0.0,
            "fast_turn_rate_rad_s": self.fast_turn_rate_rad_s > self.slow_turn_rate_rad_s,
            "turn_rate_filter_s": self.turn_rate_filter_s >= 0.0,
            "heading_source": self.heading_source in ("blend", "odometry", "gyro"),
            "rest_speed_m_s": self.rest_speed_m_s > 0.0,
            "rest_settle_s": self.rest_settle_s >= 0.0,
            "rest_time_constant_s": self.rest_time_constant_s > 0.0,
            "straight_steer_rad": self.straight_steer_rad >= 0.0,
            "straight_settle_s": self.straight_settle_s >= 0.0,
            "straight_time_constant_s": self.straight_time_constant_s > 0.0,
            "bias_gate_rad_s": self.bias_gate_rad_s > 0.0,
            "turn_skid_fraction": 0.0 <= self.turn_skid_fraction < 1.0,
            "bias_reacquire_s": self.bias_reacquire_s > 0.0,
            "bias_reacquire_moving_s": self.bias_reacquire_moving_s > 0.0,
            "slip_filter_s": self.slip_filter_s >= 0.0,
            "slip_rate_low_rad_s": self.slip_rate_low_rad_s > 0.0,
            "slip_rate_high_rad_s": self.slip_rate_high_rad_s > self.slip_rate_low_rad_s,
            "slip_agree_rad_s": 0.0 < self.slip_agree_rad_s < self.slip_rate_low_rad_s,
            "slip_max_s": self.slip_max_s >= 0.0,
            "event_debounce_cycles": self.event_debounce_cycles >= 1,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"invalid EstimatorParams: {', '.join(bad)}")
