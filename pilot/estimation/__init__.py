"""Position estimator (paper §3): encoders for distance, odometry and gyro for heading.

Public API: ``PositionEstimator(geometry, params)`` with ``reset(pose)`` and
``update(*, now_s, dt_s, samples, steer_angles_rad) -> EstimatorOutput``;
``EstimatorParams``; ``ESTIMATOR_EVENTS``. Details and the interpretation of the paper:
``docs/estimator.md``.
"""

from pilot.estimation.estimator import ESTIMATOR_EVENTS, EstimatorOutput, PositionEstimator
from pilot.estimation.params import EstimatorParams, HeadingSource

__all__ = [
    "ESTIMATOR_EVENTS",
    "EstimatorOutput",
    "EstimatorParams",
    "HeadingSource",
    "PositionEstimator",
]
