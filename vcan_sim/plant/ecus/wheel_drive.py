"""An emulated wheel drive (WD_LF … WD_RR): velocity loop, encoder, current, heat, timeout.

More: ``docs/plant.md`` (vcan_sim.plant.ecus.wheel_drive).
"""

from __future__ import annotations

from typing import Protocol

from drivers.codec import Codec, Frame
from drivers.protocol import (
    DriveState,
    EmcyCode,
    NmtCommand,
    WheelMode,
    diag_due,
    wheel_cmd_name,
    wheel_diag_name,
    wheel_status_name,
)
from vcan_sim.plant.ecus.drive_models import (
    CommandWatchdog,
    Encoder,
    ThermalModel,
    VelocityEstimator,
    VelocityLoop,
)
from vcan_sim.plant.ecus.node import REG_COMMUNICATION, REG_GENERIC, REG_TEMPERATURE, EcuNode
from vcan_sim.plant.params import WheelDriveParams

ACCEL_LIMIT_RAD_S2 = 15.0
"""Assumed: the drive's velocity ramp; 0.1 m/s (1.54 rad/s) is reached in ~0.1 s, well
inside one 8 s stereo period, and a 15.7 kg rover does not lurch."""

STATUS_VELOCITY_LIMIT_RAD_S = 10.235
"""WHEEL_STATUS ``velocity`` range (DBC): a faster estimate is reported saturated."""


class WheelActuator(Protocol):
    """The part of the physics model one wheel drive uses (``vcan_sim.plant.rover_model``)."""

    def set_wheel_velocity(
        self, index: int, *, target_rad_s: float, max_torque_nm: float
    ) -> None: ...

    def wheel_state(self, index: int) -> tuple[float, float, float]:
        """(angle rad, velocity rad/s, applied torque N·m) of wheel ``index``."""
        ...


