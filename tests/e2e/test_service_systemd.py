"""``morca pilot`` as systemd runs it: a real process, the notify protocol, SIGTERM (§10).

The pilot is started as a subprocess with ``NOTIFY_SOCKET`` naming a datagram socket this
test binds (a filesystem path, which a network namespace does not hide) and
``WATCHDOG_USEC`` set, as systemd does for ``Type=notify`` with ``WatchdogSec=``. Its CAN
bus is python-can ``udp_multicast`` inside a private network namespace the test creates
(loopback only: no multicast leaves the machine), where a recorder on the same group
decodes every frame with the DBC codec. In the first test no plant runs: the drives
answer nothing, the pilot still cycles (SYNC at 50 Hz) and must still stop cleanly. In
the second ``morca sim`` runs in the namespace too, plant and pilot in lockstep (time
passes per SYNC, so a loaded machine cannot make the nodes silent), a ground station
there makes the rover drive, and SIGTERM must brake its wheels to rest before the drives
are released.
"""

from __future__ import annotations

import importlib
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from contextlib import ExitStack
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from drivers.bus_config import UDP_MULTICAST_GROUP, BusConfig, open_bus
from drivers.codec import Codec
from drivers.protocol import NmtCommand
from tests.support.bus_tap import BusTap
from vcan_sim.harness.ground_station import GroundStation, mavlink2_common, waypoints
from vcan_sim.harness.netns import PrivateNetns

ROOT = Path(__file__).resolve().parents[2]
MORCA = Path(sys.executable).with_name("morca")
BUS = f"udp_multicast:{UDP_MULTICAST_GROUP}"
WATCHDOG_USEC = 400_000  # WATCHDOG=1 is due every 0.2 s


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


LOCKSTEP_ANSWER_TIMEOUT_S = 2.0
"""Lockstep: how long a SYNC waits for the plant; far above what a loaded machine delays a
plant that answers (milliseconds), so only a dead plant makes a node silent."""


