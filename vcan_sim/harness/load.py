"""The load rig (``docs/experiments.md``, the service under load): the service in ``wall``
mode against the plant, a signed ground station, and the load processes.

More: ``docs/harness.md`` (vcan_sim.harness.load).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import re
import select
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gateway.cycle_clock import Tick
from gateway.mavlink.mission_codec import encode
from gateway.runtime import PilotService
from pilot.commands import MoveTo
from pilot.outputs import CycleOutput
from vcan_sim.harness.ground_station import AUTO_MODE, GroundStationError
from vcan_sim.harness.in_process import InProcessRig, InProcessSettings
from vcan_sim.harness.rig import RigError, free_zenoh_endpoint
from vcan_sim.scenarios.reader import load_scenario, scenario_dir

RATE_HZ = 50.0
"""The service's cycle rate in the rig."""
RESEND_S = 0.25
MAX_ATTEMPTS = 40
PROBE_EVERY_S = 2.0
SAFE_STOP_WAIT_S = 1.0
TRUTH_TIMEOUT_S = 10.0
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
PROBE_COMMAND = mavlink.MAV_CMD_GET_MESSAGE_INTERVAL
"""The command of the responsiveness probe: harmless, answered by ACK + MESSAGE_INTERVAL."""
AUTOGROUP = Path("/proc/self/autogroup")


def unit_nice(unit_file: Path) -> int:
    """The ``Nice=`` of a systemd unit file (0 if it sets none)."""
    found = re.search(r"^Nice=(-?\d+)\s*$", unit_file.read_text(encoding="utf-8"), re.MULTILINE)
    return int(found.group(1)) if found else 0


def _set_nice(nice: int) -> None:
    """Every thread of this process at ``nice`` (Linux keeps a nice value per thread)."""
    for task in os.listdir("/proc/self/task"):
        with contextlib.suppress(ProcessLookupError):  # a thread that ended meanwhile
            os.setpriority(os.PRIO_PROCESS, int(task), nice)


def _autogroup_nice() -> int | None:
    """The nice value of this session's autogroup, None without autogroups."""
    try:
        enabled = Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1"
        return int(AUTOGROUP.read_text().split()[-1]) if enabled else None
    except (OSError, ValueError, IndexError):
        return None


