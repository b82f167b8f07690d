"""The emulated CiA 402 wheel and steering drives: ``Cia402Ecu`` (the CANopen node, the
402 state machine, the heartbeat consumer) with the joint of the physics model it turns.

More: ``docs/plant.md`` (vcan_sim.plant.ecus.cia402_drive).
"""

from __future__ import annotations

import math
from pathlib import Path

from drivers.cia402 import objects as co
from drivers.cia402.objects import Mode
from drivers.cia402.state_machine import State
from vcan_sim.plant.ecus.cia402_ecu import EMCY_OVER_TEMPERATURE, REG_TEMPERATURE, Cia402Ecu
from vcan_sim.plant.ecus.drive_models import Encoder, ThermalModel, VelocityEstimator
from vcan_sim.plant.ecus.steering_drive import JAM_TORQUE_NM, SteerActuator
from vcan_sim.plant.ecus.wheel_drive import WheelActuator
from vcan_sim.plant.params import SteerDriveParams, WheelDriveParams


def _factor(ecu: Cia402Ecu) -> float:
    """Position units per joint revolution from the drive's own factor group."""
    increments = ecu.value(co.POSITION_ENCODER_RESOLUTION, 1) / ecu.value(
        co.POSITION_ENCODER_RESOLUTION, 2
    )
    gear = ecu.value(co.GEAR_RATIO, 1) / ecu.value(co.GEAR_RATIO, 2)
    return float(increments * gear)


