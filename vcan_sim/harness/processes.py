"""The plant and the pilot as separate processes: ``morca sim`` and ``morca pilot``.

More: ``docs/harness.md`` (vcan_sim.harness.processes).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import resource
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import zenoh

from drivers.bus_config import UDP_MULTICAST_GROUP, BusConfig, open_bus
from gateway.config import ZenohSection
from gateway.events import catalogue
from gateway.zenoh_link import rover_key, session_config
from pilot.types import Event
from vcan_sim.harness.ground_station import GroundStation
from vcan_sim.harness.netns import NetnsError, PrivateNetns, netns_unavailable
from vcan_sim.harness.recording import PilotRow, Recording, contact_change, truth_row
from vcan_sim.harness.rig import RigBase, RigError, RigSettings
from vcan_sim.plant.outputs import CONTACTS_KEY, wait_for_subscriber

PILOT_MAVLINK_PORT = 14550
"""The pilot's MAVLink port inside the private namespace (nothing else lives there)."""
READY_TIMEOUT_S = 120.0
"""Longest wait for ``morca sim`` to say it is ready (imports and the world, loaded machine)."""
STOP_TIMEOUT_S = 20.0
CYCLE_WAIT_S = 0.05
STALL_TIMEOUT_S = 60.0
TRUTH_TIMEOUT_S = 10.0
STEREO_SUBSCRIBER_WAIT_S = 30.0
CAN_BUS = f"udp_multicast:{UDP_MULTICAST_GROUP}"
_CLOSING_FIGURES = re.compile(r"(\d+) stereo frames.*overruns (\d+)")
_EVENTS = catalogue()


@dataclass(frozen=True, slots=True, kw_only=True)
class ProcessSettings(RigSettings):
    """``RigSettings`` for ``morca sim`` and ``morca pilot``: ``sim_args`` are appended to
    ``morca sim``'s arguments; ``log_dir`` None: the rig's temporary directory."""

    sim_args: tuple[str, ...] = ()
    log_dir: Path | None = None


def event_from_message(message: Mapping[str, Any]) -> Event:
    """A pilot ``Event`` from its ``events`` JSON object (``gateway.telemetry.event_message``);
    ``ValueError`` for a kind the service does not declare."""
    data = message.get("data") or {}
    kind = str(message["kind"])
    spec = _EVENTS.get(kind)
    if spec is None:
        raise ValueError(f"an events message of an undeclared kind {kind!r}")
    return Event(
        spec,
        float(message["stamp_s"]),
        str(message["message"]),
        {str(k): v for k, v in data.items() if isinstance(v, int | float | str | bool)},
    )


