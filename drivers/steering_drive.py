"""One front steering drive (SD_LF, SD_RF): status in, angle commands out.

Angles are in rad, positive turning the wheel to the left (counter-clockwise seen from
above), as in the DBC and ``pilot.geometry``.
"""

from __future__ import annotations

import math

import can

from drivers.codec import Codec, Frame
from drivers.lifecycle import Lifecycle
from drivers.protocol import DriveState, SteerMode, steer_cmd_name, steer_status_name
from drivers.rover_config import RoverBusConfig
from pilot.types import SteerSample


class SteeringDrive(Lifecycle):
    """Driver of one steering drive node. Not thread-safe; the RoverBus owns it."""

    def __init__(self, node: str, codec: Codec, *, config: RoverBusConfig) -> None:
        super().__init__(node)
        self.node = node
        self._codec = codec
        self._config = config
        self.status_name = steer_status_name(node)
        self.cmd_name = steer_cmd_name(node)
        self._counter = 0
        self.angle_rad = 0.0
        self.rate_rad_s = 0.0
        self.drive_state = DriveState.DISABLED
        self.at_limit = False
        self.saturated_commands = 0
        """Angle commands clipped to ``max_steer_angle_rad``."""

    def on_status(self, frame: Frame) -> None:
        """A STEER_STATUS answer of the current cycle."""
        signals = frame.signals
        self.angle_rad = float(signals["angle"])
        self.rate_rad_s = float(signals["rate"])
        self.drive_state = DriveState(int(signals["state"]))
        self.at_limit = bool(signals["at_limit"])

    @property
    def fault(self) -> bool:
        return self.drive_state in (DriveState.FAULT, DriveState.TIMEOUT)

    def sample(self, *, valid: bool) -> SteerSample:
        return SteerSample(
            angle_rad=self.angle_rad,
            valid=valid,
            enabled=self.drive_state is DriveState.ENABLED,
            fault=self.fault,
        )

    def _command(self, mode: SteerMode, angle_rad: float) -> can.Message:
        msg = self._codec.encode(
            self.cmd_name, {"mode": int(mode), "angle_target": angle_rad}, sequence=self._counter
        )
        self._counter = (self._counter + 1) % 16
        return msg

    def angle_command(self, angle_rad: float) -> can.Message:
        """STEER_CMD in POSITION mode, clipped to the steering limit.

        Raises ``NotActiveError`` unless ACTIVE and ``ValueError`` for a non-finite value.
        """
        self.require_active("steering command")
        if not math.isfinite(angle_rad):
            raise ValueError(f"{self.node}: steering angle {angle_rad} is not finite")
        limit = self._config.max_steer_angle_rad
        if abs(angle_rad) > limit:
            self.saturated_commands += 1
            angle_rad = math.copysign(limit, angle_rad)
        return self._command(SteerMode.POSITION, angle_rad)

    def idle_command(self) -> can.Message:
        """STEER_CMD in IDLE mode, angle 0: drive de-energised (INACTIVE is enough)."""
        self.require_configured("idle command")
        return self._command(SteerMode.IDLE, 0.0)