class Cia402WheelDrive(Cia402Ecu):
    """A wheel drive (profile / cyclic synchronous velocity) on wheel ``index``."""

    def __init__(
        self,
        name: str,
        *,
        node_id: int,
        eds: Path,
        index: int,
        actuator: WheelActuator,
        params: WheelDriveParams,
        encoder_offset_ticks: int = 0,
    ) -> None:
        super().__init__(
            name,
            node_id=node_id,
            eds=eds,
            supported=(Mode.PROFILE_VELOCITY, Mode.CYCLIC_SYNCHRONOUS_VELOCITY),
        )
        self.index = index
        self.params = params
        self._actuator = actuator
        units_per_rev = _factor(self)
        if round(units_per_rev) != params.ticks_per_wheel_rev:
            raise ValueError(
                f"{eds.name}: factor group gives {units_per_rev:g} increments per wheel turn, "
                f"the plant's wheel drive {params.ticks_per_wheel_rev}"
            )
        self._units_per_rad = units_per_rev / (2.0 * math.pi)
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
        self._setpoint_rad_s = 0.0
        self.ticks = self.encoder.sample(0.0)
        self.velocity_rad_s = 0.0
        self.current_a = 0.0
        self._overheated = False

    def _rad(self, units: float) -> float:
        return units / self._units_per_rad

    def _process_value(self, index: int) -> int | None:
        if index == co.POSITION_ACTUAL:
            ticks = self.ticks
            return ticks - (1 << 32) if ticks >= 1 << 31 else ticks
        if index == co.VELOCITY_ACTUAL:
            return round(self.velocity_rad_s * self._units_per_rad)
        if index == co.CURRENT_ACTUAL:
            rated_ma = float(self.value(co.MOTOR_RATED_CURRENT)) or 1.0
            return max(-32768, min(32767, round(self.current_a * 1e6 / rated_ma)))
        if index == co.WINDING_TEMPERATURE:
            return max(-32768, min(32767, round(self.thermal.temperature_c * 10.0)))
        if index == co.DC_LINK_VOLTAGE:
            return round(self.params.bus_voltage_v * 1000.0)
        return super()._process_value(index)

    def _mode_status(self) -> int:
        at_target = abs(self._target_rad_s() - self.velocity_rad_s) < 0.05
        return co.SW_TARGET_REACHED if at_target else 0

    def _target_rad_s(self) -> float:
        limit = self._rad(float(self.value(co.MAX_PROFILE_VELOCITY)))
        limit = min(limit, self.params.max_wheel_speed_rad_s)
        return max(-limit, min(limit, self._rad(float(self.value(co.TARGET_VELOCITY)))))

    def _reset_application(self) -> None:
        self._setpoint_rad_s = 0.0
        if self._overheated and self._cool_enough():
            self._overheated = False

    def _cool_enough(self) -> bool:
        return self.thermal.temperature_c < self.params.over_temperature_warning_c

    def _fault_cleared(self) -> bool:
        return not self._overheated or self._cool_enough()

    def _on_transition(self, before: State) -> None:
        if before is State.FAULT:
            self._overheated = False
        if self.state402 is State.OPERATION_ENABLED and before is not State.QUICK_STOP_ACTIVE:
            self._setpoint_rad_s = self.velocity_rad_s

    def _drive_joint(self, dt_s: float) -> None:
        state = self.state402
        max_torque = self.params.max_wheel_torque_nm
        if state is State.OPERATION_ENABLED:
            target = self._target_rad_s()
            if self.mode == Mode.CYCLIC_SYNCHRONOUS_VELOCITY:
                self._setpoint_rad_s = target
            else:
                accelerating = abs(target) > abs(self._setpoint_rad_s)
                rate = self.value(
                    co.PROFILE_ACCELERATION if accelerating else co.PROFILE_DECELERATION
                )
                step = self._rad(float(rate)) * dt_s
                self._setpoint_rad_s += max(-step, min(step, target - self._setpoint_rad_s))
        elif state is State.QUICK_STOP_ACTIVE:
            step = self._rad(float(self.value(co.QUICK_STOP_DECELERATION))) * dt_s
            self._setpoint_rad_s -= max(-step, min(step, self._setpoint_rad_s))
            if self._setpoint_rad_s == 0.0:
                self._quick_stop_done()
        else:
            self._setpoint_rad_s = 0.0
            max_torque = self.params.idle_drag_torque_nm  # the gearbox's drag
        self._actuator.set_wheel_velocity(
            self.index, target_rad_s=self._setpoint_rad_s, max_torque_nm=max_torque
        )

    @property
    def powered(self) -> bool:
        return self.state402.powered

    def _sample_joint(self, now_s: float, dt_s: float) -> None:
        angle_rad, _, torque_nm = self._actuator.wheel_state(self.index)
        self.ticks = self.encoder.sample(angle_rad)
        self.velocity_rad_s = self._velocity.update(self.ticks, dt_s)
        powered = self.state402.powered
        self.current_a = self.params.current_for_wheel_torque_a(torque_nm) if powered else 0.0
        temperature_c = self.thermal.step(self.current_a, dt_s)
        if not self._overheated and temperature_c >= self.params.over_temperature_c:
            self._overheated = True
            self._fault(EMCY_OVER_TEMPERATURE, REG_TEMPERATURE)
        elif self._overheated and self.error_code == EMCY_OVER_TEMPERATURE and self._cool_enough():
            self._emcy(0, 0)  # the cause is gone; the drive stays in FAULT until reset


