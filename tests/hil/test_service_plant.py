"""``morca pilot``'s runtime against the real plant, in one process on a python-can
``virtual`` bus in lockstep, driven by a pymavlink ground station over loopback UDP: the
paper's Fig. 11 mission flown end to end (DESIGN §1, §3, §6). The rig is
``tests.support.service_rig`` (the harness's in-process rig)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.support.service_rig import service_rig
from vcan_sim.harness.ground_station import waypoints
from vcan_sim.harness.in_process import InProcessRig

pytestmark = pytest.mark.sim


@pytest.fixture
def fig11() -> Iterator[InProcessRig]:
    with service_rig("fig11") as rig:
        yield rig


def test_fig11_mission_flown_from_a_ground_station(fig11: InProcessRig) -> None:
    gcs = fig11.gcs
    heartbeat = gcs.hello()
    assert heartbeat.type == mavlink.MAV_TYPE_GROUND_ROVER
    ack = gcs.upload(waypoints((1.0, 1.0)))
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == mavlink.MAV_RESULT_ACCEPTED
    arm = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert arm.result == mavlink.MAV_RESULT_ACCEPTED, arm
    start = len(fig11.recording.truth)
    reached: Any = gcs.wait("MISSION_ITEM_REACHED", timeout_s=120.0)
    assert reached.seq == 0
    path = [(p.x_m, p.y_m, p.yaw_rad) for p in fig11.recording.truth[start:]]
    x, y, _ = path[-1]
    assert math.hypot(x - 1.0, y - 1.0) < 0.15, f"stopped at ({x:.3f}, {y:.3f})"
    # Fig. 11: a hard turn toward the goal first, then straight: the heading reaches the
    # goal bearing (45 deg) early, in the first third of the path.
    headings = [math.degrees(h) for _, _, h in path]
    first_aligned = next(i for i, h in enumerate(headings) if h > 35.0)
    assert first_aligned < len(path) / 3
    current = gcs.wait("MISSION_CURRENT", timeout_s=5.0)
    assert current.seq == 0
