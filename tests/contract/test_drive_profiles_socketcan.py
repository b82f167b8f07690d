"""The drive-profile contract on the real kernel SocketCAN stack (``vcan0``), both profiles:
the pilot's bus and the plant's electronics (``vcan_sim.plant.kinematic_rover``, on a thread)
are two raw CAN sockets on ``vcan0``. Runs where a real ``vcan0`` exists
(``scripts/vcan-vm``); the waits are wider there (Python runs 12-15x slower in the VM),
and only ``ON_VCAN0`` of the contract runs there (the VM's minutes are few; the other
cases run on ``virtual`` and ``udp_multicast``, whose frames take the same code path)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.support.drive_profile_contract import (
    ENCODER_NEAR_WRAP,
    DriveProfileContract,
    ProfilePair,
    fault_hooks,
)
from tests.support.socketcan_vcan0 import require, socketcan_bus, vcan0_problem
from vcan_sim.plant.kinematic_rover import PROFILES, PlantThread, Profile

ON_VCAN0 = (
    "test_started_nodes_answer_every_sync",
    "test_active_wheels_follow_their_velocity_and_steering_its_angle",
)


@pytest.fixture(params=PROFILES)
def profile_pair(request: pytest.FixtureRequest) -> Iterator[ProfilePair]:
    if request.node.originalname not in ON_VCAN0:
        pytest.skip("runs on the virtual and udp_multicast buses (see the module docstring)")
    require(vcan0_problem())
    profile: Profile = request.param
    with socketcan_bus() as pilot, socketcan_bus() as node_bus:
        nodes = PlantThread(node_bus, profile, encoder_offsets_ticks=ENCODER_NEAR_WRAP)
        try:
            kill, heat = fault_hooks(nodes)
            yield ProfilePair(pilot, profile, kill_node=kill, heat_wheel=heat)
        finally:
            nodes.stop()


@pytest.mark.socketcan
class TestDriveProfilesSocketcan(DriveProfileContract):
    collect_timeout_s = 5.0
    answer_timeout_s = 0.5
