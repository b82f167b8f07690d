"""``RoverBus``: the CAN side of the pilot, as the service runtime uses it.

One cycle (DESIGN §3)::

    k = rover.send_sync()                               # SYNC(k mod 256)
    samples = rover.collect(k, timeout_s=0.008)          # the answers to SYNC k
    rover.send_setpoints(pilot_step(samples))            # 6 WHEEL_CMD + 2 STEER_CMD

Start-up and shut-down::

    rover.configure(); rover.start_nodes()               # drivers INACTIVE, NMT START
    rover.activate()                                     # drivers ACTIVE, NMT ENABLE_DRIVES
    ...
    rover.deactivate()                                   # idle commands, NMT DISABLE_DRIVES
    rover.finalize()

The RoverBus owns the device drivers, not the python-can bus (the caller opens and shuts
it down). It runs in the caller's thread and starts none; it is not thread-safe. Every
received frame goes through ``ReceivePath`` (decode, E2E, counted); nothing raises out of
``collect`` or ``poll`` (bus receive errors are counted in ``receiver.rx_errors``), and neither
waits longer than its timeout. Send errors are counted in ``sender.tx_errors`` and do not
raise: the missing answers (and the drives' command timeout) make them visible and safe.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import can

from drivers.bus_stats import BusStats, StatsSnapshot
from drivers.codec import Codec, Frame
from drivers.cycle import CycleAssembler, NodeCycleCounters
from drivers.frame_receiver import FrameReceiver
from drivers.frame_sender import FrameSender
from drivers.imu import Imu
from drivers.lifecycle import LifecycleState
from drivers.nmt_master import EMITS, NmtMaster
from drivers.protocol import (
    ALL_NODES,
    IMU_NODE,
    PILOT_NODE,
    STEER_NODES,
    WHEEL_NODES,
    NmtCommand,
    emcy_name,
    heartbeat_name,
)
from drivers.receive_path import ReceivePath
from drivers.rover_config import RoverBusConfig
from drivers.secoc import SECURED, SecOcSender
from drivers.steering_drive import SteeringDrive
from drivers.sync import SyncProducer
from drivers.wheel_drive import WheelDrive
from pilot.types import Event, NodeHealth, Samples, Setpoints


class RoverBus:
    """SYNC, answers, commands, NMT and statistics over one python-can bus."""

    EMITS = EMITS
    """Event kinds (and severities) found in ``drain_events()``."""

    def __init__(
        self,
        bus: can.BusABC,
        *,
        codec: Codec | None = None,
        config: RoverBusConfig | None = None,
        bitrate_bit_s: int = 1_000_000,
        clock: Callable[[], float] = time.monotonic,
        secoc: SecOcSender | None = None,
    ) -> None:
        self.bus = bus
        self.secoc = secoc
        """With it, the command frames go out secured on CAN FD (``drivers.secoc``)."""
        self.codec = codec if codec is not None else Codec.load()
        self.config = config if config is not None else RoverBusConfig()
        self._clock = clock
        codec, config = self.codec, self.config
        self.stats = BusStats(bitrate_bit_s=bitrate_bit_s)
        own_ids = [m.frame_id for m in codec.messages if m.sender == PILOT_NODE]
        self.receive = ReceivePath(codec, stats=self.stats, ignore_ids=own_ids)
        self.wheels = tuple(WheelDrive(n, codec, config=config) for n in WHEEL_NODES)
        self.steers = tuple(SteeringDrive(n, codec, config=config) for n in STEER_NODES)
        self.imu = Imu(IMU_NODE)
        self.nmt_master = NmtMaster(
            codec,
            node_ids={n: codec.node_ids[n] for n in ALL_NODES},
            heartbeat_timeout_cycles=config.heartbeat_timeout_cycles,
            cycle_period_s=1.0 / config.cycle_rate_hz,
        )
        self.sync = SyncProducer(codec)
        secured_ids = frozenset(codec.info(name).frame_id for name in SECURED)

        def protect(msg: can.Message) -> can.Message:
            if self.secoc is not None and msg.arbitration_id in secured_ids:
                return self.secoc.protect(msg)
            return msg

        self.sender = FrameSender(bus, self.stats, clock=clock, protect=protect)
        self.receiver = FrameReceiver(bus, self._handle, clock=clock)

        answer: dict[int, tuple[str, Callable[[Frame], None]]] = {}
        per_sync: dict[int, str] = {}
        diagnostics: dict[int, str] = {}

        def add(name: str, node: str, handler: Callable[[Frame], None], *, diag: bool) -> None:
            frame_id = codec.info(name).frame_id
            answer[frame_id] = (node, handler)
            (diagnostics if diag else per_sync)[frame_id] = node

        for wheel in self.wheels:
            add(wheel.status_name, wheel.node, wheel.on_status, diag=False)
            add(wheel.diag_name, wheel.node, wheel.on_diag, diag=True)
        for steer in self.steers:
            add(steer.status_name, steer.node, steer.on_status, diag=False)
        add(Imu.RATE_NAME, IMU_NODE, self.imu.on_rate, diag=False)
        add(Imu.TILT_NAME, IMU_NODE, self.imu.on_tilt, diag=False)
        self._answers = answer
        self.cycle = CycleAssembler(per_sync=per_sync, diagnostics=diagnostics)
        self._heartbeat_ids = frozenset(codec.info(heartbeat_name(n)).frame_id for n in ALL_NODES)
        self._emcy_ids = frozenset(codec.info(emcy_name(n)).frame_id for n in ALL_NODES)
        self._ids_by_node: dict[str, frozenset[int]] = {
            n: frozenset(m.frame_id for m in codec.messages if m.node == n and m.sender == n)
            for n in ALL_NODES
        }

    # -- lifecycle ------------------------------------------------------------------

    @property
    def drivers(self) -> tuple[WheelDrive | SteeringDrive | Imu | NmtMaster, ...]:
        return (*self.wheels, *self.steers, self.imu, self.nmt_master)

    @property
    def state(self) -> LifecycleState:
        return self.nmt_master.state

    def configure(self) -> None:
        """All drivers UNCONFIGURED -> INACTIVE (reads work, motion is refused)."""
        for driver in self.drivers:
            driver.configure()

    def activate(self) -> None:
        """All drivers INACTIVE -> ACTIVE, then NMT ENABLE_DRIVES to every node."""
        for driver in self.drivers:
            driver.activate()
        self.nmt(NmtCommand.ENABLE_DRIVES)

    def deactivate(self) -> None:
        """Stop the wheels (idle commands), NMT DISABLE_DRIVES, drivers ACTIVE -> INACTIVE."""
        self.send_setpoints(Setpoints.stop(len(self.wheels), len(self.steers)))
        self.nmt(NmtCommand.DISABLE_DRIVES)
        for driver in self.drivers:
            driver.deactivate()

    def finalize(self) -> None:
        """Deactivate if active; then every driver is FINALIZED."""
        if self.state is LifecycleState.ACTIVE:
            self.deactivate()
        for driver in self.drivers:
            driver.finalize()

    # -- sending --------------------------------------------------------------------

    def add_listener(self, listener: can.Listener) -> None:
        """``listener`` sees every frame received and sent (e.g. a ``CanutilsLogWriter``)."""
        self.sender.listeners.append(listener)

    def send_sync(self) -> int:
        """Send the next SYNC; returns its extended counter k (the wire has k mod 256)."""
        k, msg = self.sync.next()
        self.cycle.begin(k)
        self.sender.send(msg)
        return k

    def send_setpoints(self, setpoints: Setpoints) -> None:
        """Send 6 WHEEL_CMD + 2 STEER_CMD.

        ``drive_enabled`` True: VELOCITY / POSITION commands (``NotActiveError`` unless
        ACTIVE; nothing is sent then). False: mode IDLE and zero (INACTIVE is enough).
        All eight frames are built before any is sent.
        """
        velocities, angles = setpoints.wheel_velocity_rad_s, setpoints.steer_angle_rad
        if len(velocities) != len(self.wheels) or len(angles) != len(self.steers):
            raise ValueError(
                f"setpoints need {len(self.wheels)} wheel velocities and {len(self.steers)} "
                f"steering angles, got {len(velocities)} and {len(angles)}"
            )
        if setpoints.drive_enabled:
            frames = [w.velocity_command(v) for w, v in zip(self.wheels, velocities, strict=True)]
            frames += [s.angle_command(a) for s, a in zip(self.steers, angles, strict=True)]
        else:
            frames = [w.idle_command() for w in self.wheels]
            frames += [s.idle_command() for s in self.steers]
        for msg in frames:
            self.sender.send(msg)

    def nmt(self, command: NmtCommand, *, node: str | None = None) -> None:
        """Send NMT ``command`` to ``node`` (None: all nodes); see ``NmtMaster``."""
        self.sender.send(self.nmt_master.nmt_command(command, node=node))
        if command is NmtCommand.RESET_NODE:
            # A reset node restarts its counters: a repeat right after it is no fault.
            for nodes in ALL_NODES if node is None else (node,):
                for frame_id in self._ids_by_node[nodes]:
                    self.receive.sequences.forget(frame_id)

    def start_nodes(self, *, node: str | None = None) -> None:
        self.nmt(NmtCommand.START, node=node)

    def stop_nodes(self, *, node: str | None = None) -> None:
        self.nmt(NmtCommand.STOP, node=node)

    def enable_drives(self, *, node: str | None = None) -> None:
        self.nmt(NmtCommand.ENABLE_DRIVES, node=node)

    def disable_drives(self, *, node: str | None = None) -> None:
        self.nmt(NmtCommand.DISABLE_DRIVES, node=node)

    def reset_nodes(self, *, node: str | None = None) -> None:
        self.nmt(NmtCommand.RESET_NODE, node=node)

    # -- receiving ------------------------------------------------------------------

    def _handle(self, msg: can.Message) -> None:
        for listener in self.sender.listeners:
            listener.on_message_received(msg)
        frame = self.receive.process(msg, now_s=self._clock())
        if not isinstance(frame, Frame):
            return
        frame_id = frame.frame_id
        answer = self._answers.get(frame_id)
        if answer is not None:
            node, handler = answer
            if self.cycle.offer(frame_id, node, echo=frame.sequence):
                handler(frame)
            return
        cycle = self.sync.last if self.sync.last is not None else 0
        if frame_id in self._heartbeat_ids:
            self.nmt_master.on_heartbeat(frame, cycle=cycle)
        elif frame_id in self._emcy_ids:
            self.nmt_master.on_emcy(frame, cycle=cycle)

    def poll(self, *, timeout_s: float) -> int:
        """Process frames for up to ``timeout_s`` (heartbeats between cycles); returns count.

        Bounded by the time, not by the traffic: a flood cannot keep it running.
        """
        return self.receiver.poll(timeout_s=timeout_s)

    def collect(self, k: int, *, timeout_s: float) -> Samples:
        """Wait up to ``timeout_s`` for the answers to SYNC ``k``; the cycle's samples.

        Returns as soon as every expected answer arrived, and never later than
        ``timeout_s`` (whatever else the bus carries). A node that did not answer has
        ``valid=False`` (its fields hold the last good values). ``k`` must be the SYNC
        just sent by ``send_sync``.
        """
        if k != self.sync.last:
            raise ValueError(f"collect({k}): the last SYNC sent is {self.sync.last}")
        cycle = self.cycle
        self.receiver.until(lambda: cycle.complete, timeout_s=timeout_s)
        answered = cycle.finish()
        for node in self.nmt_master.drain_restarts():  # rebooted: OPERATIONAL again, drives off
            self.start_nodes(node=node)
        return self._samples(k, answered)

    def _samples(self, k: int, answered: frozenset[str]) -> Samples:
        health: dict[str, NodeHealth] = {}
        faults: dict[str, str] = {}
        drive_faults: dict[str, bool] = {w.node: w.fault for w in self.wheels}
        drive_faults.update({s.node: s.fault for s in self.steers})
        silent_after = self.config.silent_after_cycles
        counters = self.cycle.counters
        late: set[str] = set()
        for node in ALL_NODES:
            fault = self.nmt_master.nodes[node].fault
            if fault is None and drive_faults.get(node, False):
                fault = "drive reports a fault"
            if fault is not None:
                faults[node] = fault
            if counters[node].stale_cycles >= silent_after or self.nmt_master.heartbeat_silent(
                node, cycle=k
            ):
                health[node] = NodeHealth.SILENT
                if counters[node].late_while_stale:
                    late.add(node)
            elif fault is not None:
                health[node] = NodeHealth.FAULT
            else:
                health[node] = NodeHealth.OK
            self.nmt_master.note_health(node, health[node], cycle=k, late=node in late)
        return Samples(
            cycle=k,
            wheels=tuple(w.sample(valid=w.node in answered) for w in self.wheels),
            steers=tuple(s.sample(valid=s.node in answered) for s in self.steers),
            imu=self.imu.sample(valid=IMU_NODE in answered),
            node_health=health,
            node_faults=faults,
            node_late=frozenset(late),
        )

    # -- statistics and events ------------------------------------------------------

    def statistics(self) -> StatsSnapshot:
        return self.stats.snapshot(now_s=self._clock())

    @property
    def node_counters(self) -> dict[str, NodeCycleCounters]:
        """Per node: answered cycles, missing and late answers, cycles since last answer."""
        return self.cycle.counters

    def drain_events(self) -> list[Event]:
        """Non-nominal and notable CAN events since the last call (``EMITS``)."""
        return self.nmt_master.drain_events()
