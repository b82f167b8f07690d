"""HIL with the plant and the pilot as separate processes (DESIGN §1, §9).

``morca sim`` and ``morca pilot`` (the real command lines) run in a private network
namespace on python-can ``udp_multicast``, in lockstep (the pilot's SYNC drives the
plant); a signed pymavlink ground station in this process (its socket made inside the
namespace) flies the paper's Fig. 11 mission, and the plant's own truth, received over
zenoh, says where the rover ended. The rig is ``vcan_sim.harness.processes.ProcessRig``,
the one ``morca demo --processes`` uses.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest

from pilot.commands import MoveTo
from pilot.geometry import ROCKY7
from vcan_sim.harness.processes import ProcessRig, ProcessSettings
from vcan_sim.scenarios.reader import load_scenario, scenario_dir

pytestmark = [pytest.mark.sim, pytest.mark.netns]

SPEED_M_S = 0.3
SIM_LIMIT_S = 60.0


def reference_point(x_m: float, y_m: float, yaw_rad: float) -> tuple[float, float]:
    """The point the pilot's fuzzy controllers steer (world frame), from the body pose."""
    return (
        x_m + ROCKY7.pivot_x_m * math.cos(yaw_rad),
        y_m + ROCKY7.pivot_x_m * math.sin(yaw_rad),
    )


@pytest.fixture
def fig11_rig() -> Iterator[ProcessRig]:
    settings = ProcessSettings(
        scenario=load_scenario("fig11"), scenario_file=scenario_dir() / "fig11.toml", stereo=False
    )
    with ProcessRig(settings) as rig:
        yield rig


def test_fig11_flown_to_the_goal_across_processes(fig11_rig: ProcessRig) -> None:
    rig = fig11_rig
    gcs, recording = rig.gcs, rig.recording
    scenario = load_scenario("fig11")
    goal = scenario.mission[-1]
    assert isinstance(goal, MoveTo)
    gcs.fly(tuple(scenario.mission), speed_m_s=SPEED_M_S)
    armed_cycle = recording.truth[-1].cycle

    def completed() -> bool:  # MAVLink and the zenoh event travel separately
        return 0 in gcs.reached and any(e.kind == "mission.complete" for e in recording.events)

    while not completed():
        assert rig.sim_time_s < SIM_LIMIT_S, "the mission did not complete in time"
        gcs.step()
    final = recording.truth[-1]
    ref_x, ref_y = reference_point(final.x_m, final.y_m, final.yaw_rad)
    assert math.hypot(ref_x - goal.x_m, ref_y - goal.y_m) < 0.10
    # The plant moved only because the pilot commanded it: it left the start, and the
    # truth samples are one per SYNC the plant answered, in order.
    start = recording.truth[0]
    assert math.hypot(start.x_m, start.y_m) < 0.01
    cycles = [row.cycle for row in recording.truth if row.cycle >= armed_cycle]
    assert cycles == sorted(cycles)
    # The pilot's own view arrived over zenoh too: its estimate agrees with the truth.
    pilot = recording.pilot[-1]
    assert math.hypot(pilot.x_m - final.x_m, pilot.y_m - final.y_m) < 0.05
    assert gcs.signed == gcs.received > 0
