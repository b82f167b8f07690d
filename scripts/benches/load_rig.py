"""The rig of the load benchmark and test (issue #7): the service in ``wall`` mode against
the plant, a signed ground station, and the load processes.

- The plant is ``morca sim`` (wall clock, no stereo) in a process of its own, as the
  rover's electronics are other hardware: inside a private network namespace
  (``vcan_sim.harness.netns``, root) on python-can ``udp_multicast``, its truth published
  on zenoh over a unix socket (``PlantProcess``). ``PilotService`` (``cycle.clock =
  "wall"``, 50 Hz, zenoh listening on a free loopback endpoint, MAVLink on a free
  loopback port, signing required, as deployed) cycles on a thread of this process; only
  its CAN socket is made inside the namespace. Without root the rig cannot be built
  (``RigUnavailableError`` says why).
- The ground station is ``vcan_sim.harness.ground_station.GroundStation`` (pymavlink, signed) on the
  test's or benchmark's thread; its waits select on its socket, sim time is wall time.
  ``command`` resends a COMMAND_LONG (confirmation + 1) every ``RESEND_S`` until its
  COMMAND_ACK arrives, as ground stations do, since a flooded socket drops datagrams.
  ``window`` runs it for a while and, like an operator, re-arms after a safe stop that
  did not end by itself (``safe_stop`` without ``safe_stop_over`` within a second).
- The load: ``load_subscribers.py`` and ``load_flood.py`` in processes of their own
  (``Helper``), so their cost is not the service's. They stand for other machines (the
  network a flood comes from, remote subscribers), so they run outside the rig's
  priority: in a session of their own (their own autogroup) at nice 0, as other units'
  processes under systemd's default ``CPUWeight``. What they cost the service (reading
  the datagrams, zenoh sending to ten sessions) stays in the service.
- Priority: the rig runs this process at the unit's ``Nice=`` (``scripts/morca-pilot.service``)
  as systemd runs the service, and its session's autogroup at the same value (the part
  the unit's ``CPUWeight`` plays between cgroups), when it may (root); otherwise at the
  priority it has, and says so. The plant process, started from here, inherits it: on
  the rover the drives are other hardware, which the load processes cannot take the CPU
  from either.

Every cycle is probed (``CycleProbe``): period, work, MAVLink poll time, thread CPU time.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import re
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import can  # noqa: E402
import zenoh  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from drivers.bus_config import BusConfig, open_bus  # noqa: E402
from gateway.config import ZenohSection, load_config  # noqa: E402
from gateway.cycle_clock import Tick  # noqa: E402
from gateway.runtime import PilotService  # noqa: E402
from gateway.zenoh_link import rover_key, session_config  # noqa: E402
from pilot.commands import MoveTo  # noqa: E402
from pilot.piloting import CycleOutput  # noqa: E402
from vcan_sim.harness.ground_station import GroundStation, GroundStationError, mavlink2_common  # noqa: E402
from vcan_sim.harness.in_process import write_key  # noqa: E402
from vcan_sim.harness.netns import NetnsError, PrivateNetns, netns_unavailable  # noqa: E402
from vcan_sim.harness.processes import CAN_BUS, sim_ready_line  # noqa: E402

ROVER = "rocky7"
RATE_HZ = 50.0
"""The service's cycle rate in the rig (the bare loop beside it ticks at the same rate)."""
RESEND_S = 0.25
MAX_ATTEMPTS = 40
PROBE_EVERY_S = 2.0
SAFE_STOP_WAIT_S = 1.0
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
PROBE_COMMAND = mavlink.MAV_CMD_GET_MESSAGE_INTERVAL
"""The command of the responsiveness probe: harmless, answered by ACK + MESSAGE_INTERVAL."""
TRUTH_TIMEOUT_S = 10.0
_OVERRUNS = re.compile(r"overruns (\d+)")
UNIT = ROOT / "scripts" / "morca-pilot.service"


def unit_nice() -> int:
    """The ``Nice=`` of the shipped systemd unit (0 if it sets none)."""
    found = re.search(r"^Nice=(-?\d+)\s*$", UNIT.read_text(encoding="utf-8"), re.MULTILINE)
    return int(found.group(1)) if found else 0


