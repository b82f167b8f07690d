"""A short closed loop over a real kernel ``vcan0`` on the CiA 402 profile: as
``tests/hil/test_closed_loop_socketcan.py`` for rocky7 (``tests.support.vcan0_loop``),
with ``drives.profile = "cia402"`` and the plant's CiA 402 drives (``morca sim --drives
cia402``'s electronics) on another socketcan socket, the IMU on the DBC: a mixed bus
through the kernel's CAN stack.

Also measured (printed, not asserted): the start-up of the 8 drives on ``vcan0``: the
rig's set-up (the service's ``start``: SDO set-up, NMT START) and from the ground
station's arming to every drive in OPERATION ENABLED; in the VM Python runs 12-15x slower
than on a rover's computer.

Run it: ``scripts/vcan-vm .venv/bin/pytest -p no:hypothesispytest -m socketcan
tests/hil/test_closed_loop_cia402_socketcan.py -s``.
"""

from __future__ import annotations

import math
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from drivers.cia402.rover_bus import Cia402RoverBus
from drivers.cia402.state_machine import State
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

VM_OVERRIDES = (
    "drives.sdo_timeout_s=3.0",  # the VM is slow; an answer still comes
    "drives.configure_timeout_s=300.0",
)


@pytest.fixture(autouse=True)
def vcan0() -> None:
    require(vcan0_problem())


@pytest.mark.timeout(GUEST_TIMEOUT_S)
def test_short_fig11_drive_toward_the_goal_over_vcan0_with_cia402_drives(
    capsys: pytest.CaptureFixture[str],
) -> None:
    kernel_before = kernel_tx_packets()
    started_s = time.monotonic()
    with closed_loop(drives="cia402", overrides=VM_OVERRIDES) as loop:
        start_s = time.monotonic() - started_s
        rover = loop.service.rover
        assert isinstance(rover, Cia402RoverBus)
        gcs = loop.gcs
        assert gcs.hello().type == mavlink.MAV_TYPE_GROUND_ROVER
        assert gcs.upload(waypoints(GOAL_XY_M)).type == mavlink.MAV_MISSION_ACCEPTED
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == (
            mavlink.MAV_RESULT_ACCEPTED
        )
        armed_s = time.monotonic()
        arm = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert arm.result == mavlink.MAV_RESULT_ACCEPTED, arm
        gcs.wait_until(
            lambda: all(d.state402 is State.OPERATION_ENABLED for d in rover.all_drives),
            timeout_s=GUEST_TIMEOUT_S,
        )
        enable_s = time.monotonic() - armed_s
        start = len(loop.recording.truth)
        gcs.run_for(DRIVE_S)
        stats = rover.stats
        tx_frames = sum(stats.tx_by_id.values())
        rx_frames = sum(stats.rx_by_id.values())
        first, last = loop.recording.truth[start], loop.recording.truth[-1]
        cycles = len(loop.recording.truth)  # the plant's physics cycles: one per SYNC
        rejected = dict(stats.rejected_by_reason)
    kernel_frames = kernel_tx_packets() - kernel_before
    gx, gy = GOAL_XY_M
    closed_m = math.hypot(gx - first.x_m, gy - first.y_m) - math.hypot(gx - last.x_m, gy - last.y_m)
    assert closed_m > 0.35, f"closed only {closed_m:.3f} m on the goal"
    assert math.degrees(last.yaw_rad) > 20.0, f"heading {math.degrees(last.yaw_rad):.1f} deg"
    assert not rejected, rejected
    # Every cycle's SYNC, RPDOs and TPDOs crossed the kernel's vcan0.
    for drive in rover.all_drives:
        assert stats.tx_by_id[drive.rpdo_id] >= cycles - 1
        assert all(stats.rx_by_id[i] >= cycles - 1 for i in drive.per_sync_ids)
    assert kernel_frames >= tx_frames + rx_frames, (kernel_frames, tx_frames, rx_frames)
    with capsys.disabled():
        print(
            f"\nvcan0 cia402 closed loop: start-up {start_s:.2f} s (rig set-up; SDO set-up "
            f"{rover.configure_time_s:.2f} s) + {enable_s:.2f} s from arming to 8 drives in "
            f"OPERATION ENABLED; {cycles} cycles, closed {closed_m:.3f} m on the goal to "
            f"({last.x_m:.3f}, {last.y_m:.3f}); pilot tx {tx_frames} rx {rx_frames}, kernel "
            f"+{kernel_frames}"
        )