class PlantProcess:
    """``morca sim`` in ``netns`` on ``udp_multicast``, listening for zenoh on ``endpoint``
    (publishing the rocks touching the rover with ``contacts``).

    ``close()`` stops it (SIGTERM) and reads the stereo frames it rendered and its
    overruns from its closing line (``stereo_frames``, ``overruns``).
    """

    def __init__(
        self,
        *,
        netns: PrivateNetns,
        settings: RigSettings,
        endpoint: str,
        log_dir: Path,
        sim_args: tuple[str, ...] = (),
        contacts: bool = True,
    ) -> None:
        self.endpoint = endpoint
        self.log_path = log_dir / "sim.log"
        self.stereo_frames: int | None = None
        self.overruns: int | None = None
        self._log = self.log_path.open("a", encoding="utf-8")
        s = settings
        if s.scenario_file is None:
            raise RigError("a plant process needs the scenario's file (morca sim loads it)")
        scenario = str(s.scenario_file)
        argv = [
            *(sys.executable, "-m", "gateway.cli", "sim", "--scenario", scenario),
            *("--can", CAN_BUS, "--clock", s.clock, "--rate-hz", repr(s.rate_hz)),
            *("--rover-id", s.rover_id, "--zenoh-listen", endpoint, "--drives", s.drives),
        ]
        if contacts:
            argv.append("--contacts")
        if s.seed is not None:
            argv += ["--seed", str(s.seed)]
        period_s = s.plant_stereo_period_s
        if period_s is None:
            argv.append("--no-stereo")
        else:
            argv += ["--await-stereo-subscriber-s", repr(STEREO_SUBSCRIBER_WAIT_S)]
            if s.stereo_period_s is not None:
                argv += ["--stereo-period-s", repr(period_s)]
        argv += sim_args
        self.process = subprocess.Popen(
            netns.command(argv),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=self._log,
            text=True,
        )
        line = sim_ready_line(self.process)
        if not line.startswith("morca sim: ready"):
            self.close()
            raise RigError(f"morca sim did not start: {line.strip()!r}; {tail(self.log_path)}")

    def check(self) -> None:
        """RigError when ``morca sim`` has exited."""
        code = self.process.poll()
        if code is not None:
            raise RigError(f"morca sim exited with {code}; {tail(self.log_path)}")

    def kill(self, signum: int = signal.SIGKILL) -> None:
        signal_and_wait(self.process, signum)

    def close(self) -> None:
        """Stop ``morca sim`` (idempotent) and read its closing figures."""
        signal_and_wait(self.process, signal.SIGTERM)
        if self.process.stdout is not None:
            self.process.stdout.close()
        if not self._log.closed:
            self._log.close()
            with contextlib.suppress(OSError):
                found = _CLOSING_FIGURES.findall(self.log_path.read_text(encoding="utf-8"))
                if found:
                    self.stereo_frames, self.overruns = (int(v) for v in found[-1])


class Observer:
    """A zenoh session recording the plant's truth and contacts and, with ``pilot``, the
    pilot's ``telemetry/pose`` + ``telemetry/state`` (as its rows) and ``events``.

    Handlers run on zenoh's threads and only append; a message that cannot be read is
    counted in ``bad_messages``, never raised.
    """

    def __init__(
        self,
        *,
        listen: tuple[str, ...],
        connect: tuple[str, ...],
        rover_id: str,
        recording: Recording,
        pilot: bool = False,
    ) -> None:
        self.recording = recording
        self.bad_messages = 0
        self.truth_seen = threading.Condition()
        self._poses: dict[int, Mapping[str, Any]] = {}
        self._poses_lock = threading.Lock()
        try:
            self._session = zenoh.open(
                session_config(ZenohSection(mode="peer", listen=listen, connect=connect))
            )
        except zenoh.ZError as exc:
            raise RigError(f"cannot open the observer's zenoh session: {exc}") from exc
        handlers: dict[str, Callable[[Mapping[str, Any]], None]] = {
            "sim/truth": self._on_truth,
            CONTACTS_KEY: lambda m: recording.contacts.append(contact_change(m)),
        }
        if pilot:
            handlers |= {
                "telemetry/pose": self._on_pose,
                "telemetry/state": self._on_state,
                "events": lambda m: recording.events.append(event_from_message(m)),
            }
        self._subscribers = [
            self._session.declare_subscriber(rover_key(rover_id, suffix), self._handler(read))
            for suffix, read in handlers.items()
        ]

    def _handler(self, read: Callable[[Mapping[str, Any]], None]) -> Callable[[zenoh.Sample], None]:
        def handle(sample: zenoh.Sample) -> None:
            try:
                read(json.loads(sample.payload.to_bytes()))
            except (ValueError, KeyError, TypeError):
                self.bad_messages += 1

        return handle

    def _on_truth(self, message: Mapping[str, Any]) -> None:
        self.recording.truth.append(truth_row(message))
        with self.truth_seen:
            self.truth_seen.notify_all()

    def wait_for_truth(self, *, more_than: int, timeout_s: float) -> bool:
        """Whether the recording holds more than ``more_than`` truth rows within ``timeout_s``."""
        truth = self.recording.truth
        with self.truth_seen:
            return self.truth_seen.wait_for(lambda: len(truth) > more_than, timeout=timeout_s)

    def _on_pose(self, message: Mapping[str, Any]) -> None:
        with self._poses_lock:  # zenoh calls the pose and state handlers on two threads
            self._poses[int(message["cycle"])] = message

    def _on_state(self, state: Mapping[str, Any]) -> None:
        """A pilot row from the state and the pose of the same cycle (the pilot publishes
        the pose first)."""
        cycle = int(state["cycle"])
        with self._poses_lock:
            pose = self._poses.pop(cycle, None)
            for old in [c for c in self._poses if c < cycle]:
                del self._poses[old]
        if pose is None:
            return
        self.recording.pilot.append(
            PilotRow(
                cycle=cycle,
                time_s=float(state["stamp_s"]),
                x_m=float(pose["x_m"]),
                y_m=float(pose["y_m"]),
                heading_rad=float(pose["heading_rad"]),
                odometer_m=float(pose["distance_m"]),
                speed_m_s=float(pose["speed_m_s"]),
                fsm_state=str(state["fsm_state"]),
                activity=state.get("command"),
                distance_to_goal_m=state.get("distance_to_goal_m"),
            )
        )

    @property
    def session(self) -> zenoh.Session:
        """The observer's session: it hears the plant and the pilot."""
        return self._session

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self._subscribers.clear()
        if not self._session.is_closed():
            self._session.close()


