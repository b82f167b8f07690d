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
    """Everything the position estimator can be tuned with; the defaults are the design.

    Distance from the six encoders (``pilot.estimation.wheel_odometry``):

    - ``min_coefficient_ratio``: a wheel whose kinematic share of the motion is smaller than
      this fraction of the largest wheel's (e.g. the inner wheel near the centre of a tight
      turn) says little about the distance this cycle and is left out of the fusion.
    - ``outlier_rel_tolerance`` / ``outlier_abs_tolerance_m``: a wheel whose projected
      travel differs from the median of all wheels by more than
      ``max(abs, rel · |median|)`` is an outlier this cycle (a slipping wheel). 5 % and
      0.1 mm (≈ 2 ticks of the 9,600-tick encoder: its quantisation over one cycle).
    - ``min_wheels``: fewer usable wheels than this and the odometry is degraded (an event;
      ``healthy`` False). Three leave one redundant wheel for the vote.
    - ``turn_from_wheel_difference``: the odometric turn adds what the fused wheels'
      left/right difference says beyond the steering geometry (``ε``); False leaves the
      steering geometry alone (the baseline of the tests).

    Stuck encoders (``pilot.estimation.stuck_wheels``):

    - ``stuck_window_m``: the consistency of each wheel is judged over windows of this much
      predicted travel of that wheel (5 cm: ~40 ms of slip cannot trip it, a frozen encoder
      is found within half a second at 10 cm/s).
    - ``stuck_ratio``: measured over predicted travel below this → the encoder is stuck:
      excluded, event raised.
    - ``recovery_tolerance`` / ``recovery_windows``: an excluded wheel that agrees with the
      others within this ratio tolerance for this many windows in a row is taken back.

    Heading (``pilot.estimation.heading``): a fuzzy blend of two sources, by turn rate.

    - ``slow_turn_rate_rad_s`` (2 °/s) and ``fast_turn_rate_rad_s`` (4 °/s): below the
      first the turn is slow, heading comes from odometry (the gyro's noise and residual
      bias are as big as the signal); above the second it is fast, heading comes from the
      gyro (odometry suffers wheel slip and skid); in between both memberships are partial
      and the heading increment is their weighted average.
    - ``turn_rate_filter_s``: the turn rate compared with the thresholds is the larger of
      the odometric turn rate and its low-pass with this time constant: quick to call a
      turn fast (its start, or a reversal through 0, where the filter alone lagged and
      left the heading to odometry while the steering swung: fig13 lost 1° so), slow to
      call it slow again. The turn rate is the *odometry's*, not the gyro's: a gyro that
      claims a fast turn the wheels do not make has a bias step, not a turn.
    - ``heading_source``: ``"blend"`` (the design), ``"odometry"`` or ``"gyro"`` to use a
      single source (the baselines of the tests; degraded operation).

    Gyro bias (``pilot.estimation.gyro_bias``):

    - ``rest_speed_m_s``: all usable wheels slower than this → the rover is still;
      ``rest_settle_s`` of stillness before the gyro is trusted to read pure bias.
    - ``rest_time_constant_s``: the bias is the running mean of the at-rest readings, then an
      exponential average with this time constant.
    - ``straight_steer_rad`` / ``straight_settle_s``: both front wheels steered within this
      of straight for this long while moving → the odometric turn is only the wheels'
      left/right difference, and the gyro's yaw rate minus odometry's is a bias sample;
      ``straight_time_constant_s`` (45 s) is the optimum ~N/K of a gyro with white noise
      N = 0.0009 rad/s/√Hz and bias random walk K = 2e-5 rad/s/√s (the plant's): shorter
      follows the walk better, longer averages the noise (and any yaw the wheels miss)
      better.
    - ``bias_gate_rad_s``: a sample further than this from the current estimate is ignored
      (something turns the rover that the wheels do not see), once an estimate exists;
      while turning the allowance grows by ``turn_skid_fraction`` of the odometric turn
      rate (0.2: twice the 10 % by which skid falsifies the wheels' turn in the tests).
      A gyro reading outside its allowance is not used for the heading that cycle (it is
      suspect).
    - ``bias_reacquire_s``: the gate gives way when every sample has been outside it for
      this long (0.5 s: 25 samples in a row, each an 8σ event for the plant's gyro noise),
      at rest; ``bias_reacquire_moving_s`` (3 s) driving straight or turning, where a rock
      can really spin the rover for a second that the wheels do not feel (marsyard seed 2:
      4–5 °/s for 1 s while backing up steered straight, taken for a step with 0.5 s). Then
      the bias has stepped, the estimate restarts from the mean of those samples, an event
      is raised.
    - ``update_bias_while_straight``: False leaves only the at-rest updates (a baseline).

    Wheel slip (``pilot.estimation.slip``): the gyro's yaw over the odometry's when they
    disagree.

    - ``slip_filter_s``: the gyro-minus-odometry yaw residual is low-passed with this
      time constant (0.1 s: ±0.2 °/s on a calm marsyard leg, a 5 °/s spin seen in 2
      cycles).
    - ``slip_rate_low_rad_s`` (1 °/s) / ``slip_rate_high_rad_s`` (2 °/s): the fuzzy set
      "the wheels slip": from the first the gyro's weight is raised, from the second the
      gyro alone gives the heading.
    - ``slip_agree_rad_s`` (0.5 °/s): an episode is over when the low-passed residual is
      back under this (the wheels and the gyro agree again, as after a spin): its
      heading is then taken. A residual that stays between this and the slip threshold
      is a bias error, not slip.
    - ``slip_max_s``: an episode longer than this (6 s; marsyard's spins last 0.5–1.6 s,
      its skids against a rock in a turn up to 3 s) is a bias step, not slip: its
      heading is dropped, and no episode starts until the two agree again. 0: slip is
      ignored (the former design, a baseline).

    Events:

    - ``event_debounce_cycles``: the IMU-lost / odometry-degraded events (and their
      all-clear) are raised after this many consecutive cycles in the new condition (5:
      0.1 s at 50 Hz), so one dropped frame does not raise a pair; the heading and distance
      react in the very cycle regardless.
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
