"""``InProcessRig``: ``morca pilot``'s service in this process against the plant.

More: ``docs/harness.md`` (vcan_sim.harness.in_process).
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import threading
import time
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Any, Literal

import can
import zenoh

from drivers.bus_config import BusConfig, open_bus
from gateway import stereo_wire
from gateway.config import ZenohSection, load_config
from gateway.runtime import PilotService
from gateway.zenoh_link import ZenohLink, rover_key, session_config
from vcan_sim.harness.ground_station import GroundStation
from vcan_sim.harness.netns import PrivateNetns
from vcan_sim.harness.processes import CAN_BUS, Observer, PlantProcess
from vcan_sim.harness.recording import PilotRecorder, PlantRecorder, Recording
from vcan_sim.harness.rig import RigBase, RigError, RigSettings, free_zenoh_endpoint
from vcan_sim.plant.loop import Plant, PlantOutput
from vcan_sim.plant.outputs import ZenohOutput, wait_for_subscriber
from vcan_sim.plant.rovers import ROVERS, pilot_config

ZENOH_READY_TIMEOUT_S = 10.0
TRUTH_RATE_HZ = 10.0
THREAD_JOIN_S = 20.0
_channels = itertools.count()

PlantRunner = Literal["thread", "caller", "process"]


@dataclass(frozen=True, slots=True, kw_only=True)
class InProcessSettings(RigSettings):
    """``RigSettings`` and how this rig wires them (see the module docstring).

    ``plant_outputs`` go beside the rig's own.
    """

    can: str = "virtual"
    plant: PlantRunner = "thread"
    service_thread: bool = False
    zenoh: bool = True
    plant_zenoh: ZenohSection | None = None
    pilot_listen: tuple[str, ...] = ()
    """Zenoh endpoints the pilot's session listens on, for tools outside the rig
    (``morca telemetry -e``); it connects to the plant's session either way."""
    render_workers: bool = True
    plant_outputs: tuple[PlantOutput, ...] = ()