@contextmanager
def priority(wanted: int) -> Iterator[int]:
    """This process (and its session's autogroup) at nice ``wanted`` for the block;
    yields the nice value it runs at, the one it had when it may not raise its priority.

    Between sessions only the autogroups' weights count (as cgroups' do under systemd),
    so the group gets the same value as the threads.
    """
    before = os.getpriority(os.PRIO_PROCESS, 0)
    group_before = _autogroup_nice()
    try:
        _set_nice(wanted)
        if group_before is not None:
            AUTOGROUP.write_text(str(wanted))
    except PermissionError:
        _set_nice(before)
        print(
            f"load rig: may not run at Nice={wanted} (needs root); running at nice {before}",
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


def kernel_drops(port: int) -> int:
    """Datagrams the kernel dropped for the UDP socket on 127.0.0.1:``port`` because its
    receive queue was full (``/proc/net/udp``, last column); 0 if it is not listed."""
    local = f"0100007F:{port:04X}"
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if fields[1] == local:
            return int(fields[-1])
    return 0


class CycleProbe:
    """Records each cycle's period (``Tick.dt_s``), work (tick to end of the cycle) and
    MAVLink poll time, the CPU time of the service's thread (``thread_time``) and, for
    each overrun, its span on ``CLOCK_MONOTONIC``: from the overrunning cycle's tick to
    the moment the clock counted it. The service's own ``on_cycle`` still runs."""

    def __init__(self, service: PilotService) -> None:
        self.periods_s: list[float] = []
        self.works_s: list[float] = []
        self.polls_s: list[float] = []
        self.overrun_spans: list[tuple[float, float]] = []
        self.thread_cpu_s = 0.0
        self._tick_at = 0.0
        self._tick_monotonic_s = time.monotonic()
        self._on_cycle = service.on_cycle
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
        service.on_cycle = self._cycled

    def _cycled(self, tick: Tick, out: CycleOutput) -> None:
        if self._on_cycle is not None:
            self._on_cycle(tick, out)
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
    """What happened between the start and the end of ``LoadRig.window``."""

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


class LoadRig:
    """The rig of the module docstring: ``rig`` (its service, ground station, recording),
    the cycle ``probe`` and the operator's resends and re-arms."""

    def __init__(self, rig: InProcessRig, nice: int) -> None:
        self.rig = rig
        self.service = rig.service
        self.gcs = rig.gcs
        self.nice = nice
        """The nice value this process ran the rig at."""
        self.probe = CycleProbe(rig.service)
        self.resumes = 0
        self._texts_seen = 0

    @property
    def port(self) -> int:
        """The service's MAVLink UDP port on 127.0.0.1."""
        return self.rig.mavlink_port

    @property
    def zenoh_endpoint(self) -> str:
        return self.service.config.zenoh.listen[0]

    @property
    def plant_overruns(self) -> int | None:
        """``morca sim``'s overruns, from its closing line (once the rig is closed)."""
        plant = self.rig.plant_process
        return plant.overruns if plant is not None else None

    def check(self) -> None:
        """RigError if the service's thread failed or the plant's process ended."""
        self.rig.check()

    def position(self) -> tuple[float, float]:
        """The latest true (x, y) of the rover, m (waits for the first sample)."""
        observer = self.rig.observer
        assert observer is not None  # the plant runs as a process
        if not observer.wait_for_truth(more_than=0, timeout_s=TRUTH_TIMEOUT_S):
            raise RigError(f"no truth from morca sim within {TRUTH_TIMEOUT_S:g} s")
        last = self.rig.recording.truth[-1]
        return last.x_m, last.y_m

    def command(self, command: int, *params: float) -> CommandResult:
        """COMMAND_LONG to the vehicle, resent every ``RESEND_S`` until acknowledged."""
        t0 = time.monotonic()
        for attempt in range(MAX_ATTEMPTS):
            try:
                ack = self.gcs.command(
                    command, *params, confirmation=attempt % 256, timeout_s=RESEND_S
                )
            except GroundStationError:
                continue
            return CommandResult(ack, attempt + 1, (time.monotonic() - t0) * 1e3)
        return CommandResult(None, MAX_ATTEMPTS, math.inf)

    def fly(self, goal: tuple[float, float], *, speed_m_s: float) -> None:
        """Upload MOVE_TO ``goal`` (world x, y in m), set the speed, AUTO, arm."""
        gcs = self.gcs
        gcs.hello(timeout_s=10.0)
        ack = gcs.upload([encode(MoveTo(*goal))])
        if ack.type != mavlink.MAV_MISSION_ACCEPTED:
            raise RigError(f"mission not accepted: {ack}")
        steps = (
            (mavlink.MAV_CMD_DO_CHANGE_SPEED, (1, speed_m_s, -1)),
            (mavlink.MAV_CMD_DO_SET_MODE, (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO_MODE)),
            (ARM, (1,)),
        )
        for command, params in steps:
            result = self.command(command, *params)
            if result.ack is None or result.ack.result != mavlink.MAV_RESULT_ACCEPTED:
                raise RigError(f"command {command} not accepted: {result}")

    def forget_recorded(self, *, keep: int = 1000) -> None:
        """Drop all but the last ``keep`` of what the rig recorded to judge runs by (truth,
        pilot rows, events, contacts, STATUSTEXTs) and the probe's per-cycle figures, between
        windows: a long run's memory is then the service's, not the recording's."""
        recording = self.rig.recording
        for rows in (recording.truth, recording.pilot, recording.events, recording.contacts):
            del rows[:-keep]
        texts = self.gcs.texts
        dropped = max(0, len(texts) - keep)
        del texts[:dropped]
        self._texts_seen = max(0, self._texts_seen - dropped)
        probe = self.probe
        for figures in (probe.periods_s, probe.works_s, probe.polls_s, probe.overrun_spans):
            figures.clear()

    def _resume_after_safe_stop(self) -> None:
        """An operator's answer to a safe stop that does not end by itself: re-arm."""
        texts = self.gcs.texts
        new = [t.text for t in texts[self._texts_seen :]]
        if not any(t.startswith("recovery.safe_stop:") for t in new):
            self._texts_seen = len(texts)
            return
        stopped_at = time.monotonic()
        while time.monotonic() - stopped_at < SAFE_STOP_WAIT_S:
            self.gcs.step()
        self._texts_seen = len(texts)
        if any(t.text.startswith("recovery.safe_stop_over:") for t in texts[-8:]):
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

    def window(
        self, seconds: float, *, until: Callable[[], bool] = lambda: True, more_s: float = 60.0
    ) -> Window:
        """Run the ground station for ``seconds``, then on until ``until()`` (at most
        ``more_s`` more), probing the command round trip every ``PROBE_EVERY_S``."""
        service, probe = self.service, self.probe
        first, first_poll, cpu = len(probe.periods_s), len(probe.polls_s), probe.thread_cpu_s
        first_overrun = len(probe.overrun_spans)
        overruns, published = service.clock.overruns, _published(service)
        link = dataclasses.asdict(service.mavlink.stats)
        drops = kernel_drops(self.port)
        resumes = self.resumes
        start = self.position()
        out = Window()
        t0 = time.monotonic()
        next_probe = t0
        while True:
            now = time.monotonic()
            if now - t0 >= seconds and (until() or now - t0 >= seconds + more_s):
                break
            self.check()
            if now >= next_probe:
                next_probe = now + PROBE_EVERY_S
                out.probes.append(self.command(PROBE_COMMAND, mavlink.MAVLINK_MSG_ID_ATTITUDE))
            self.gcs.step()
            self._resume_after_safe_stop()
        end = self.position()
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
    *, nice: int = 0, scenario: str = "fig11", overrides: Sequence[str] = ()
) -> Iterator[LoadRig]:
    """The plant's process, the service on a thread, a signed ground station, at ``nice``
    (see the module docstring); ``overrides`` are ``--set`` lines applied after the
    rig's own. Raises ``RigError`` where no network namespace can be made."""
    settings = InProcessSettings(
        scenario=load_scenario(scenario),
        scenario_file=scenario_dir() / f"{scenario}.toml",
        clock="wall",
        rate_hz=RATE_HZ,
        stereo=False,
        plant="process",
        service_thread=True,
        pilot_overrides=(
            f"zenoh.listen={json.dumps([free_zenoh_endpoint()])}",
            "zenoh.telemetry_rate_hz=10.0",
            *overrides,
        ),
    )
    with priority(nice) as running_at, InProcessRig(settings) as rig:
        yield LoadRig(rig, running_at)


