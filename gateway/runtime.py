"""The service runtime of ``morca pilot``: the one composition root (DESIGN §1–§3).

It wires the pilot (pure logic), the drivers (CAN) and the links (MAVLink, Zenoh), and
runs the cycle of DESIGN §3 on one thread::

    tick      = clock.next_tick()                     # wall: paced; lockstep: at once
    k         = rover.send_sync()                     # SYNC(k)
    samples   = rover.collect(k, timeout_s=...)       # the answers to SYNC k
    elevation = perception.for_cycle(k)               # maps finished off-cycle (wall) or
                                                      # the frame of SYNC k - L (lockstep)
    out       = pilot.step(now_s, dt_s, samples, elevation=...)
    sent      = drive_power.setpoints(out.setpoints)  # energise, or brake then release
    rover.send_setpoints(sent)                        # 6 WHEEL_CMD + 2 STEER_CMD
    events → zenoh ``events`` + MAVLink STATUSTEXT; telemetry at its rate; MAVLink poll;
    state.dir (pose checkpoint, origin and home, parameters, mission); systemd watchdog

At start the state kept in ``state.dir`` is restored (``gateway.restart``): after a
restart the pilot resumes from its pose checkpoint and refuses to arm until the operator
confirms the pose or re-localizes.

Stopping (SIGTERM, ``run``'s ``stop`` event) goes through the same cycle: the pilot is
disarmed, arming is refused, the cycle runs on until the drives are braked and off (at
most ``STOP_TIMEOUT_S``), then ``stop()`` leaves the bus safe: idle (zero) commands, NMT
DISABLE_DRIVES, then NMT STOP as the last frames.
"""

from __future__ import annotations

import dataclasses
import gc
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can

from drivers import secoc
from drivers.bus_config import BusConfig, open_bus
from drivers.codec import Codec
from drivers.drive_power import DrivePower
from drivers.lifecycle import LifecycleState
from drivers.rejection_watch import RejectionWatch
from drivers.rover_config import RoverBusConfig
from gateway import events as service_events
from gateway.config import GeometrySection, ServiceConfig, configured_origin
from gateway.cycle_clock import LockstepClock, Tick, WallClock
from gateway.drive_profile import build_rover_bus
from gateway.mavlink import events as mavlink_events
from gateway.mavlink.settings import LinkSettings
from gateway.mavlink.signing import SigningPolicy
from gateway.mavlink.vehicle import MavlinkVehicle
from gateway.perception import Perception
from gateway.pilot_vehicle import Health, PilotVehicle
from gateway.restart import Keeper, localize_request
from gateway.sd_notify import Notifier
from gateway.state_dir import StateDir
from gateway.telemetry import ServiceHealth, TelemetryBuilder, event_message
from gateway.zenoh_link import ZenohLink
from pilot import events as pilot_events
from pilot.avoidance import AvoidanceParams
from pilot.commands import ForwardTuning
from pilot.elevation import ElevationMap, ElevationMapper, ElevationParams
from pilot.estimation import PositionEstimator
from pilot.geometry import RoverGeometry
from pilot.layer import PilotingLayer
from pilot.motion import WheelCoordinator
from pilot.outputs import CycleOutput
from pilot.params import PilotParams
from pilot.types import Event, Samples, Setpoints, Severity

log = logging.getLogger(__name__)

SIGNING_STATE_FILE = "mavlink-signing.json"
_LOG_LEVELS = {
    Severity.EMERGENCY: logging.CRITICAL,
    Severity.ALERT: logging.CRITICAL,
    Severity.CRITICAL: logging.CRITICAL,
    Severity.ERROR: logging.ERROR,
    Severity.WARNING: logging.WARNING,
    Severity.NOTICE: logging.INFO,
    Severity.INFO: logging.INFO,
    Severity.DEBUG: logging.DEBUG,
}
"""Every event also goes to the journal (systemd), at the level of its severity."""

