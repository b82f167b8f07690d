"""The emulated IMU node: gyro rates and tilt from gravity, sampled at every physics step.

IMU_RATE carries the three gyro rates (body frame x forward, y left, z up, right-handed);
IMU_TILT roll (positive right side down) and pitch (positive nose down) from the
accelerometers, the board temperature and whether the accelerometer can be trusted. Both
answer every SYNC in PRE_OPERATIONAL and OPERATIONAL. The IMU has no power stage: it
refuses ENABLE_DRIVES / DISABLE_DRIVES.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from drivers.codec import Codec
from vcan_sim.plant.ecus.imu_models import (
    STANDARD_GRAVITY_M_S2,
    GyroModel,
    GyroParams,
    TiltParams,
    TiltReading,
    TiltSensor,
)
from vcan_sim.plant.ecus.node import EcuNode
from vcan_sim.plant.params import ImuParams

IMU_RATE = "IMU_RATE"
IMU_TILT = "IMU_TILT"

ACCEL_VALID_TOLERANCE_M_S2 = 2.0
"""Assumed: the tilt is flagged untrustworthy when |f| strays more than 0.2 g from g
(the rover is bumping or accelerating hard)."""


class InertialTruth(Protocol):
    """What the IMU reads from the physics model (``vcan_sim.plant.rover_model``)."""

    def body_rates_rad_s(self) -> tuple[float, float, float]:
        """True angular rates of the body, body frame (x forward, y left, z up)."""
        ...

    def gravity_in_body(self) -> tuple[float, float, float]:
        """The gravity vector in the body frame ((0, 0, −9.81) when level)."""
        ...


def gyro_params(params: ImuParams) -> GyroParams:
    """The gyro error model from the plant's parameter file (same bias on every axis)."""
    bias = params.gyro_bias_rad_s
    return GyroParams(
        noise_density_rad_s_sqrt_hz=params.gyro_noise_density_rad_s_sqrt_hz,
        bias_rad_s=(bias, bias, bias),
        bias_walk_rad_s_sqrt_s=params.gyro_bias_random_walk_rad_s_sqrt_s,
        lsb_rad_s=params.gyro_quantum_rad_s,
        range_rad_s=params.gyro_range_rad_s,
    )


def tilt_params(params: ImuParams) -> TiltParams:
    """Accelerometer noise that gives ``tilt_noise_rad`` of tilt noise (σ_a = σ_θ · g)."""
    return TiltParams(
        accel_noise_m_s2=params.tilt_noise_rad * STANDARD_GRAVITY_M_S2,
        accel_lsb_m_s2=0.0,
        valid_tolerance_m_s2=ACCEL_VALID_TOLERANCE_M_S2,
    )


class Imu(EcuNode):
    """The IMU node (node id 9)."""

    def __init__(
        self,
        name: str,
        *,
        codec: Codec,
        truth: InertialTruth,
        params: ImuParams,
        rng: np.random.Generator,
    ) -> None:
        super().__init__(name, codec)
        self.params = params
        self._truth = truth
        self.gyro = GyroModel(gyro_params(params), rng)
        self._tilt = TiltSensor(tilt_params(params), rng)
        self.rates_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.tilt = TiltReading(roll_rad=0.0, pitch_rad=0.0, accel_valid=False)

    def _after_step(self, now_s: float, dt_s: float) -> None:
        if dt_s <= 0:
            return
        self.rates_rad_s = self.gyro.sample(self._truth.body_rates_rad_s(), dt_s)
        gx, gy, gz = self._truth.gravity_in_body()
        self.tilt = self._tilt.sample((-gx, -gy, -gz))  # specific force at rest: −g

    def _answer_sync(self, sync_counter: int, now_s: float) -> None:
        x, y, z = self.rates_rad_s
        self._send_answer(
            IMU_RATE,
            {"rate_x": x, "rate_y": y, "rate_z": z},
            sync_counter=sync_counter,
            now_s=now_s,
        )
        self._send_answer(
            IMU_TILT,
            {
                "roll": max(-3.1416, min(3.1416, self.tilt.roll_rad)),
                "pitch": max(-1.5708, min(1.5708, self.tilt.pitch_rad)),
                "temperature": self.params.temperature_c,
                "accel_valid": int(self.tilt.accel_valid),
            },
            sync_counter=sync_counter,
            now_s=now_s,
        )