class LoadProcess:
    """A load process (``python -m MODULE ARGS``) on pipes.

    ``outside``: it stands for other machines' work (the network a flood arrives from,
    remote subscribers), so it runs outside the rig's priority: in a session of its own
    (so its own autogroup) at nice 0. Otherwise it inherits this process's priority.
    """

    def __init__(self, module: str, *args: str, outside: bool = False) -> None:
        self.module = module
        self.proc = subprocess.Popen(
            [sys.executable, "-m", module, *args],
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
                raise RuntimeError(f"{self.module}: no output within {timeout_s} s")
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
            raise RuntimeError(f"{self.module} ended without a result")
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
def load(
    rig: LoadRig, *, subscribers: int, flood_rate_per_s: float
) -> Iterator[tuple[LoadProcess, LoadProcess]]:
    """The subscribers (ready: the service knows every subscription), then the flood."""
    started: list[LoadProcess] = []

    def start(module: str, *args: str, ready_timeout_s: float) -> LoadProcess:
        process = LoadProcess(module, *args, outside=True)
        started.append(process)
        if process.line(ready_timeout_s, pump=rig.gcs.step) != "ready":
            raise RuntimeError(f"{module} did not get ready")
        return process

    try:
        subs = start(
            "vcan_sim.harness.zenoh_subscribers",
            *("--connect", rig.zenoh_endpoint, "--sessions", str(subscribers)),
            ready_timeout_s=60.0,
        )
        flood = start(
            "vcan_sim.harness.mavlink_flood",
            *("--port", str(rig.port), "--rate", f"{flood_rate_per_s}"),
            ready_timeout_s=30.0,
        )
        yield subs, flood
    finally:
        for process in started:
            process.kill()


__all__ = [
    "ARM",
    "PROBE_COMMAND",
    "RATE_HZ",
    "RESEND_S",
    "CommandResult",
    "CycleProbe",
    "LoadProcess",
    "LoadRig",
    "Window",
    "kernel_drops",
    "load",
    "load_rig",
    "priority",
    "unit_nice",
]
