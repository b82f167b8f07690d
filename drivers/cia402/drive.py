"""One CiA 402 drive behind a ``canopen.RemoteNode``: its set-up, its PDOs, its 402 steps.

``configure_device`` is the start-up SDO configuration (blocking; ``Cia402RoverBus`` runs
it on a worker thread while its own thread receives). It checks the device type, the
supported modes and the factor group against the configuration, maps the PDOs, selects
the mode, sets the profile, the quick stop and the heartbeats; any SDO abort or timeout
raises ``DriveConfigError`` naming the drive and the object.

In the cycle (the bus's thread): ``on_tpdo`` takes a transmit PDO (decoded by the
library's ``PdoMap``), ``sample`` gives the pilot's ``WheelSample`` / ``SteerSample``,
and ``velocity_command`` / ``angle_command`` / ``idle_command`` build the receive PDO:
the controlword of the next 402 step (``state_machine.controlword_toward``) with the
target. Each commanded transition is checked against the statusword: a drive that has
not reached the state its controlword asks for after ``transition_cycles`` SYNCs, or
that leaves OPERATION ENABLED unbidden, is faulty until the drives are next switched
(``deactivate`` / ``activate``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import can
import canopen
from canopen.objectdictionary import ObjectDictionary
from canopen.pdo.base import PdoMap

from drivers.cia402 import events
from drivers.cia402 import objects as od
from drivers.cia402.config import DrivesConfig, DriveSpec
from drivers.cia402.objects import Mode
from drivers.cia402.pdo_mapping import PdoPlan, Slot, disable, save, slots
from drivers.cia402.sdo_access import DriveConfigError, SdoAccess
from drivers.cia402.state_machine import (
    State,
    controlword_toward,
    decode_statusword,
    expected_after,
)
from drivers.lifecycle import Lifecycle
from drivers.wheel_drive import unwrap_step
from pilot.types import EventSpec, SteerSample, WheelSample

DIAG_EVERY_SYNCS = 10
"""The wheels' current/temperature PDO goes every 10th SYNC (transmission type 10)."""

Emit = Callable[[EventSpec, str, str], None]
"""(event, node, message): how a drive reports to the bus's event list."""