def _set_nice(nice: int) -> None:
    """Every thread of this process at ``nice`` (Linux keeps a nice value per thread)."""
    for task in os.listdir("/proc/self/task"):
        with contextlib.suppress(ProcessLookupError):  # a thread that ended meanwhile
            os.setpriority(os.PRIO_PROCESS, int(task), nice)


AUTOGROUP = Path("/proc/self/autogroup")


def _autogroup_nice() -> int | None:
    """The nice value of this session's autogroup, None without autogroups."""
    try:
        enabled = Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1"
        return int(AUTOGROUP.read_text().split()[-1]) if enabled else None
    except (OSError, ValueError, IndexError):
        return None


@contextmanager
def unit_priority() -> Iterator[int]:
    """This process at the unit's nice value for the block (restored after); yields the
    nice value it runs at, which is the one it had when it may not raise its priority.

    With the kernel's autogroups the session's group gets the same nice value: between
    sessions only the groups' weights count (as cgroups' do under systemd, where the
    unit's ``CPUWeight`` plays that part), so another session's work would otherwise
    share the CPU with the rig as an equal whatever the threads' nice values.
    """
    before = os.getpriority(os.PRIO_PROCESS, 0)
    group_before = _autogroup_nice()
    wanted = unit_nice()
    try:
        _set_nice(wanted)
        if group_before is not None:
            AUTOGROUP.write_text(str(wanted))
    except PermissionError:
        _set_nice(before)
        print(
            f"load rig: may not run at the unit's Nice={wanted} (needs root); "
            f"running at nice {before}",
            file=sys.stderr,
        )
        yield before
        return
    try:
        yield wanted
    finally:
        _set_nice(before)
        if group_before is not None:
            AUTOGROUP.write_text(str(group_before))


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def kernel_drops(port: int) -> int:
    """Datagrams the kernel dropped for the UDP socket on 127.0.0.1:``port`` because its
    receive queue was full (``/proc/net/udp``, last column); 0 if it is not listed."""
    local = f"0100007F:{port:04X}"
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if fields[1] == local:
            return int(fields[-1])
    return 0


class RigUnavailableError(RuntimeError):
    """The rig cannot be built here (no private network namespace: not root, tools missing)."""


