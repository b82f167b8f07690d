"""Stock MAVProxy flies a mission against the running service and the plant (DESIGN §6).

MAVProxy (PyPI ``MAVProxy``, pinned) is in the test extra: the test runs the
``mavproxy.py`` named by ``MORCA_MAVPROXY``, else the one installed beside this Python,
else one on ``PATH``, and fails when there is none. It is
driven through its standard input with its stock commands, each sent once MAVProxy has
printed the answer to the previous one: ``signing key`` (when the service requires
signing), ``set wp_use_mission_int 0`` (local-frame waypoints in metres, see
``docs/mavlink.md``), ``wp load``, ``mode AUTO``, ``arm throttle``, ``disarm``.

The service and the plant run lockstep on their own threads in this process (the
harness's in-process rig); MAVProxy talks to the service's UDP port on loopback. The
rover's position is the plant's ground truth.
"""

from __future__ import annotations

import hashlib
import math
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from gateway.mavlink.model import MissionState
from pilot.commands import MoveTo
from tests.support.mavproxy import MavProxy, mavproxy
from vcan_sim.harness.in_process import InProcessRig, InProcessSettings
from vcan_sim.scenarios.reader import load_scenario

pytestmark = pytest.mark.sim

PASSPHRASE = "morca-test-passphrase"
MISSION = "QGC WPL 110\n0\t1\t1\t16\t0\t0\t0\t0\t0.6\t0.0\t0\t1\n"  # LOCAL_NED, 0.6 m north


@contextmanager
def running_service(key: bytes | None) -> Iterator[InProcessRig]:
    """fig11 without stereo or zenoh; plant and service on threads of their own, in
    lockstep; signing required with ``key`` (None: off)."""
    settings = InProcessSettings(
        scenario=load_scenario("fig11"),
        stereo=False,
        zenoh=False,
        signing=key is not None,
        key=key,
        service_thread=True,
    )
    with InProcessRig(settings) as rig:
        yield rig


@pytest.mark.parametrize("signing", ["off", "required"])
def test_mavproxy_flies_a_mission_with_its_stock_commands(tmp_path: Path, signing: str) -> None:
    executable = mavproxy()
    # MAVProxy's `signing key` hashes the passphrase into the key.
    key = hashlib.sha256(PASSPHRASE.encode()).digest() if signing != "off" else None
    mission = tmp_path / "mission.txt"
    mission.write_text(MISSION)
    with running_service(key) as rig:
        service, path = rig.service, rig.recording.truth
        assert service is not None
        proxy = MavProxy(executable, rig.mavlink_port, tmp_path)
        try:
            proxy.command("module list", "signing")  # its modules are loaded
            if signing != "off":
                proxy.send(f"signing key {PASSPHRASE}")
            proxy.wait_for("online system 1")
            proxy.send("set wp_use_mission_int 0")
            proxy.command(f"wp load {mission}", "MISSION_ACK: TYPE_MISSION: ACCEPTED")
            assert service.pilot.mission == (MoveTo(0.6, 0.0, seq=0),)
            proxy.command("mode AUTO", "DO_SET_MODE: ACCEPTED")
            proxy.command("arm throttle", "COMPONENT_ARM_DISARM: ACCEPTED")
            deadline = time.monotonic() + 60.0
            while service.vehicle.snapshot().mission_state is not MissionState.COMPLETE:
                assert time.monotonic() < deadline, f"mission not complete; at {path[-1]}"
                threading.Event().wait(0.05)
            x, y = path[-1].x_m, path[-1].y_m
            assert math.hypot(x - 0.6, y) < 0.15
            proxy.command("disarm", "COMPONENT_ARM_DISARM: ACCEPTED")
            assert service.mavlink.stats.handler_errors == 0
            if signing != "off":
                assert service.mavlink.stats.refused_unauthenticated == 0
                assert service.mavlink.stats.bad_signature == 0
        finally:
            proxy.close()
