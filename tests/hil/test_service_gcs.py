"""A pymavlink ground station flies the running service against the plant (DESIGN §6).

Everything a ground station sees here went through the real chain: MAVLink bytes on
loopback UDP → ``MavlinkVehicle`` → ``PilotVehicle`` → the pilot → CAN frames on a
python-can ``virtual`` bus → the plant's emulated drives → pybullet, and back. Positions
and speeds are judged on the plant's ground truth, never on what the pilot believes.
"""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.support.service_rig import service_rig, speed_m_s
from vcan_sim.harness.ground_station import waypoints
from vcan_sim.harness.in_process import InProcessRig

pytestmark = pytest.mark.sim

AUTO, GUIDED = 10, 15
POSITION_ONLY = 0b1101_1111_1000
"""SET_POSITION_TARGET type_mask: use x, y, z; ignore velocity, acceleration, yaw."""


def fly(rig: InProcessRig, mode: int) -> None:
    gcs = rig.gcs
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, mode).result == mavlink.MAV_RESULT_ACCEPTED
    arm = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert arm.result == mavlink.MAV_RESULT_ACCEPTED, arm


def param(rig: InProcessRig, name: str) -> float:
    rig.gcs.mav.param_request_read_send(1, 1, name.encode(), -1)
    value: Any = rig.gcs.wait("PARAM_VALUE", lambda m: m.param_id == name)
    return float(value.param_value)


def distance_to(rig: InProcessRig, x_m: float, y_m: float) -> float:
    last = rig.recording.truth[-1]
    return math.hypot(last.x_m - x_m, last.y_m - y_m)


def test_a_three_waypoint_mission_reports_each_item_as_the_rover_drives_it() -> None:
    goals = [(0.6, 0.0), (1.1, 0.4), (1.1, 1.0)]
    with service_rig("fig11") as rig:  # the paper's 0.1 m/s
        gcs = rig.gcs
        gcs.hello()
        assert gcs.upload(waypoints(*goals)).type == mavlink.MAV_MISSION_ACCEPTED
        assert [(round(i.x / 1e4, 3), round(-i.y / 1e4, 3)) for i in gcs.download()] == goals
        fly(rig, AUTO)
        for seq, (x, y) in enumerate(goals):
            leg_start = len(rig.recording.truth)
            reached = gcs.wait("MISSION_ITEM_REACHED", timeout_s=90.0)
            assert reached.seq == seq
            closest = min(math.hypot(p.x_m - x, p.y_m - y) for p in rig.recording.truth[leg_start:])
            assert closest < 0.10, f"item {seq}: passed {closest:.3f} m from it"  # the radius
            last = rig.recording.truth[-1]
            assert distance_to(rig, x, y) < 0.15, f"item {seq} reported at {last}"
        texts = [m.text for m in gcs.inbox if m.get_type() == "STATUSTEXT"]
        assert not [t for t in texts if "goal.passed" in t], texts  # arrived, not passed
        currents = [m.seq for m in gcs.inbox if m.get_type() == "MISSION_CURRENT"]
        assert currents == sorted(currents)
        assert {0, 1, 2} <= set(currents)
        done = gcs.wait("MISSION_CURRENT", lambda m: m.mission_state == 5, timeout_s=10.0)
        assert done.seq == 2  # MISSION_STATE_COMPLETE on the last item
        rig.gcs.run_for(1.0)
        assert speed_m_s(rig, 0.8) < 0.01  # it stopped at the end of the mission


def test_cruise_speed_read_and_set_live_changes_the_rovers_speed() -> None:
    """Halving CRUISE_SPEED mid-leg halves the measured speed. (Slower, not faster: the
    plant's drives saturate at 2.8 rad/s, about 0.18 m/s, below the pilot's 0.5 m/s limit.)"""
    with service_rig("fig11") as rig:
        gcs = rig.gcs
        gcs.hello()
        assert param(rig, "CRUISE_SPEED") == pytest.approx(0.1)
        assert gcs.upload(waypoints((6.0, 0.0))).type == mavlink.MAV_MISSION_ACCEPTED
        fly(rig, AUTO)
        rig.gcs.run_for(3.0)
        cruise = speed_m_s(rig, 2.0)
        gcs.mav.param_set_send(1, 1, b"CRUISE_SPEED", 0.05, mavlink.MAV_PARAM_TYPE_REAL32)
        echo = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "CRUISE_SPEED")
        assert echo.param_value == pytest.approx(0.05)
        rig.gcs.run_for(3.0)
        slow = speed_m_s(rig, 2.0)
        assert cruise == pytest.approx(0.1, rel=0.15)
        assert slow == pytest.approx(0.05, rel=0.2)
        assert param(rig, "CRUISE_SPEED") == pytest.approx(0.05)
        # Out of range: refused with the value in force, and the rover keeps its speed.
        gcs.mav.param_set_send(1, 1, b"CRUISE_SPEED", 5.0, mavlink.MAV_PARAM_TYPE_REAL32)
        refused = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "CRUISE_SPEED")
        assert refused.param_value == pytest.approx(0.05)
        rig.gcs.run_for(2.0)
        assert speed_m_s(rig, 2.0) == pytest.approx(0.05, rel=0.2)


def test_guided_targets_drive_the_rover_to_each_and_stop_there() -> None:
    with service_rig("fig11") as rig:
        gcs = rig.gcs
        gcs.hello()
        fly(rig, GUIDED)
        for x, y in [(0.8, 0.5), (1.5, 1.0)]:  # each ahead: outside the turning circle
            ned_north, ned_east = x, -y
            gcs.mav.set_position_target_local_ned_send(
                0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, ned_north, ned_east, 0.0,
                *[0.0] * 8,
            )  # fmt: skip

            def arrived(x: float = x, y: float = y) -> bool:
                return distance_to(rig, x, y) < 0.15 and speed_m_s(rig, 0.5) < 0.005

            gcs.wait_until(arrived, timeout_s=60.0)
        assert rig.service.pilot.mode.value == "GUIDED"
        assert rig.service.pilot.armed
