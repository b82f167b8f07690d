"""An emulated front steering drive (SD_LF, SD_RF): a position loop with a rate limit.

More: ``docs/plant.md`` (vcan_sim.plant.ecus.steering_drive).
"""

from __future__ import annotations

from typing import Protocol

from drivers.codec import Codec, Frame
from drivers.protocol import DriveState, EmcyCode, SteerMode, steer_cmd_name, steer_status_name
from vcan_sim.plant.ecus.drive_models import CommandWatchdog
from vcan_sim.plant.ecus.node import REG_COMMUNICATION, REG_GENERIC, EcuNode
from vcan_sim.plant.params import SteerDriveParams

JAM_TORQUE_NM = 1000.0
"""A jam holds the steering joint with this torque: far above anything the drive or the
ground can apply, so the wheel does not turn."""

AT_LIMIT_MARGIN_RAD = 0.01
"""``at_limit`` is set within this of a steering stop."""


class SteerActuator(Protocol):
    """The part of the physics model a steering drive uses (``vcan_sim.plant.rover_model``)."""

    def set_steer_position(
        self, index: int, *, target_rad: float, max_torque_nm: float
    ) -> None: ...

    def steer_state(self, index: int) -> tuple[float, float]:
        """(angle rad, rate rad/s) of steering joint ``index``, positive to the left."""
        ...


class SteeringDrive(EcuNode):
    """One steering drive node, turning front wheel ``index`` (LF, RF = 0, 1)."""

    has_drive = True

    def __init__(
        self,
        name: str,
        *,
        index: int,
        codec: Codec,
        actuator: SteerActuator,
        params: SteerDriveParams,
        steer_limit_rad: float,
    ) -> None:
        super().__init__(name, codec)
        self.index = index
        self.params = params
        self._actuator = actuator
        self._limit_rad = steer_limit_rad
        self._command_names = frozenset({steer_cmd_name(name)})
        self._status_name = steer_status_name(name)
        self._watchdog = CommandWatchdog(timeout_s=params.command_timeout_s)
        self._mode = SteerMode.IDLE
        self._target_rad = 0.0
        self._setpoint_rad = 0.0
        self._timed_out = False
        self.angle_rad = 0.0
        self.rate_rad_s = 0.0
        self.jammed_at_rad: float | None = None
        """Fault injection: the angle the steering is mechanically jammed at."""

    @property
    def drive_state(self) -> DriveState:
        if not self.nmt.drive_enabled:
            return DriveState.DISABLED
        return DriveState.TIMEOUT if self._timed_out else DriveState.ENABLED

    def jam(self) -> None:
        """Jam the steering at its current angle (fault injection)."""
        if self.jammed_at_rad is None:
            self.jammed_at_rad = self.angle_rad

    def unjam(self) -> None:
        self.jammed_at_rad = None

    def _reset_application(self) -> None:
        self._mode = SteerMode.IDLE
        self._timed_out = False
        self._watchdog.disarm()

    def _on_drive_power(self, *, enabled: bool, now_s: float) -> None:
        self._mode = SteerMode.IDLE
        self._setpoint_rad = self.angle_rad
        self._target_rad = self.angle_rad
        if enabled:
            self._watchdog.arm(now_s)
        else:
            self._watchdog.disarm()
        if self._timed_out:
            self._timed_out = False
            self._send_emcy(EmcyCode.NO_ERROR, register=0, info=0.0, now_s=now_s)

    def _on_command(self, frame: Frame, now_s: float) -> None:
        signals = frame.signals
        self._mode = SteerMode(int(signals["mode"]))
        target = float(signals["angle_target"])
        self._target_rad = max(-self._limit_rad, min(self._limit_rad, target))
        if self.nmt.drive_enabled:
            self._watchdog.feed(now_s)
        if self._timed_out:
            self._timed_out = False
            self._send_emcy(EmcyCode.NO_ERROR, register=0, info=0.0, now_s=now_s)

    def actuate(self, dt_s: float) -> None:
        if self.jammed_at_rad is not None:
            self._actuator.set_steer_position(
                self.index, target_rad=self.jammed_at_rad, max_torque_nm=JAM_TORQUE_NM
            )
            return
        if not self.nmt.drive_enabled or self._mode is SteerMode.IDLE:
            self._setpoint_rad = self.angle_rad
            self._actuator.set_steer_position(
                self.index, target_rad=self.angle_rad, max_torque_nm=0.0
            )
            return
        if not self._timed_out:
            step = self.params.max_rate_rad_s * dt_s
            delta = max(-step, min(step, self._target_rad - self._setpoint_rad))
            self._setpoint_rad += delta
        self._actuator.set_steer_position(
            self.index, target_rad=self._setpoint_rad, max_torque_nm=self.params.max_torque_nm
        )

    def _after_step(self, now_s: float, dt_s: float) -> None:
        self.angle_rad, self.rate_rad_s = self._actuator.steer_state(self.index)
        if self.nmt.drive_enabled and not self._timed_out and self._watchdog.expired(now_s):
            self._timed_out = True
            self._send_emcy(
                EmcyCode.COMMAND_TIMEOUT,
                register=REG_GENERIC | REG_COMMUNICATION,
                info=0.0,
                now_s=now_s,
            )

    def _answer_sync(self, sync_counter: int, now_s: float) -> None:
        at_limit = abs(self.angle_rad) >= self._limit_rad - AT_LIMIT_MARGIN_RAD
        self._send_answer(
            self._status_name,
            {
                "angle": max(-3.2768, min(3.2767, self.angle_rad)),
                "rate": max(-32.768, min(32.767, self.rate_rad_s)),
                "state": int(self.drive_state),
                "at_limit": int(at_limit),
            },
            sync_counter=sync_counter,
            now_s=now_s,
        )
