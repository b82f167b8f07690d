"""Position estimator (paper §3): encoders for distance, odometry and gyro for heading.

Public API: ``PositionEstimator(geometry, params)`` with ``reset(pose)`` and
``update(*, now_s, dt_s, samples, steer_angles_rad) -> EstimatorOutput``;
``EstimatorParams``; its events are ``pilot.events.ESTIMATOR_EVENTS``. Details and the
interpretation of the paper: ``docs/estimator.md``.
"""

from pilot.estimation.estimator import EstimatorOutput, PositionEstimator
from pilot.estimation.params import EstimatorParams, HeadingSource

__all__ = [
    "EstimatorOutput",
    "EstimatorParams",
    "HeadingSource",
    "PositionEstimator",
]