class ProcessRig(RigBase):
    """``morca sim`` + ``morca pilot`` + the observer for one run (module docstring), plus
    what the fault tests need: ``kill_plant``, ``kill_pilot``, ``start_pilot`` and
    ``open_bus`` (a bus on the namespace's CAN, for a tap)."""

    settings: ProcessSettings

    def __init__(self, settings: ProcessSettings, recording: Recording | None = None) -> None:
        super().__init__(settings, recording, prefix="morca-processes-")
        self.log_dir = settings.log_dir or self.tmp
        self.netns: PrivateNetns | None = None
        self.observer: Observer | None = None
        self.plant: PlantProcess | None = None
        self.pilot: subprocess.Popen[str] | None = None
        self.pilot_starts = 0
        self._expected_down: set[str] = set()
        self._last_truth_wall = time.monotonic()
        self._taps: list[tuple[can.Notifier, can.BusABC]] = []

    # -- set-up --------------------------------------------------------------------

    def _open(self) -> None:
        if self.settings.rover != "rocky7":
            raise RigError(
                f"rover {self.settings.rover!r}: plant and pilot as processes simulate Rocky 7 "
                "only; run it in one process"
            )
        reason = netns_unavailable()
        if reason is not None:
            raise RigError(f"plant and pilot as processes {reason}")
        self.log_dir.mkdir(parents=True, exist_ok=True)
        try:
            self.netns = self.stack.enter_context(PrivateNetns())
        except NetnsError as exc:
            raise RigError(str(exc)) from exc
        s = self.settings
        self.plant = PlantProcess(
            netns=self.netns,
            settings=s,
            endpoint=self._endpoint("plant"),
            log_dir=self.log_dir,
            sim_args=s.sim_args,
        )
        self.stack.callback(self._close_plant)
        self.observer = Observer(
            listen=(self._endpoint("observer"),),
            connect=(self._endpoint("plant"),),
            rover_id=s.rover_id,
            recording=self.recording,
            pilot=True,
        )
        self.stack.callback(self.observer.close)
        self.stack.callback(self._stop_pilot)
        self.start_pilot()

    def _endpoint(self, name: str) -> str:
        return f"unixsock-stream/{self.tmp / name}.sock"

    def pilot_argv(self) -> list[str]:
        """``morca pilot`` with the rig's configuration (``--set`` overrides)."""
        s = self.settings
        overrides = [
            *self.service_overrides(),
            'can.interface="udp_multicast"',
            f'can.channel="{UDP_MULTICAST_GROUP}"',
            'zenoh.mode="peer"',
            "zenoh.listen=[]",
            f"zenoh.connect={json.dumps([self._endpoint('plant'), self._endpoint('observer')])}",
            f"zenoh.telemetry_rate_hz={s.rate_hz!r}",
            f'mavlink.address="udpin:127.0.0.1:{PILOT_MAVLINK_PORT}"',
            *s.pilot_overrides,
        ]
        argv = [sys.executable, "-m", "gateway.cli", "pilot"]
        for override in overrides:
            argv += ["--set", override]
        return argv

    def start_pilot(self) -> None:
        """Start ``morca pilot`` (again, after ``kill_pilot``: the same state directory)."""
        if self.pilot is not None and self.pilot.poll() is None:
            raise RigError("morca pilot is already running")
        assert self.netns is not None
        self._expected_down.discard("pilot")
        log = (self.log_dir / "pilot.log").open("a", encoding="utf-8")
        self.stack.callback(log.close)
        self.pilot = subprocess.Popen(
            self.netns.command(self.pilot_argv()),
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            text=True,
        )
        self.pilot_starts += 1
        self._last_truth_wall = time.monotonic()

    # -- running -------------------------------------------------------------------

    @property
    def mavlink_port(self) -> int:
        return PILOT_MAVLINK_PORT

    @contextlib.contextmanager
    def _entered(self) -> Iterator[None]:
        assert self.netns is not None
        with self.netns.entered():
            yield

    def sockets(self) -> contextlib.AbstractContextManager[None]:
        """The block in which this thread's new sockets are made inside the namespace."""
        return self._entered()

    def ground_station(self, **options: Any) -> GroundStation:
        """A ground station in the namespace (create it inside ``sockets()``); its waiting
        runs ``cycle()``, its clock is the plant's sim time."""
        defaults: dict[str, Any] = {"advance": self.cycle, "clock": lambda: self.sim_time_s}
        return GroundStation(self.mavlink_port, **{"key": self.key or None, **defaults, **options})

    def open_bus(self) -> can.BusABC:
        """A python-can bus on the run's CAN (``udp_multicast`` in the namespace); the
        caller shuts it down."""
        with self.sockets():
            return open_bus(BusConfig.parse(CAN_BUS))

    def viz_zenoh(self) -> ZenohSection:
        """A zenoh session for a view: connected to the plant's, listening on a socket of
        its own in the run's directory, which the pilot's session then connects to."""
        return ZenohSection(listen=(self._endpoint("view"),), connect=(self._endpoint("plant"),))

    def wait_for_view(self, rover_id: str, *, timeout_s: float) -> bool:
        """Whether the observer's session knows a view's telemetry subscriber within
        ``timeout_s`` (the pilot's session is in its own process; the observer, another
        peer of the plant's, stands for it)."""
        assert self.observer is not None
        key = rover_key(rover_id, "telemetry/pose")
        return wait_for_subscriber(self.observer.session, key, timeout_s=timeout_s)

    def tap_can(self, listener: can.Listener) -> None:
        """``listener`` hears every frame of the run's CAN until the rig closes."""
        bus = self.open_bus()
        if not self._taps:
            self.stack.callback(self._close_taps)
        self._taps.append((can.Notifier(bus, [listener]), bus))

    def _close_taps(self) -> None:
        for notifier, bus in self._taps:
            notifier.stop()
            bus.shutdown()
        self._taps.clear()

    @property
    def sim_time_s(self) -> float:
        """The plant's sim time of the last truth sample received (0 before the first)."""
        truth = self.recording.truth
        return truth[-1].sim_time_s if truth else 0.0

    def cycle(self) -> None:
        """Wait for the plant's next truth sample (at most ``CYCLE_WAIT_S``); RigError when
        a process exited unasked or sim time stood still too long."""
        assert self.observer is not None
        assert self.plant is not None
        arrived = self.observer.wait_for_truth(
            more_than=len(self.recording.truth), timeout_s=CYCLE_WAIT_S
        )
        now = time.monotonic()
        if arrived:
            self._last_truth_wall = now
        if "sim" not in self._expected_down:
            self.plant.check()
        if self.pilot is not None and "pilot" not in self._expected_down:
            code = self.pilot.poll()
            if code is not None:
                log = tail(self.log_dir / "pilot.log")
                raise RigError(f"morca pilot exited with {code}; {log}")
        if not self._expected_down and now - self._last_truth_wall > STALL_TIMEOUT_S:
            raise RigError(f"no truth from the plant for {STALL_TIMEOUT_S:g} s")

    def kill_pilot(self, signum: int = signal.SIGKILL) -> None:
        """Send ``signum`` to ``morca pilot`` and wait for it to end."""
        self._expected_down.add("pilot")
        signal_and_wait(self.pilot, signum)

    def kill_plant(self, signum: int = signal.SIGKILL) -> None:
        """Send ``signum`` to ``morca sim`` and wait for it to end."""
        assert self.plant is not None
        self._expected_down.add("sim")
        self.plant.kill(signum)

    def cpu_s(self) -> float:
        """CPU time (s) of this process, the processes it has waited for and the running
        ``morca sim`` / ``morca pilot`` (``/proc/<pid>/stat``)."""
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
        total = time.process_time() + children.ru_utime + children.ru_stime
        ticks = os.sysconf("SC_CLK_TCK")
        running = [self.pilot, self.plant.process if self.plant is not None else None]
        for process in running:
            if process is not None and process.poll() is None:
                with contextlib.suppress(OSError, IndexError, ValueError):
                    fields = Path(f"/proc/{process.pid}/stat").read_text().rsplit(")", 1)[1]
                    utime, stime = fields.split()[11:13]
                    total += (int(utime) + int(stime)) / ticks
        return total

    def link_summary(self) -> dict[str, Any]:
        """What the run's links did, as far as this process can tell."""
        rec = self.recording
        kinds = [e.kind for e in rec.events]
        return {
            "stereo_frames_missing": kinds.count("perception.frame_missing"),
            "stereo_frames_rejected": kinds.count("perception.frame_rejected"),
            "cycles": rec.pilot[-1].cycle + 1 if rec.pilot else 0,
            "observer_bad_messages": self.observer.bad_messages if self.observer else 0,
            "pilot_starts": self.pilot_starts,
        }

    # -- tear-down -----------------------------------------------------------------

    def _stop_pilot(self) -> None:
        """SIGTERM: the pilot brakes and disables the drives, then NMT STOP."""
        self._expected_down.add("pilot")
        signal_and_wait(self.pilot, signal.SIGTERM)

    def _close_plant(self) -> None:
        assert self.plant is not None
        self._expected_down.add("sim")
        self.plant.close()
        if self.plant.stereo_frames is not None:
            self.recording.stereo_frames = self.plant.stereo_frames


def sim_ready_line(process: subprocess.Popen[str]) -> str:
    """The first line ``morca sim`` prints on its standard output (a pipe): ``morca sim:
    ready …`` once it runs; "" when nothing came within ``READY_TIMEOUT_S``."""
    stdout = process.stdout
    assert stdout is not None
    readable, _, _ = select.select([stdout], [], [], READY_TIMEOUT_S)
    return stdout.readline() if readable else ""


def tail(path: Path) -> str:
    """The last line of a process's log, for an error message."""
    try:
        lines = path.read_text(encoding="utf-8").strip().splitlines()
    except OSError:
        return f"no {path}"
    return f"last of {path}: {lines[-1] if lines else '(empty)'}"


def signal_and_wait(process: subprocess.Popen[str] | None, signum: int) -> None:
    """Send ``signum`` to ``process`` (if it runs) and wait for it, killing it after
    ``STOP_TIMEOUT_S``."""
    if process is None or process.poll() is not None:
        return
    process.send_signal(signum)
    try:
        process.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


__all__ = [
    "CAN_BUS",
    "PILOT_MAVLINK_PORT",
    "Observer",
    "PlantProcess",
    "ProcessRig",
    "ProcessSettings",
    "event_from_message",
]
