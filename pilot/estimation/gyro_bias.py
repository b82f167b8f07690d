"""Gyro bias estimation: at rest (wheels still) and while driving straight.

At rest the body does not rotate, so each gyro axis reads its bias plus noise. While
driving straight (both front wheels steered straight, the odometric turn is zero) the body
does not turn about its z axis either, so ``rate_z − odometric turn rate`` is a sample of
the z bias (x and y are not: terrain pitches and rolls the body). Each sample moves the
estimate by ``(sample − bias) · dt / min(t_seen, τ)``: the running mean of everything seen
until ``τ`` seconds of samples have been seen, an exponential average with time constant
``τ`` after that (``τ`` is ``rest_time_constant_s`` or ``straight_time_constant_s``).
Samples further than ``bias_gate_rad_s`` from the estimate are ignored once an estimate
exists.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from pilot.estimation.params import EstimatorParams

BiasSource = Literal["rest", "straight"]


@dataclass(slots=True)
class GyroBiasEstimator:
    """The three gyro biases (body x, y, z; rad/s) and how much evidence backs them."""

    params: EstimatorParams
    bias_rad_s: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    seen_s: float = 0.0
    """Seconds of samples behind the z estimate (0: no estimate yet)."""
    _seen_xy_s: float = 0.0

    def _gain(self, seen_s: float, dt_s: float, time_constant_s: float) -> float:
        return dt_s / min(seen_s + dt_s, time_constant_s)

    def _accepts(self, sample_rad_s: float, axis: int, seen_s: float) -> bool:
        return (
            seen_s == 0.0
            or abs(sample_rad_s - self.bias_rad_s[axis]) <= self.params.bias_gate_rad_s
        )

    def update_at_rest(self, rates_rad_s: tuple[float, float, float], dt_s: float) -> bool:
        """One at-rest sample of all three axes; True if it was used."""
        tau = self.params.rest_time_constant_s
        if not self._accepts(rates_rad_s[2], 2, self.seen_s):
            return False
        gain_z = self._gain(self.seen_s, dt_s, tau)
        gain_xy = self._gain(self._seen_xy_s, dt_s, tau)
        for axis, gain in ((0, gain_xy), (1, gain_xy), (2, gain_z)):
            self.bias_rad_s[axis] += (rates_rad_s[axis] - self.bias_rad_s[axis]) * gain
        self.seen_s += dt_s
        self._seen_xy_s += dt_s
        return True

    def update_straight(
        self, rate_z_rad_s: float, odometric_turn_rate_rad_s: float, dt_s: float
    ) -> bool:
        """One driving-straight sample of the z axis; True if it was used."""
        sample = rate_z_rad_s - odometric_turn_rate_rad_s
        if not self._accepts(sample, 2, self.seen_s):
            return False
        gain = self._gain(self.seen_s, dt_s, self.params.straight_time_constant_s)
        self.bias_rad_s[2] += (sample - self.bias_rad_s[2]) * gain
        self.seen_s += dt_s
        return True
