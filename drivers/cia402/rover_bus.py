"""``Cia402RoverBus``: the CAN side of the pilot for a rover whose drives speak CiA 402.

The same interface and cycle as ``drivers.rover_bus.RoverBus`` (DESIGN §3)::

    k = rover.send_sync()                          # pilot heartbeat + SYNC (counter 1..240)
    samples = rover.collect(k, timeout_s=0.008)    # the TPDOs and the IMU's answers to SYNC k
    rover.send_setpoints(pilot_step(samples))      # 8 RPDOs: controlword + target

Start-up and shut-down::

    rover.configure(); rover.start_nodes()         # SDO set-up of every drive, NMT START
    rover.activate()                               # the 402 steps toward OPERATION ENABLED
    ...
    rover.deactivate()                             # toward READY TO SWITCH ON (power off)
    rover.finalize()

A mixed bus: the six wheel and two steering drives are CANopen nodes (``canopen``
``RemoteNode``s from their EDS files); the IMU stays a ``dbc/rocky7.dbc`` node (node 9),
decoded by the DBC codec with its E2E checks. The pilot sends no DBC NMT on this bus (a
drive would read one as a CiA 301 NMT command); the IMU answers SYNC in PRE-OPERATIONAL.

Threads: the cycle runs in the caller's thread, which does every receive. ``configure``
runs the drives' blocking SDO set-ups on a worker thread (``setup_workers``), one drive
after the other, while the caller's thread receives and hands the SDO answers over; a
drive that rebooted is configured again the same way while the cycle goes on. Nothing
raises out of
``collect`` or ``poll``; send and receive errors are counted as in ``RoverBus``.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import can
import canopen
from canopen.objectdictionary import ObjectDictionary

from drivers import events as driver_events
from drivers.bus_stats import BusStats, StatsSnapshot
from drivers.cia402 import events
from drivers.cia402.config import DrivesConfig
from drivers.cia402.drive import Cia402Drive, Cia402Steer, Cia402Wheel
from drivers.cia402.objects import emcy_text
from drivers.cia402.setup_workers import Outcome, SetupWorkers
from drivers.codec import Codec, Frame, Rejection, RejectReason
from drivers.cycle import CycleAssembler, NodeCycleCounters
from drivers.frame_receiver import FrameReceiver
from drivers.frame_sender import FrameSender
from drivers.imu import Imu
from drivers.lifecycle import Lifecycle, LifecycleState
from drivers.nmt_master import NmtMaster
from drivers.protocol import IMU_NODE, NODE_IDS, STEER_NODES, WHEEL_NODES
from drivers.receive_path import ReceivePath
from drivers.rover_config import RoverBusConfig
from drivers.sync import CIA301_SYNC, SyncProducer
from pilot.types import Event, EventSpec, NodeHealth, Samples, Setpoints

NMT_START = 0x01
NMT_STOP = 0x02
NMT_ENTER_PRE_OPERATIONAL = 0x80
NMT_RESET_NODE = 0x81
HEARTBEAT_OPERATIONAL = 0x05
"""The state byte of the pilot's own heartbeat."""
BOOT_UP = 0x00

ALL_NODES = (*WHEEL_NODES, *STEER_NODES, IMU_NODE)


class _PilotNetwork(canopen.Network):
    """A ``canopen.Network`` whose frames go out through the rover bus (one send path)."""

    def __init__(self, send: Callable[[can.Message], bool]) -> None:
        super().__init__()
        self._send_frame = send

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        msg = can.Message(
            arbitration_id=can_id, data=bytes(data), is_extended_id=False, is_remote_frame=remote
        )
        if not self._send_frame(msg):
            raise can.CanError(f"could not send 0x{can_id:03X}")


@dataclass(slots=True)
class DriveNodeStatus:
    """What the bus knows of one drive's NMT side."""

    nmt_state: int | None = None
    last_heard_cycle: int | None = None
    config_error: str | None = None