class Cia402Drive(Lifecycle):
    """The driver of one CiA 402 drive. Not thread-safe; the bus owns it."""

    target_index: int = od.TARGET_VELOCITY

    def __init__(
        self,
        node: str,
        *,
        node_id: int,
        spec: DriveSpec,
        config: DrivesConfig,
        object_dictionary: ObjectDictionary,
        network: canopen.Network,
    ) -> None:
        super().__init__(node)
        self.node = node
        self.node_id = node_id
        self.spec = spec
        self._config = config
        self.remote = canopen.RemoteNode(node_id, object_dictionary)
        network.add_node(self.remote)
        # Heartbeat and EMCY are handled in the bus's thread (its receive loop), not in
        # the callbacks the library subscribes for a notifier thread.
        network.unsubscribe(0x700 + node_id, self.remote.nmt.on_heartbeat)
        network.unsubscribe(0x80 + node_id, self.remote.emcy.on_emcy)
        network.unsubscribe(0, self.remote.nmt.on_command)
        self.remote.sdo.RESPONSE_TIMEOUT = config.sdo_timeout_s
        self.sdo = SdoAccess(node, self.remote)
        self.od = object_dictionary
        self.configured = False
        self.rated_current_ma: float | None = None
        self.statusword = 0
        self.state402 = State.NOT_READY_TO_SWITCH_ON
        self.mode_display: int | None = None
        self._raw_position: int | None = None
        self._position_units = 0
        self.velocity_rad_s = 0.0
        self.current_a: float | None = None
        self.temperature_c: float | None = None
        self.bus_voltage_v: float | None = None
        self.saturated_commands = 0
        self.fault_reason: str | None = None
        """Why the pilot holds this drive faulty (latched until the drives are switched)."""
        self.emcy_active: int | None = None
        """The last EMCY code not yet cleared (by an EMCY 0x0000), or None."""
        self._want_power = False
        self._reset_fault = False
        self._controlword_sent = 0
        self._expected: State | None = None
        self._expected_since = 0
        self._cycle = 0
        self._rpdo: PdoMap | None = None
        self._tpdos: dict[int, tuple[PdoMap, bool]] = {}
        self._tpdo_slots: dict[int, tuple[tuple[Slot, Callable[[int], None]], ...]] = {}
        self._rpdo_size = 0
        self._rpdo_slots: tuple[Slot, ...] = ()
        self._handlers: dict[int, Callable[[int], None]] = {
            od.STATUSWORD: self._on_statusword,
            od.POSITION_ACTUAL: self._on_position,
            od.MODES_OF_OPERATION_DISPLAY: self._on_mode_display,
            od.VELOCITY_ACTUAL: self._on_velocity,
            od.CURRENT_ACTUAL: self._on_current,
            od.DC_LINK_VOLTAGE: self._on_voltage,
        }
        if spec.temperature_index:
            self._handlers[spec.temperature_index] = self._on_temperature
        self.emit: Emit = lambda spec, node, message: None

    # -- what the pilot maps ---------------------------------------------------------

    def pdo_plan(self) -> tuple[PdoPlan, ...]:
        """The transmit PDOs: statusword, position, mode display every SYNC."""
        return (PdoPlan(1, (od.STATUSWORD, od.POSITION_ACTUAL, od.MODES_OF_OPERATION_DISPLAY)),)

    @property
    def per_sync_ids(self) -> tuple[int, ...]:
        """COB-IDs of the transmit PDOs expected in every cycle's answers."""
        return tuple(cob for cob, (_, per_sync) in self._tpdos.items() if per_sync)

    @property
    def tpdo_ids(self) -> tuple[int, ...]:
        return tuple(self._tpdos)

    @property
    def rpdo_id(self) -> int:
        return 0x200 + self.node_id if self._rpdo is None else int(self._rpdo.cob_id or 0)

    # -- SDO configuration (a worker thread) ------------------------------------------

    def configure_device(self) -> None:
        """The start-up SDO configuration (see the module docstring). Blocking."""
        self.configured = False
        device_type = self.sdo.read(od.DEVICE_TYPE)
        if device_type & 0xFFFF != od.CIA402_DEVICE_PROFILE:
            raise DriveConfigError(
                f"{self.sdo.where()}: object 0x1000 (device type) is "
                f"0x{device_type:08X}, not a CiA 402 drive (low 16 bits 402 = 0x0192)"
            )
        mode = self.spec.mode
        if self.sdo.has(od.SUPPORTED_DRIVE_MODES):
            supported = self.sdo.read(od.SUPPORTED_DRIVE_MODES)
            if not supported >> mode.supported_bit & 1:
                raise DriveConfigError(
                    f"{self.sdo.where()}: object 0x6502 (supported drive "
                    f"modes) 0x{supported:08X} lacks {mode.name.lower()}"
                )
        self._check_factor_group()
        if self.sdo.has(od.MOTOR_RATED_CURRENT):
            self.rated_current_ma = float(self.sdo.read(od.MOTOR_RATED_CURRENT))
        if self.sdo.has(od.SYNC_COUNTER_OVERFLOW):
            self.sdo.write(od.SYNC_COUNTER_OVERFLOW, None, od.SYNC_COUNTER_OVERFLOW_VALUE)
        self._map_pdos()
        self.sdo.write(od.MODES_OF_OPERATION, None, int(mode))
        self._write_profile()
        self.sdo.write(od.QUICK_STOP_OPTION, None, 6)  # quick stop ramp, then hold (stays QS)
        self.sdo.write(od.ABORT_CONNECTION_OPTION, None, int(od.AbortConnectionOption.QUICK_STOP))
        self.sdo.write(od.PRODUCER_HEARTBEAT_TIME, None, self._config.drive_heartbeat_ms)
        consumer = self._config.pilot_node_id << 16 | self._config.heartbeat_consumer_ms
        self.sdo.write(od.CONSUMER_HEARTBEAT_TIME, 1, consumer)
        self.configured = True

    def _check_factor_group(self) -> None:
        units = self.spec.units
        checks = (
            (
                od.POSITION_ENCODER_RESOLUTION,
                units.encoder_counts_per_rev,
                "encoder_counts_per_rev",
            ),
            (od.GEAR_RATIO, units.gear_ratio, "gear_ratio"),
        )
        for index, configured, key in checks:
            if not (self.sdo.has(index, 1) and self.sdo.has(index, 2)):
                continue
            numerator, denominator = self.sdo.read(index, 1), self.sdo.read(index, 2)
            if denominator == 0 or not math.isclose(numerator / denominator, configured):
                raise DriveConfigError(
                    f"{self.sdo.where()}: {self.sdo.object_text(index, None)} "
                    f"says {numerator}/{denominator}, the configuration's {key} is {configured}"
                )

    def _write_profile(self) -> None:
        spec, units = self.spec, self.spec.units
        values = {
            od.MAX_PROFILE_VELOCITY: units.from_rad(spec.max_velocity_rad_s),
            od.PROFILE_ACCELERATION: units.from_rad(spec.acceleration_rad_s2),
            od.PROFILE_DECELERATION: units.from_rad(spec.acceleration_rad_s2),
            od.QUICK_STOP_DECELERATION: units.from_rad(spec.quick_stop_deceleration_rad_s2),
        }
        if spec.mode is Mode.PROFILE_POSITION:
            values[od.PROFILE_VELOCITY] = units.from_rad(spec.max_velocity_rad_s)
        for index, value in values.items():
            if self.sdo.has(index):
                self.sdo.write(index, None, value)

    def _map_pdos(self) -> None:
        remote = self.remote
        try:
            remote.rpdo.read(from_od=True)
            remote.tpdo.read(from_od=True)
        except (KeyError, ValueError) as exc:
            raise DriveConfigError(f"{self.node}: the EDS's PDO objects: {exc}") from exc
        rpdo_maps, tpdo_maps = remote.rpdo.map, remote.tpdo.map
        assert rpdo_maps is not None
        assert tpdo_maps is not None
        rpdo = remote.rpdo[1]
        save(self.sdo, rpdo, (od.CONTROLWORD, self.target_index), 1, enabled=True)
        self._rpdo = rpdo
        self._rpdo_slots = slots(rpdo)
        self._rpdo_size = max(slot.end for slot in self._rpdo_slots)
        for number in list(rpdo_maps)[1:]:
            disable(self.sdo, remote.rpdo[number])
        self._tpdos = {}
        planned = {plan.number: plan for plan in self.pdo_plan()}
        for number, tpdo in tpdo_maps.items():
            plan = planned.get(number)
            objects = tuple(i for i in plan.objects if self.sdo.has(i)) if plan is not None else ()
            if plan is None or not objects:
                disable(self.sdo, tpdo)
                continue
            start = (
                1 if plan.transmission_type > 1 and self.sdo.has(od.SYNC_COUNTER_OVERFLOW) else None
            )
            save(self.sdo, tpdo, objects, plan.transmission_type, enabled=True, sync_start=start)
            cob_id = int(tpdo.cob_id or 0)
            self._tpdos[cob_id] = (tpdo, plan.per_sync)
            self._tpdo_slots[cob_id] = tuple(
                (slot, self._handlers[slot.index])
                for slot in slots(tpdo)
                if slot.index in self._handlers
            )

    # -- the cycle ------------------------------------------------------------------

    def on_tpdo(
        self, cob_id: int, data: bytes | bytearray, timestamp_s: float, *, cycle: int
    ) -> None:
        """A transmit PDO of this drive arrived: each mapped object decoded by the library's
        object dictionary at the slot its map gives (``ValueError`` for a short payload)."""
        layout = self._tpdo_slots[cob_id]
        self._cycle = cycle
        for slot, handler in layout:
            if slot.end > len(data):
                raise ValueError(f"{self.node}: PDO 0x{cob_id:03X} has {len(data)} bytes")
            value = slot.variable.decode_raw(bytes(data[slot.start : slot.end]))
            assert isinstance(value, int)
            handler(value)

    def _on_statusword(self, value: int) -> None:
        self.statusword = value
        state = decode_statusword(value)
        before = self.state402
        if state is before:
            return
        self.state402 = state
        self.emit(events.STATE, self.node, f"{self.node} is {state.value}")
        if self._expected is state:
            self._expected = None
        elif self._want_power and before is State.OPERATION_ENABLED and self.fault_reason is None:
            self._latch(f"left OPERATION ENABLED for {state.value} unbidden")
        if state.faulty:
            self.emit(events.FAULT, self.node, f"{self.node} is {state.value}")

    def _on_position(self, value: int) -> None:
        raw = value % (1 << 32)
        if self._raw_position is None:
            self._position_units = value
        else:
            self._position_units += unwrap_step(self._raw_position, raw)
        self._raw_position = raw

    def _on_mode_display(self, value: int) -> None:
        self.mode_display = value
        wrong = self.state402 is State.OPERATION_ENABLED and value != int(self.spec.mode)
        if wrong and self.fault_reason is None:
            self._latch(f"mode of operation {value}, configured {int(self.spec.mode)}")

    def _on_velocity(self, value: int) -> None:
        self.velocity_rad_s = self.spec.units.to_rad(value)

    def _on_current(self, value: int) -> None:
        rated_ma = self.rated_current_ma if self.rated_current_ma is not None else 1000.0
        self.current_a = value / 1000.0 * rated_ma / 1000.0

    def _on_voltage(self, value: int) -> None:
        self.bus_voltage_v = value / 1000.0

    def _on_temperature(self, value: int) -> None:
        self.temperature_c = value / 10.0

    def _latch(self, reason: str) -> None:
        self.fault_reason = reason
        self.emit(events.FAULT, self.node, f"{self.node}: {reason}")

    @property
    def fault(self) -> bool:
        """FAULT REACTION, FAULT with its emergency active, or a latched pilot-side reason.

        A drive in FAULT whose emergency has cleared (the cause is gone) is not faulty
        here: the operator's re-arm resets it (``activate``).
        """
        if self.state402 is State.FAULT_REACTION_ACTIVE or self.fault_reason is not None:
            return True
        return self.state402 is State.FAULT and self.emcy_active is not None

    @property
    def fault_text(self) -> str | None:
        if self.fault_reason is not None:
            return self.fault_reason
        if self.fault:
            return f"CiA 402 state {self.state402.value}"
        return None

    @property
    def position_rad(self) -> float:
        return self.spec.units.to_rad(self._position_units)

    def begin_cycle(self, cycle: int) -> None:
        """SYNC ``cycle`` was sent: the clock of the transition checks."""
        self._cycle = cycle

    def _controlword(self) -> int:
        """This cycle's controlword; tracks the state it should bring."""
        state = self.state402
        word = controlword_toward(state, want_power=self._want_power, reset_fault=self._reset_fault)
        if self._reset_fault and state is State.FAULT:
            self.emit(events.FAULT_RESET, self.node, f"{self.node}: fault reset")
        self._reset_fault = False  # only a fault present when the drives were switched on
        expected = expected_after(state, word, previous=self._controlword_sent)
        if expected is state:
            self._expected = None
        elif self._expected is not expected:
            self._expected, self._expected_since = expected, self._cycle
        elif (
            self._cycle - self._expected_since > self._config.transition_cycles
            and self.fault_reason is None
        ):
            self._latch(
                f"still {state.value} {self._cycle - self._expected_since} cycles after "
                f"controlword 0x{word:04X} asked for {expected.value}"
            )
        return self._mode_bits(word)

    def _mode_bits(self, word: int) -> int:
        """Hook: the operation-mode specific controlword bits (4..6, 8)."""
        return word

    def _frame(self, target: int) -> can.Message:
        """The receive PDO: each object encoded by the library's object dictionary into the
        slot its map gives."""
        assert self._rpdo is not None
        word = self._controlword()
        self._controlword_sent = word
        values = {od.CONTROLWORD: word, self.target_index: target}
        data = bytearray(self._rpdo_size)
        for slot in self._rpdo_slots:
            data[slot.start : slot.end] = slot.variable.encode_raw(values[slot.index])
        return can.Message(
            arbitration_id=int(self._rpdo.cob_id or 0), data=data, is_extended_id=False
        )

    def command(self, target: int) -> can.Message:
        """The receive PDO with the next 402 step toward power, and ``target`` (units)."""
        self.require_active("motion command")
        self._want_power = True
        return self._frame(target)

    def idle_command(self) -> can.Message:
        """Power stage off (toward READY TO SWITCH ON), target at rest (INACTIVE is enough)."""
        self.require_configured("idle command")
        self._want_power = False
        return self._frame(self._idle_target())

    def _idle_target(self) -> int:
        return 0

    def restart_checks(self) -> None:
        """Forget what the pilot held against the drive: it was configured anew."""
        self.fault_reason = None
        self._expected = None
        self.emcy_active = None

    def _on_activate(self) -> None:
        self.fault_reason = None
        self._expected = None
        self._reset_fault = True

    def _on_deactivate(self) -> None:
        self.fault_reason = None
        self._expected = None
        self._reset_fault = False

    def clip(self, value: float, limit: float, what: str) -> float:
        if not math.isfinite(value):
            raise ValueError(f"{self.node}: {what} {value} is not finite")
        if abs(value) > limit:
            self.saturated_commands += 1
            return math.copysign(limit, value)
        return value


