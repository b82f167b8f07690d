"""Pure models of the IMU's sensors: a three-axis rate gyro and tilt from the accelerometers.

Every random draw comes from the ``numpy.random.Generator`` passed in, so a lockstep run is
repeatable for a given seed. Body frame: x forward, y left, z up.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

Vector3 = tuple[float, float, float]

STANDARD_GRAVITY_M_S2 = 9.80665


def quantise(value: float, lsb: float) -> float:
    """Round ``value`` to the nearest multiple of ``lsb`` (0 leaves it unchanged)."""
    return value if lsb <= 0 else round(value / lsb) * lsb


@dataclass(frozen=True, slots=True)
class GyroParams:
    """Rate gyro error model (per axis, the same on all three).

    - ``noise_density_rad_s_sqrt_hz``: white rate noise (angle random walk) N; a sample
      taken over ``dt_s`` has standard deviation ``N / sqrt(dt_s)``.
    - ``bias_rad_s``: the turn-on bias of x, y, z.
    - ``bias_walk_rad_s_sqrt_s``: bias random walk K; the bias moves by
      ``K · sqrt(dt_s) · n`` each sample, n standard normal.
    - ``lsb_rad_s``: quantisation of the sensor's output; ``range_rad_s``: saturation.
    """

    noise_density_rad_s_sqrt_hz: float
    bias_rad_s: tuple[float, float, float]
    bias_walk_rad_s_sqrt_s: float
    lsb_rad_s: float
    range_rad_s: float

    def sample_std_rad_s(self, dt_s: float) -> float:
        """Standard deviation of the white noise of one sample taken over ``dt_s``."""
        return self.noise_density_rad_s_sqrt_hz / math.sqrt(dt_s)


class GyroModel:
    """Measured rate = true rate + bias (+ random walk, + injected step) + white noise,
    saturated and quantised. (Plain floats, not numpy: three axes are faster so.)"""

    def __init__(self, params: GyroParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng
        self._bias_rad_s: Vector3 = params.bias_rad_s
        self.bias_step_rad_s: Vector3 = (0.0, 0.0, 0.0)
        """Bias added by a fault (the gyro bias step), on top of the modelled bias."""

    @property
    def bias_rad_s(self) -> Vector3:
        """The current total bias (turn-on + random walk + injected step)."""
        b, s = self._bias_rad_s, self.bias_step_rad_s
        return (b[0] + s[0], b[1] + s[1], b[2] + s[2])

    def sample(self, true_rate_rad_s: Sequence[float], dt_s: float) -> Vector3:
        """One measurement of the body rates over a sample period ``dt_s``."""
        p = self.params
        n = self._rng.standard_normal(6).tolist()  # 3 for the bias walk, 3 for the noise
        walk = p.bias_walk_rad_s_sqrt_s * math.sqrt(dt_s)
        b = self._bias_rad_s
        self._bias_rad_s = (b[0] + walk * n[0], b[1] + walk * n[1], b[2] + walk * n[2])
        sigma = p.sample_std_rad_s(dt_s)
        bias = self.bias_rad_s
        limit, lsb = p.range_rad_s, p.lsb_rad_s
        x, y, z = (
            quantise(max(-limit, min(limit, true_rate_rad_s[i] + bias[i] + sigma * n[3 + i])), lsb)
            for i in range(3)
        )
        return x, y, z


@dataclass(frozen=True, slots=True)
class TiltParams:
    """Accelerometer error model for tilt: white noise per axis (m/s²), quantisation,
    and how far |f| may stray from g before the tilt is flagged untrustworthy."""

    accel_noise_m_s2: float
    accel_lsb_m_s2: float
    valid_tolerance_m_s2: float


@dataclass(frozen=True, slots=True)
class TiltReading:
    """Roll (positive right side down) and pitch (positive nose down), rad."""

    roll_rad: float
    pitch_rad: float
    accel_valid: bool


def tilt_from_specific_force(force_m_s2: Sequence[float]) -> tuple[float, float]:
    """Roll and pitch from the specific force an accelerometer measures at rest.

    At rest the accelerometer reads the reaction to gravity, ``f = −g`` in the body
    frame: ``(0, 0, +9.81)`` when level. Nose down (pitch > 0) tilts +x downward, so
    ``f_x < 0``; right side down (roll > 0) tilts +y (left) upward, so ``f_y > 0``.
    """
    fx, fy, fz = force_m_s2
    roll_rad = math.atan2(fy, fz)
    pitch_rad = math.atan2(-fx, math.hypot(fy, fz))
    return roll_rad, pitch_rad


def specific_force_at_rest(roll_rad: float, pitch_rad: float) -> Vector3:
    """The body-frame specific force of a resting IMU at this tilt (inverse of above)."""
    g = STANDARD_GRAVITY_M_S2
    return (
        -g * math.sin(pitch_rad),
        g * math.cos(pitch_rad) * math.sin(roll_rad),
        g * math.cos(pitch_rad) * math.cos(roll_rad),
    )


class TiltSensor:
    """Tilt from gravity: noisy, quantised accelerometer → roll and pitch."""

    def __init__(self, params: TiltParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng

    def sample(self, specific_force_m_s2: Sequence[float]) -> TiltReading:
        """Roll and pitch from one noisy accelerometer sample of ``specific_force_m_s2``."""
        p = self.params
        n = self._rng.standard_normal(3).tolist()
        fx, fy, fz = (
            quantise(specific_force_m_s2[i] + p.accel_noise_m_s2 * n[i], p.accel_lsb_m_s2)
            for i in range(3)
        )
        roll_rad, pitch_rad = tilt_from_specific_force((fx, fy, fz))
        magnitude_m_s2 = math.sqrt(fx * fx + fy * fy + fz * fz)
        valid = abs(magnitude_m_s2 - STANDARD_GRAVITY_M_S2) <= p.valid_tolerance_m_s2
        return TiltReading(roll_rad=roll_rad, pitch_rad=pitch_rad, accel_valid=valid)
