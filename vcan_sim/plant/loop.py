"""The plant loop: the pybullet rover and its emulated electronics on one CAN bus.

More: ``docs/plant.md`` (vcan_sim.plant.loop).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol

import can
import numpy as np

from drivers.bus_stats import BusStats
from drivers.codec import Codec, Frame, Rejection, RejectReason
from drivers.protocol import PILOT_NODE
from drivers.secoc import SECURED, SecOcReceiver, Verdict
from drivers.sequence import SequenceChecker
from gateway.stereo_schedule import frame_taken
from pilot.stereo_frame import StereoFrame
from vcan_sim.plant.ecus.cia402_nodes import build_cia402_nodes
from vcan_sim.plant.ecus.node import EcuNode
from vcan_sim.plant.ecus.rover_nodes import AnyRoverNodes, BusNode, build_nodes
from vcan_sim.plant.faults import DelayLine, FaultPlan
from vcan_sim.plant.lateness import Lateness
from vcan_sim.plant.params import DEFAULT_PARAMS, RoverParams
from vcan_sim.plant.render_workers import RenderWorkerError, RenderWorkers
from vcan_sim.plant.rover_model import RoverModel, TruthPose
from vcan_sim.scenarios.model import FaultSpec, Scenario

LOG = logging.getLogger(__name__)

Clock = Literal["lockstep", "wall"]
CLOCKS: tuple[Clock, ...] = ("lockstep", "wall")

DEFAULT_PERIOD_S = 0.02
"""DESIGN §3: 50 Hz by default; the pilot may run 10–100 Hz."""
MIN_PERIOD_S = 0.01
MAX_PERIOD_S = 0.1

SYNC_MESSAGE = "SYNC"
_POLL_S = 0.05
"""How long a lockstep loop thread waits for a frame before checking for stop."""


@dataclass(frozen=True, slots=True)
class TruthSample:
    """Ground truth after one physics cycle: the SYNC it answered and the body pose.

    ``cycle`` is the extended SYNC counter (0 before the first SYNC); ``sim_time_s`` the
    simulated time since the rover was put down.
    """

    cycle: int
    sim_time_s: float
    pose: TruthPose

    def as_json(self) -> dict[str, float | int]:
        """The JSON object published on ``rover/<id>/sim/truth`` (``docs/plant.md``)."""
        p = self.pose
        return {
            "cycle": self.cycle,
            "sim_time_s": self.sim_time_s,
            "x_m": p.x_m,
            "y_m": p.y_m,
            "z_m": p.z_m,
            "roll_rad": p.roll_rad,
            "pitch_rad": p.pitch_rad,
            "yaw_rad": p.yaw_rad,
        }


class PlantOutput(Protocol):
    """Where the plant's truth and stereo frames go (zenoh, a test's recorder)."""

    def truth(self, sample: TruthSample) -> None: ...

    def stereo(self, frame: StereoFrame) -> None: ...


@dataclass
class PlantCounters:
    """What the plant loop did, for reports and tests."""

    cycles: int = 0
    """Physics cycles run (lockstep: accepted SYNCs)."""
    syncs_rejected: int = 0
    """SYNCs dropped by the sequence check (a repeated counter) or undecodable."""
    stereo_frames: int = 0
    overruns: int = 0
    """Wall clock: physics steps that started more than a period late."""
    late_syncs: int = 0
    """SYNCs answered more than half a period after they were sent (a starved plant)."""
    tx_errors: int = 0
    """Frames python-can refused to send (counted, the plant carries on)."""
    handler_errors: int = 0
    """Exceptions raised while handling a frame (a bug: logged, counted, never raised)."""
    faults_applied: dict[str, int] = field(default_factory=dict)


class Plant:
    """The simulated Rocky 7 on a python-can bus (see the module docstring)."""

    def __init__(
        self,
        *,
        model: RoverModel,
        bus: can.BusABC,
        codec: Codec,
        nodes: AnyRoverNodes,
        faults: FaultPlan,
        clock: Clock = "lockstep",
        period_s: float = DEFAULT_PERIOD_S,
        stereo_period_s: float | None = None,
        outputs: Sequence[PlantOutput] = (),
        owns_bus: bool = False,
        secoc_key: bytes | None = None,
    ) -> None:
        if clock not in CLOCKS:
            raise ValueError(f"clock must be one of {', '.join(CLOCKS)}, got {clock!r}")
        if not MIN_PERIOD_S - 1e-12 <= period_s <= MAX_PERIOD_S + 1e-12:
            raise ValueError(
                f"period_s {period_s} is outside {MIN_PERIOD_S}..{MAX_PERIOD_S} s (10–100 Hz)"
            )
        if stereo_period_s is not None and stereo_period_s <= 0:
            raise ValueError("stereo_period_s must be > 0 (or None for no stereo)")
        self.model = model
        self.bus = bus
        self.codec = codec
        self.nodes = nodes
        self.faults = faults
        self.clock: Clock = clock
        self.period_s = period_s
        self.stereo_period_s = stereo_period_s
        self.outputs = list(outputs)
        self.stats = BusStats(bitrate_bit_s=1_000_000)
        self.counters = PlantCounters()
        self.lateness = Lateness(deadline_s=period_s / 2)
        self.secoc = (
            SecOcReceiver(secoc_key, secured_ids=(codec.info(n).frame_id for n in SECURED))
            if secoc_key is not None
            else None
        )
        """Authenticated mode: the drives verify every command frame (``drivers.secoc``)."""
        self._owns_bus = owns_bus
        self._sync_sequence = SequenceChecker()
        self._sync_id = codec.info(SYNC_MESSAGE).frame_id
        self._canopen = nodes.canopen
        self._canopen_nodes: tuple[BusNode, ...] = (
            (*nodes.wheels, *nodes.steering) if nodes.canopen is not None else ()
        )
        self._sync_counter = nodes.sync_counter
        self._node_sent_ids = frozenset(
            m.frame_id for m in codec.messages if m.sender != PILOT_NODE
        ) | (nodes.canopen.sent_ids if nodes.canopen is not None else frozenset())
        self._all_nodes: tuple[BusNode, ...] = tuple(nodes)
        self._addressees: dict[int, BusNode] = {
            m.frame_id: nodes.by_name(m.node)
            for m in codec.messages
            if m.sender == PILOT_NODE and m.node is not None
        }
        """Commands go to the node they address; NMT (and unknown ids) to every node."""
        self._steps = 0
        self._cycle = 0
        self._last_sync: int | None = None
        self._delayed_tx = DelayLine()
        self._delayed_rx = DelayLine()
        self._releasing = False
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False
        self._powered = False
        self._workers: RenderWorkers | None = None

    # ------------------------------------------------------------------ construction

    @classmethod
    def create(
        cls,
        scenario: Scenario,
        *,
        bus: can.BusABC,
        params: RoverParams = DEFAULT_PARAMS,
        clock: Clock = "lockstep",
        period_s: float = DEFAULT_PERIOD_S,
        extra_faults: Sequence[FaultSpec] = (),
        stereo_period_s: float | Literal["scenario"] | None = "scenario",
        outputs: Sequence[PlantOutput] = (),
        encoder_offsets_ticks: Sequence[int] = (0, 0, 0, 0, 0, 0),
        owns_bus: bool = False,
        render_workers: bool = False,
        drives: Literal["rocky7", "cia402"] = "rocky7",
        secoc_key: bytes | None = None,
    ) -> Plant:
        """Build the world of ``scenario``, its nine nodes and its fault plan on ``bus``.

        The faults are the scenario's plus ``extra_faults`` (the command line's).
        ``stereo_period_s`` defaults to the scenario's (None when it disables stereo);
        pass None for no stereo, or a period in seconds of sim time. ``render_workers``
        renders the pair in two processes beside the plant (``vcan_sim.plant.render_workers``:
        the same images, delivered while the plant goes on); if they cannot start, the
        plant says so in its log and draws the pairs itself. The nodes boot at once:
        their boot-up heartbeats are on the bus when this returns.
        """
        codec = Codec.load()
        imu_seed, fault_seed = np.random.SeedSequence(scenario.seed).spawn(2)
        model = RoverModel.create(scenario, params)
        try:
            nodes = (build_cia402_nodes if drives == "cia402" else build_nodes)(
                codec=codec,
                hardware=model,
                params=params,
                imu_rng=np.random.default_rng(imu_seed),
                encoder_offsets_ticks=encoder_offsets_ticks,
            )
            faults = FaultPlan(
                (*scenario.faults, *extra_faults),
                codec=codec,
                rng=np.random.default_rng(fault_seed),
                owners=nodes.canopen.owners if nodes.canopen is not None else None,
            )
            if stereo_period_s == "scenario":
                stereo_period_s = scenario.stereo.period_s if scenario.stereo.enabled else None
            plant = cls(
                model=model,
                bus=bus,
                codec=codec,
                nodes=nodes,
                faults=faults,
                clock=clock,
                period_s=period_s,
                stereo_period_s=stereo_period_s,
                outputs=outputs,
                owns_bus=owns_bus,
                secoc_key=secoc_key,
            )
            if render_workers and stereo_period_s is not None:
                try:
                    plant._workers = RenderWorkers(
                        scenario,
                        params,
                        make_frame=model.stereo_cameras.frame,
                        deliver=plant._deliver_stereo,
                    )
                except RenderWorkerError as exc:  # the same images, drawn here
                    LOG.warning("plant: %s; the plant renders the stereo pairs itself", exc)
        except BaseException:
            model.close()
            raise
        plant.power_on()
        return plant

    # ------------------------------------------------------------------ state

    @property
    def sim_time_s(self) -> float:
        """Simulated time: physics cycles run × period (exact, no accumulated error)."""
        return self._steps * self.period_s

    @property
    def cycle(self) -> int:
        """The extended counter of the last accepted SYNC (0 before the first)."""
        return self._cycle

    @property
    def render_workers(self) -> RenderWorkers | None:
        """The render workers (``Plant.create(render_workers=True)``), else None."""
        return self._workers

    def truth(self) -> TruthSample:
        """Ground truth now (for tests and reports; the pilot never sees it)."""
        with self._lock:  # pybullet is not thread-safe: never read it beside the loop
            return TruthSample(
                cycle=self._cycle, sim_time_s=self.sim_time_s, pose=self.model.truth_pose()
            )

    def node_outcomes(self) -> dict[str, tuple[int, dict[str, int]]]:
        """Per rocky7 node: frames received and their outcomes (``EcuNode.outcomes``)."""
        with self._lock:
            return {
                node.name: (node.received, node.outcomes())
                for node in self.nodes
                if isinstance(node, EcuNode)
            }

    def rejected_by_nodes(self) -> dict[str, dict[str, int]]:
        """Per node, the frames it rejected by reason (``{"WD_LF": {"bad_crc": 2}}``)."""
        return {node.name: dict(node.rejected) for node in self.nodes if node.rejected}

    # ------------------------------------------------------------------ lifecycle

    def power_on(self) -> None:
        """Boot every node (boot-up heartbeats) and sample the rover at rest (idempotent)."""
        with self._lock:
            if self._powered:
                return
            self._powered = True
            now_s = self.sim_time_s
            self.faults.nodes.apply(self.nodes, now_s=now_s)
            for node in self.nodes:
                node.power_on(now_s)
                node.after_step(now_s, 0.0)
            self._flush()

    def start(self) -> None:
        """Run the plant loop on a thread until :meth:`stop`."""
        if self._thread is not None:
            raise RuntimeError("the plant is already running")
        self._stop.clear()
        self._thread = threading.Thread(target=self.run, name=f"plant-{self.clock}", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the loop thread (if any) and wait for it."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def close(self) -> None:
        """Stop, close the physics model and, when the plant owns it, the bus (idempotent)."""
        self.stop()
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._workers is not None:
                self._workers.close()
            self.model.close()
            if self._owns_bus:
                self.bus.shutdown()

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def run(self, stop: threading.Event | None = None, *, until_s: float | None = None) -> None:
        """The plant loop in the calling thread, until ``stop`` (or :meth:`stop`) is set
        or, with ``until_s``, sim time reaches it."""
        stop_event = stop or self._stop

        def running() -> bool:
            if stop_event.is_set() or self._stop.is_set():
                return False
            return until_s is None or self.sim_time_s < until_s - 1e-9

        if self.clock == "lockstep":
            while running():
                self.step_once(timeout_s=_POLL_S)
        else:
            self._run_wall(running)

    # ------------------------------------------------------------------ receiving

    def step_once(self, *, timeout_s: float = 0.0) -> bool:
        """Receive one frame (waiting up to ``timeout_s``) and handle it; False if none."""
        msg = self.bus.recv(timeout=timeout_s)
        if msg is None:
            return False
        self.handle(msg)
        return True

    def poll(self) -> int:
        """Handle every frame already received (never waits); returns how many."""
        handled = 0
        while self.step_once(timeout_s=0.0):
            handled += 1
        return handled

    def handle(self, msg: can.Message) -> None:
        """One frame from the bus. Never raises: problems are counted."""
        with self._lock:
            now_s = self.sim_time_s
            self.stats.record_rx(msg, now_s=now_s)
            if msg.arbitration_id in self._node_sent_ids and not msg.is_extended_id:
                self.stats.record_ignored()  # a node's frame (udp_multicast echoes our own)
                return
            try:
                self._release_due_rx()
                if not self.faults.frames:
                    self._dispatch(msg)
                    if msg.arbitration_id == self._sync_id and msg.timestamp > 0:
                        self._note_sync_lag(msg.timestamp)
                    return
                for release in self.faults.frames.apply(msg, now_s=now_s):
                    if release.at_s > now_s + 1e-9:
                        self._delayed_rx.push(release)
                    else:
                        self._dispatch(release.message)
            except Exception:
                self.counters.handler_errors += 1
                LOG.exception("plant: error while handling frame 0x%03X", msg.arbitration_id)

    def _dispatch(self, msg: can.Message) -> None:
        if self._canopen is not None and self._canopen.claims(msg):
            self.stats.record_accepted()
            now_s = self.sim_time_s
            for drive in self._canopen_nodes:
                drive.receive_frame(msg, now_s=now_s)  # type: ignore[union-attr]
            self._flush(self._canopen_nodes)
            return
        secured = self.secoc is not None and msg.arbitration_id in self.secoc.secured_ids
        result = self._verify(msg) if secured else self.codec.decode(msg)
        if isinstance(result, Frame):
            self.stats.record_accepted()
        else:
            self.stats.record_rejection(result)
        if result.frame_id == self._sync_id:
            self._on_sync(result)
            return
        now_s = self.sim_time_s
        addressee = self._addressees.get(result.frame_id)
        listeners: Sequence[BusNode] = self._all_nodes if addressee is None else (addressee,)
        for node in listeners:
            node.receive(result, now_s=now_s)
        self._flush(listeners)

    def _note_sync_lag(self, sent_s: float) -> None:
        now_s = time.time()
        report = self.lateness.note_sync(lag_s=now_s - sent_s, now_s=now_s)
        self.counters.late_syncs = self.lateness.missed_syncs
        if report is not None:
            LOG.warning("%s", report)

    def _verify(self, msg: can.Message) -> Frame | Rejection:
        """A secured command: its authentic PDU decoded, or why it was refused."""
        assert self.secoc is not None
        verified = self.secoc.verify(msg)
        if isinstance(verified, Verdict):
            info = self.codec.info_by_id(msg.arbitration_id)
            return Rejection(
                RejectReason(verified.value),
                msg.arbitration_id,
                info.name if info is not None else None,
                verified.value,
                msg.timestamp,
            )
        return self.codec.decode(verified)

    def _on_sync(self, result: Frame | Rejection) -> None:
        if isinstance(result, Rejection) or not self._sync_sequence.check(
            result.frame_id, result.sequence
        ):
            self.counters.syncs_rejected += 1
            if isinstance(result, Frame):
                self.stats.record_rejection(
                    Rejection(
                        RejectReason.REPEATED_COUNTER,
                        result.frame_id,
                        result.name,
                        f"SYNC {result.sequence} repeated",
                        result.timestamp_s,
                    )
                )
            return
        counter = result.sequence
        if self._last_sync is not None:
            self._cycle += self._sync_counter.step(self._last_sync, counter)
        else:
            self._cycle = self._sync_counter.cycle_of_first(counter)
        self._last_sync = counter
        if self.clock == "lockstep":
            self._physics_cycle()
        now_s = self.sim_time_s
        for node in self.nodes:
            node.answer_sync(counter, now_s)
        self._flush()
        self._release_due_rx()

    def _release_due_rx(self) -> None:
        """Hand the nodes the received frames a delay fault held until now."""
        if self._releasing or not len(self._delayed_rx):
            return
        self._releasing = True
        try:
            for msg in self._delayed_rx.due(self.sim_time_s):
                self._dispatch(msg)
        finally:
            self._releasing = False

    # ------------------------------------------------------------------ the cycle

    def _physics_cycle(self) -> None:
        """One period of physics with the electronics around it (see the module doc)."""
        dt_s = self.period_s
        self.faults.nodes.apply(self.nodes, now_s=self.sim_time_s)
        for node in self.nodes:
            node.actuate(dt_s)
        self.model.step(dt_s)
        self._steps += 1
        self.counters.cycles += 1
        now_s = self.sim_time_s
        for node in self.nodes:
            node.after_step(now_s, dt_s)
        if self.stereo_period_s is not None and frame_taken(
            self._steps, dt_s=dt_s, period_s=self.stereo_period_s
        ):
            self._take_stereo(now_s)
        if self.outputs:
            sample = self.truth()
            for output in self.outputs:
                output.truth(sample)

    def _take_stereo(self, now_s: float) -> None:
        """The pair at the pose of this SYNC: to the render workers, or drawn here."""
        if self._workers is not None:
            try:
                self._workers.submit(
                    cycle=self._cycle, stamp_s=now_s, views=self.model.stereo_views()
                )
                return
            except RenderWorkerError:
                pass  # said once by the workers; drawn here from now on
        self._deliver_stereo(self.model.render_stereo(cycle=self._cycle, stamp_s=now_s))

    def _deliver_stereo(self, frame: StereoFrame) -> None:
        """A rendered pair to the outputs (from the render workers' collector thread)."""
        self.counters.stereo_frames += 1
        for output in self.outputs:
            output.stereo(frame)

    def _flush(self, nodes: Sequence[BusNode] | None = None) -> None:
        """Send what the nodes (default: all) queued, lowest id first, and what delays
        have released."""
        now_s = self.sim_time_s
        queued = [msg for node in nodes or self._all_nodes for msg in node.take_outbox()]
        queued.sort(key=lambda m: m.arbitration_id)
        frames = self.faults.frames
        for msg in queued:
            if not frames:
                self._send(msg, now_s)
                continue
            for release in frames.apply(msg, now_s=now_s):
                if release.at_s > now_s + 1e-9:
                    self._delayed_tx.push(release)
                else:
                    self._send(release.message, now_s)
        for msg in self._delayed_tx.due(now_s):
            self._send(msg, now_s)
        if frames:
            self.counters.faults_applied = dict(frames.applied)

    def _send(self, msg: can.Message, now_s: float) -> None:
        try:
            self.bus.send(msg)
        except can.CanError as exc:
            self.counters.tx_errors += 1
            LOG.warning("plant: could not send 0x%03X: %s", msg.arbitration_id, exc)
            return
        self.stats.record_tx(msg, now_s=now_s)

    # ------------------------------------------------------------------ wall clock

    def _run_wall(self, running: Callable[[], bool]) -> None:
        next_step = time.monotonic() + self.period_s
        while running():
            wait_s = next_step - time.monotonic()
            if wait_s > 0:
                msg = self.bus.recv(timeout=min(wait_s, _POLL_S))
                if msg is not None:
                    self.handle(msg)
                continue
            with self._lock:
                try:
                    self._physics_cycle()
                    self._flush()
                    self._release_due_rx()
                except Exception:
                    self.counters.handler_errors += 1
                    LOG.exception("plant: error in the physics cycle")
            next_step += self.period_s
            if time.monotonic() > next_step:
                self.counters.overruns += 1
                report = self.lateness.note_overrun(now_s=time.time())
                if report is not None:
                    LOG.warning("%s", report)
                next_step = time.monotonic() + self.period_s
