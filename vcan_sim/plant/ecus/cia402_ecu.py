"""The base of the emulated CiA 402 drives: a ``canopen.LocalNode`` on the drive's EDS
and what every CiA 402 drive does the same way, whatever joint it turns.

More: ``docs/plant.md`` (vcan_sim.plant.ecus.cia402_ecu).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import can
import canopen
from canopen.objectdictionary import ODVariable
from canopen.pdo.base import PDO_NOT_VALID, PdoMap
from canopen.sdo.exceptions import SdoAbortedError

from drivers.cia402 import objects as co
from drivers.cia402.objects import Mode
from drivers.cia402.state_machine import State, apply, decode_controlword
from drivers.codec import Frame, Rejection
from vcan_sim.plant.ecus.cia402_network import OutboxNetwork

NMT_INITIALISING = 0
NMT_STOPPED = 4
NMT_OPERATIONAL = 5
NMT_PRE_OPERATIONAL = 127
NMT_RESET_NODE = 0x81
NMT_RESET_COMMUNICATION = 0x82

ABORT_UNSUPPORTED_ACCESS = 0x06010000
ABORT_PARAMETER_INCOMPATIBLE = 0x06040043
ABORT_VALUE_RANGE = 0x06090030
ABORT_DEVICE_STATE = 0x08000022

EMCY_HEARTBEAT = 0x8130
EMCY_OVER_TEMPERATURE = 0x4310
EMCY_UNEXPECTED_SYNC_LENGTH = 0x8240
REG_GENERIC = 0x01
REG_CURRENT = 0x02
REG_TEMPERATURE = 0x08
REG_COMMUNICATION = 0x10

_MISSING = object()

PROCESS_OBJECTS = frozenset(
    {
        co.STATUSWORD,
        co.MODES_OF_OPERATION_DISPLAY,
        co.POSITION_ACTUAL,
        co.VELOCITY_ACTUAL,
        co.CURRENT_ACTUAL,
        co.DC_LINK_VOLTAGE,
        co.ERROR_CODE,
        co.ERROR_REGISTER,
        co.WINDING_TEMPERATURE,
    }
)
"""Objects whose value the drive computes (read callbacks), not stored ones."""


class Cia402Ecu:
    """Base of the emulated CiA 402 drives (the plant's node protocol: ``EcuNode``'s)."""

    has_drive = True

    def __init__(self, name: str, *, node_id: int, eds: Path, supported: tuple[Mode, ...]) -> None:
        self.name = name
        self.node_id = node_id
        self._eds = eds
        self._supported = supported
        self.network = OutboxNetwork()
        self.local = canopen.LocalNode(node_id, canopen.import_od(str(eds), node_id))
        self.network[node_id] = self.local
        self.network.unsubscribe(0, self.local.nmt.on_command)
        self.network.subscribe(0, self._on_nmt)
        self.local.add_read_callback(self._read)
        self.local.add_write_callback(self._check_write)
        self._values: dict[tuple[int, int], Any] = {}
        self.rejected: Counter[str] = Counter()
        self.accepted = 0
        self.dead = False
        self.state402 = State.NOT_READY_TO_SWITCH_ON
        self.error_code = 0
        self.error_register = 0
        self._controlword_applied = 0
        self._maps_dirty = True
        self._syncs_seen: dict[int, int] = {}
        self._event_last: dict[int, bytes] = {}
        self._consumer_id: int | None = None
        self._consumer_time_s = 0.0
        self._consumer_heard_s: float | None = None
        self._consumer_lost = False
        self.connection_losses = 0
        """Heartbeat consumer timeouts (and NMT exits while powered) so far."""
        self.now_s = 0.0

    # ------------------------------------------------------------------ the object dictionary

    def value(self, index: int, subindex: int = 0) -> Any:
        """The stored (or EDS default) value of a stored object, decoded (cached until the
        object is written)."""
        key = (index, subindex)
        cached = self._values.get(key, _MISSING)
        if cached is not _MISSING:
            return cached
        obj = self.local.object_dictionary[index]
        if not isinstance(obj, ODVariable):
            obj = obj[subindex]
        value = obj.decode_raw(self.local.get_data(index, subindex))
        if index not in PROCESS_OBJECTS:
            self._values[key] = value
        return value

    def store(self, index: int, value: int, subindex: int = 0) -> None:
        """Set an object the drive itself owns (no access check)."""
        obj = self.local.object_dictionary[index]
        if not isinstance(obj, ODVariable):
            obj = obj[subindex]
        self.local.data_store.setdefault(index, {})[subindex] = obj.encode_raw(value)
        self._values.pop((index, subindex), None)

    def _process_value(self, index: int) -> int | None:
        """The live value of a process object (``PROCESS_OBJECTS``)."""
        if index == co.STATUSWORD:
            return self.statusword
        if index == co.MODES_OF_OPERATION_DISPLAY:
            return self.mode_display
        if index == co.ERROR_CODE:
            return self.error_code
        if index == co.ERROR_REGISTER:
            return self.error_register
        return None

    def _read(self, index: int, subindex: int, od: ODVariable) -> int | None:
        if index in PROCESS_OBJECTS:
            return self._process_value(index)
        return None

    def _check_write(self, index: int, subindex: int, od: ODVariable, data: bytes) -> None:
        """CiA 301 rules the library leaves to the application (raise = SDO abort)."""
        try:
            self._check_rules(index, subindex, od, data)
        finally:  # the library stores the data after this: the cached value is stale
            self._values.pop((index, subindex), None)

    def _check_rules(self, index: int, subindex: int, od: ODVariable, data: bytes) -> None:
        decoded = od.decode_raw(data)
        value = int(decoded) if isinstance(decoded, int | float) else 0
        if index in PROCESS_OBJECTS:
            raise SdoAbortedError(ABORT_UNSUPPORTED_ACCESS)
        pdo_comm = 0x1400 <= index < 0x1600 or 0x1800 <= index < 0x1A00
        pdo_map = 0x1600 <= index < 0x1800 or 0x1A00 <= index < 0x1C00
        if pdo_comm and subindex == 1:
            current = self.value(index, 1)
            valid = not current & PDO_NOT_VALID
            if valid and (value & 0x7FF) != (current & 0x7FF):
                raise SdoAbortedError(ABORT_VALUE_RANGE)
            self._maps_dirty = True
        if pdo_map:
            comm = index - 0x200
            if self.value(comm, 1) & PDO_NOT_VALID == 0:
                raise SdoAbortedError(ABORT_PARAMETER_INCOMPATIBLE)
            if subindex > 0 and self.value(index, 0) != 0:
                raise SdoAbortedError(ABORT_PARAMETER_INCOMPATIBLE)
            if subindex > 0 and value:
                self._check_mappable(value)
            self._maps_dirty = True
        if index == co.SYNC_COUNTER_OVERFLOW and self.value(co.COMMUNICATION_CYCLE_PERIOD):
            raise SdoAbortedError(ABORT_DEVICE_STATE)
        if index == co.MODES_OF_OPERATION and value not in {int(m) for m in self._supported}:
            raise SdoAbortedError(ABORT_VALUE_RANGE)
        if index == co.CONSUMER_HEARTBEAT_TIME and subindex == 1:
            self._set_consumer(int(value))

    def _check_mappable(self, entry: int) -> None:
        index, subindex, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
        try:
            obj = self.local.object_dictionary[index]
            if not isinstance(obj, ODVariable):
                obj = obj[subindex]
        except KeyError:
            raise SdoAbortedError(0x06020000) from None
        if not obj.pdo_mappable or len(obj) != bits:
            raise SdoAbortedError(0x06040041)

    # ------------------------------------------------------------------ the plant's protocol

    def power_on(self, now_s: float) -> None:
        """Boot: boot-up message, PRE-OPERATIONAL, 402 SWITCH ON DISABLED."""
        self._boot(now_s, reset_application=True)

    def receive(self, result: Frame | Rejection, *, now_s: float) -> None:
        """A frame decoded with the DBC: nothing a CiA 402 drive reads."""

    def receive_frame(self, msg: can.Message, *, now_s: float) -> None:
        """A CANopen frame the plant received (raw), at sim time ``now_s``."""
        if self.dead or msg.is_remote_frame or msg.is_error_frame:
            return
        self.network.now_s = self.now_s = now_s
        if self._consumer_id is not None and msg.arbitration_id == 0x700 + self._consumer_id:
            self._heard_producer(now_s)
            return
        if self.local.nmt.state == "STOPPED" and msg.arbitration_id != 0:
            return
        self.network.notify(msg.arbitration_id, msg.data, now_s)

    def actuate(self, dt_s: float) -> None:
        """Apply the commands received (controlword, mode, targets); drive the joint."""
        if self._maps_dirty and self.local.nmt.state == "OPERATIONAL":
            self._read_maps()
        self._step_state()
        self._drive_joint(dt_s)

    def after_step(self, now_s: float, dt_s: float) -> None:
        self.network.now_s = self.now_s = now_s
        self._sample_joint(now_s, dt_s)
        self._watch_consumer(now_s)
        self._send_event_tpdos()
        self.network.run_periodic(now_s)

    def answer_sync(self, sync_counter: int, now_s: float) -> None:
        """Send the synchronous TPDOs due at this SYNC (OPERATIONAL only)."""
        if self.dead or self.local.nmt.state != "OPERATIONAL":
            return
        self.network.now_s = now_s
        if self._maps_dirty:
            self._read_maps()
        counting = bool(self.value(co.SYNC_COUNTER_OVERFLOW))
        for number, pdo in self._maps(self.local.tpdo).items():
            ttype = pdo.trans_type
            if not pdo.enabled or ttype is None or not 1 <= ttype <= 240:
                continue
            seen = self._syncs_seen.get(number)
            if seen is None:
                start = self._sync_start(number)
                if counting and start and sync_counter != start:
                    continue
                seen = 0
            if seen % ttype == 0:
                self._transmit(pdo)
            self._syncs_seen[number] = seen + 1

    @staticmethod
    def _maps(pdo: canopen.pdo.PdoBase) -> canopen.pdo.PdoMaps:
        assert pdo.map is not None
        return pdo.map

    def _sync_start(self, number: int) -> int:
        """TPDO ``number``'s SYNC start value (sub-index 6; 0 when the EDS has none)."""
        index = co.TPDO_COMMUNICATION + number - 1
        if 6 not in self.local.object_dictionary[index]:  # type: ignore[operator]
            return 0
        return int(self.value(index, 6))

    def take_outbox(self) -> list[can.Message]:
        out = self.network.take_outbox()
        return [] if self.dead else out

    @property
    def reported_state(self) -> str:
        return str(self.local.nmt.state)

    # ------------------------------------------------------------------ NMT

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if len(data) != 2:
            self.rejected["nmt_length"] += 1
            return
        command, addressed = data[0], data[1]
        if addressed not in (0, self.node_id):
            return
        self.accepted += 1
        was_operational = self.local.nmt.state == "OPERATIONAL"
        if command in (NMT_RESET_NODE, NMT_RESET_COMMUNICATION):
            self._boot(self.now_s, reset_application=command == NMT_RESET_NODE)
            return
        self.local.nmt.on_command(can_id, data, timestamp)
        state = self.local.nmt.state
        if state == "OPERATIONAL" and not was_operational:
            self._read_maps()
            self._syncs_seen = {}
        if was_operational and state != "OPERATIONAL":
            self._syncs_seen = {}
            if self.state402.powered:
                self._connection_lost()

    def _boot(self, now_s: float, *, reset_application: bool) -> None:
        self.network.now_s = self.now_s = now_s
        for task in list(self.network._tasks):
            task.stop()
        self._values.clear()
        if reset_application:
            self.local.data_store.clear()
        else:  # reset communication: the communication objects only
            for index in [i for i in self.local.data_store if 0x1000 <= i < 0x2000]:
                del self.local.data_store[index]
        self._consumer_id = None
        self._consumer_heard_s = None
        self._consumer_lost = False
        self._syncs_seen = {}
        self._maps_dirty = True
        self._reset_application()
        self.local.nmt.send_command(0x81)  # INITIALISING: the boot-up message
        self.local.nmt.send_command(0x80)  # PRE-OPERATIONAL: the heartbeat producer starts
        self.state402 = State.SWITCH_ON_DISABLED
        self._controlword_applied = 0

    def _reset_application(self) -> None:
        """Hook: power-up or reset node."""

    def _read_maps(self) -> None:
        self.local.rpdo.read()
        self.local.tpdo.read()
        for pdo in self._maps(self.local.rpdo).values():
            if self._apply_rpdo not in pdo.callbacks:
                pdo.add_callback(self._apply_rpdo)
        self._maps_dirty = False

    def _apply_rpdo(self, pdo: PdoMap) -> None:
        """An RPDO arrived: its objects into the dictionary, acted on at the next step."""
        for variable in pdo.map:
            if variable.length:
                self.local.data_store.setdefault(variable.index, {})[variable.subindex] = (
                    variable.get_data()
                )
                self._values.pop((variable.index, variable.subindex), None)
        self.accepted += 1

    def _transmit(self, pdo: PdoMap) -> None:
        """Send a TPDO: each mapped object (live or stored) encoded by the library's object
        dictionary into the byte slot the library's map gives (whole objects: CiA 301)."""
        data = bytearray((pdo.length + 7) // 8)
        for variable in pdo.map:
            if not variable.length:
                continue
            start = int(variable.offset or 0) // 8
            live = self._read(variable.index, variable.subindex, variable.od)
            raw = (
                variable.od.encode_raw(live)
                if live is not None
                else self.local.get_data(variable.index, variable.subindex)
            )
            data[start : start + len(raw)] = raw
        self.network.send_message(int(pdo.cob_id or 0), bytes(data))

    def _send_event_tpdos(self) -> None:
        """Event-driven TPDOs (type 254/255): sent when their data changes."""
        if self.dead or self.local.nmt.state != "OPERATIONAL":
            return
        for number, pdo in self._maps(self.local.tpdo).items():
            if not pdo.enabled or pdo.trans_type not in (254, 255):
                continue
            data = b"".join(self.local.get_data(v.index, v.subindex) for v in pdo.map if v.length)
            if self._event_last.get(number) != data:
                self._event_last[number] = data
                self._transmit(pdo)

    # ------------------------------------------------------------------ heartbeat consumer

    def _set_consumer(self, value: int) -> None:
        node_id, time_ms = (value >> 16) & 0x7F, value & 0xFFFF
        self._consumer_id = node_id if node_id and time_ms else None
        self._consumer_time_s = time_ms / 1000.0
        self._consumer_heard_s = None

    def _heard_producer(self, now_s: float) -> None:
        self._consumer_heard_s = now_s
        if self._consumer_lost:
            self._consumer_lost = False
            self._emcy(0, 0)

    def _watch_consumer(self, now_s: float) -> None:
        heard = self._consumer_heard_s
        if self._consumer_lost or heard is None:
            return
        if now_s - heard >= self._consumer_time_s - 1e-6:
            self._consumer_lost = True
            self._emcy(EMCY_HEARTBEAT, REG_GENERIC | REG_COMMUNICATION)
            self._connection_lost()

    def _connection_lost(self) -> None:
        """CiA 402 0x6007: what the drive does when it loses the pilot."""
        self.connection_losses += 1
        option = self.value(co.ABORT_CONNECTION_OPTION)
        if not self.state402.powered or option == co.AbortConnectionOption.NO_ACTION:
            return
        if option == co.AbortConnectionOption.FAULT:
            self._fault(EMCY_HEARTBEAT, REG_COMMUNICATION, send=False)
        elif option == co.AbortConnectionOption.DISABLE_VOLTAGE:
            self.state402 = State.SWITCH_ON_DISABLED
        else:
            self.state402 = State.QUICK_STOP_ACTIVE

    # ------------------------------------------------------------------ faults

    def _emcy(self, code: int, register: int) -> None:
        self.error_code = code
        self.error_register = register
        if self.local.nmt.state in ("OPERATIONAL", "PRE-OPERATIONAL"):
            self.local.emcy.send(code, register)

    def _fault(self, code: int, register: int, *, send: bool = True) -> None:
        if self.state402.faulty:
            return
        self.state402 = State.FAULT_REACTION_ACTIVE
        if send:
            self._emcy(code, register | REG_GENERIC)
        else:
            self.error_code = code

    def _fault_cleared(self) -> bool:
        """Hook: the cause of the latched fault is gone (a reset may then leave FAULT)."""
        return True

    # ------------------------------------------------------------------ 402

    @property
    def statusword(self) -> int:
        state = self.state402
        words = {
            State.NOT_READY_TO_SWITCH_ON: 0x0000,
            State.SWITCH_ON_DISABLED: 0x0040,
            State.READY_TO_SWITCH_ON: 0x0021,
            State.SWITCHED_ON: 0x0023,
            State.OPERATION_ENABLED: 0x0027,
            State.QUICK_STOP_ACTIVE: 0x0007,
            State.FAULT_REACTION_ACTIVE: 0x000F,
            State.FAULT: 0x0008,
        }
        word = words[state] | co.SW_REMOTE
        if state in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED):
            word |= co.SW_VOLTAGE_ENABLED
        return word | self._mode_status()

    def _mode_status(self) -> int:
        """Hook: the operation-mode specific statusword bits (10, 12, 13)."""
        return 0

    @property
    def mode(self) -> int:
        return int(self.value(co.MODES_OF_OPERATION))

    @property
    def mode_display(self) -> int:
        mode = self.mode
        return mode if mode in {int(m) for m in self._supported} else 0

    def _step_state(self) -> None:
        if self.state402 is State.FAULT_REACTION_ACTIVE:
            self.state402 = State.FAULT
        word = int(self.value(co.CONTROLWORD))
        command = decode_controlword(word, previous=self._controlword_applied)
        self._controlword_applied = word
        if self.state402 is State.FAULT and command is not None:
            if command.name != "FAULT_RESET" or not self._fault_cleared():
                return
            self.error_code = 0
            self.error_register = 0
        before = self.state402
        self.state402 = apply(self.state402, command)
        if self.state402 is not before:
            self._on_transition(before)

    def _on_transition(self, before: State) -> None:
        """Hook: the 402 state changed on a command."""

    def _quick_stop_done(self) -> None:
        """The quick stop ramp reached zero: 0x605A decides what follows."""
        option = self.value(co.QUICK_STOP_OPTION)
        if option in (0, 1, 2, 3, 4):
            self.state402 = State.SWITCH_ON_DISABLED

    def _drive_joint(self, dt_s: float) -> None:
        """Hook: actuate the joint for the coming period."""

    def _sample_joint(self, now_s: float, dt_s: float) -> None:
        """Hook: sample the joint after the physics step."""
