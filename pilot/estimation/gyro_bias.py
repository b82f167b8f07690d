"""Gyro bias estimation: at rest (wheels still) and while driving straight.

At rest the body does not rotate, so each gyro axis reads its bias plus noise. While
driving straight (both front wheels steered straight, the odometric turn is zero) the body
does not turn about its z axis either, so ``rate_z − odometric turn rate`` is a sample of
the z bias (x and y are not: terrain pitches and rolls the body). Each sample moves the
estimate by ``(sample − bias) · dt / min(t_seen, τ)``: the running mean of everything seen
until ``τ`` seconds of samples have been seen, an exponential average with time constant
``τ`` after that (``τ`` is ``rest_time_constant_s`` or ``straight_time_constant_s``).
Samples further than ``bias_gate_rad_s`` from the estimate are ignored once an estimate
exists (something turns the rover that the wheels do not see), unless every sample has been
outside the gate for ``bias_reacquire_s``: then the gyro's bias has stepped (a fault the
plant can inject), and the estimate starts again from the current sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from pilot.estimation.params import EstimatorParams

BiasSource = Literal["rest", "straight"]
SampleFate = Literal["used", "ignored", "reacquired"]
"""What became of a bias sample: averaged in, ignored by the gate, or (after
``bias_reacquire_s`` of samples all outside the gate) taken as a fresh start."""


@dataclass(slots=True)
class GyroBiasEstimator:
    """The three gyro biases (body x, y, z; rad/s) and how much evidence backs them."""

    params: EstimatorParams
    bias_rad_s: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    seen_s: float = 0.0
    """Seconds of samples behind the z estimate (0: no estimate yet)."""
    _seen_xy_s: float = 0.0
    _gated_s: float = 0.0
    """Seconds of consecutive samples the gate has refused."""

    def _gain(self, seen_s: float, dt_s: float, time_constant_s: float) -> float:
        return dt_s / min(seen_s + dt_s, time_constant_s)

    def _admit(self, sample_rad_s: float, dt_s: float, *, xy_too: bool) -> SampleFate | None:
        """Gate a z sample: None to use it as usual, else what happened to it."""
        if (
            self.seen_s == 0.0
            or abs(sample_rad_s - self.bias_rad_s[2]) <= self.params.bias_gate_rad_s
        ):
            self._gated_s = 0.0
            return None
        self._gated_s += dt_s
        if self._gated_s < self.params.bias_reacquire_s:
            return "ignored"
        # The gyro has disagreed with the estimate for too long to be a disturbance: its
        # bias has stepped. Start again from this sample.
        self._gated_s = 0.0
        self.seen_s = 0.0
        if xy_too:
            self._seen_xy_s = 0.0
        return "reacquired"

    def update_at_rest(self, rates_rad_s: tuple[float, float, float], dt_s: float) -> SampleFate:
        """One at-rest sample of all three axes."""
        fate = self._admit(rates_rad_s[2], dt_s, xy_too=True)
        if fate == "ignored":
            return fate
        tau = self.params.rest_time_constant_s
        gain_z = self._gain(self.seen_s, dt_s, tau)
        gain_xy = self._gain(self._seen_xy_s, dt_s, tau)
        for axis, gain in ((0, gain_xy), (1, gain_xy), (2, gain_z)):
            self.bias_rad_s[axis] += (rates_rad_s[axis] - self.bias_rad_s[axis]) * gain
        self.seen_s += dt_s
        self._seen_xy_s += dt_s
        return fate or "used"

    def update_straight(
        self, rate_z_rad_s: float, odometric_turn_rate_rad_s: float, dt_s: float
    ) -> SampleFate:
        """One driving-straight sample of the z axis."""
        sample = rate_z_rad_s - odometric_turn_rate_rad_s
        fate = self._admit(sample, dt_s, xy_too=False)
        if fate == "ignored":
            return fate
        gain = self._gain(self.seen_s, dt_s, self.params.straight_time_constant_s)
        self.bias_rad_s[2] += (sample - self.bias_rad_s[2]) * gain
        self.seen_s += dt_s
        return fate or "used"