STOP_TIMEOUT_S = 3.0
"""Longest wait (monotonic) for the brakes when the service is asked to stop."""
LOCALIZE_TIMEOUT_S = 5.0
"""Longest a zenoh ``localize`` query waits for the cycle to apply it."""
LOAD_SMOOTHING_S = 1.0
"""Time constant of the cycle load reported in SYS_STATUS."""
STEREO_RECENT_S = 2.0
"""An elevation map this recent makes the stereo healthy in SYS_STATUS (or
``perception.max_map_age_s`` when set)."""


def rover_geometry(section: GeometrySection) -> RoverGeometry:
    """The wheel geometry of ``[rover.geometry]``."""
    front, middle, rear = section.wheel_x_m
    return RoverGeometry(
        wheel_radius_m=section.wheel_radius_m,
        track_m=section.track_m,
        wheel_x_m=(front, middle, rear),
        pivot_x_m=section.pivot_x_m,
        steer_limit_rad=section.steer_limit_rad,
    )


def build_pilot(config: ServiceConfig) -> tuple[PilotingLayer, ElevationMapper]:
    """The pilot with its components, from the configuration: the estimator, the wheel
    coordinator and the controllers on the configured geometry, the avoidance footprint
    and the elevation grid's near edge (the rover's front) from it too."""
    g = config.rover.geometry
    geometry = rover_geometry(g)
    mapper = ElevationMapper(ElevationParams(grid_near_x_m=g.front_x_m))
    pilot = PilotingLayer(
        estimator=PositionEstimator(geometry),
        coordinator=WheelCoordinator(geometry),
        tuning=ForwardTuning(geometry=geometry, front_x_m=g.front_x_m),
        mapper=mapper,
        params=PilotParams(
            cruise_speed_m_s=config.pilot.cruise_speed_m_s,
            final_condition_enabled=config.pilot.final_condition,
            max_map_age_s=config.perception.max_map_age_s,
            avoidance=AvoidanceParams(
                body_half_length_m=g.half_length_m, body_half_width_m=g.half_width_m
            ),
        ),
    )
    return pilot, mapper


def link_settings(config: ServiceConfig) -> LinkSettings:
    m = config.mavlink
    return LinkSettings(
        address=m.address,
        system_id=m.system_id,
        component_id=m.component_id,
        signing=SigningPolicy(m.signing),
        key_file=Path(m.key_file) if m.signing != "off" else None,
        state_file=Path(config.state.dir) / SIGNING_STATE_FILE if m.signing != "off" else None,
        stream_rates_hz=dict(m.stream_rates_hz),
    )