def config_file(tmp_path: Path, *, clock: str = "wall") -> Path:
    """``morca pilot``'s configuration on the namespace's bus, cycling on ``clock``."""
    state = tmp_path / "state"
    state.mkdir()
    path = tmp_path / "pilot.toml"
    path.write_text(
        f"""
[can]
interface = "udp_multicast"
channel = "{UDP_MULTICAST_GROUP}"

[cycle]
clock = "{clock}"
rate_hz = 50.0
{f"answer_timeout_s = {LOCKSTEP_ANSWER_TIMEOUT_S}" if clock == "lockstep" else ""}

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
    with netns.entered():
        recorder = BusTap(open_bus(BusConfig.parse(BUS)))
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
        syncs_before = sum(1 for f in recorder.frames() if f.name == "SYNC")
        assert syncs_before > 0  # cycling: SYNC is on the bus
        process.send_signal(signal.SIGTERM)
        assert notify.wait_for("STOPPING")["STOPPING"] == "1"
        _, stderr = process.communicate(timeout=20)
        assert process.returncode == 0, stderr
        deadline = time.monotonic() + 10.0
        while not any(f.name == "NMT" for f in recorder.frames()[-2:]):
            assert time.monotonic() < deadline, "NMT STOP never reached the bus"
            threading.Event().wait(0.02)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
        recorder.close()
        notify.close()
    frames = recorder.frames()
    assert not recorder.rejected, recorder.rejected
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


def sim_available() -> str | None:
    """None if ``morca sim`` can run here (the sim extra), else why not."""
    try:
        importlib.import_module("pybullet")
        importlib.import_module("vcan_sim.plant.command")
    except ImportError as exc:
        return f"morca sim is not available: {exc}"
    return None


@pytest.mark.netns
@pytest.mark.sim
def test_sigterm_while_driving_brakes_the_plants_rover_before_nmt_stop(
    netns: PrivateNetns, tmp_path: Path
) -> None:
    reason = sim_available()
    if reason is not None:
        pytest.skip(reason)
    with netns.entered():
        recorder = BusTap(open_bus(BusConfig.parse(BUS)))
    # Lockstep (plant and pilot): time passes per SYNC, so a loaded machine slows the run
    # down but cannot make the nodes silent or the braking short.
    sim_argv = ["sim", "--scenario", "fig11", "--can", BUS, "--clock", "lockstep", "--no-zenoh"]
    sim = subprocess.Popen(
        netns.command([str(MORCA), *sim_argv, "--no-stereo"]),
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    pilot: subprocess.Popen[str] | None = None
    gcs: GroundStation | None = None
    dialect = ExitStack()
    dialect.enter_context(mavlink2_common())
    try:
        assert sim.stdout is not None
        assert sim.stdout.readline().startswith("morca sim: ready")
        pilot = subprocess.Popen(
            netns.command(
                [str(MORCA), "pilot", "--config", str(config_file(tmp_path, clock="lockstep"))]
            ),
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        with netns.entered():  # the ground station's UDP socket lives in the namespace
            gcs = GroundStation(14550)
        gcs.hello(timeout_s=20.0)
        assert gcs.upload(waypoints((5.0, 0.0))).type == mavlink.MAV_MISSION_ACCEPTED
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10, timeout_s=20.0).result == 0
        deadline = time.monotonic() + 20.0
        arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        while gcs.command(arm, 1, timeout_s=20.0).result != 0:  # nodes booting
            assert time.monotonic() < deadline, "the pilot never armed"
        deadline = time.monotonic() + 30.0
        while not any(
            f.name.startswith("WHEEL_STATUS") and abs(float(f.signals["velocity"])) > 1.0
            for f in recorder.frames(last=40)
        ):
            assert time.monotonic() < deadline, f"never drove: {[t.text for t in gcs.texts]}"
            gcs.step()
        pilot.send_signal(signal.SIGTERM)
        _, stderr = pilot.communicate(timeout=20)
        assert pilot.returncode == 0, stderr
    finally:
        if gcs is not None:
            gcs.close()
        for process in (pilot, sim):
            if process is not None and process.poll() is None:
                process.send_signal(signal.SIGTERM)
                try:
                    process.communicate(timeout=20)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.communicate()
        recorder.close()
        dialect.close()
    codec = Codec.load()
    frames = recorder.frames()
    assert not recorder.rejected, recorder.rejected
    pilot_frames = [f for f in frames if codec.info(f.name).sender == "PILOT"]
    assert [f.name for f in pilot_frames[-2:]] == ["NMT", "NMT"]
    assert [NmtCommand(int(f.signals["command"])) for f in pilot_frames[-2:]] == [
        NmtCommand.DISABLE_DRIVES,
        NmtCommand.STOP,
    ]
    assert all(f.signals["mode"] == 0 for f in pilot_frames[-10:-2])  # idle, zero
    released = max(i for i, f in enumerate(frames) if f.name == "NMT")
    status = [f for f in frames[:released] if f.name.startswith("WHEEL_STATUS")][-6:]
    assert len(status) == 6
    assert all(abs(float(f.signals["velocity"])) < 0.05 for f in status)  # at rest first


UNIT = ROOT / "scripts" / "morca-pilot.service"
EXPOSURE_MAX = 2.0  # systemd's scale: 0 fully locked down, 10 fully exposed
DOCUMENTED_WITH_SYSTEMD = "252"  # the version whose score the docs record


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed")
def test_unit_exposure_stays_low_and_is_the_one_documented() -> None:
    """``systemd-analyze security`` of the shipped unit (offline: no systemd needed) stays
    at or below 2.0; with the systemd version the docs name, the score they record
    (docs/deployment.md, docs/security.md) is the one measured, so a unit change that
    moves it must update them."""
    version = subprocess.run(
        ["systemd-analyze", "--version"], check=True, capture_output=True, text=True, timeout=30
    ).stdout.split()[1]
    security = subprocess.run(
        ["systemd-analyze", "security", "--offline=true", str(UNIT)],
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    )
    found = re.search(r"Overall exposure level for \S+: (\d+\.\d+)", security.stdout)
    assert found is not None, security.stdout[-400:]
    score = float(found.group(1))
    assert score <= EXPOSURE_MAX, security.stdout[-400:]
    if version == DOCUMENTED_WITH_SYSTEMD:
        for page in ("deployment.md", "security.md"):
            text = (ROOT / "docs" / page).read_text()
            assert f"`systemd-analyze security` score: {score}" in text, (
                f"docs/{page} does not record the measured score {score}"
            )
