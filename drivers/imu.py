"""The IMU: gyro rates (IMU_RATE) and tilt from gravity (IMU_TILT), sampled at SYNC.

Body frame x forward, y left, z up; rates right-handed (rad/s). Roll positive right side
down, pitch positive nose down (rad). While IMU_TILT says ``accel_valid`` = 0 (the
accelerometer saturates) the tilt keeps its last trustworthy value and ``tilt_valid`` is
False.
"""

from __future__ import annotations

from drivers.codec import Frame
from drivers.lifecycle import Lifecycle
from pilot.types import ImuSample


class Imu(Lifecycle):
    """Driver of the IMU node (read only: it takes no commands)."""

    RATE_NAME = "IMU_RATE"
    TILT_NAME = "IMU_TILT"

    def __init__(self, node: str = "IMU") -> None:
        super().__init__(node)
        self.node = node
        self.rate_x_rad_s = 0.0
        self.rate_y_rad_s = 0.0
        self.rate_z_rad_s = 0.0
        self.roll_rad = 0.0
        self.pitch_rad = 0.0
        self.temperature_c: float | None = None
        self.tilt_valid = False
        self.ever_answered = False

    def on_rate(self, frame: Frame) -> None:
        signals = frame.signals
        self.rate_x_rad_s = float(signals["rate_x"])
        self.rate_y_rad_s = float(signals["rate_y"])
        self.rate_z_rad_s = float(signals["rate_z"])
        self.ever_answered = True

    def on_tilt(self, frame: Frame) -> None:
        signals = frame.signals
        self.temperature_c = float(signals["temperature"])
        self.tilt_valid = bool(signals["accel_valid"])
        if self.tilt_valid:
            self.roll_rad = float(signals["roll"])
            self.pitch_rad = float(signals["pitch"])
        self.ever_answered = True

    def sample(self, *, valid: bool) -> ImuSample | None:
        """The cycle's sample; None until the IMU has answered once."""
        if not self.ever_answered:
            return None
        return ImuSample(
            rate_x_rad_s=self.rate_x_rad_s,
            rate_y_rad_s=self.rate_y_rad_s,
            rate_z_rad_s=self.rate_z_rad_s,
            roll_rad=self.roll_rad,
            pitch_rad=self.pitch_rad,
            valid=valid,
            tilt_valid=self.tilt_valid,
        )
