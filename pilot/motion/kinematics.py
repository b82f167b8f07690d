"""Rocky 7 wheel-coordination kinematics: one centre of rotation on ``x = pivot_x_m``.

Body frame: x forward, y left (``pilot.geometry``). For a body motion of speed ``v`` and
curvature ``k`` (``pilot.motion.body``) the centre of rotation is ``C = (p, 1/k)`` with
``p = geometry.pivot_x_m`` and the yaw rate is ``w = v k``. A wheel at ``(x_i, y_i)``
then moves with the rigid-body velocity

    v_x,i = v (1 - k y_i)        v_y,i = v k (x_i - p)

- front wheels (steered, LF and RF): steering angle ``d_i = atan2(k (x_i - p), 1 - k y_i)``
  (positive to the left), wheel speed ``v sqrt((1 - k y_i)^2 + (k (x_i - p))^2) / r``;
- middle and rear wheels (not steered): wheel speed ``v (1 - k y_i) / r``; their lateral
  velocity ``v k (x_i - p)`` is scrub that the rocker-bogie cannot avoid (small: the
  centre line lies between them).

All of this holds while ``1 - k y_i > 0`` for every wheel, i.e. the centre of rotation
stays outside the track; the steering limit ensures it (``curvature_limit_1_m``).
Inverting the inner front wheel's angle at the limit ``L`` gives the largest curvature

    k_max = tan L / ((x_f - p) + (track / 2) tan L).
"""

from __future__ import annotations

import math

from pilot.geometry import RoverGeometry

FRONT_WHEELS: tuple[int, int] = (0, 3)
"""Wheel indices (LF, RF) of the steered wheels, in steering order."""


def check_geometry(geometry: RoverGeometry) -> None:
    """Raise ValueError when ``geometry`` cannot be coordinated by these equations."""
    front_x = geometry.wheel_x_m[0]
    if not front_x > geometry.pivot_x_m:
        raise ValueError("the front axle must lie ahead of the pivot line")
    if not geometry.track_m > 0.0 or not geometry.wheel_radius_m > 0.0:
        raise ValueError("track and wheel radius must be positive")
    if not 0.0 < geometry.steer_limit_rad < math.pi / 2.0:
        raise ValueError("the steering limit must lie in (0, pi/2) rad")


def front_lever_m(geometry: RoverGeometry) -> float:
    """Longitudinal distance from the pivot line to the front axle (m)."""
    return geometry.wheel_x_m[0] - geometry.pivot_x_m


def curvature_limit_1_m(geometry: RoverGeometry) -> float:
    """Largest |curvature| (1/m) the steering limit allows (inner front wheel at the limit)."""
    tan_limit = math.tan(geometry.steer_limit_rad)
    return tan_limit / (front_lever_m(geometry) + 0.5 * geometry.track_m * tan_limit)


def steer_angles_rad(geometry: RoverGeometry, curvature_1_m: float) -> tuple[float, float]:
    """Front steering angles (LF, RF; rad, positive left) that point at the centre of rotation."""
    lever = front_lever_m(geometry)
    half = 0.5 * geometry.track_m
    k = curvature_1_m
    return (math.atan2(k * lever, 1.0 - k * half), math.atan2(k * lever, 1.0 + k * half))


def wheel_speed_factors(geometry: RoverGeometry, curvature_1_m: float) -> tuple[float, ...]:
    """Per wheel (LF..RR), the ratio of the wheel's rim speed to the body speed ``v``.

    The wheel angular velocity is ``v * factor / wheel_radius_m``; every factor is
    positive within the curvature limit.
    """
    k = curvature_1_m
    factors = []
    for i in range(6):
        x, y = geometry.wheel_position_m(i)
        along = 1.0 - k * y
        if i in FRONT_WHEELS:
            factors.append(math.hypot(along, k * (x - geometry.pivot_x_m)))
        else:
            factors.append(along)
    return tuple(factors)


def curvature_for_steer_angle(geometry: RoverGeometry, steer_index: int, angle_rad: float) -> float:
    """The curvature at which front wheel ``steer_index`` (0 LF, 1 RF) has ``angle_rad``.

    The angle of each front wheel grows monotonically with the curvature; an angle the
    wheel never reaches (beyond the outer wheel's asymptote) gives -inf or +inf.
    """
    y = 0.5 * geometry.track_m if steer_index == 0 else -0.5 * geometry.track_m
    t = math.tan(angle_rad)
    denominator = front_lever_m(geometry) + y * t
    if denominator <= 0.0:
        return -math.inf if angle_rad < 0.0 else math.inf
    return t / denominator
