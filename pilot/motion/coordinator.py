"""Wheel coordination: a body motion becomes six wheel velocities and two steering angles.

Each cycle the coordinator moves the motion it applies from last cycle's toward the
commanded one as far as the actuator limits allow, then converts it with the Rocky 7
kinematics (``pilot.motion.kinematics``). Limiting the *body* motion rather than each
wheel keeps every output consistent with one centre of rotation, also while the
steering is still turning:

1. clip the commanded curvature to what the steering limit allows;
2. restrict it to the curvatures both front wheels reach within their steering rate;
3. at that curvature, take the speeds for which every wheel stays within its velocity
   limit and its acceleration limit; if none exists (the curvature step changes the
   wheels' speed ratios faster than they may accelerate), shorten the curvature step
   (bisection; the previous curvature is always feasible);
4. clamp the commanded speed into those speeds (negative speed: reversing);
5. pass each actuator through the single-wheel limits (``pilot.motion.wheels``) as a
   last guard.

With the drives disabled the output is zero wheel velocity with the steering held where
it is; the applied speed restarts from zero when the drives are enabled again.
"""

from __future__ import annotations

import math

from pilot.geometry import ROCKY7, RoverGeometry
from pilot.motion.body import BodyMotion
from pilot.motion.kinematics import (
    check_geometry,
    curvature_for_steer_angle,
    curvature_limit_1_m,
    steer_angles_rad,
    wheel_speed_factors,
)
from pilot.motion.wheels import WheelLimits, limit_steer_angle, limit_wheel_velocity
from pilot.types import Setpoints

_BISECTION_STEPS = 40
_TOLERANCE = 1e-12


class WheelCoordinator:
    """Body motion -> wheel coordination -> single wheel motion -> ``Setpoints``.

    Starts at rest with the steering straight. Not thread-safe; one instance per rover.
    """

    def __init__(self, geometry: RoverGeometry = ROCKY7, limits: WheelLimits | None = None) -> None:
        check_geometry(geometry)
        self._geometry = geometry
        self._limits = limits if limits is not None else WheelLimits()
        self._curvature_limit = curvature_limit_1_m(geometry)
        self.reset()

    def reset(self) -> None:
        """Back to rest with the steering straight (e.g. after the drives were re-homed)."""
        self._speed_m_s = 0.0
        self._curvature_1_m = 0.0
        self._wheels: tuple[float, ...] = (0.0,) * 6
        self._steers: tuple[float, float] = (0.0, 0.0)

    @property
    def geometry(self) -> RoverGeometry:
        return self._geometry

    @property
    def limits(self) -> WheelLimits:
        return self._limits

    @property
    def curvature_limit_1_m(self) -> float:
        """Largest |curvature| the steering limit allows (1/m)."""
        return self._curvature_limit

    @property
    def applied(self) -> BodyMotion:
        """The body motion the last setpoints realise (after clipping and rate limits)."""
        return BodyMotion(self._speed_m_s, self._curvature_1_m)

    def setpoints(self, motion: BodyMotion, *, dt_s: float, drive_enabled: bool) -> Setpoints:
        """Setpoints for this cycle, ``dt_s`` after the previous call."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be positive and finite, got {dt_s}")
        if not drive_enabled:
            self._speed_m_s = 0.0
            self._wheels = (0.0,) * 6
            return Setpoints(self._wheels, self._steers, drive_enabled=False)

        limit = self._curvature_limit
        wanted = min(max(motion.curvature_1_m, -limit), limit)
        lo, hi = self._curvature_window(dt_s)
        curvature = min(max(wanted, lo), hi)
        window = self._speed_window(curvature, dt_s)
        if window is None:
            curvature, window = self._feasible_step(curvature, dt_s)
        speed = min(max(motion.speed_m_s, window[0]), window[1])

        factors = wheel_speed_factors(self._geometry, curvature)
        radius = self._geometry.wheel_radius_m
        wheels = tuple(
            limit_wheel_velocity(speed * f / radius, prev, limits=self._limits, dt_s=dt_s)
            for f, prev in zip(factors, self._wheels, strict=True)
        )
        steers_ideal = steer_angles_rad(self._geometry, curvature)
        steers = (
            self._limit_steer(steers_ideal[0], self._steers[0], dt_s),
            self._limit_steer(steers_ideal[1], self._steers[1], dt_s),
        )
        self._speed_m_s = speed
        self._curvature_1_m = curvature
        self._wheels = wheels
        self._steers = steers
        return Setpoints(wheels, steers, drive_enabled=True)

    def _limit_steer(self, target: float, previous: float, dt_s: float) -> float:
        return limit_steer_angle(
            target,
            previous,
            limit_rad=self._geometry.steer_limit_rad,
            max_rate_rad_s=self._limits.max_steer_rate_rad_s,
            dt_s=dt_s,
        )

    def _curvature_window(self, dt_s: float) -> tuple[float, float]:
        """Curvatures both front wheels reach from their last angles within ``dt_s``."""
        lo, hi = -self._curvature_limit, self._curvature_limit
        step = self._limits.max_steer_rate_rad_s * dt_s
        top = self._geometry.steer_limit_rad  # < pi/2: tan stays monotonic
        for index, previous in enumerate(self._steers):
            lowest, highest = max(previous - step, -top), min(previous + step, top)
            lo = max(lo, curvature_for_steer_angle(self._geometry, index, lowest))
            hi = min(hi, curvature_for_steer_angle(self._geometry, index, highest))
        # The last curvature is always reachable; keep it inside despite rounding.
        return min(lo, self._curvature_1_m), max(hi, self._curvature_1_m)

    def _speed_window(self, curvature: float, dt_s: float) -> tuple[float, float] | None:
        """Body speeds keeping every wheel within its velocity and acceleration limits."""
        radius = self._geometry.wheel_radius_m
        top = self._limits.max_wheel_speed_rad_s
        step = self._limits.max_wheel_accel_rad_s2 * dt_s
        lo, hi = -math.inf, math.inf
        for factor, previous in zip(
            wheel_speed_factors(self._geometry, curvature), self._wheels, strict=True
        ):
            scale = radius / factor
            lo = max(lo, -top * scale, (previous - step) * scale)
            hi = min(hi, top * scale, (previous + step) * scale)
        if lo > hi + _TOLERANCE:
            return None
        return (lo, hi) if lo <= hi else (hi, hi)

    def _feasible_step(self, target: float, dt_s: float) -> tuple[float, tuple[float, float]]:
        """The curvature nearest ``target`` toward the last one that has a speed window."""
        start = self._curvature_1_m
        good, bad = 0.0, 1.0
        for _ in range(_BISECTION_STEPS):
            mid = 0.5 * (good + bad)
            if self._speed_window(start + mid * (target - start), dt_s) is None:
                bad = mid
            else:
                good = mid
        curvature = start + good * (target - start)
        window = self._speed_window(curvature, dt_s)
        if window is None:  # only by rounding: hold the last speed
            window = (self._speed_m_s, self._speed_m_s)
        return curvature, window
