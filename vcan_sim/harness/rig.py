"""The rig protocol: the plant and ``morca pilot`` wired together for one run.

Two implementations: ``InProcessRig`` (``vcan_sim.harness.in_process``: the pilot's
service in this process) and ``ProcessRig`` (``vcan_sim.harness.processes``: ``morca
sim`` and ``morca pilot`` as processes in a private network namespace). Both record the
run into a ``Recording``, hand out signed ground stations (``ground_station``) and tear
everything down when left (the pilot first: it brakes, disables the drives, NMT STOP).
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import socket
import tempfile
from contextlib import AbstractContextManager, ExitStack
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, Protocol, Self

import can

from gateway.config import ZenohSection
from vcan_sim.harness.ground_station import GroundStation, mavlink2_common
from vcan_sim.harness.recording import Recording
from vcan_sim.scenarios.model import Scenario

Clock = Literal["lockstep", "wall"]
LOCKSTEP_ANSWER_TIMEOUT_S = 5.0
"""In lockstep the plant answers after its physics (and, on stereo cycles, its rendering):
give it time rather than count it silent."""
WALL_ANSWER_TIMEOUT_S = 0.008
RIG_SDO_TIMEOUT_S = 2.0
"""The emulated CiA 402 drives answer SDOs from a Python process on a shared machine: a
loaded one takes longer than real drives (the product's 0.3 s), and a late start-up is not
what a rig tests."""
RIG_CONFIGURE_TIMEOUT_S = 120.0


class RigError(RuntimeError):
    """The rig could not be set up or one of its parts stopped."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RigSettings:
    """What every rig needs: the scenario, the cycle (rate in Hz, clock), the perception
    latency (s), signing and the pilot's extra ``--set`` overrides.

    ``scenario_file`` and ``seed`` are what ``scenario`` was loaded from (what a plant
    process is given). ``stereo`` False runs the plant without cameras (the pilot then
    expects no frames); ``stereo_period_s`` None takes the scenario's. ``answer_timeout_s``
    None: 5 s in lockstep (the plant answers after its physics), 8 ms on the wall clock.
    ``key`` None with ``signing``: 32 fresh random bytes. ``state_dir`` None: the rig's
    temporary directory (which also holds the key file).
    """

    scenario: Scenario
    scenario_file: Path | None = None
    seed: int | None = None
    rate_hz: float = 50.0
    latency_s: float = 0.3
    rover_id: str = "rocky7"
    clock: Clock = "lockstep"
    stereo: bool = True
    stereo_period_s: float | None = None
    answer_timeout_s: float | None = None
    signing: bool = True
    key: bytes | None = None
    state_dir: Path | None = None
    pilot_overrides: tuple[str, ...] = ()
    drives: Literal["rocky7", "cia402"] = "rocky7"
    """The drive protocol of plant and pilot (``docs/drives.md``)."""
    rover: str = "rocky7"
    """The simulated rover (``vcan_sim.plant.rovers``): the plant's parameter set and the
    pilot's configuration file of it."""
    can_key: bytes | None = None
    """Authenticated CAN commands (``drivers.secoc``) with this key; None: off."""

    @property
    def plant_stereo_period_s(self) -> float | None:
        """Seconds of sim time between the plant's stereo frames; None: no stereo."""
        if not self.stereo:
            return None
        if self.stereo_period_s is not None:
            return self.stereo_period_s
        stereo = self.scenario.stereo
        return stereo.period_s if stereo.enabled else None


class Rig(Protocol):
    """What the demo, the HIL tests and the benches use of a rig."""

    recording: Recording
    key: bytes
    """The MAVLink signing key (empty when signing is off)."""
    gcs: GroundStation
    """The rig's ground station (signed with ``key``), open while the rig is."""

    @property
    def mavlink_port(self) -> int: ...

    @property
    def sim_time_s(self) -> float: ...

    def cycle(self) -> None:
        """Let the run advance a little (one cycle, or until the next truth sample)."""

    def viz_zenoh(self) -> ZenohSection:
        """A zenoh session for a view of the run (it hears plant and pilot)."""

    def wait_for_view(self, rover_id: str, *, timeout_s: float) -> bool:
        """Whether the run's sessions know a view's subscribers within ``timeout_s``."""

    def tap_can(self, listener: can.Listener) -> None:
        """``listener`` hears every frame of the run's CAN until the rig closes."""

    def ground_station(self, **options: Any) -> GroundStation:
        """Another ground station on the rig's vehicle (the caller closes it)."""

    def cpu_s(self) -> float:
        """CPU time (s) the run has taken so far, every process of it."""

    def link_summary(self) -> dict[str, Any]:
        """What the links did, for a report."""

    def __enter__(self) -> Self: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


class RigBase:
    """The set-up and tear-down both rigs share: a private temporary directory with the
    key file, the process-wide MAVLink 2 choice, the rig's ground station and the parts
    closed in reverse order of opening (``self.stack``)."""

    gcs: GroundStation

    def __init__(self, settings: RigSettings, recording: Recording | None, *, prefix: str) -> None:
        self.settings = settings
        self.recording = recording if recording is not None else Recording()
        self.stack = ExitStack()
        self.tmp = Path(self.stack.enter_context(tempfile.TemporaryDirectory(prefix=prefix)))
        self.state_dir = settings.state_dir or self.tmp
        self.key = b""
        self.key_file: Path | None = None
        if settings.signing:
            self.key, self.key_file = write_key(self.tmp, settings.key)
        self.can_key_file: Path | None = None
        if settings.can_key is not None:
            _, self.can_key_file = write_key(self.tmp, settings.can_key, name="can.key")

    def __enter__(self) -> Self:
        try:
            self.stack.enter_context(mavlink2_common())
            self._open()
            with self.sockets():
                self.gcs = self.ground_station()
            self.stack.callback(self.gcs.close)
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close every part in reverse order of opening (idempotent)."""
        self.stack.close()

    def _open(self) -> None:
        raise NotImplementedError

    def sockets(self) -> AbstractContextManager[None]:
        """The block in which a ground station creates its socket."""
        return contextlib.nullcontext()

    def ground_station(self, **options: Any) -> GroundStation:
        raise NotImplementedError

    def service_overrides(self) -> list[str]:
        """The ``--set`` overrides every rig's pilot runs with (``docs/configuration.md``):
        the rate, the clock, perception as the plant's stereo needs, signing, state."""
        s = self.settings
        period_s = s.plant_stereo_period_s or 0.0
        answer_s = s.answer_timeout_s
        if answer_s is None:
            answer_s = LOCKSTEP_ANSWER_TIMEOUT_S if s.clock == "lockstep" else WALL_ANSWER_TIMEOUT_S
        overrides = [
            f"rover.id={json.dumps(s.rover_id)}",
            f"cycle.clock={json.dumps(s.clock)}",
            f"cycle.rate_hz={s.rate_hz!r}",
            f"cycle.answer_timeout_s={answer_s!r}",
            f"perception.stereo_period_s={period_s!r}",
            f"perception.latency_s={s.latency_s!r}",
        ]
        if self.can_key_file is not None:
            overrides += [
                'can.authentication="secoc"',
                f"can.key_file={json.dumps(str(self.can_key_file))}",
            ]
        if self.key_file is not None:
            overrides += [
                'mavlink.signing="required"',
                f"mavlink.key_file={json.dumps(str(self.key_file))}",
            ]
        else:
            overrides.append('mavlink.signing="off"')
        overrides.append(f"state.dir={json.dumps(str(self.state_dir))}")
        overrides.append(f"drives.profile={json.dumps(s.drives)}")
        if s.drives == "cia402":
            overrides += [
                f"drives.sdo_timeout_s={RIG_SDO_TIMEOUT_S!r}",
                f"drives.configure_timeout_s={RIG_CONFIGURE_TIMEOUT_S!r}",
            ]
        return overrides


def write_key(
    directory: Path, key: bytes | None = None, *, name: str = "mavlink.key"
) -> tuple[bytes, Path]:
    """``key`` (default: 32 fresh random bytes) as 64 hex characters in a 0600 key file."""
    key = key if key is not None else secrets.token_bytes(32)
    path = directory / name
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as out:
        out.write(key.hex() + "\n")
    return key, path


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def free_zenoh_endpoint() -> str:
    """A zenoh endpoint on 127.0.0.1 that nothing listens on right now."""
    return f"tcp/127.0.0.1:{free_tcp_port()}"


__all__ = [
    "Clock",
    "Rig",
    "RigBase",
    "RigError",
    "RigSettings",
    "free_tcp_port",
    "free_zenoh_endpoint",
    "write_key",
]
