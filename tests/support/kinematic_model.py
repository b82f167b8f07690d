"""A kinematic Rocky 7 for closed-loop tests of the forward controllers.

The model takes the wheel setpoints as achieved (the coordinator already applies the
actuators' rate limits) and moves the body as the non-steered middle and rear wheels
dictate: their mean rim speed on each side gives the speed of the reference point
``(pivot_x_m, 0)`` and their difference the yaw rate. The pose is integrated exactly
along the arc. It is a fake plant, honest to the kinematic contract of
``pilot.motion.kinematics`` (no slip, no dynamics): enough to check geometry and
convergence of the controllers, not their robustness to terrain.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from pilot.forward import ForwardController
from pilot.geometry import ROCKY7, RoverGeometry
from pilot.motion import BodyMotion, WheelCoordinator
from pilot.types import Pose2D, Setpoints

_UNSTEERED_LEFT = (1, 2)
_UNSTEERED_RIGHT = (4, 5)


class KinematicRover:
    """Integrates the body pose (body origin, world frame) from wheel setpoints."""

    def __init__(self, pose: Pose2D, geometry: RoverGeometry = ROCKY7) -> None:
        self.geometry = geometry
        self.pose = pose

    def body_rates(self, setpoints: Setpoints) -> tuple[float, float]:
        """(reference-point speed m/s, yaw rate rad/s) the setpoints produce."""
        if not setpoints.drive_enabled:
            return 0.0, 0.0
        r = self.geometry.wheel_radius_m
        w = setpoints.wheel_velocity_rad_s
        left = r * sum(w[i] for i in _UNSTEERED_LEFT) / len(_UNSTEERED_LEFT)
        right = r * sum(w[i] for i in _UNSTEERED_RIGHT) / len(_UNSTEERED_RIGHT)
        return 0.5 * (left + right), (right - left) / self.geometry.track_m

    def step(self, setpoints: Setpoints, dt_s: float) -> Pose2D:
        """Advance by ``dt_s`` under ``setpoints``; returns the new pose."""
        speed, yaw_rate = self.body_rates(setpoints)
        p = self.pose
        ox = self.geometry.pivot_x_m
        c, s = math.cos(p.heading_rad), math.sin(p.heading_rad)
        rx, ry = p.x_m + ox * c, p.y_m + ox * s  # reference point in the world
        dh = yaw_rate * dt_s
        if abs(dh) < 1e-12:
            rx += speed * dt_s * c
            ry += speed * dt_s * s
        else:
            radius = speed / yaw_rate
            heading = p.heading_rad + dh
            rx += radius * (math.sin(heading) - s)
            ry -= radius * (math.cos(heading) - c)
        heading = p.heading_rad + dh
        c, s = math.cos(heading), math.sin(heading)
        self.pose = Pose2D(rx - ox * c, ry - ox * s, heading)
        return self.pose


@dataclass(frozen=True, slots=True)
class Sample:
    """One cycle of a closed-loop run: time, pose, the motion actually applied."""

    time_s: float
    pose: Pose2D
    applied: BodyMotion


def drive(
    controller: ForwardController,
    start: Pose2D,
    *,
    duration_s: float,
    dt_s: float = 0.02,
    until: Callable[[Pose2D], bool] | None = None,
    geometry: RoverGeometry = ROCKY7,
) -> list[Sample]:
    """Run controller -> wheel coordinator -> kinematic rover at 1/dt_s Hz.

    Stops after ``duration_s`` of simulated time or when ``until(pose)`` holds (the
    test's own final-condition detector); returns every cycle.
    """
    rover = KinematicRover(start, geometry)
    coordinator = WheelCoordinator(geometry)
    samples = []
    for k in range(round(duration_s / dt_s)):
        if until is not None and until(rover.pose):
            break
        setpoints = coordinator.setpoints(
            controller.command(rover.pose), dt_s=dt_s, drive_enabled=True
        )
        samples.append(Sample(k * dt_s, rover.pose, coordinator.applied))
        rover.step(setpoints, dt_s)
    return samples