class Cia402Wheel(Cia402Drive):
    """A wheel drive in profile or cyclic synchronous velocity."""

    target_index = od.TARGET_VELOCITY

    def pdo_plan(self) -> tuple[PdoPlan, ...]:
        temperature = (self.spec.temperature_index,) if self.spec.temperature_index else ()
        return (
            *super().pdo_plan(),
            PdoPlan(2, (od.VELOCITY_ACTUAL,)),
            PdoPlan(
                3,
                (od.CURRENT_ACTUAL, *temperature, od.DC_LINK_VOLTAGE),
                transmission_type=DIAG_EVERY_SYNCS,
                per_sync=False,
            ),
        )

    def velocity_command(self, velocity_rad_s: float) -> can.Message:
        """Target velocity (rad/s at the wheel, positive forward), clipped to the limit."""
        self.require_active("velocity command")
        velocity_rad_s = self.clip(velocity_rad_s, self.spec.max_velocity_rad_s, "wheel velocity")
        return self.command(self.spec.units.from_rad(velocity_rad_s))

    def sample(self, *, valid: bool) -> WheelSample:
        return WheelSample(
            position_rad=self.position_rad,
            velocity_rad_s=self.velocity_rad_s,
            valid=valid,
            enabled=self.state402 is State.OPERATION_ENABLED,
            fault=self.fault,
            current_a=self.current_a,
            temperature_c=self.temperature_c,
        )