class PlantProcess:
    """``morca sim`` (wall clock, no stereo) in a private network namespace on
    ``udp_multicast``; its truth read over zenoh on a unix socket (module docstring).

    ``position()`` is the latest truth sample's (x, y) in m; ``close()`` stops it with
    SIGINT and reads its overrun count from its last line (``overruns``).
    """

    def __init__(self, directory: Path, scenario: str) -> None:
        reason = netns_unavailable()
        if reason is not None:
            raise RigUnavailableError(
                f"the load rig runs the plant in a network namespace: {reason}"
            )
        self.overruns: int | None = None
        self._latest: tuple[float, float] | None = None
        self._seen = threading.Condition()
        self._log_path = directory / "sim.log"
        self._log = self._log_path.open("w", encoding="utf-8")
        self._session: zenoh.Session | None = None
        self.proc: subprocess.Popen[str] | None = None
        try:
            self.netns = PrivateNetns()
        except NetnsError as exc:
            self._log.close()
            raise RigUnavailableError(str(exc)) from exc
        try:
            self._start(directory, scenario)
        except BaseException:
            self.close()
            raise

    def _start(self, directory: Path, scenario: str) -> None:
        endpoint = f"unixsock-stream/{directory / 'plant.sock'}"
        argv = [
            *(sys.executable, "-m", "gateway.cli", "sim", "--scenario", scenario),
            *("--can", CAN_BUS, "--clock", "wall", "--no-stereo", "--rover-id", ROVER),
            *("--zenoh-listen", endpoint),
        ]
        self.proc = subprocess.Popen(
            self.netns.command(argv),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=self._log,
            text=True,
        )
        line = sim_ready_line(self.proc)
        if not line.startswith("morca sim: ready"):
            raise RuntimeError(f"morca sim did not start: {line.strip()!r}; see {self._log_path}")
        self._session = zenoh.open(
            session_config(ZenohSection(mode="peer", listen=(), connect=(endpoint,)))
        )
        self._session.declare_subscriber(rover_key(ROVER, "sim/truth"), self._on_truth)

    def _on_truth(self, sample: zenoh.Sample) -> None:
        try:
            message = json.loads(sample.payload.to_bytes())
            position = (float(message["x_m"]), float(message["y_m"]))
        except (ValueError, KeyError, TypeError):
            return  # the plant's own JSON: nothing else publishes there
        with self._seen:
            self._latest = position
            self._seen.notify_all()

    def open_bus(self) -> can.BusABC:
        """A python-can bus on the plant's ``udp_multicast`` group (socket in the namespace)."""
        with self.netns.entered():
            return open_bus(BusConfig.parse(CAN_BUS))

    def position(self) -> tuple[float, float]:
        """The latest true (x, y) of the rover, m (waits for the first sample)."""
        with self._seen:
            if not self._seen.wait_for(lambda: self._latest is not None, TRUTH_TIMEOUT_S):
                raise RuntimeError(f"no truth from morca sim within {TRUTH_TIMEOUT_S:g} s")
            assert self._latest is not None
            return self._latest

    def check(self) -> None:
        """Raise if ``morca sim`` has exited."""
        if self.proc is not None and self.proc.poll() is not None:
            raise RuntimeError(
                f"morca sim exited with {self.proc.returncode}; see {self._log_path}"
            )

    def close(self) -> None:
        """Stop ``morca sim`` (SIGINT), read its overruns, close the session and namespace."""
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.send_signal(signal.SIGINT)
                try:
                    self.proc.wait(timeout=20.0)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
            if self.proc.stdout is not None:
                self.proc.stdout.close()
            self.proc = None
        self._log.close()
        found = _OVERRUNS.findall(self._log_path.read_text(encoding="utf-8"))
        self.overruns = int(found[-1]) if found else None
        if self._session is not None and not self._session.is_closed():
            self._session.close()
        self.netns.close()


class CycleProbe:
    """Records each cycle's period (``Tick.dt_s``), work (tick to end of the cycle) and
    MAVLink poll time, the CPU time of the service's thread (``thread_time``: what the
    cycle costs, whatever the machine's scheduling does to its timing) and, for each
    overrun, its span on ``CLOCK_MONOTONIC``: from the overrunning cycle's tick to the
    moment the clock counted it."""

    def __init__(self, service: PilotService) -> None:
        self.periods_s: list[float] = []
        self.works_s: list[float] = []
        self.polls_s: list[float] = []
        self.overrun_spans: list[tuple[float, float]] = []
        self.thread_cpu_s = 0.0
        self._tick_at = 0.0
        self._tick_monotonic_s = time.monotonic()
        clock = service.clock
        next_tick = clock.next_tick
        poll = service.mavlink.poll

        def probed_tick() -> Tick:
            overruns = clock.overruns
            tick = next_tick()
            now = time.monotonic()
            if clock.overruns > overruns:
                self.overrun_spans.append((self._tick_monotonic_s, now))
            self._tick_monotonic_s = now
            self._tick_at = time.perf_counter()
            return tick

        def probed_poll(now_s: float) -> None:
            t0 = time.perf_counter()
            poll(now_s)
            self.polls_s.append(time.perf_counter() - t0)

        service.clock.next_tick = probed_tick  # type: ignore[method-assign]  # a probe
        service.mavlink.poll = probed_poll  # type: ignore[method-assign]  # a probe
        service.on_cycle = self._on_cycle

    def _on_cycle(self, tick: Tick, _out: CycleOutput) -> None:
        self.periods_s.append(tick.dt_s)
        self.works_s.append(time.perf_counter() - self._tick_at)
        self.thread_cpu_s = time.thread_time()


@dataclass(frozen=True)
class CommandResult:
    """A COMMAND_LONG's COMMAND_ACK (None: never answered), sends needed, ms from the first."""

    ack: Any
    attempts: int
    round_trip_ms: float