class PilotService:
    """``morca pilot``: owns the bus side, the links and the cycle (one thread)."""

    def __init__(
        self,
        config: ServiceConfig,
        *,
        bus: can.BusABC | None = None,
        notifier: Notifier | None = None,
        zenoh: bool = True,
    ) -> None:
        self.config = config
        cycle = config.cycle
        self._owns_bus = bus is None
        self.bus = (
            bus
            if bus is not None
            else open_bus(
                BusConfig(
                    interface=config.can.interface,
                    channel=config.can.channel,
                    bitrate_bit_s=config.can.bitrate,
                    options=dict(config.can.options),
                )
            )
        )
        try:
            self._build(config, zenoh=zenoh)
        except BaseException:
            if self._owns_bus:  # release the bus opened above, then report why
                self.bus.shutdown()
            raise
        self.notifier = notifier if notifier is not None else Notifier()
        self.telemetry = TelemetryBuilder()
        rate = config.zenoh.telemetry_rate_hz
        self._telemetry_every = max(1, round(cycle.rate_hz / rate))
        self._answer_timeout_s = cycle.answer_timeout_s
        self._last_watchdog_s = float("-inf")
        self._status: dict[str, Any] = {}
        self.cycles = 0
        self.last_output: CycleOutput | None = None
        self.on_cycle: Callable[[Tick, CycleOutput], None] | None = None
        self._started = False
        self._stopping = False
        self._stopped = False

    def _build(self, config: ServiceConfig, *, zenoh: bool) -> None:
        """Everything after the bus; the MAVLink socket is closed again if zenoh fails."""
        cycle = config.cycle
        codec = Codec.load(Path(config.can.dbc) if config.can.dbc else None)
        self.rover = build_rover_bus(
            self.bus,
            config.drives,
            codec=codec,
            config=RoverBusConfig(
                max_steer_angle_rad=config.rover.geometry.steer_limit_rad,
                cycle_rate_hz=cycle.rate_hz,
                silent_after_cycles=cycle.silent_cycles,
            ),
            bitrate_bit_s=config.can.bitrate,
            secoc=(
                secoc.SecOcSender(secoc.load_key(Path(config.can.key_file)))
                if config.can.authentication == "secoc"
                else None
            ),
        )
        self.drive_power = DrivePower(self.rover)
        self.rejections = RejectionWatch()
        self.lockstep = cycle.clock == "lockstep"
        self.clock: WallClock | LockstepClock = (
            LockstepClock(cycle.rate_hz) if self.lockstep else WallClock(cycle.rate_hz)
        )
        self.pilot, mapper = build_pilot(config)
        geometry = rover_geometry(config.rover.geometry)
        self.keeper = Keeper(
            StateDir(Path(config.state.dir)),
            checkpoint_rate_hz=config.state.checkpoint_rate_hz,
            wheel_radius_m=geometry.wheel_radius_m,
        )
        geo, geo_events = self.keeper.load_geo(configured_origin(config))
        self.vehicle = PilotVehicle(self.pilot, origin=geo.origin, home=geo.home)
        self.perception = Perception(
            mapper,
            lockstep=self.lockstep,
            latency_cycles=round(config.perception.latency_s * cycle.rate_hz),
            stereo_period_s=config.perception.stereo_period_s,
            dt_s=1.0 / cycle.rate_hz,
            frame_timeout_s=config.perception.frame_timeout_s,
        )
        settings = link_settings(config)
        self.mavlink = MavlinkVehicle(self.vehicle, settings)
        self._pending_events = geo_events + self.keeper.restore(
            self.pilot, self.vehicle, self.mavlink.missions
        )
        self._requests: queue.Queue[tuple[bytes | None, queue.Queue[dict[str, object]]]] = (
            queue.Queue()
        )
        self._load = 0.0
        self._last_map_s = -math.inf
        try:
            self.zenoh: ZenohLink | None = (
                ZenohLink.open(config.zenoh, config.rover.id) if zenoh else None
            )
        except BaseException:
            self.mavlink.close()
            raise

    # -- life cycle ----------------------------------------------------------------

    def start(self) -> None:
        """Configure the drivers, start the nodes, subscribe, tell systemd READY."""
        self.rover.configure()
        self.rover.start_nodes()
        self.perception.start()
        if self.zenoh is not None:
            self.zenoh.subscribe("stereo", self.perception.submit)
            self.zenoh.declare_status(lambda: dict(self._status))
            self.zenoh.declare_request("localize", self._localize)
        self._started = True
        if self.config.cycle.clock == "wall":
            self._freeze_heap()
        self.notifier.ready("cycling")

    @staticmethod
    def _freeze_heap() -> None:
        """Move everything set up so far out of the garbage collector's sight, so that a
        full collection does not overrun a wall-clock cycle (``docs/deployment.md``, "Cycle
        timing"). Frozen objects are still freed by reference counting; ``stop`` unfreezes.
        """
        gc.collect()
        gc.freeze()

    def run(self, stop: threading.Event, *, max_cycles: int | None = None) -> None:
        """Cycle until ``stop`` is set (or ``max_cycles``), then ``stop()`` the service."""
        if not self._started:
            self.start()
        try:
            deadline_s = math.inf
            while max_cycles is None or self.cycles < max_cycles:
                if stop.is_set() and not self._stopping:
                    self.begin_stop()
                    deadline_s = time.monotonic() + STOP_TIMEOUT_S
                if self._stopping and (
                    self.rover.state is not LifecycleState.ACTIVE or time.monotonic() > deadline_s
                ):
                    break
                self.run_cycle()
        except Exception:
            log.exception("the cycle failed: braking the rover and stopping the service")
            raise
        finally:
            self.stop()

    @property
    def status(self) -> dict[str, Any]:
        """The last ``telemetry/state`` (what the ``status`` queryable answers)."""
        return dict(self._status)

    def begin_stop(self) -> None:
        """Disarm and refuse arming from now on; the cycle then brakes the wheels."""
        self._stopping = True
        self.notifier.stopping()
        self.vehicle.refuse_arming("the pilot service is stopping")
        if self.pilot.armed:
            self.pilot.disarm()

    def _localize(self, payload: bytes | None) -> dict[str, object]:
        """A zenoh ``localize`` query (zenoh's thread): applied by the next cycle."""
        answer: queue.Queue[dict[str, object]] = queue.Queue(maxsize=1)
        self._requests.put((payload, answer))
        try:
            return answer.get(timeout=LOCALIZE_TIMEOUT_S)
        except queue.Empty:
            return {"accepted": False, "reason": "the pilot did not answer in time"}

    def run_cycle(self) -> CycleOutput:
        """One cycle of DESIGN §3 (see the module docstring)."""
        tick = self.clock.next_tick()
        started_s = time.perf_counter()
        rover = self.rover
        k = rover.send_sync()
        samples = rover.collect(k, timeout_s=self._answer_timeout_s)
        # Events raised outside a cycle (the mission kept in state.dir) take its time.
        extra = [dataclasses.replace(e, time_s=tick.now_s) for e in self._pending_events]
        self._pending_events = []
        elevation = self.perception.for_cycle(k, extra, tick.now_s)
        while not self._requests.empty():  # zenoh localize queries: before the step
            payload, answer = self._requests.get_nowait()
            answer.put(localize_request(self.vehicle, payload))
        out = self.pilot.step(tick.now_s, tick.dt_s, samples, elevation=elevation)
        setpoints = self.drive_power.setpoints(out.setpoints, samples, tick.now_s)
        if setpoints is not None:
            rover.send_setpoints(setpoints)
        self.vehicle.update(out.telemetry, samples.imu, samples)
        if elevation is not None:
            self._last_map_s = tick.now_s
        self.vehicle.update_health(self._health(tick.now_s))
        # One time base for every event of the cycle: the drivers and the endpoint stamp
        # theirs on clocks of their own.
        link_events = self.mavlink.drain_events()
        links = [
            *rover.drain_events(),
            *self.rejections.update(rover.stats, now_s=tick.now_s),
            *link_events,
            *self.vehicle.drain_events(),
        ]
        events = [*out.events, *extra, *(dataclasses.replace(e, time_s=tick.now_s) for e in links)]
        self._report(events)
        if k % self._telemetry_every == 0:
            health = ServiceHealth(
                cycle_overruns=self.clock.overruns,
                bus=rover.statistics(),
                nodes=samples.node_health,
                answers=rover.node_counters,
            )
            self._status = self.telemetry.state(out.telemetry, health)
        if self.zenoh is not None:
            self._publish(out, samples, setpoints or out.setpoints, elevation, k)
        self.mavlink.poll(tick.now_s)
        self.keeper.missions.save_if_changed(self.mavlink.missions.items)
        self._pending_events += self.keeper.after_cycle(
            tick.now_s,
            out.telemetry,
            self.vehicle,
            [w.position_rad if w.valid else None for w in samples.wheels],
            params_changed=any(e.spec is mavlink_events.PARAM_SET for e in link_events),
        )
        self._watchdog()
        busy = (time.perf_counter() - started_s) / self.clock.period_s
        self._load += (busy - self._load) * min(1.0, self.clock.period_s / LOAD_SMOOTHING_S)
        self.cycles += 1
        self.last_output = out
        if self.on_cycle is not None:
            self.on_cycle(tick, out)
        return out

    def stop(self) -> None:
        """Leave the bus safe (zero commands, drives off, NMT STOP last), close links."""
        if self._stopped:
            return
        self._stopped = True
        if not self._stopping:
            self.notifier.stopping()
        try:
            if self.rover.state is LifecycleState.ACTIVE:
                self.drive_power.brake_to_rest(
                    period_s=self.clock.period_s,
                    answer_timeout_s=self._answer_timeout_s,
                    timeout_s=STOP_TIMEOUT_S,
                    pace=not self.lockstep,
                )
                self.rover.deactivate()
            else:
                self.rover.send_setpoints(
                    Setpoints.stop(len(self.rover.wheels), len(self.rover.steers))
                )
                self.rover.disable_drives()
            self.rover.stop_nodes()
            self.rover.finalize()
        finally:
            self.perception.stop()
            self.keeper.close()
            self.mavlink.close()
            if self.zenoh is not None:
                self.zenoh.close()
            if self._owns_bus:
                self.bus.shutdown()
            self.notifier.close()
            if self.config.cycle.clock == "wall":
                gc.unfreeze()

    # -- parts of the cycle --------------------------------------------------------

    def _health(self, now_s: float) -> Health:
        # Both drive profiles' wheel drivers report the drives' bus voltage.
        readings = (getattr(w, "bus_voltage_v", None) for w in self.rover.wheels)
        volts = [v for v in readings if isinstance(v, float)]
        recent_s = self.config.perception.max_map_age_s or STEREO_RECENT_S
        return Health(
            bus_voltage_v=sum(volts) / len(volts) if volts else None,
            load=self._load,
            stereo_expected=self.zenoh is not None and self._last_map_s > -math.inf,
            stereo_recent=now_s - self._last_map_s <= recent_s,
        )

    def _report(self, events: list[Event]) -> None:
        for event in events:
            log.log(
                _LOG_LEVELS.get(event.severity, logging.INFO), "%s: %s", event.kind, event.message
            )
            seq = event.data.get("seq")
            if event.spec is pilot_events.COMMAND_DONE and isinstance(seq, int):
                self.mavlink.report_item_reached(seq)
            elif event.spec is pilot_events.MISSION_COMPLETE:
                self.vehicle.mission_complete()
            if not event.spec.texted_by_endpoint and event.spec not in service_events.RESTATED:
                self.mavlink.report_event(event)
            if self.zenoh is not None:
                self.zenoh.publish_json("events", event_message(event))

    def _publish(
        self,
        out: CycleOutput,
        samples: Samples,
        sent: Setpoints,
        elevation: ElevationMap | None,
        k: int,
    ) -> None:
        assert self.zenoh is not None
        if elevation is not None:
            self.zenoh.publish_json(
                "telemetry/elevation", self.telemetry.elevation(elevation, out.telemetry)
            )
        if k % self._telemetry_every:
            return
        tel = out.telemetry
        self.zenoh.publish_json("telemetry/pose", self.telemetry.pose(tel))
        self.zenoh.publish_json("telemetry/wheels", self.telemetry.wheels(tel, samples, sent))
        if samples.imu is not None:
            self.zenoh.publish_json("telemetry/imu", self.telemetry.imu(tel, samples.imu))
        self.zenoh.publish_json("telemetry/state", self._status)

    def _watchdog(self) -> None:
        interval = self.notifier.watchdog_interval_s
        if interval is None:
            return
        now = time.monotonic()
        if now - self._last_watchdog_s >= interval:
            self.notifier.watchdog()
            self._last_watchdog_s = now


__all__ = [
    "STOP_TIMEOUT_S",
    "PilotService",
    "build_pilot",
    "link_settings",
]
