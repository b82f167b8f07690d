"""The demo's rig: the plant and ``morca pilot``'s service in one process, wired for real.

- CAN: two python-can ``virtual`` buses on one private channel (the embedded default: no
  root, no kernel module, no network set-up); the plant runs its lockstep loop on its own
  thread (one physics period per SYNC), the service cycles on the caller's thread.
- Zenoh: two real peer sessions on loopback, scouting off: the plant's listens on
  ``tcp/127.0.0.1:<free port>`` and publishes stereo frames (and truth, 10 Hz) there; the
  service's connects to it and subscribes to ``rover/<id>/stereo``. The rig waits until
  the plant's side sees the service's subscriber before the first cycle, so no frame is
  published into the void. In lockstep the service applies the frame of SYNC k at cycle
  k + ``latency_cycles`` (``[perception]``), waiting for it if it has not arrived.
- MAVLink: the service's endpoint on ``udpin:127.0.0.1:0`` with signing required; the key
  is 32 fresh random bytes in a key file of mode 0600 in a private temporary directory,
  which also holds the signing state. The ground station (``demo_gcs``) gets the same key.

``DemoRig`` is a context manager: leaving it stops the service (zero commands, drives
off, NMT STOP), the plant thread, both zenoh sessions and the buses, and removes the
temporary directory.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import secrets
import socket
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import can
import zenoh

from gateway import stereo_wire
from gateway.config import ServiceConfig, ZenohSection, load_config
from gateway.runtime import PilotService
from gateway.zenoh_link import ZenohLink, rover_key, session_config
from pilot.piloting import CycleOutput
from vcan_sim.harness.recording import PilotRecorder, PlantRecorder, Recording
from vcan_sim.plant.loop import Plant
from vcan_sim.plant.outputs import ZenohOutput, wait_for_subscriber
from vcan_sim.scenarios.reader import Scenario

ZENOH_READY_TIMEOUT_S = 10.0
TRUTH_RATE_HZ = 10.0
_channels = itertools.count()


class RigError(RuntimeError):
    """The rig could not be set up (a port, a zenoh session, the service)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RigSettings:
    """How to wire one run: the scenario, the cycle rate (Hz) and perception latency."""

    scenario: Scenario
    rate_hz: float = 50.0
    latency_cycles: int = 2
    rover_id: str = "rocky7"
    drives: Literal["rocky7", "cia402"] = "rocky7"
    """The drive protocol of plant and pilot (``docs/drives.md``)."""


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def write_key(directory: Path) -> tuple[bytes, Path]:
    """32 fresh random bytes, written as 64 hex characters to a 0600 key file."""
    key = secrets.token_bytes(32)
    path = directory / "mavlink.key"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as out:
        out.write(key.hex() + "\n")
    return key, path


def service_config(
    settings: RigSettings, *, zenoh_endpoint: str, key_file: Path, state_dir: Path
) -> ServiceConfig:
    """The service's configuration for the rig (the keys of ``docs/configuration.md``)."""
    overrides = [
        *service_overrides(settings, key_file=key_file, state_dir=state_dir),
        'zenoh.mode="peer"',
        "zenoh.listen=[]",
        f"zenoh.connect={json.dumps([zenoh_endpoint])}",
        'mavlink.address="udpin:127.0.0.1:0"',
    ]
    return load_config(None, overrides=overrides)


def service_overrides(settings: RigSettings, *, key_file: Path, state_dir: Path) -> list[str]:
    """The ``--set`` overrides every demo pilot runs with, in-process or as ``morca pilot``:
    lockstep, the rate, perception as the scenario's stereo needs, signing required."""
    stereo = settings.scenario.stereo
    return [
        f"rover.id={json.dumps(settings.rover_id)}",
        'cycle.clock="lockstep"',
        f"cycle.rate_hz={settings.rate_hz!r}",
        # In lockstep the plant answers after its physics (and, on stereo cycles, its
        # rendering): give it time rather than count it silent.
        "cycle.answer_timeout_s=5.0",
        f"perception.stereo_period_s={stereo.period_s if stereo.enabled else 0.0!r}",
        f"perception.latency_cycles={settings.latency_cycles}",
        'mavlink.signing="required"',
        f"mavlink.key_file={json.dumps(str(key_file))}",
        f"state.dir={json.dumps(str(state_dir))}",
        f"drives.profile={json.dumps(settings.drives)}",
    ]


