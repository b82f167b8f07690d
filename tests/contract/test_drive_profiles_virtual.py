"""The drive-profile contract on python-can's ``virtual`` bus, both profiles, the node side
(the plant's electronics on a kinematic rover) in a thread of this process."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import can
import pytest

from drivers.cia402.rover_bus import Cia402RoverBus
from tests.support.drive_profile_contract import (
    ENCODER_NEAR_WRAP,
    DriveProfileContract,
    ProfilePair,
    all_valid,
    fault_hooks,
)
from vcan_sim.plant.kinematic_rover import PROFILES, PlantThread, Profile


@pytest.fixture(params=PROFILES)
def profile_pair(request: pytest.FixtureRequest) -> Iterator[ProfilePair]:
    profile: Profile = request.param
    channel = f"profiles-{uuid.uuid4().hex[:8]}"
    pilot = can.Bus(interface="virtual", channel=channel)
    node_bus = can.Bus(interface="virtual", channel=channel)
    nodes = PlantThread(node_bus, profile, encoder_offsets_ticks=ENCODER_NEAR_WRAP)
    kill, heat = fault_hooks(nodes)
    try:
        yield ProfilePair(pilot, profile, kill_node=kill, heat_wheel=heat)
    finally:
        nodes.stop()
        node_bus.shutdown()
        pilot.shutdown()


class TestDriveProfilesVirtual(DriveProfileContract):
    pass


def test_a_cia402_drive_that_reboots_is_configured_again_while_the_cycle_goes_on() -> None:
    """NMT RESET NODE to WD_LM: its boot-up message makes the pilot run its SDO set-up
    again on a worker (``drives.rebooted``, ``drives.configured``) while the other drives
    keep answering, then NMT START: it answers again, with the pilot's mapping."""
    channel = f"reboot-{uuid.uuid4().hex[:8]}"
    pilot = can.Bus(interface="virtual", channel=channel)
    node_bus = can.Bus(interface="virtual", channel=channel)
    nodes = PlantThread(node_bus, "cia402")
    try:
        contract = DriveProfileContract()
        rover = contract.started(ProfilePair(pilot, "cia402"))
        assert isinstance(rover, Cia402RoverBus)
        rover.drain_events()
        rover.reset_nodes(node="WD_LM")
        samples = contract.run_until(
            rover, lambda s: not s.wheels[1].valid, timeout_s=contract.answer_timeout_s
        )
        assert samples.wheels[0].valid  # the others go on
        contract.run_until(rover, all_valid, timeout_s=contract.answer_timeout_s)
        kinds = [e.kind for e in rover.drain_events() if e.data.get("node") == "WD_LM"]
        assert "drives.rebooted" in kinds
        assert "drives.configured" in kinds
        rover.finalize()
    finally:
        nodes.stop()
        node_bus.shutdown()
        pilot.shutdown()