@dataclass
class Window:
    """What happened between the start and the end of ``Rig.window``."""

    seconds: float = 0.0
    cycles: int = 0
    overruns: int = 0
    overrun_spans: list[tuple[float, float]] = field(default_factory=list)
    """``CycleProbe.overrun_spans`` of the window."""
    periods_ms: list[float] = field(default_factory=list)
    works_ms: list[float] = field(default_factory=list)
    polls_ms: list[float] = field(default_factory=list)
    thread_cpu_s: float = 0.0
    """CPU time of the service's thread over the window."""
    driven_m: float = 0.0
    probes: list[CommandResult] = field(default_factory=list)
    resumes: int = 0
    published: int = 0
    link: dict[str, int] = field(default_factory=dict)
    kernel_drops: int = 0

    @property
    def answered(self) -> list[CommandResult]:
        return [p for p in self.probes if p.ack is not None]


@dataclass
class Rig:
    plant: PlantProcess
    service: PilotService
    probe: CycleProbe
    gcs: GroundStation
    failure: list[BaseException]
    resumes: int = 0
    nice: int = 0
    """The nice value this process ran the rig at."""
    _texts_seen: int = 0

    @property
    def port(self) -> int:
        """The service's MAVLink UDP port on 127.0.0.1."""
        return self.service.mavlink.local_address[1]

    @property
    def zenoh_endpoint(self) -> str:
        return self.service.config.zenoh.listen[0]

    def check(self) -> None:
        """Raise if the service's cycle thread failed or the plant's process ended."""
        if self.failure:
            raise RuntimeError("the service's cycle failed") from self.failure[0]
        self.plant.check()

    def command(self, command: int, *params: float) -> CommandResult:
        """COMMAND_LONG to the vehicle, resent every ``RESEND_S`` until acknowledged."""
        p = [*params, *[0.0] * (7 - len(params))]
        t0 = time.monotonic()
        for attempt in range(MAX_ATTEMPTS):
            self.gcs.mav.command_long_send(1, 1, command, attempt % 256, *p)
            try:
                ack = self.gcs.wait(
                    "COMMAND_ACK", lambda m: m.command == command, timeout_s=RESEND_S
                )
            except GroundStationError:
                continue
            return CommandResult(ack, attempt + 1, (time.monotonic() - t0) * 1e3)
        return CommandResult(None, MAX_ATTEMPTS, math.inf)

    def fly(self, goal: tuple[float, float], *, speed_m_s: float) -> None:
        """Upload MOVE_TO ``goal`` (world x, y in m), set the speed, AUTO, arm."""
        gcs = self.gcs
        gcs.hello(timeout_s=10.0)
        gcs.upload((MoveTo(*goal),))
        steps = (
            (mavlink.MAV_CMD_DO_CHANGE_SPEED, (1, speed_m_s, -1)),
            (mavlink.MAV_CMD_DO_SET_MODE, (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10)),
            (ARM, (1,)),
        )
        for command, params in steps:
            result = self.command(command, *params)
            if result.ack is None or result.ack.result != mavlink.MAV_RESULT_ACCEPTED:
                raise RuntimeError(f"command {command} not accepted: {result}")

    def _resume_after_safe_stop(self) -> None:
        """An operator's answer to a safe stop that does not end by itself: re-arm."""
        texts = self.gcs.texts
        new = [t.text for t in texts[self._texts_seen :]]
        if not any(t.startswith("safe_stop:") for t in new):
            self._texts_seen = len(texts)
            return
        stopped_at = time.monotonic()
        while time.monotonic() - stopped_at < SAFE_STOP_WAIT_S:
            self.gcs.step()
        self._texts_seen = len(texts)
        if any(t.text.startswith("safe_stop_over:") for t in texts[-8:]):
            return
        self.command(ARM, 0)
        for _ in range(10):
            result = self.command(ARM, 1)
            if result.ack is not None and result.ack.result == mavlink.MAV_RESULT_ACCEPTED:
                self.resumes += 1
                return
            wait_until = time.monotonic() + SAFE_STOP_WAIT_S
            while time.monotonic() < wait_until:
                self.gcs.step()

    def window(self, seconds: float, *, until: Callable[[], bool] = lambda: True) -> Window:
        """Run the ground station for ``seconds``, then on until ``until()`` (at most 60 s
        more), probing the command round trip every ``PROBE_EVERY_S``."""
        service, probe = self.service, self.probe
        first, first_poll, cpu = len(probe.periods_s), len(probe.polls_s), probe.thread_cpu_s
        first_overrun = len(probe.overrun_spans)
        overruns, published = service.clock.overruns, _published(service)
        link = dataclasses.asdict(service.mavlink.stats)
        drops = kernel_drops(self.port)
        resumes = self.resumes
        start = self.plant.position()
        out = Window()
        t0 = time.monotonic()
        next_probe = t0
        while True:
            now = time.monotonic()
            if now - t0 >= seconds and (until() or now - t0 >= seconds + 60.0):
                break
            self.check()
            if now >= next_probe:
                next_probe = now + PROBE_EVERY_S
                out.probes.append(self.command(PROBE_COMMAND, mavlink.MAVLINK_MSG_ID_ATTITUDE))
            self.gcs.step()
            self._resume_after_safe_stop()
        end = self.plant.position()
        out.seconds = time.monotonic() - t0
        out.periods_ms = [p * 1e3 for p in probe.periods_s[first:]]
        out.works_ms = [w * 1e3 for w in probe.works_s[first:]]
        out.polls_ms = [p * 1e3 for p in probe.polls_s[first_poll:]]
        out.thread_cpu_s = probe.thread_cpu_s - cpu
        out.cycles = len(out.periods_ms)
        out.overruns = service.clock.overruns - overruns
        out.overrun_spans = probe.overrun_spans[first_overrun:]
        out.published = _published(service) - published
        out.link = {k: v - link[k] for k, v in dataclasses.asdict(service.mavlink.stats).items()}
        out.kernel_drops = kernel_drops(self.port) - drops
        out.driven_m = math.hypot(end[0] - start[0], end[1] - start[1])
        out.resumes = self.resumes - resumes
        return out


