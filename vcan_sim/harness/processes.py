"""The plant and the pilot as separate processes: ``morca sim`` and ``morca pilot``.

``ProcessRig`` is ``DemoRig``'s twin for ``morca demo --processes`` and the multi-process
HIL tests (DESIGN §1, §9):

- CAN: python-can ``udp_multicast`` (group ``UDP_MULTICAST_GROUP``) inside a private
  network namespace made for the run (``vcan_sim.harness.netns``: root only). Both
  processes are started in it with ``nsenter``; this process enters it only to create
  its own sockets (the ground station's UDP socket, a test's bus tap).
- Zenoh: unix sockets in the rig's private temporary directory, which reach across the
  namespace by path (zenoh's own threads would not follow a ``setns``). ``morca sim``
  listens on ``plant.sock`` and publishes stereo frames, truth (every cycle) and, with
  ``--contacts``, the rocks touching the rover (``sim/contacts``); the rig's observer
  session listens on ``observer.sock`` and connects to the plant; ``morca pilot``
  connects to both. The observer turns what it hears into the demo's ``Recording``:
  truth and contacts from the plant, the pilot's ``telemetry/pose`` + ``telemetry/state``
  (published every cycle here) as its rows, and its ``events``. Ground truth thus comes
  from the plant process, over the same zenoh keys any subscriber sees.
- Time: ``lockstep`` by default. The pilot's SYNC drives the plant (one physics period
  per SYNC), so the pair runs as fast as the two processes allow and a run is
  deterministic; ``morca sim --await-stereo-subscriber-s`` holds the first SYNC until
  the pilot subscribes to the stereo frames, so the first frame is not lost. ``wall``
  runs both on the clock (the rover's mode; needed where time must pass without the
  pilot, e.g. a drive's 200 ms command timeout after the pilot died).
- MAVLink: ``morca pilot`` listens on ``udpin:127.0.0.1:14550`` inside the namespace,
  signing required, with a fresh key in a 0600 file; ``sockets()`` is the block in which
  a ground station creates its socket there.

Each process's standard error goes to ``sim.log`` / ``pilot.log`` in ``log_dir``. The
rig's ``cycle()`` (what the ground station runs between reads) waits for the plant's
next truth sample (at most ``CYCLE_WAIT_S``) and raises ``RigError`` when a process the
caller did not stop has exited, or when sim time stands still for ``STALL_TIMEOUT_S``.

Leaving the rig stops the pilot with SIGTERM (it brakes, disables the drives, NMT STOP),
then the plant, the observer and the namespace, and removes the temporary directory.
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
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Literal

import can
import zenoh

from drivers.bus_config import UDP_MULTICAST_GROUP, BusConfig, open_bus
from gateway.config import ZenohSection
from gateway.events import catalogue
from gateway.zenoh_link import rover_key, session_config
from pilot.types import Event, Severity
from vcan_sim.harness.in_process import RigError, RigSettings, service_overrides, write_key
from vcan_sim.harness.netns import NetnsError, PrivateNetns, netns_unavailable
from vcan_sim.harness.recording import (
    PilotRow,
    Recording,
    contact_change,
    truth_row,
)
from vcan_sim.plant.outputs import CONTACTS_KEY
from vcan_sim.scenarios.reader import Scenario

PILOT_MAVLINK_PORT = 14550
"""The pilot's MAVLink port inside the private namespace (nothing else lives there)."""
READY_TIMEOUT_S = 120.0
"""Longest wait for ``morca sim`` to say it is ready (imports and the world, loaded machine)."""
STOP_TIMEOUT_S = 20.0
CYCLE_WAIT_S = 0.05
STALL_TIMEOUT_S = 60.0
STEREO_SUBSCRIBER_WAIT_S = 30.0
CAN_BUS = f"udp_multicast:{UDP_MULTICAST_GROUP}"
_STEREO_FRAMES = re.compile(r"(\d+) stereo frames")

Clock = Literal["lockstep", "wall"]


