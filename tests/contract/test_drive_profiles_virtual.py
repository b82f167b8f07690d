"""The drive-profile contract on python-can's ``virtual`` bus, both profiles, the node side
(the plant's electronics on a kinematic rover) in a thread of this process."""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterator

import can
import pytest

from drivers.cia402.rover_bus import Cia402RoverBus
from tests.contract.drive_profile_contract import DriveProfileContract, ProfilePair, all_valid
from vcan_sim.plant.faults import NodeFaults
from vcan_sim.plant.kinematic_rover import PROFILES, PlantThread, Profile
from vcan_sim.scenarios.reader import FaultKind, FaultSpec

ENCODER_NEAR_WRAP = (2**31 - 600, 2**32 - 600, 0, 0, 0, 0)
"""WD_LF crosses the signed 32-bit wrap (CiA 402 0x6064), WD_LM the unsigned one (rocky7)."""


def fault_hooks(
    nodes: PlantThread,
) -> tuple[Callable[[str, bool], None], Callable[[int, float], None]]:
    """The node side's fault hooks: a dead node (the plant's node-fault plan), a winding
    temperature (set between the plant's cycles)."""
    plant = nodes.plant

    def kill(name: str, dead: bool) -> None:
        specs = [FaultSpec(FaultKind.DEAD_NODE, name, 0.0, None)] if dead else []
        with plant._lock:
            plant.faults.nodes = NodeFaults(specs)
            plant.faults.nodes.apply(plant.nodes, now_s=plant.sim_time_s)

    def heat(index: int, temperature_c: float) -> None:
        with plant._lock:
            plant.nodes.wheels[index].thermal.temperature_c = temperature_c

    return kill, heat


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