class Cia402RoverBus:
    """SYNC, PDOs, NMT, SDO set-up and statistics of a CiA 402 rover over one bus."""

    EMITS: tuple[EventSpec, ...] = (*events.ALL, *driver_events.ALL)
    """The events found in ``drain_events()``: the drives' and the IMU's (``NmtMaster``)."""

    def __init__(
        self,
        bus: can.BusABC,
        *,
        drives: DrivesConfig,
        codec: Codec | None = None,
        config: RoverBusConfig | None = None,
        bitrate_bit_s: int = 1_000_000,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.bus = bus
        self.drives_config = drives
        self.codec = codec if codec is not None else Codec.load()
        self.config = config if config is not None else RoverBusConfig()
        self._clock = clock
        self.stats = BusStats(bitrate_bit_s=bitrate_bit_s)
        self.receiver = FrameReceiver(bus, self._handle, clock=clock)
        self._lock = threading.Lock()
        self.sender = FrameSender(bus, self.stats, clock=clock, lock=self._lock)
        self._events: list[Event] = []
        self._period_s = 1.0 / self.config.cycle_rate_hz
        self.network = _PilotNetwork(self.sender.send)
        self.network.bus = bus

        def node_od(path: str, node_id: int) -> ObjectDictionary:
            return canopen.import_od(path, node_id)

        self.wheels = tuple(
            Cia402Wheel(
                name,
                node_id=drives.node_ids[name],
                spec=drives.wheel,
                config=drives,
                object_dictionary=node_od(str(drives.wheel.eds), drives.node_ids[name]),
                network=self.network,
            )
            for name in WHEEL_NODES
        )
        self.steers = tuple(
            Cia402Steer(
                name,
                node_id=drives.node_ids[name],
                spec=drives.steer,
                config=drives,
                object_dictionary=node_od(str(drives.steer.eds), drives.node_ids[name]),
                network=self.network,
            )
            for name in STEER_NODES
        )
        self.all_drives: tuple[Cia402Drive, ...] = (*self.wheels, *self.steers)
        for drive in self.all_drives:
            drive.emit = self._emit_drive
        self.nodes = {d.node: DriveNodeStatus() for d in self.all_drives}
        self.imu = Imu(IMU_NODE)
        self.imu_monitor = NmtMaster(
            self.codec,
            node_ids={IMU_NODE: NODE_IDS[IMU_NODE]},
            heartbeat_timeout_cycles=self.config.heartbeat_timeout_cycles,
            cycle_period_s=self._period_s,
        )
        self.receive = ReceivePath(self.codec, stats=self.stats)
        self.sync = SyncProducer(self.codec, counter=CIA301_SYNC)
        self._echo = 0
        imu_answers = {
            self.codec.info(Imu.RATE_NAME).frame_id: self.imu.on_rate,
            self.codec.info(Imu.TILT_NAME).frame_id: self.imu.on_tilt,
        }
        self._imu_answers = imu_answers
        self._imu_heartbeat = self.codec.info(f"HEARTBEAT_{IMU_NODE}").frame_id
        self._imu_emcy = self.codec.info(f"EMCY_{IMU_NODE}").frame_id
        self._imu_ids = frozenset({*imu_answers, self._imu_heartbeat, self._imu_emcy})
        per_sync: dict[int, str] = {i: IMU_NODE for i in imu_answers}
        self._tpdo_owner: dict[int, Cia402Drive] = {}
        for drive in self.all_drives:
            for plan in drive.pdo_plan():
                cob_id = 0x180 + 0x100 * (plan.number - 1) + drive.node_id
                self._tpdo_owner[cob_id] = drive
                if plan.per_sync:
                    per_sync[cob_id] = drive.node
        self.cycle = CycleAssembler(per_sync=per_sync, diagnostics={})
        self._heartbeat_owner = {0x700 + d.node_id: d for d in self.all_drives}
        self._emcy_owner = {0x80 + d.node_id: d for d in self.all_drives}
        self._sdo_ids = frozenset(0x580 + d.node_id for d in self.all_drives)
        own = {0x000, 0x080, 0x700 + drives.pilot_node_id}
        for drive in self.all_drives:
            own |= {0x200 + n * 0x100 + drive.node_id for n in range(4)}
            own.add(0x600 + drive.node_id)
        self._own_ids = frozenset(own)
        self._setups = SetupWorkers(join_timeout_s=2 * drives.sdo_timeout_s + 1.0)
        self._configured_once = False
        self._first_cycle: int | None = None
        self._silent: dict[str, bool] = {}

    # -- lifecycle ------------------------------------------------------------------

    @property
    def drivers(self) -> tuple[Lifecycle, ...]:
        return (*self.all_drives, self.imu, self.imu_monitor)

    @property
    def state(self) -> LifecycleState:
        return self.imu_monitor.state

    def configure(self) -> None:
        """Drivers UNCONFIGURED -> INACTIVE, and every drive's SDO set-up.

        Bounded by ``configure_timeout_s``; a drive whose set-up failed is reported
        (``drives.configuration_failed``, naming the object) and stays unconfigured (its
        node is faulty) until it boots again.
        """
        for driver in self.drivers:
            driver.configure()
        start = time.monotonic()
        self._start_setup(*self.all_drives)
        deadline = start + self.drives_config.configure_timeout_s
        while self._setups and time.monotonic() < deadline:
            self.receiver.pump(0.002)
            self._report_setups(self._setups.finished(), start_nodes=False)
        self._report_setups(self._setups.abandon(), start_nodes=False)
        self.configure_time_s = time.monotonic() - start
        self._configured_once = True

    configure_time_s: float = 0.0
    """Wall time the last ``configure`` took (the start-up's SDO part)."""

    def activate(self) -> None:
        """Drivers INACTIVE -> ACTIVE: from the next commands on, the 402 steps toward
        OPERATION ENABLED (a drive in FAULT whose emergency cleared gets a fault reset)."""
        for driver in self.drivers:
            driver.activate()

    def deactivate(self) -> None:
        """Power off (controlword toward READY TO SWITCH ON, zero targets), ACTIVE -> INACTIVE."""
        self.send_setpoints(Setpoints.stop(len(self.wheels), len(self.steers)))
        for driver in self.drivers:
            driver.deactivate()

    def finalize(self) -> None:
        if self.state is LifecycleState.ACTIVE:
            self.deactivate()
        self._setups.abandon()
        for driver in self.drivers:
            driver.finalize()

    # -- SDO workers ----------------------------------------------------------------

    def _start_setup(self, *drives: Cia402Drive) -> None:
        for drive in drives:
            self.nodes[drive.node].config_error = None
        self._setups.start([(d.node, d.configure_device) for d in drives])

    def _report_setups(self, outcomes: list[Outcome], *, start_nodes: bool) -> None:
        for outcome in outcomes:
            name, status = outcome.node, self.nodes[outcome.node]
            if outcome.error is None:
                self.drive(name).restart_checks()
                self._emit(
                    events.CONFIGURED,
                    name,
                    f"{name} configured in {outcome.seconds * 1000:.0f} ms",
                    seconds=outcome.seconds,
                )
                if start_nodes:
                    self.drive(name).remote.nmt.send_command(NMT_START)
            else:
                status.config_error = f"configuration failed: {outcome.error}"
                self._emit(events.CONFIGURATION_FAILED, name, f"{name}: {outcome.error}")

    # -- sending --------------------------------------------------------------------

    def add_listener(self, listener: can.Listener) -> None:
        """``listener`` sees every frame received and sent."""
        self.sender.listeners.append(listener)

    def send_sync(self) -> int:
        """The pilot's heartbeat (what the drives consume) and the next SYNC; returns k."""
        k, msg = self.sync.next()
        self._echo = self.sync.counter.wire(k)
        self.cycle.begin(k, echo=self._echo)
        for drive in self.all_drives:
            drive.begin_cycle(k)
        self.sender.send(
            can.Message(
                arbitration_id=0x700 + self.drives_config.pilot_node_id,
                data=bytes([HEARTBEAT_OPERATIONAL]),
                is_extended_id=False,
            )
        )
        self.sender.send(msg)
        return k

    def send_setpoints(self, setpoints: Setpoints) -> None:
        """One RPDO per configured drive: controlword + target velocity / position.

        ``drive_enabled`` True: the 402 steps toward OPERATION ENABLED with the targets
        (``NotActiveError`` unless ACTIVE; nothing is sent then). False: toward READY TO
        SWITCH ON, zero velocity, steering held where it is (INACTIVE is enough).
        """
        velocities, angles = setpoints.wheel_velocity_rad_s, setpoints.steer_angle_rad
        if len(velocities) != len(self.wheels) or len(angles) != len(self.steers):
            raise ValueError(
                f"setpoints need {len(self.wheels)} wheel velocities and {len(self.steers)} "
                f"steering angles, got {len(velocities)} and {len(angles)}"
            )
        frames: list[can.Message] = []
        if setpoints.drive_enabled:
            for drive in self.all_drives:
                drive.require_active("motion command")
            for wheel, velocity in zip(self.wheels, velocities, strict=True):
                if wheel.configured:
                    frames.append(wheel.velocity_command(velocity))
            for steer, angle in zip(self.steers, angles, strict=True):
                if steer.configured:
                    frames.append(steer.angle_command(angle))
        else:
            frames = [d.idle_command() for d in self.all_drives if d.configured]
        for msg in frames:
            self.sender.send(msg)

    def _nmt(self, command: int, node: str | None) -> None:
        for driver in self.drivers:
            driver.require_configured(f"NMT 0x{command:02X}")
        if node is None:
            self.network.nmt.send_command(command)
        else:
            next(d for d in self.all_drives if d.node == node).remote.nmt.send_command(command)

    def start_nodes(self, *, node: str | None = None) -> None:
        """NMT START (all drives, or ``node``): PDOs flow from the next SYNC."""
        self._nmt(NMT_START, node)

    def stop_nodes(self, *, node: str | None = None) -> None:
        self._nmt(NMT_STOP, node)

    def reset_nodes(self, *, node: str | None = None) -> None:
        self._nmt(NMT_RESET_NODE, node)

    def enable_drives(self, *, node: str | None = None) -> None:
        """CiA 402 has no NMT power command: power follows the controlword (``activate``)."""

    def disable_drives(self, *, node: str | None = None) -> None:
        """Power off now: the idle RPDO (controlword toward READY TO SWITCH ON)."""
        for drive in self.all_drives:
            if drive.configured and (node is None or drive.node == node):
                self.sender.send(drive.idle_command())

    # -- receiving ------------------------------------------------------------------

    def _handle(self, msg: can.Message) -> None:
        with self._lock:
            for listener in self.sender.listeners:
                listener.on_message_received(msg)
            frame_id = msg.arbitration_id
            if frame_id in self._imu_ids and not msg.is_extended_id:
                self._handle_imu(msg)
                return
            now_s = self._clock()
            stats = self.stats
            stats.record_rx(msg, now_s=now_s)
            if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
                self._reject(RejectReason.UNSUPPORTED_FRAME, msg, "not a classic data frame")
                return
            if frame_id in self._own_ids:
                stats.record_ignored()
                return
            drive = self._tpdo_owner.get(frame_id)
            if drive is not None:
                if not drive.configured or frame_id not in drive.tpdo_ids:
                    stats.record_ignored()
                    return
                try:
                    drive.on_tpdo(frame_id, msg.data, msg.timestamp, cycle=self._cycle_now())
                except (struct.error, ValueError, KeyError) as exc:
                    self._reject(RejectReason.WRONG_LENGTH, msg, str(exc))
                    return
                stats.record_accepted()
                self.cycle.offer(frame_id, drive.node, echo=self._echo)
                return
            if frame_id in self._sdo_ids:
                stats.record_accepted()
                self.network.notify(frame_id, msg.data, msg.timestamp)
                return
            drive = self._heartbeat_owner.get(frame_id)
            if drive is not None:
                self._on_heartbeat(drive, msg)
                return
            drive = self._emcy_owner.get(frame_id)
            if drive is not None:
                self._on_emcy(drive, msg)
                return
            self._reject(RejectReason.UNKNOWN_ID, msg, "no drive or IMU frame")

    def _reject(self, reason: RejectReason, msg: can.Message, detail: str) -> None:
        self.stats.record_rejection(
            Rejection(reason, msg.arbitration_id, None, detail, msg.timestamp)
        )

    def _cycle_now(self) -> int:
        return self.sync.last if self.sync.last is not None else 0

    def _handle_imu(self, msg: can.Message) -> None:
        frame = self.receive.process(msg, now_s=self._clock())
        if not isinstance(frame, Frame):
            return
        handler = self._imu_answers.get(frame.frame_id)
        if handler is not None:
            if self.cycle.offer(frame.frame_id, IMU_NODE, echo=frame.sequence):
                handler(frame)
        elif frame.frame_id == self._imu_heartbeat:
            self.imu_monitor.on_heartbeat(frame, cycle=self._cycle_now())
        else:
            self.imu_monitor.on_emcy(frame, cycle=self._cycle_now())

    def _on_heartbeat(self, drive: Cia402Drive, msg: can.Message) -> None:
        if len(msg.data) != 1:
            self._reject(RejectReason.WRONG_LENGTH, msg, "a heartbeat has one byte")
            return
        self.stats.record_accepted()
        drive.remote.nmt.on_heartbeat(msg.arbitration_id, msg.data, msg.timestamp)
        state = msg.data[0] & 0x7F
        status = self.nodes[drive.node]
        status.last_heard_cycle = self._cycle_now()
        if state != status.nmt_state:
            name = canopen.nmt.NMT_STATES.get(state, f"state {state}")
            self._emit(events.NMT_STATE, drive.node, f"{drive.node} is {name}")
        status.nmt_state = state
        # A boot-up message is a (re)boot whatever the state heard before it.
        if state == BOOT_UP and self._configured_once and not self._setups.running(drive.node):
            self._emit(events.REBOOTED, drive.node, f"{drive.node} booted: configuring it again")
            drive.configured = False
            self._start_setup(drive)

    def _on_emcy(self, drive: Cia402Drive, msg: can.Message) -> None:
        if len(msg.data) != 8:
            self._reject(RejectReason.WRONG_LENGTH, msg, "an EMCY has eight bytes")
            return
        self.stats.record_accepted()
        drive.remote.emcy.on_emcy(msg.arbitration_id, msg.data, msg.timestamp)
        entry = drive.remote.emcy.log[-1]
        if entry.code & 0xFF00 == 0:
            if drive.emcy_active is not None:
                self._emit(events.EMCY_CLEARED, drive.node, f"{drive.node}: emergency cleared")
            drive.emcy_active = None
            return
        drive.emcy_active = entry.code
        self._emit(
            events.EMCY,
            drive.node,
            f"{drive.node}: EMCY 0x{entry.code:04X} {emcy_text(entry.code)}",
            code=entry.code,
            register=entry.register,
        )

    def poll(self, *, timeout_s: float) -> int:
        """Process frames for up to ``timeout_s``; returns how many."""
        count = self.receiver.poll(timeout_s=timeout_s)
        self._report_setups(self._setups.finished(), start_nodes=True)
        return count

    def collect(self, k: int, *, timeout_s: float) -> Samples:
        """Wait up to ``timeout_s`` for the answers to SYNC ``k``; the cycle's samples."""
        if k != self.sync.last:
            raise ValueError(f"collect({k}): the last SYNC sent is {self.sync.last}")
        cycle = self.cycle
        self.receiver.until(lambda: cycle.complete, timeout_s=timeout_s)
        answered = cycle.finish()
        self._report_setups(self._setups.finished(), start_nodes=True)
        return self._samples(k, answered)

    def _heartbeat_silent(self, node: str, k: int) -> bool:
        last = self.nodes[node].last_heard_cycle
        first = self._first_cycle if self._first_cycle is not None else k
        return k - (last if last is not None else first) >= self.config.heartbeat_timeout_cycles

    def _samples(self, k: int, answered: frozenset[str]) -> Samples:
        if self._first_cycle is None:
            self._first_cycle = k
        health: dict[str, NodeHealth] = {}
        faults: dict[str, str] = {}
        counters = self.cycle.counters
        silent_after = self.config.silent_after_cycles
        for drive in self.all_drives:
            status = self.nodes[drive.node]
            fault = status.config_error or drive.fault_text
            if fault is None and drive.emcy_active is not None:
                fault = f"EMCY 0x{drive.emcy_active:04X} {emcy_text(drive.emcy_active)}"
            if fault is not None:
                faults[drive.node] = fault
            silent = counters[drive.node].stale_cycles >= silent_after or self._heartbeat_silent(
                drive.node, k
            )
            if status.config_error is not None:
                health[drive.node] = NodeHealth.FAULT
            elif silent:
                health[drive.node] = NodeHealth.SILENT
            else:
                health[drive.node] = NodeHealth.FAULT if fault is not None else NodeHealth.OK
            self._note_health(drive.node, health[drive.node], k)
        imu_fault = self.imu_monitor.nodes[IMU_NODE].fault
        if imu_fault is not None:
            faults[IMU_NODE] = imu_fault
        if counters[IMU_NODE].stale_cycles >= silent_after or self.imu_monitor.heartbeat_silent(
            IMU_NODE, cycle=k
        ):
            health[IMU_NODE] = NodeHealth.SILENT
        else:
            health[IMU_NODE] = NodeHealth.FAULT if imu_fault is not None else NodeHealth.OK
        self.imu_monitor.note_health(IMU_NODE, health[IMU_NODE], cycle=k)
        return Samples(
            cycle=k,
            wheels=tuple(w.sample(valid=w.node in answered) for w in self.wheels),
            steers=tuple(s.sample(valid=s.node in answered) for s in self.steers),
            imu=self.imu.sample(valid=IMU_NODE in answered),
            node_health=health,
            node_faults=faults,
        )

    def _note_health(self, node: str, health: NodeHealth, k: int) -> None:
        silent = health is NodeHealth.SILENT
        if silent != self._silent.get(node, False):
            spec = events.SILENT if silent else events.ANSWERING
            text = "silent" if silent else "answering again"
            self._emit(spec, node, f"{node} is {text}")
        self._silent[node] = silent

    # -- statistics and events ------------------------------------------------------

    def _emit(self, spec: EventSpec, node: str, message: str, **data: float | int | str) -> None:
        self._events.append(
            spec.make(self._cycle_now() * self._period_s, message, node=node, **data)
        )

    def _emit_drive(self, spec: EventSpec, node: str, message: str) -> None:
        self._emit(spec, node, message)

    def statistics(self) -> StatsSnapshot:
        return self.stats.snapshot(now_s=self._clock())

    @property
    def node_counters(self) -> dict[str, NodeCycleCounters]:
        return self.cycle.counters

    def drain_events(self) -> list[Event]:
        """Drive events and the IMU's since the last call, oldest first."""
        drained, self._events = self._events, []
        return [*drained, *self.imu_monitor.drain_events()]

    def drive(self, node: str) -> Cia402Drive:
        """The driver of drive ``node`` (``WD_LF`` ... ``SD_RF``)."""
        for drive in self.all_drives:
            if drive.node == node:
                return drive
        raise KeyError(node)
