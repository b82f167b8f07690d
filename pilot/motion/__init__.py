"""The pilot's motion sub-layers: body motion -> wheel coordination -> single wheel motion.

``BodyMotion`` is what every forward controller, avoidance manoeuvre and backup produces;
``WheelCoordinator`` turns it into ``pilot.types.Setpoints`` for Rocky 7.
"""

from pilot.motion.body import BodyMotion
from pilot.motion.coordinator import WheelCoordinator
from pilot.motion.kinematics import (
    curvature_limit_1_m,
    steer_angles_rad,
    wheel_speed_factors,
)
from pilot.motion.wheels import WheelLimits

__all__ = [
    "BodyMotion",
    "WheelCoordinator",
    "WheelLimits",
    "curvature_limit_1_m",
    "steer_angles_rad",
    "wheel_speed_factors",
]
