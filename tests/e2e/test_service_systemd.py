"""``morca pilot`` as systemd runs it: a real process, the notify protocol, SIGTERM (§10).

The pilot is started as a subprocess with ``NOTIFY_SOCKET`` naming a datagram socket this
test binds (a filesystem path, which a network namespace does not hide) and
``WATCHDOG_USEC`` set, as systemd does for ``Type=notify`` with ``WatchdogSec=``. Its CAN
bus is python-can ``udp_multicast`` inside a private network namespace the test creates
(loopback only: no multicast leaves the machine), where a recorder on the same group
decodes every frame with the DBC codec. No plant runs: the drives answer nothing, the
pilot still cycles (SYNC at 50 Hz) and must still stop cleanly.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from drivers.bus_config import UDP_MULTICAST_GROUP, BusConfig, open_bus
from drivers.codec import Codec, Frame
from drivers.protocol import NmtCommand
from tests.contract.bus_pairs import PrivateNetns, can_create_netns

ROOT = Path(__file__).resolve().parents[2]
MORCA = Path(sys.executable).with_name("morca")
BUS = f"udp_multicast:{UDP_MULTICAST_GROUP}"
WATCHDOG_USEC = 400_000  # WATCHDOG=1 is due every 0.2 s


@pytest.fixture(scope="module")
def netns() -> Iterator[PrivateNetns]:
    reason = can_create_netns()
    if reason is not None:
        pytest.skip(reason)
    namespace = PrivateNetns()
    try:
        yield namespace
    finally:
        namespace.close()


class Recorder:
    """Every frame on the namespace's multicast group, in arrival order, on a thread."""

    def __init__(self, netns: PrivateNetns) -> None:
        with netns.entered():
            self._bus: can.BusABC = open_bus(BusConfig.parse(BUS))
        self.frames: list[can.Message] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="can-recorder")
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self._bus.recv(timeout=0.05)
            if msg is not None:
                with self._lock:
                    self.frames.append(msg)

    def decoded(self) -> list[Frame]:
        codec = Codec.load()
        with self._lock:
            frames = list(self.frames)
        out = []
        for msg in frames:
            result = codec.decode(msg)
            assert isinstance(result, Frame), result
            out.append(result)
        return out

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._bus.shutdown()


class NotifySocket:
    """The datagram socket systemd listens on for sd_notify(3) messages."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._sock.bind(str(path))
        self.messages: list[dict[str, str]] = []

    def wait_for(self, key: str, *, timeout_s: float = 20.0) -> dict[str, str]:
        """The next message (in order) that sets ``key``, after those already taken."""
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            assert remaining > 0, f"no {key} from the pilot; got {self.messages}"
            self._sock.settimeout(remaining)
            try:
                data = self._sock.recv(4096)
            except TimeoutError:
                continue
            fields = dict(line.split("=", 1) for line in data.decode().splitlines() if line)
            self.messages.append(fields)
            if key in fields:
                return fields

    def close(self) -> None:
        self._sock.close()


def config_file(tmp_path: Path) -> Path:
    state = tmp_path / "state"
    state.mkdir()
    path = tmp_path / "pilot.toml"
    path.write_text(
        f"""
[can]
interface = "udp_multicast"
channel = "{UDP_MULTICAST_GROUP}"

[cycle]
clock = "wall"
rate_hz = 50.0

[zenoh]
listen = ["tcp/127.0.0.1:7447"]

[mavlink]
address = "udpin:127.0.0.1:14550"
signing = "off"

[state]
dir = "{state}"
"""
    )
    return path


@pytest.mark.netns
def test_ready_watchdog_stopping_and_sigterm_leaves_the_bus_safe(
    netns: PrivateNetns, tmp_path: Path
) -> None:
    notify = NotifySocket(tmp_path / "notify.sock")
    recorder = Recorder(netns)
    env = {
        **os.environ,
        "NOTIFY_SOCKET": str(notify.path),
        "WATCHDOG_USEC": str(WATCHDOG_USEC),
    }
    env.pop("WATCHDOG_PID", None)
    process = subprocess.Popen(
        netns.command([str(MORCA), "pilot", "--config", str(config_file(tmp_path))]),
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        ready = notify.wait_for("READY")
        assert ready["READY"] == "1"
        for _ in range(3):
            assert notify.wait_for("WATCHDOG")["WATCHDOG"] == "1"
        syncs_before = sum(1 for f in recorder.decoded() if f.name == "SYNC")
        assert syncs_before > 0  # cycling: SYNC is on the bus
        process.send_signal(signal.SIGTERM)
        assert notify.wait_for("STOPPING")["STOPPING"] == "1"
        _, stderr = process.communicate(timeout=20)
        assert process.returncode == 0, stderr
        deadline = time.monotonic() + 10.0
        while not any(f.name == "NMT" for f in recorder.decoded()[-2:]):
            assert time.monotonic() < deadline, "NMT STOP never reached the bus"
            threading.Event().wait(0.02)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
        recorder.close()
        notify.close()
    frames = recorder.decoded()
    kinds = [next(k for k in ("READY", "WATCHDOG", "STOPPING") if k in m) for m in notify.messages]
    assert kinds[0] == "READY"
    assert set(kinds[1:-1]) == {"WATCHDOG"}
    assert kinds[-1] == "STOPPING"
    last = frames[-10:]
    assert [f.name for f in last[:8]] == [
        *(f"WHEEL_CMD_{w}" for w in ("LF", "LM", "LR", "RF", "RM", "RR")),
        "STEER_CMD_LF",
        "STEER_CMD_RF",
    ]
    assert all(f.signals["mode"] == 0 for f in last[:8])  # IDLE
    assert all(f.signals.get("velocity_target", 0.0) == 0.0 for f in last[:6])
    assert all(f.signals["angle_target"] == 0.0 for f in last[6:8])
    assert [NmtCommand(int(f.signals["command"])) for f in last[8:]] == [
        NmtCommand.DISABLE_DRIVES,
        NmtCommand.STOP,
    ]
    assert all(f.signals["node_id"] == 0 for f in last[8:])  # to every node
