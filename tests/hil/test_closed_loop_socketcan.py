"""A short closed loop over a real kernel ``vcan0`` (DESIGN §1, §3): ``PilotService`` opens
its own python-can ``socketcan`` bus from configuration (``can.interface = "socketcan"``,
``can.channel = "vcan0"``), the pybullet plant answers on another socketcan socket, and a
pymavlink ground station uploads the paper's Fig. 11 mission (MOVE_TO (1, 1) m), sets
AUTO and arms. Lockstep, so the guest's slowness (``scripts/vcan-vm``: Python 12–15×
slower) changes the wall time, not the run.

Judged by the plant's ground truth (the rover turned toward the goal and closed on it)
and by the kernel: every SYNC, command and status frame went through ``vcan0``, whose
own packet counter (``/sys/class/net/vcan0/statistics/tx_packets``) must have counted at
least every frame the pilot sent and received. No stereo frames (the map is not needed
on flat ground with no rocks) and no zenoh: the CAN side is what this test is about.

Run it: ``scripts/vcan-vm .venv/bin/pytest -p no:hypothesispytest -m socketcan
tests/hil/test_closed_loop_socketcan.py`` (``-s`` prints the figures it measured).
"""

from __future__ import annotations

import math
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from drivers.codec import Codec
from tests.support.socketcan_vcan0 import require, vcan0_problem
from tests.support.vcan0_loop import (
    DRIVE_S,
    GOAL_XY_M,
    GUEST_TIMEOUT_S,
    closed_loop,
    kernel_tx_packets,
)
from vcan_sim.harness.ground_station import waypoints

pytestmark = [pytest.mark.socketcan, pytest.mark.sim]


@pytest.fixture(autouse=True)
def vcan0() -> None:
    require(vcan0_problem())


@pytest.mark.timeout(GUEST_TIMEOUT_S)
def test_short_fig11_drive_toward_the_goal_over_vcan0(capsys: pytest.CaptureFixture[str]) -> None:
    codec = Codec.load()
    sync_id = codec.info("SYNC").frame_id
    wheel_cmd_ids = [m.frame_id for m in codec.messages if m.name.startswith("WHEEL_CMD_")]
    wheel_status_ids = [m.frame_id for m in codec.messages if m.name.startswith("WHEEL_STATUS_")]
    kernel_before = kernel_tx_packets()
    wall_start_s = time.monotonic()
    with closed_loop() as loop:
        assert loop.service is not None
        assert loop.service.bus.channel_info.startswith("socketcan"), loop.service.bus.channel_info
        gcs = loop.gcs
        assert gcs.hello().type == mavlink.MAV_TYPE_GROUND_ROVER
        assert gcs.upload(waypoints(GOAL_XY_M)).type == mavlink.MAV_MISSION_ACCEPTED
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == mavlink.MAV_RESULT_ACCEPTED
        arm = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert arm.result == mavlink.MAV_RESULT_ACCEPTED, arm
        start = len(loop.recording.truth)
        drive_wall_start_s = time.monotonic()
        gcs.run_for(DRIVE_S)
        drive_wall_s = time.monotonic() - drive_wall_start_s
        stats = loop.service.rover.stats
        tx_frames = sum(stats.tx_by_id.values())
        rx_frames = sum(stats.rx_by_id.values())
        syncs = stats.tx_by_id[sync_id]
        first, last = loop.recording.truth[start], loop.recording.truth[-1]
        cycles = len(loop.recording.truth)  # the plant's physics cycles: one per SYNC
    kernel_frames = kernel_tx_packets() - kernel_before
    wall_s = time.monotonic() - wall_start_s

    gx, gy = GOAL_XY_M
    closed_m = math.hypot(gx - first.x_m, gy - first.y_m) - math.hypot(gx - last.x_m, gy - last.y_m)
    moved_m = math.hypot(last.x_m - first.x_m, last.y_m - first.y_m)
    # Fig. 11: it turns toward the goal's bearing (45 deg left of its start heading) and
    # closes on it: at 0.1 m/s for 8 s minus the turn, well over a third of a metre.
    assert closed_m > 0.35, f"closed only {closed_m:.3f} m on the goal (moved {moved_m:.3f} m)"
    assert math.degrees(last.yaw_rad) > 20.0, f"heading {math.degrees(last.yaw_rad):.1f} deg"
    # The frames crossed the kernel's vcan0: the pilot sent a SYNC and six wheel commands
    # every cycle and heard the six drives answer, and the kernel counted them all.
    assert syncs >= cycles
    assert all(stats.tx_by_id[i] >= cycles - 1 for i in wheel_cmd_ids), dict(stats.tx_by_id)
    assert all(stats.rx_by_id[i] >= cycles - 1 for i in wheel_status_ids), dict(stats.rx_by_id)
    assert kernel_frames >= tx_frames + rx_frames, (kernel_frames, tx_frames, rx_frames)
    with capsys.disabled():
        print(
            f"\nvcan0 closed loop: {DRIVE_S:.1f} s of sim driving in {drive_wall_s:.1f} s wall "
            f"({wall_s:.1f} s with set-up), {cycles} cycles; closed {closed_m:.3f} m on the goal, "
            f"moved {moved_m:.3f} m to ({last.x_m:.3f}, {last.y_m:.3f}) heading "
            f"{math.degrees(last.yaw_rad):.1f} deg; pilot tx {tx_frames} rx {rx_frames} frames "
            f"({syncs} SYNC), kernel vcan0 tx_packets +{kernel_frames}"
        )