class Cia402Steer(Cia402Drive):
    """A steering drive in cyclic synchronous or profile position."""

    target_index = od.TARGET_POSITION

    def _write_profile(self) -> None:
        super()._write_profile()
        if self.sdo.has(od.SOFTWARE_POSITION_LIMIT, 2):
            limit = self.spec.units.from_rad(self.spec.max_angle_rad)
            self.sdo.write(od.SOFTWARE_POSITION_LIMIT, 1, -limit)
            self.sdo.write(od.SOFTWARE_POSITION_LIMIT, 2, limit)

    def angle_command(self, angle_rad: float) -> can.Message:
        """Target angle (rad, positive left), clipped to the steering limit."""
        self.require_active("steering command")
        angle_rad = self.clip(angle_rad, self.spec.max_angle_rad, "steering angle")
        return self.command(self.spec.units.from_rad(angle_rad))

    def _mode_bits(self, word: int) -> int:
        """Profile position: a new set-point (bit 4 edge) every other SYNC, at once (bit 5)."""
        if self.spec.mode is not Mode.PROFILE_POSITION or not word & od.CW_ENABLE_OPERATION:
            return word
        word |= od.CW_CHANGE_SET_IMMEDIATELY
        if not self._controlword_sent & od.CW_NEW_SETPOINT:
            word |= od.CW_NEW_SETPOINT
        return word

    def _idle_target(self) -> int:
        return self._position_units

    @property
    def angle_rad(self) -> float:
        return self.position_rad

    def sample(self, *, valid: bool) -> SteerSample:
        return SteerSample(
            angle_rad=self.position_rad,
            valid=valid,
            enabled=self.state402 is State.OPERATION_ENABLED,
            fault=self.fault,
        )