class InProcessRig(RigBase):
    """Plant + service + links for one run (see the module docstring)."""

    settings: InProcessSettings

    def __init__(self, settings: InProcessSettings, recording: Recording | None = None) -> None:
        super().__init__(settings, recording, prefix="morca-rig-")
        self._plant: Plant | None = None
        self.plant_process: PlantProcess | None = None
        self.observer: Observer | None = None
        """With a plant process: the session that records its truth."""
        self.plant_session: zenoh.Session | None = None
        self._service: PilotService | None = None
        self.netns: PrivateNetns | None = None
        self.channel = ""
        """The python-can ``virtual`` channel (another bus on it sees every frame)."""
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._failure: list[BaseException] = []

    @property
    def plant(self) -> Plant:
        """The plant (in this process: ``plant`` "thread" or "caller")."""
        if self._plant is None:
            raise RigError("the plant does not run in this process")
        return self._plant

    @property
    def service(self) -> PilotService:
        if self._service is None:
            raise RigError("the rig is not open")
        return self._service

    # -- set-up ------------------------------------------------------------------------

    def _open(self) -> None:
        s = self.settings
        plant_publishes = s.plant_stereo_period_s is not None or s.plant_zenoh is not None
        in_process = s.plant != "process"
        endpoint = self._open_plant_zenoh() if s.zenoh and in_process and plant_publishes else None
        plant_bus, service_bus = self._open_plant()
        if service_bus is not None:
            self.stack.callback(service_bus.shutdown)
        overrides = self.service_overrides()
        overrides += ['mavlink.address="udpin:127.0.0.1:0"']
        if service_bus is None:  # the service opens its bus from its configuration
            bus = BusConfig.parse(s.can)
            overrides += [
                f"can.interface={json.dumps(bus.interface)}",
                f"can.channel={json.dumps(bus.channel)}",
            ]
        if endpoint is not None:
            overrides += [
                'zenoh.mode="peer"',
                f"zenoh.listen={json.dumps(list(s.pilot_listen))}",
                f"zenoh.connect={json.dumps([endpoint])}",
            ]
        config = load_config(pilot_config(s.rover), overrides=[*overrides, *s.pilot_overrides])
        if plant_bus is not None:
            self._create_plant(plant_bus)
        plant = self._plant
        if plant is not None and s.plant == "thread":
            # The plant answers from the start: a CiA 402 pilot configures its drives
            # (SDO) in ``start``. In lockstep nothing moves before the first SYNC.
            self._start_thread(plant.run, "plant")
        service = self._service = PilotService(config, bus=service_bus, zenoh=s.zenoh)
        self.stack.callback(self._stop_service)
        service.on_cycle = PilotRecorder(self.recording)
        service.start()
        if endpoint is not None and plant is not None and plant.stereo_period_s:
            self._wait_for_stereo_subscriber()
        if s.service_thread:
            self._start_thread(self._run_service, "pilot-service")

    def _open_plant_zenoh(self) -> str:
        """The plant's zenoh session; returns the endpoint the service connects to."""
        s = self.settings
        section = s.plant_zenoh
        endpoint = free_zenoh_endpoint()
        if section is None:
            section = ZenohSection(listen=(endpoint,))
        else:
            endpoint = (section.listen or section.connect)[0]
        try:
            self.plant_session = zenoh.open(session_config(section))
        except Exception as exc:  # zenoh raises its own ZError
            raise RigError(f"cannot open the plant's zenoh session: {exc}") from exc
        self.plant_link = ZenohLink(self.plant_session, s.rover_id)
        self.stack.callback(self.plant_link.close)
        self._plant_endpoint = endpoint
        return endpoint

    def _open_plant(self) -> tuple[can.BusABC | None, can.BusABC | None]:
        """(the plant's bus, None for a plant process; the service's bus, None when the
        service opens it from its configuration)."""
        s = self.settings
        if s.plant == "process":
            self.netns = self.stack.enter_context(PrivateNetns())
            self.plant_process = PlantProcess(
                netns=self.netns,
                settings=s,
                endpoint=f"unixsock-stream/{self.tmp / 'plant.sock'}",
                log_dir=self.tmp,
                contacts=False,
            )
            self.stack.callback(self.plant_process.close)
            observer = self.observer = Observer(
                listen=(),
                connect=(self.plant_process.endpoint,),
                rover_id=s.rover_id,
                recording=self.recording,
            )
            self.stack.callback(observer.close)
            with self.netns.entered():
                return None, open_bus(BusConfig.parse(CAN_BUS))
        if s.can == "virtual":
            self.channel = f"morca-rig-{os.getpid()}-{next(_channels)}"
            return (
                can.Bus(interface="virtual", channel=self.channel),
                can.Bus(interface="virtual", channel=self.channel),
            )
        return open_bus(BusConfig.parse(s.can)), None

    def _create_plant(self, bus: can.BusABC) -> None:
        s = self.settings
        outputs: list[PlantOutput] = [PlantRecorder(self.recording), *s.plant_outputs]
        if self.plant_session is not None:
            outputs.append(
                ZenohOutput(
                    self.plant_link,
                    encode_stereo=stereo_wire.encode,
                    truth_every=max(1, round(s.rate_hz / TRUTH_RATE_HZ)),
                )
            )
        try:
            plant = self._plant = Plant.create(
                s.scenario,
                bus=bus,
                clock=s.clock,
                period_s=1.0 / s.rate_hz,
                stereo_period_s=s.plant_stereo_period_s,
                outputs=outputs,
                owns_bus=True,
                render_workers=s.render_workers,
                drives=s.drives,
                params=ROVERS[s.rover],
                secoc_key=s.can_key,
            )
        except BaseException:
            bus.shutdown()
            raise
        recorder = outputs[0]
        assert isinstance(recorder, PlantRecorder)
        recorder.attach(plant.model)
        self.stack.callback(plant.close)
        self.stack.callback(self._stop_threads)

    def _wait_for_stereo_subscriber(self) -> None:
        """Block until the plant's session knows the service's stereo subscriber."""
        assert self.plant_session is not None
        key = rover_key(self.settings.rover_id, "stereo")
        if not wait_for_subscriber(self.plant_session, key, timeout_s=ZENOH_READY_TIMEOUT_S):
            raise RigError(
                "the pilot's zenoh session did not subscribe to the plant's stereo "
                f"frames within {ZENOH_READY_TIMEOUT_S:g} s"
            )

    def _start_thread(self, target: Any, name: str) -> None:
        thread = threading.Thread(target=self._guarded, args=(target,), name=name, daemon=True)
        self._threads.append(thread)
        thread.start()

    def _guarded(self, target: Any) -> None:
        try:
            target(self._stop)
        except BaseException as exc:
            self._failure.append(exc)

    def _run_service(self, stop: threading.Event) -> None:
        self.service.run(stop)

    # -- running -----------------------------------------------------------------------

    @property
    def mavlink_port(self) -> int:
        return int(self.service.mavlink.local_address[1])

    @property
    def sim_time_s(self) -> float:
        if self._plant is not None:
            return self._plant.sim_time_s
        truth = self.recording.truth
        return truth[-1].sim_time_s if truth else 0.0

    def sockets(self) -> AbstractContextManager[None]:
        """Nothing to enter: the ground station's socket is on this machine's loopback."""
        return contextlib.nullcontext()

    def ground_station(self, **options: Any) -> GroundStation:
        """A ground station on the service's MAVLink port, signed with the rig's key.

        With the service cycling here, its waiting runs the cycles and its clock is sim
        time; with the service on its thread, it waits on its socket, on the wall clock.
        """
        if self.settings.service_thread:
            defaults: dict[str, Any] = {"clock": time.monotonic}
        else:
            defaults = {"advance": self.cycle, "clock": lambda: self.sim_time_s}
        return GroundStation(self.mavlink_port, **{"key": self.key or None, **defaults, **options})

    def viz_zenoh(self) -> ZenohSection:
        """A zenoh session for a view: connected to the plant's, listening on a free
        loopback endpoint of its own, which the pilot's session then connects to."""
        return ZenohSection(listen=(free_zenoh_endpoint(),), connect=(self._plant_endpoint,))

    def wait_for_view(self, rover_id: str, *, timeout_s: float) -> bool:
        """Whether the plant's and the pilot's sessions know a view's subscribers within
        ``timeout_s`` (so it hears the run from the first cycle)."""
        pilot = self.service.zenoh
        if self.plant_session is None or pilot is None:
            raise RigError("a view needs the plant's and the pilot's zenoh sessions")
        keys = [(self.plant_session, "sim/truth"), (self.plant_session, "stereo")]
        keys += [(pilot.session, "telemetry/pose"), (pilot.session, "events")]
        return all(
            wait_for_subscriber(session, rover_key(rover_id, suffix), timeout_s=timeout_s)
            for session, suffix in keys
        )

    def tap_can(self, listener: can.Listener) -> None:
        """``listener`` hears every frame the pilot sends and receives, on its thread."""
        self.service.rover.add_listener(listener)

    def cycle(self) -> None:
        """One service cycle (or, with the service on its thread, a check that it runs)."""
        self.check()
        if not self.settings.service_thread:
            self.service.run_cycle()

    def check(self) -> None:
        """RigError when a thread of the rig failed or the plant's process ended."""
        if self._failure:
            raise RigError(f"a thread of the rig failed: {self._failure[0]!r}") from self._failure[
                0
            ]
        if any(not t.is_alive() for t in self._threads):
            raise RigError("a thread of the rig has stopped")
        if self.plant_process is not None:
            self.plant_process.check()

    def cpu_s(self) -> float:
        """CPU time of this process (all threads), s: plant and service both run here."""
        return time.process_time()

    def link_summary(self) -> dict[str, Any]:
        """What the service's links did (for the report's ``link``)."""
        service = self._service
        if service is None:
            return {}
        stats = service.mavlink.stats
        return {
            "mavlink_bad_signature": stats.bad_signature,
            "mavlink_refused_unauthenticated": stats.refused_unauthenticated,
            "stereo_frames_missing": service.perception.missing,
            "stereo_frames_rejected": service.perception.rejected,
            "cycles": service.cycles,
        }

    # -- tear-down ---------------------------------------------------------------------

    def _stop_service(self) -> None:
        """The service stops first (zero commands, drives off, NMT STOP), on its thread
        when it runs on one."""
        service = self.service
        if self.settings.service_thread:
            self._stop.set()
            for thread in self._threads:
                if thread.name == "pilot-service":
                    thread.join(THREAD_JOIN_S)
        service.stop()

    def _stop_threads(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(THREAD_JOIN_S)
        self._threads.clear()


__all__ = ["InProcessRig", "InProcessSettings"]
