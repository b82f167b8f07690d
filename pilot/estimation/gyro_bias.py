"""Gyro bias estimation: at rest (wheels still) and while driving straight; bias steps.

At rest the body does not rotate, so each gyro axis reads its bias plus noise. While
driving straight (both front wheels steered straight) the odometric turn (the wheels'
left/right difference, ``wheel_odometry``) is what the body really turns about its z axis
as far as the wheels can tell, so ``rate_z − odometric turn rate`` is a sample of the z
bias (x and y are not: terrain pitches and rolls the body). Each sample moves the
estimate by ``(sample − bias) · dt / min(t_seen, τ)``: the running mean of everything seen
until ``τ`` seconds of samples have been seen, an exponential average with time constant
``τ`` after that (``τ`` is ``rest_time_constant_s`` or ``straight_time_constant_s``).

Gate and steps: a sample that claims more turn than the wheels make by more than its
*allowance* (``bias_gate_rad_s``, plus ``turn_skid_fraction`` of the odometric turn rate
while turning), or a turn the other way, is ignored once an estimate exists: something
turns the rover that the wheels do not see. Less turn than the wheels say is not
suspect: that is their slip and skid (a rover whose wheels turn it against a rock).
When every sample has been outside for ``bias_reacquire_s`` at rest, or
``bias_reacquire_moving_s`` moving (longer: a rock can really spin the rover for a second
with its wheels straight; ``docs/estimator.md`` §5), the gyro's bias has stepped (a fault
the plant can inject): the estimate starts again from the mean of those samples. While
turning (``watch_moving``) the samples are only watched for such a step,
never averaged in: the odometry's turn is not good enough there to measure a bias with.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from pilot.estimation.params import EstimatorParams

BiasSource = Literal["rest", "straight", "turning"]
SampleFate = Literal["used", "watched", "ignored", "reacquired"]
"""What became of a bias sample: averaged in, only watched (in a turn, within its
allowance), ignored by the gate, or (after ``bias_reacquire_s`` of samples all outside the
gate) the end of a window whose mean is the new estimate."""


@dataclass(slots=True)
class GyroBiasEstimator:
    """The three gyro biases (body x, y, z; rad/s) and how much evidence backs them."""

    params: EstimatorParams
    bias_rad_s: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    seen_s: float = 0.0
    """Seconds of samples behind the z estimate (0: no estimate yet)."""
    _seen_xy_s: float = 0.0
    _gated_s: float = 0.0
    """Seconds of consecutive samples the gate has refused ..."""
    _gated_sum: float = 0.0
    """... and the time integral of those samples (their mean is the next estimate)."""

    def _gain(self, seen_s: float, dt_s: float, time_constant_s: float) -> float:
        return dt_s / min(seen_s + dt_s, time_constant_s)

    def outside(self, rate_z_rad_s: float, odometric_turn_rate_rad_s: float) -> bool:
        """Whether the gyro, bias-compensated, claims a turn the wheels do not make: more
        turn than the odometry's by more than the allowance, or a turn the other way.
        (Less turn than the wheels say is their slip or skid, which the gyro is for: a
        rover whose wheels turn it against a rock, say.) Never before an estimate exists."""
        if self.seen_s == 0.0:
            return False
        residual = rate_z_rad_s - self.bias_rad_s[2] - odometric_turn_rate_rad_s
        along = residual if odometric_turn_rate_rad_s >= 0.0 else -residual
        allowance = self.allowance_rad_s(odometric_turn_rate_rad_s)
        return along > allowance or along < -abs(odometric_turn_rate_rad_s) - allowance

    def _admit(
        self, rate_z_rad_s: float, odometric_turn_rate_rad_s: float, dt_s: float, *, moving: bool
    ) -> SampleFate | None:
        """Gate a z sample: None to use it as usual, else what happened to it."""
        sample_rad_s = rate_z_rad_s - odometric_turn_rate_rad_s
        if not self.outside(rate_z_rad_s, odometric_turn_rate_rad_s):
            self._gated_s = 0.0
            self._gated_sum = 0.0
            return None
        self._gated_s += dt_s
        self._gated_sum += sample_rad_s * dt_s
        p = self.params
        if self._gated_s < (p.bias_reacquire_moving_s if moving else p.bias_reacquire_s):
            return "ignored"
        # The gyro has disagreed with the estimate for too long to be a disturbance: its
        # bias has stepped. Start again from the mean of the samples that showed it.
        self.bias_rad_s[2] = self._gated_sum / self._gated_s
        self.seen_s = self._gated_s
        self._gated_s = 0.0
        self._gated_sum = 0.0
        return "reacquired"

    def update_at_rest(self, rates_rad_s: tuple[float, float, float], dt_s: float) -> SampleFate:
        """One at-rest sample of all three axes."""
        fate = self._admit(rates_rad_s[2], 0.0, dt_s, moving=False)
        if fate == "ignored":
            return fate
        tau = self.params.rest_time_constant_s
        if fate == "reacquired":
            self._seen_xy_s = 0.0
        else:
            gain_z = self._gain(self.seen_s, dt_s, tau)
            self.bias_rad_s[2] += (rates_rad_s[2] - self.bias_rad_s[2]) * gain_z
            self.seen_s += dt_s
        gain_xy = self._gain(self._seen_xy_s, dt_s, tau)
        for axis in (0, 1):
            self.bias_rad_s[axis] += (rates_rad_s[axis] - self.bias_rad_s[axis]) * gain_xy
        self._seen_xy_s += dt_s
        return fate or "used"

    def update_straight(
        self, rate_z_rad_s: float, odometric_turn_rate_rad_s: float, dt_s: float
    ) -> SampleFate:
        """One driving-straight sample of the z axis."""
        sample = rate_z_rad_s - odometric_turn_rate_rad_s
        fate = self._admit(rate_z_rad_s, odometric_turn_rate_rad_s, dt_s, moving=True)
        if fate is not None:
            return fate
        gain = self._gain(self.seen_s, dt_s, self.params.straight_time_constant_s)
        self.bias_rad_s[2] += (sample - self.bias_rad_s[2]) * gain
        self.seen_s += dt_s
        return "used"

    def watch_moving(
        self, rate_z_rad_s: float, odometric_turn_rate_rad_s: float, dt_s: float
    ) -> SampleFate:
        """One z sample while moving and not straight: watched for a bias step only."""
        fate = self._admit(rate_z_rad_s, odometric_turn_rate_rad_s, dt_s, moving=True)
        return fate or "watched"

    def allowance_rad_s(self, odometric_turn_rate_rad_s: float) -> float:
        """How far a z sample may be from the estimate before it is suspect: the gate, plus
        the share of the turn rate that wheel skid can hide from the odometry."""
        p = self.params
        return p.bias_gate_rad_s + p.turn_skid_fraction * abs(odometric_turn_rate_rad_s)