def _published(service: PilotService) -> int:
    return service.zenoh.published if service.zenoh is not None else 0


@contextmanager
def load_rig(
    directory: Path, *, scenario: str = "fig11", overrides: Sequence[str] = ()
) -> Iterator[Rig]:
    """The plant's process, the service on a thread, a signed ground station, at the
    unit's priority (see the module docstring); ``overrides`` are ``--set`` lines applied
    after the rig's own. Raises ``RigUnavailableError`` where no network namespace can be made."""
    with unit_priority() as nice, _threads(directory, scenario, overrides) as rig:
        rig.nice = nice
        yield rig


@contextmanager
def _threads(directory: Path, scenario: str, overrides: Sequence[str]) -> Iterator[Rig]:
    key, key_file = write_key(directory)
    config = load_config(
        None,
        overrides=[
            'mavlink.signing="required"',
            f"mavlink.key_file={json.dumps(str(key_file))}",
            f"state.dir={json.dumps(str(directory))}",
            'mavlink.address="udpin:127.0.0.1:0"',
            'cycle.clock="wall"',
            f"cycle.rate_hz={RATE_HZ!r}",
            "cycle.answer_timeout_s=0.008",
            f"zenoh.listen={json.dumps([free_endpoint()])}",
            "zenoh.telemetry_rate_hz=10.0",
            f"rover.id={json.dumps(ROVER)}",
            *overrides,
        ],
    )
    plant = PlantProcess(directory, scenario)
    stop = threading.Event()
    failure: list[BaseException] = []
    try:
        service_bus = plant.open_bus()
        try:
            with mavlink2_common():
                service = PilotService(config, bus=service_bus)
                probe = CycleProbe(service)

                def cycle() -> None:
                    try:
                        service.run(stop)
                    except BaseException as exc:
                        failure.append(exc)

                thread = threading.Thread(target=cycle, name="pilot-service")
                thread.start()
                gcs: GroundStation | None = None
                try:

                    def wait_for_data() -> None:
                        assert gcs is not None
                        select.select([gcs.conn.port.fileno()], [], [], 0.01)

                    gcs = GroundStation(
                        service.mavlink.local_address[1],
                        key=key,
                        cycle=wait_for_data,
                        clock=time.monotonic,
                    )
                    yield Rig(plant, service, probe, gcs, failure)
                finally:
                    stop.set()
                    thread.join(15.0)
                    if gcs is not None:
                        gcs.close()
        finally:
            service_bus.shutdown()
    finally:
        plant.close()


