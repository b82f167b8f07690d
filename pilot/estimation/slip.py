"""Wheel slip: when the gyro and the wheels disagree about the yaw for a moment, the
gyro's yaw is the true one.

The residual ``r = rate_z − bias_z − odometric body turn rate``, low-passed, is the
fuzzy set "the wheels slip": from ``slip_rate_low_rad_s`` the gyro's weight is raised,
from ``slip_rate_high_rad_s`` the gyro alone is believed (a floor under its weight).
While an episode runs the gyro's hypothesis (heading, and the position driven along it)
is integrated beside the pose, which keeps the odometry's rule, so a stepped gyro never
turns the rover. An episode that ends in agreement (``slip_agree_rad_s``) within
``slip_max_s`` is slip: the hypothesis replaces the pose. A longer one, or one during
which the bias estimator finds a step, is dropped, and none starts until the two agree
again. ``docs/estimator.md`` §4a has the reasons and the measurements.

Pure logic, time passed in: one ``update`` per cycle.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from pilot.estimation.heading import LowPass
from pilot.estimation.params import EstimatorParams


class SlipState(enum.Enum):
    """Whether the wheels and the gyro agree on the yaw."""

    AGREE = "agree"
    SLIP = "slip"
    """An episode runs: the gyro's hypothesis weights its yaw by ``μ_slip``."""
    PERSISTENT = "persistent"
    """An episode was dropped: no new one until the gyro and the wheels agree."""


class SlipAction(enum.Enum):
    """What the estimator has to do with its two heading hypotheses this cycle."""

    NONE = "none"
    BEGIN = "begin"
    """An episode starts: integrate the gyro's hypothesis beside the pose from here."""
    ACCEPT = "accept"
    """It ended in agreement, in time: the gyro's hypothesis replaces the pose."""
    REVERT = "revert"
    """It lasted too long (a bias step, not slip): the gyro's hypothesis is dropped."""


@dataclass(frozen=True, slots=True)
class SlipVerdict:
    """One cycle's result: the floor under the gyro's weight (0 … 1) and the action."""

    gyro_weight_floor: float
    action: SlipAction


class SlipDetector:
    """Watches the gyro-minus-odometry yaw residual for slip episodes (module docstring)."""

    def __init__(self, params: EstimatorParams) -> None:
        self.params = params
        self._residual = LowPass(params.slip_filter_s)
        self.state = SlipState.AGREE
        self.episode_s = 0.0
        """How long the running episode has lasted (0 outside one)."""

    @property
    def residual_rad_s(self) -> float:
        """The low-passed residual (rad/s, + the gyro turns more to the left)."""
        return self._residual.value

    def membership(self) -> float:
        """μ_slip of the low-passed residual."""
        p = self.params
        excess = abs(self._residual.value) - p.slip_rate_low_rad_s
        return min(1.0, max(0.0, excess / (p.slip_rate_high_rad_s - p.slip_rate_low_rad_s)))

    def reset(self) -> None:
        """Forget the residual and any episode (the estimator was reset)."""
        self._residual.reset()
        self.state = SlipState.AGREE
        self.episode_s = 0.0

    def update(self, residual_rad_s: float, dt_s: float, *, comparable: bool) -> SlipVerdict:
        """Feed this cycle's residual (rad/s). ``comparable`` is False when the two cannot
        be compared (the rover still, the IMU or the odometry unusable, slip off): a
        running episode then ends as if they agreed, the gyro keeping its heading."""
        p = self.params
        if not comparable or p.slip_max_s <= 0.0:
            self._residual.reset()
            return self._end(SlipState.AGREE)
        self._residual.update(residual_rad_s, dt_s)
        mu = self.membership()
        agree = abs(self._residual.value) < p.slip_agree_rad_s
        if self.state is SlipState.AGREE:
            if mu <= 0.0:
                return SlipVerdict(0.0, SlipAction.NONE)
            self.state = SlipState.SLIP
            self.episode_s = dt_s
            return SlipVerdict(mu, SlipAction.BEGIN)
        if self.state is SlipState.PERSISTENT:
            if agree:
                self.state = SlipState.AGREE
            return SlipVerdict(0.0, SlipAction.NONE)
        if agree:
            return self._end(SlipState.AGREE)
        self.episode_s += dt_s
        if self.episode_s > p.slip_max_s:
            return self.revert()
        return SlipVerdict(mu, SlipAction.NONE)

    def revert(self) -> SlipVerdict:
        """End the running episode as a bias change (also when the bias estimator found a
        step during it): its gyro hypothesis is dropped, and no episode starts until the
        wheels and the gyro agree again."""
        self.state = SlipState.PERSISTENT
        self.episode_s = 0.0
        return SlipVerdict(0.0, SlipAction.REVERT)

    def _end(self, state: SlipState) -> SlipVerdict:
        was = self.state
        self.state = state
        self.episode_s = 0.0
        action = SlipAction.ACCEPT if was is SlipState.SLIP else SlipAction.NONE
        return SlipVerdict(0.0, action)