class WheelDrive(EcuNode):
    """One wheel drive node, driving wheel ``index`` (LF LM LR RF RM RR = 0..5)."""

    has_drive = True

    def __init__(
        self,
        name: str,
        *,
        index: int,
        codec: Codec,
        actuator: WheelActuator,
        params: WheelDriveParams,
        encoder_offset_ticks: int = 0,
    ) -> None:
        super().__init__(name, codec)
        self.index = index
        self.params = params
        self._actuator = actuator
        self._command_names = frozenset({wheel_cmd_name(name)})
        self._status_name = wheel_status_name(name)
        self._diag_name = wheel_diag_name(name)
        self._loop = VelocityLoop(
            max_torque_nm=params.max_wheel_torque_nm,
            accel_limit_rad_s2=ACCEL_LIMIT_RAD_S2,
            idle_drag_nm=params.idle_drag_torque_nm,
        )
        self.encoder = Encoder(
            ticks_per_rev=params.ticks_per_wheel_rev, offset_ticks=encoder_offset_ticks
        )
        self._velocity = VelocityEstimator(rad_per_tick=self.encoder.rad_per_tick)
        self.thermal = ThermalModel(
            ambient_c=params.ambient_temperature_c,
            thermal_resistance_k_w=params.thermal_resistance_k_w,
            time_constant_s=params.thermal_time_constant_s,
            winding_resistance_ohm=params.winding_resistance_ohm,
        )
        self._watchdog = CommandWatchdog(timeout_s=params.command_timeout_s)
        self._mode = WheelMode.IDLE
        self._target_rad_s = 0.0
        self._timed_out = False
        self._overheated = False
        self.ticks = self.encoder.sample(0.0)
        self.velocity_rad_s = 0.0
        self.current_a = 0.0
        self._current_limited = False

    # ------------------------------------------------------------------ state

    @property
    def powered(self) -> bool:
        """The power stage is on: enabled by NMT and no latched fault."""
        return self.nmt.drive_enabled and not self._overheated

    @property
    def drive_state(self) -> DriveState:
        if self._overheated:
            return DriveState.FAULT
        if not self.nmt.drive_enabled:
            return DriveState.DISABLED
        return DriveState.TIMEOUT if self._timed_out else DriveState.ENABLED

    def _fault_latched(self) -> bool:
        return self._overheated

    def _reset_application(self) -> None:
        self._mode = WheelMode.IDLE
        self._target_rad_s = 0.0
        self._timed_out = False
        self._watchdog.disarm()
        if self._overheated and self._cool_enough():
            self._overheated = False

    def _cool_enough(self) -> bool:
        return self.thermal.temperature_c < self.params.over_temperature_warning_c

    # ------------------------------------------------------------------ NMT and commands

    def _drive_command_allowed(self, command: NmtCommand) -> bool:
        return command is NmtCommand.DISABLE_DRIVES or not self._overheated or self._cool_enough()

    def _on_drive_power(self, *, enabled: bool, now_s: float) -> None:
        self._mode = WheelMode.IDLE
        self._target_rad_s = 0.0
        if not enabled:
            self._watchdog.disarm()
            return
        self._watchdog.arm(now_s)
        if self._overheated:  # _drive_command_allowed checked that it has cooled
            self._overheated = False
            self._send_emcy(EmcyCode.NO_ERROR, register=0, info=0.0, now_s=now_s)
        if self._timed_out:
            self._timed_out = False
            self._send_emcy(EmcyCode.NO_ERROR, register=0, info=0.0, now_s=now_s)

    def _on_command(self, frame: Frame, now_s: float) -> None:
        signals = frame.signals
        self._mode = WheelMode(int(signals["mode"]))
        limit = self.params.max_wheel_speed_rad_s
        self._target_rad_s = max(-limit, min(limit, float(signals["velocity_target"])))
        if self.nmt.drive_enabled:
            self._watchdog.feed(now_s)
        if self._timed_out:
            self._timed_out = False
            self._send_emcy(EmcyCode.NO_ERROR, register=0, info=0.0, now_s=now_s)

    # ------------------------------------------------------------------ the cycle

    def actuate(self, dt_s: float) -> None:
        mode = WheelMode.HOLD if self._timed_out else self._mode
        actuation = self._loop.update(
            mode=mode, target_rad_s=self._target_rad_s, powered=self.powered, dt_s=dt_s
        )
        self._actuator.set_wheel_velocity(
            self.index, target_rad_s=actuation.target_rad_s, max_torque_nm=actuation.max_torque_nm
        )

    def _after_step(self, now_s: float, dt_s: float) -> None:
        angle_rad, _, torque_nm = self._actuator.wheel_state(self.index)
        self.ticks = self.encoder.sample(angle_rad)
        self.velocity_rad_s = self._velocity.update(self.ticks, dt_s)
        self.current_a = self.params.current_for_wheel_torque_a(torque_nm) if self.powered else 0.0
        self._current_limited = self.powered and self._loop.is_current_limited(torque_nm)
        temperature_c = self.thermal.step(self.current_a, dt_s)
        if not self._overheated and temperature_c >= self.params.over_temperature_c:
            self._overheated = True
            self._send_emcy(
                EmcyCode.OVER_TEMPERATURE,
                register=REG_GENERIC | REG_TEMPERATURE,
                info=temperature_c,
                now_s=now_s,
            )
        if self.powered and not self._timed_out and self._watchdog.expired(now_s):
            self._timed_out = True
            self._send_emcy(
                EmcyCode.COMMAND_TIMEOUT,
                register=REG_GENERIC | REG_COMMUNICATION,
                info=0.0,
                now_s=now_s,
            )

    def _answer_sync(self, sync_counter: int, now_s: float) -> None:
        limit = STATUS_VELOCITY_LIMIT_RAD_S
        self._send_answer(
            self._status_name,
            {
                "position": self.ticks,
                "velocity": max(-limit, min(limit, self.velocity_rad_s)),
                "state": int(self.drive_state),
                "current_limited": int(self._current_limited),
                "overtemp_warning": int(
                    self.thermal.temperature_c >= self.params.over_temperature_warning_c
                ),
            },
            sync_counter=sync_counter,
            now_s=now_s,
        )
        if diag_due(sync_counter):
            self._send_answer(
                self._diag_name,
                {
                    "current": max(-32.768, min(32.767, self.current_a)),
                    "temperature": max(-100.0, min(300.0, self.thermal.temperature_c)),
                    "bus_voltage": self.params.bus_voltage_v,
                    "fault_overcurrent": 0,
                    "fault_overtemp": int(self._overheated),
                    "fault_encoder": 0,
                    "fault_undervoltage": 0,
                    "fault_cmd_timeout": int(self._timed_out),
                },
                sync_counter=sync_counter,
                now_s=now_s,
            )