class Cia402SteerDrive(Cia402Ecu):
    """A steering drive (cyclic synchronous / profile position) on front wheel ``index``."""

    def __init__(
        self,
        name: str,
        *,
        node_id: int,
        eds: Path,
        index: int,
        actuator: SteerActuator,
        params: SteerDriveParams,
        steer_limit_rad: float,
    ) -> None:
        super().__init__(
            name,
            node_id=node_id,
            eds=eds,
            supported=(Mode.PROFILE_POSITION, Mode.CYCLIC_SYNCHRONOUS_POSITION),
        )
        self.index = index
        self.params = params
        self._actuator = actuator
        self._limit_rad = steer_limit_rad
        self._units_per_rad = _factor(self) / (2.0 * math.pi)
        self._setpoint_rad = 0.0
        self._profile_target_rad = 0.0
        self._acknowledged = False
        self._setpoint_bit = False
        self.angle_rad = 0.0
        self.rate_rad_s = 0.0
        self.jammed_at_rad: float | None = None
        """Fault injection: the angle the steering is mechanically jammed at."""

    def jam(self) -> None:
        if self.jammed_at_rad is None:
            self.jammed_at_rad = self.angle_rad

    def unjam(self) -> None:
        self.jammed_at_rad = None

    def _rad(self, units: float) -> float:
        return units / self._units_per_rad

    def _process_value(self, index: int) -> int | None:
        if index == co.POSITION_ACTUAL:
            return round(self.angle_rad * self._units_per_rad)
        if index == co.VELOCITY_ACTUAL:
            return round(self.rate_rad_s * self._units_per_rad)
        if index == co.WINDING_TEMPERATURE:
            return 200
        return super()._process_value(index)

    def _limits_rad(self) -> tuple[float, float]:
        low, high = -self._limit_rad, self._limit_rad
        if co.SOFTWARE_POSITION_LIMIT in self.local.object_dictionary:
            low = max(low, self._rad(float(self.value(co.SOFTWARE_POSITION_LIMIT, 1))))
            high = min(high, self._rad(float(self.value(co.SOFTWARE_POSITION_LIMIT, 2))))
        return low, high

    def _goal_rad(self) -> float:
        low, high = self._limits_rad()
        if self.mode == Mode.PROFILE_POSITION:
            word = int(self.value(co.CONTROLWORD))
            new = bool(word & co.CW_NEW_SETPOINT)
            if new and not self._setpoint_bit:
                self._profile_target_rad = self._rad(float(self.value(co.TARGET_POSITION)))
                self._acknowledged = True
            elif not new:
                self._acknowledged = False
            self._setpoint_bit = new
            goal = self._profile_target_rad
        else:
            goal = self._rad(float(self.value(co.TARGET_POSITION)))
        return max(low, min(high, goal))

    def _rate_limit_rad_s(self) -> float:
        index = (
            co.PROFILE_VELOCITY if self.mode == Mode.PROFILE_POSITION else co.MAX_PROFILE_VELOCITY
        )
        return min(self._rad(float(self.value(index))), self.params.max_rate_rad_s)

    def _mode_status(self) -> int:
        word = 0
        if abs(self._setpoint_rad - self.angle_rad) < self.params.position_tolerance_rad:
            word |= co.SW_TARGET_REACHED
        if self.mode == Mode.PROFILE_POSITION and self._acknowledged:
            word |= co.SW_SETPOINT_ACKNOWLEDGE
        return word

    def _on_transition(self, before: State) -> None:
        if self.state402 is State.OPERATION_ENABLED:
            self._setpoint_rad = self.angle_rad
            self._profile_target_rad = self.angle_rad

    def _drive_joint(self, dt_s: float) -> None:
        if self.jammed_at_rad is not None:
            self._actuator.set_steer_position(
                self.index, target_rad=self.jammed_at_rad, max_torque_nm=JAM_TORQUE_NM
            )
            return
        state = self.state402
        if state is State.OPERATION_ENABLED:
            step = self._rate_limit_rad_s() * dt_s
            self._setpoint_rad += max(-step, min(step, self._goal_rad() - self._setpoint_rad))
        elif state is State.QUICK_STOP_ACTIVE:
            self._quick_stop_done()  # a position drive holds where it is
        else:
            self._setpoint_rad = self.angle_rad
            self._actuator.set_steer_position(
                self.index, target_rad=self.angle_rad, max_torque_nm=0.0
            )
            return
        self._actuator.set_steer_position(
            self.index, target_rad=self._setpoint_rad, max_torque_nm=self.params.max_torque_nm
        )

    def _sample_joint(self, now_s: float, dt_s: float) -> None:
        self.angle_rad, self.rate_rad_s = self._actuator.steer_state(self.index)