class DemoRig:
    """Plant + service + links for one run (see the module docstring)."""

    def __init__(self, settings: RigSettings, recording: Recording) -> None:
        self.settings = settings
        self.recording = recording
        self._tmp = tempfile.TemporaryDirectory(prefix="morca-demo-")
        self._closers: list[tuple[str, Callable[[], object]]] = []
        self.key = b""
        self.plant: Plant | None = None
        self.service: PilotService | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- set-up ------------------------------------------------------------------------

    def __enter__(self) -> DemoRig:
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _open(self) -> None:
        settings = self.settings
        tmp = Path(self._tmp.name)
        self.key, key_file = write_key(tmp)
        endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
        try:
            session = zenoh.open(session_config(ZenohSection(listen=(endpoint,))))
        except Exception as exc:  # zenoh raises its own ZError
            raise RigError(f"cannot open the plant's zenoh session on {endpoint}: {exc}") from exc
        self._plant_session = session
        self._plant_endpoint = endpoint
        self.plant_link = ZenohLink(session, settings.rover_id)
        self._closers.append(("plant zenoh", self.plant_link.close))

        channel = f"morca-demo-{os.getpid()}-{next(_channels)}"
        plant_bus = can.Bus(interface="virtual", channel=channel)
        service_bus = can.Bus(interface="virtual", channel=channel)
        self._closers.append(("service bus", service_bus.shutdown))

        period_s = 1.0 / settings.rate_hz
        plant_recorder = PlantRecorder(self.recording)
        zenoh_output = ZenohOutput(
            self.plant_link,
            encode_stereo=stereo_wire.encode,
            truth_every=max(1, round(settings.rate_hz / TRUTH_RATE_HZ)),
        )
        self.plant = Plant.create(
            settings.scenario,
            bus=plant_bus,
            period_s=period_s,
            outputs=[plant_recorder, zenoh_output],
            owns_bus=True,
            render_workers=True,
        )
        plant_recorder.attach(self.plant.model)
        self._closers.append(("plant", self.plant.close))
        # The plant answers from the start: a CiA 402 pilot configures its drives (SDO)
        # in ``start``. In lockstep nothing moves before the first SYNC.
        self._thread = threading.Thread(
            target=self.plant.run, args=(self._stop,), name="demo-plant", daemon=True
        )
        self._thread.start()

        config = service_config(settings, zenoh_endpoint=endpoint, key_file=key_file, state_dir=tmp)
        self.service = PilotService(config, bus=service_bus)
        self._closers.append(("service", self.service.stop))
        self.service.on_cycle = PilotRecorder(self.recording)
        self.service.start()
        self._wait_for_stereo_subscriber()

    def _wait_for_stereo_subscriber(self) -> None:
        """Block until the plant's session knows the service's stereo subscriber."""
        key = rover_key(self.settings.rover_id, "stereo")
        if not wait_for_subscriber(self._plant_session, key, timeout_s=ZENOH_READY_TIMEOUT_S):
            raise RigError(
                "the pilot's zenoh session did not subscribe to the plant's stereo "
                f"frames within {ZENOH_READY_TIMEOUT_S:g} s"
            )

    # -- running -----------------------------------------------------------------------

    @property
    def mavlink_port(self) -> int:
        assert self.service is not None
        return int(self.service.mavlink.local_address[1])

    @property
    def sim_time_s(self) -> float:
        assert self.plant is not None
        return self.plant.sim_time_s

    def viz_zenoh(self) -> ZenohSection:
        """A zenoh session for a view: connected to the plant's, listening on a free
        loopback endpoint of its own, which the pilot's session then connects to."""
        return ZenohSection(
            listen=(f"tcp/127.0.0.1:{free_tcp_port()}",), connect=(self._plant_endpoint,)
        )

    def wait_for_view(self, rover_id: str, *, timeout_s: float) -> bool:
        """Whether the plant's and the pilot's sessions know a view's subscribers within
        ``timeout_s`` (so it hears the run from the first cycle)."""
        assert self.service is not None
        assert self.service.zenoh is not None
        pilot = self.service.zenoh.session
        keys = [(self._plant_session, "sim/truth"), (self._plant_session, "stereo")]
        keys += [(pilot, "telemetry/pose"), (pilot, "events")]
        return all(
            wait_for_subscriber(session, rover_key(rover_id, suffix), timeout_s=timeout_s)
            for session, suffix in keys
        )

    def tap_can(self, listener: can.Listener) -> None:
        """``listener`` hears every frame the pilot sends and receives, on its thread."""
        assert self.service is not None
        self.service.rover.add_listener(listener)

    @contextlib.contextmanager
    def sockets(self) -> Iterator[None]:
        """The block in which a ground station creates its socket (nothing to enter here;
        ``ProcessRig`` enters its network namespace)."""
        yield

    def cpu_s(self) -> float:
        """CPU time of this process (all threads), s: plant and service both run here."""
        return time.process_time()

    def link_summary(self) -> dict[str, Any]:
        """What the service's links did (for the report's ``link``)."""
        service = self.service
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

    def cycle(self) -> CycleOutput:
        """One service cycle (the plant's thread answers its SYNC)."""
        assert self.service is not None
        if self._thread is not None and not self._thread.is_alive():
            raise RigError("the plant's loop has stopped")
        return self.service.run_cycle()

    # -- tear-down ---------------------------------------------------------------------

    def close(self) -> None:
        """Stop everything in reverse order of set-up (idempotent); the plant thread is
        stopped after the service has sent its last frames."""
        closers, self._closers = self._closers, []
        errors: list[str] = []
        for name, close in reversed(closers):
            if name == "plant":
                self._stop_plant_thread()
            try:
                close()
            except Exception as exc:
                errors.append(f"{name}: {exc}")
        self._stop_plant_thread()
        self._tmp.cleanup()
        if errors:
            raise RigError("; ".join(errors))

    def _stop_plant_thread(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(10.0)
            self._thread = None


__all__ = [
    "DemoRig",
    "RigError",
    "RigSettings",
    "free_tcp_port",
    "service_config",
    "service_overrides",
    "wait_for_subscriber",
    "write_key",
]