@dataclass(frozen=True, slots=True, kw_only=True)
class ProcessSettings:
    """One multi-process run.

    ``scenario`` (what the report and the pilot's perception settings need) is loaded
    from ``scenario_file`` with ``seed`` applied, which is what ``morca sim`` is given.
    ``stereo`` False runs ``morca sim --no-stereo`` (the pilot then expects no frames).
    ``answer_timeout_s`` None: 5 s in lockstep (the plant renders on stereo cycles),
    the configuration's default in wall mode. ``sim_args`` / ``pilot_overrides`` are
    appended to ``morca sim``'s arguments and ``morca pilot``'s ``--set`` overrides.
    ``state_dir`` None: the rig's temporary directory; ``log_dir`` None: that too.
    """

    scenario: Scenario
    scenario_file: Path
    seed: int | None = None
    rate_hz: float = 50.0
    latency_cycles: int = 2
    clock: Clock = "lockstep"
    stereo: bool = True
    answer_timeout_s: float | None = None
    sim_args: tuple[str, ...] = ()
    pilot_overrides: tuple[str, ...] = ()
    rover_id: str = "rocky7"
    log_dir: Path | None = None
    state_dir: Path | None = None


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


_EVENTS = catalogue()


class Observer:
    """The rig's zenoh session: truth, contacts, the pilot's rows and events into a
    ``Recording`` (see the module docstring). Handlers run on zenoh's threads and only
    append; a message that cannot be read is counted in ``bad_messages``, never raised."""

    def __init__(self, *, listen: str, connect: str, rover_id: str, recording: Recording) -> None:
        self.recording = recording
        self.bad_messages = 0
        self.truth_seen = threading.Condition()
        self._poses: dict[int, Mapping[str, Any]] = {}
        self._session = zenoh.open(
            session_config(ZenohSection(mode="peer", listen=(listen,), connect=(connect,)))
        )
        handlers: dict[str, Callable[[Mapping[str, Any]], None]] = {
            "sim/truth": self._on_truth,
            CONTACTS_KEY: lambda m: recording.contacts.append(contact_change(m)),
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

    def _on_pose(self, message: Mapping[str, Any]) -> None:
        self._poses[int(message["cycle"])] = message

    def _on_state(self, state: Mapping[str, Any]) -> None:
        """A pilot row from the state and the pose of the same cycle (the pilot publishes
        the pose first)."""
        cycle = int(state["cycle"])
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


class ProcessRig:
    """``morca sim`` + ``morca pilot`` + the observer for one run (module docstring).

    The same interface as ``DemoRig`` for ``demo_run`` (``key``, ``mavlink_port``,
    ``sim_time_s``, ``cycle()``, ``sockets()``, ``cpu_s()``, ``link_summary()``), plus
    what the fault tests need: ``kill_plant``, ``kill_pilot``, ``start_pilot`` and
    ``open_bus`` (a bus on the namespace's CAN, for a tap).
    """

    service = None
    """No service in this process (``DemoRig.service`` is the in-process one)."""

    def __init__(self, settings: ProcessSettings, recording: Recording) -> None:
        self.settings = settings
        self.recording = recording
        self._tmp = tempfile.TemporaryDirectory(prefix="morca-processes-")
        self.tmp = Path(self._tmp.name)
        self.log_dir = settings.log_dir or self.tmp
        self.state_dir = settings.state_dir or self.tmp
        self.key = b""
        self._key_file = self.tmp / "mavlink.key"
        self.netns: PrivateNetns | None = None
        self.observer: Observer | None = None
        self.plant: subprocess.Popen[str] | None = None
        self.pilot: subprocess.Popen[str] | None = None
        self._expected_down: set[str] = set()
        self._logs: list[IO[str]] = []
        self._last_truth_wall = time.monotonic()
        self._truth_count = 0
        self.pilot_starts = 0
        self._taps: list[tuple[can.Notifier, can.BusABC]] = []

    # -- set-up --------------------------------------------------------------------

    def __enter__(self) -> ProcessRig:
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

    @property
    def mavlink_port(self) -> int:
        return PILOT_MAVLINK_PORT

    def _open(self) -> None:
        reason = netns_unavailable()
        if reason is not None:
            raise RigError(f"plant and pilot as processes {reason}")
        self.key, self._key_file = write_key(self.tmp)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        try:
            self.netns = PrivateNetns()
        except NetnsError as exc:
            raise RigError(str(exc)) from exc
        self._start_plant()
        try:
            self.observer = Observer(
                listen=self._endpoint("observer"),
                connect=self._endpoint("plant"),
                rover_id=self.settings.rover_id,
                recording=self.recording,
            )
        except zenoh.ZError as exc:
            raise RigError(f"cannot open the observer's zenoh session: {exc}") from exc
        self.start_pilot()

    def _endpoint(self, name: str) -> str:
        return f"unixsock-stream/{self.tmp / name}.sock"

    def _log(self, name: str) -> IO[str]:
        log = (self.log_dir / f"{name}.log").open("a", encoding="utf-8")
        self._logs.append(log)
        return log

    def _start_plant(self) -> None:
        s = self.settings
        argv = [
            *(sys.executable, "-m", "gateway.cli", "sim"),
            *("--scenario", str(s.scenario_file), "--can", CAN_BUS, "--clock", s.clock),
            *("--rate-hz", repr(s.rate_hz), "--rover-id", s.rover_id),
            *("--zenoh-listen", self._endpoint("plant"), "--contacts"),
            *("--await-stereo-subscriber-s", repr(STEREO_SUBSCRIBER_WAIT_S)),
        ]
        if s.seed is not None:
            argv += ["--seed", str(s.seed)]
        if not s.stereo:
            argv.append("--no-stereo")
        argv += s.sim_args
        assert self.netns is not None
        self.plant = subprocess.Popen(
            self.netns.command(argv),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=self._log("sim"),
            text=True,
        )
        self._wait_ready(self.plant)

    def _wait_ready(self, process: subprocess.Popen[str]) -> None:
        line = sim_ready_line(process)
        if not line.startswith("morca sim: ready"):
            raise RigError(f"morca sim did not start: {line.strip()!r}; {self._tail('sim')}")

    def pilot_argv(self) -> list[str]:
        """``morca pilot`` with the rig's configuration (``--set`` overrides)."""
        s = self.settings
        rig = RigSettings(
            scenario=s.scenario,
            rate_hz=s.rate_hz,
            latency_cycles=s.latency_cycles,
            rover_id=s.rover_id,
        )
        overrides = [
            *service_overrides(rig, key_file=self._key_file, state_dir=self.state_dir),
            'can.interface="udp_multicast"',
            f'can.channel="{UDP_MULTICAST_GROUP}"',
            f'cycle.clock="{s.clock}"',
            'zenoh.mode="peer"',
            "zenoh.listen=[]",
            f"zenoh.connect={json.dumps([self._endpoint('plant'), self._endpoint('observer')])}",
            f"zenoh.telemetry_rate_hz={s.rate_hz!r}",
            f'mavlink.address="udpin:127.0.0.1:{PILOT_MAVLINK_PORT}"',
        ]
        if s.answer_timeout_s is not None:
            overrides.append(f"cycle.answer_timeout_s={s.answer_timeout_s!r}")
        elif s.clock == "wall":
            overrides.append("cycle.answer_timeout_s=0.008")
        if not s.stereo:
            overrides.append("perception.stereo_period_s=0.0")
        overrides += s.pilot_overrides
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
        log = self._log("pilot")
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

    @contextlib.contextmanager
    def sockets(self) -> Iterator[None]:
        """The block in which this thread's new sockets are made inside the namespace."""
        assert self.netns is not None
        with self.netns.entered():
            yield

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
        self._taps.append((can.Notifier(bus, [listener]), bus))

    @property
    def sim_time_s(self) -> float:
        """The plant's sim time of the last truth sample received (0 before the first)."""
        truth = self.recording.truth
        return truth[-1].sim_time_s if truth else 0.0

    def cycle(self) -> None:
        """Wait for the plant's next truth sample (at most ``CYCLE_WAIT_S``); RigError when
        a process exited unasked or sim time stood still too long."""
        assert self.observer is not None
        seen = len(self.recording.truth)
        with self.observer.truth_seen:
            self.observer.truth_seen.wait_for(
                lambda: len(self.recording.truth) > seen, timeout=CYCLE_WAIT_S
            )
        now = time.monotonic()
        if len(self.recording.truth) > seen:
            self._last_truth_wall = now
        for name, process in (("sim", self.plant), ("pilot", self.pilot)):
            if process is not None and name not in self._expected_down:
                code = process.poll()
                if code is not None:
                    raise RigError(f"morca {name} exited with {code}; {self._tail(name)}")
        if not self._expected_down and now - self._last_truth_wall > STALL_TIMEOUT_S:
            raise RigError(f"no truth from the plant for {STALL_TIMEOUT_S:g} s")

    def kill_pilot(self, signum: int = signal.SIGKILL) -> None:
        """Send ``signum`` to ``morca pilot`` and wait for it to end."""
        self._expected_down.add("pilot")
        _signal_and_wait(self.pilot, signum)

    def kill_plant(self, signum: int = signal.SIGKILL) -> None:
        """Send ``signum`` to ``morca sim`` and wait for it to end."""
        self._expected_down.add("sim")
        _signal_and_wait(self.plant, signum)

    def cpu_s(self) -> float:
        """CPU time (s) of this process, the processes it has waited for and the running
        ``morca sim`` / ``morca pilot`` (``/proc/<pid>/stat``)."""
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
        total = time.process_time() + children.ru_utime + children.ru_stime
        ticks = os.sysconf("SC_CLK_TCK")
        for process in (self.plant, self.pilot):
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

    def _tail(self, name: str) -> str:
        path = self.log_dir / f"{name}.log"
        try:
            lines = path.read_text(encoding="utf-8").strip().splitlines()
        except OSError:
            return f"no {path}"
        return f"last of {path}: {lines[-1] if lines else '(empty)'}"

    # -- tear-down -----------------------------------------------------------------

    def close(self) -> None:
        """Stop the pilot (SIGTERM: it brakes and disables the drives), the plant, the
        observer and the namespace; idempotent."""
        for name, process in (("pilot", self.pilot), ("sim", self.plant)):
            self._expected_down.add(name)
            _signal_and_wait(process, signal.SIGTERM)
        if self.plant is not None and self.plant.stdout is not None:
            self.plant.stdout.close()
        self._count_stereo_frames()
        for notifier, bus in self._taps:
            notifier.stop()
            bus.shutdown()
        self._taps.clear()
        if self.observer is not None:
            self.observer.close()
            self.observer = None
        if self.netns is not None:
            self.netns.close()
            self.netns = None
        for log in self._logs:
            log.close()
        self._logs.clear()
        self._tmp.cleanup()

    def _count_stereo_frames(self) -> None:
        """The plant's count of rendered frames, from its closing line in ``sim.log``."""
        with contextlib.suppress(OSError):
            text = (self.log_dir / "sim.log").read_text(encoding="utf-8")
            found = _STEREO_FRAMES.findall(text)
            if found:
                self.recording.stereo_frames = int(found[-1])


def sim_ready_line(process: subprocess.Popen[str]) -> str:
    """The first line ``morca sim`` prints on its standard output (a pipe): ``morca sim:
    ready …`` once it runs; "" when nothing came within ``READY_TIMEOUT_S``."""
    stdout = process.stdout
    assert stdout is not None
    readable, _, _ = select.select([stdout], [], [], READY_TIMEOUT_S)
    return stdout.readline() if readable else ""


def _signal_and_wait(process: subprocess.Popen[str] | None, signum: int) -> None:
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
    "ProcessRig",
    "ProcessSettings",
    "event_from_message",
]
