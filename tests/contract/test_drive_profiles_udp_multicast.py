"""The drive-profile contract on python-can's ``udp_multicast`` across two processes, both
profiles: the pilot's bus in this process, the plant's electronics
(``vcan_sim.plant.kinematic_rover``) in a child process, both in a private network
namespace (no multicast leaves the machine). The cases that reach into the node side's
fault hooks skip here (they run on the other buses)."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from drivers.bus_config import UDP_MULTICAST_GROUP, BusConfig, open_bus
from tests.support.drive_profile_contract import DriveProfileContract, ProfilePair
from vcan_sim.harness.netns import PrivateNetns
from vcan_sim.plant.kinematic_rover import PROFILES, Profile

ROOT = Path(__file__).resolve().parents[2]
BUS = f"udp_multicast:{UDP_MULTICAST_GROUP}"


@pytest.fixture(params=PROFILES)
def profile_pair(request: pytest.FixtureRequest, netns: PrivateNetns) -> Iterator[ProfilePair]:
    profile: Profile = request.param
    with netns.entered():
        pilot = open_bus(BusConfig.parse(BUS))
    argv = [
        sys.executable,
        "-m",
        "vcan_sim.plant.kinematic_rover",
        "--bus",
        BUS,
        "--profile",
        profile,
    ]
    nodes = subprocess.Popen(
        netns.command(argv),
        cwd=ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert nodes.stdout is not None
        line = nodes.stdout.readline().strip()
        assert line == "ready", f"the node side did not start: {line!r}"
        yield ProfilePair(pilot, profile)
    finally:
        try:
            _, stderr = nodes.communicate(timeout=20)  # closing stdin stops it
        except subprocess.TimeoutExpired:
            nodes.kill()
            _, stderr = nodes.communicate()
        pilot.shutdown()
        assert nodes.returncode == 0, stderr


@pytest.mark.netns
class TestDriveProfilesUdpMulticast(DriveProfileContract):
    pass