class Helper:
    """A benchmark process (``load_flood.py``, ``load_subscribers.py``, ``load_ticker.py``)
    on pipes.

    ``outside``: it stands for other machines' work (the network a flood arrives from,
    remote subscribers), so it runs outside the rig's priority: in a session of its own
    (so its own autogroup) at nice 0, as another unit's processes would under systemd's
    default ``CPUWeight``. Otherwise it inherits this process's priority and autogroup.
    """

    def __init__(self, script: str, *args: str, outside: bool = False) -> None:
        self.script = script
        self.proc = subprocess.Popen(
            [sys.executable, str(HERE / script), *args],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            start_new_session=outside,
        )
        if outside:
            # Before the interpreter starts its threads, which would inherit the nice value.
            os.setpriority(os.PRIO_PROCESS, self.proc.pid, 0)

    def line(self, timeout_s: float, *, pump: Callable[[], None]) -> str:
        """Its next output line, calling ``pump`` (the ground station) while waiting."""
        assert self.proc.stdout is not None
        deadline = time.monotonic() + timeout_s
        while not select.select([self.proc.stdout], [], [], 0)[0]:
            if time.monotonic() > deadline or self.proc.poll() is not None:
                raise RuntimeError(f"{self.script}: no output within {timeout_s} s")
            pump()
        return self.proc.stdout.readline().strip()

    def ask(self, request: str, timeout_s: float, *, pump: Callable[[], None]) -> Any:
        """Send a request line, return the JSON line it answers."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(request + "\n")
        self.proc.stdin.flush()
        return json.loads(self.line(timeout_s, pump=pump))

    def finish(self) -> Any:
        """Close its input (it stops), return its last line as JSON."""
        assert self.proc.stdin is not None
        assert self.proc.stdout is not None
        self.proc.stdin.close()
        lines = self.proc.stdout.read().strip().splitlines()
        self.proc.wait(30.0)
        if not lines:
            raise RuntimeError(f"{self.script} ended without a result")
        return json.loads(lines[-1])

    def kill(self) -> None:
        """End it if it still runs (idempotent)."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        for pipe in (self.proc.stdin, self.proc.stdout):
            if pipe is not None and not pipe.closed:
                pipe.close()


@contextmanager
def load(rig: Rig, *, subscribers: int, flood_rate_per_s: float) -> Iterator[tuple[Helper, Helper]]:
    """The subscribers (ready: the service knows every subscription), then the flood."""
    helpers: list[Helper] = []
    try:
        subs = Helper(
            "load_subscribers.py",
            "--connect",
            rig.zenoh_endpoint,
            "--sessions",
            str(subscribers),
            outside=True,
        )
        helpers.append(subs)
        if subs.line(60.0, pump=rig.gcs.step) != "ready":
            raise RuntimeError("the subscribers did not get ready")
        flood = Helper(
            "load_flood.py", "--port", str(rig.port), "--rate", f"{flood_rate_per_s}", outside=True
        )
        helpers.append(flood)
        if flood.line(30.0, pump=rig.gcs.step) != "ready":
            raise RuntimeError("the flood did not get ready")
        yield subs, flood
    finally:
        for helper in helpers:
            helper.kill()


__all__ = [
    "ARM",
    "PROBE_COMMAND",
    "RATE_HZ",
    "ROVER",
    "CommandResult",
    "CycleProbe",
    "Helper",
    "PlantProcess",
    "Rig",
    "RigUnavailableError",
    "Window",
    "free_endpoint",
    "kernel_drops",
    "load",
    "load_rig",
]
