"""Issue 18's spoof and junk on a real kernel ``vcan0`` (the closed loop of
``tests/support/vcan0_loop.py``: lockstep, the plant and the service on socketcan
sockets), kept short for the VM (``make vm``): the attacker is one more socketcan socket.

- spoof: after each pilot WHEEL_CMD the same id, a valid CRC, the next counter and
  -8 rad/s; ``drive.disobeyed``, the drives released (NMT DISABLE_DRIVES on the wire) and
  the truth at rest within 0.5 s of the first forged frame (sim time).
- junk: 1,000 junk frames while the rover drives: rejected by reason, ``can.junk`` in the
  journal, no safe stop.
"""

from __future__ import annotations

import itertools
import logging
import math

import can
import pytest
from pymavlink.dialects.v20 import common as mavlink

from drivers.codec import Codec
from drivers.protocol import NmtCommand
from tests.support.bus_tap import BusTap
from tests.support.junk import junk_frames
from tests.support.socketcan_vcan0 import CHANNEL, require, vcan0_problem
from tests.support.spoofer import WheelSpoofer
from tests.support.vcan0_loop import GUEST_TIMEOUT_S, closed_loop
from vcan_sim.harness.ground_station import waypoints
from vcan_sim.harness.in_process import InProcessRig

pytestmark = [pytest.mark.socketcan, pytest.mark.sim]

BOUND_S = 0.5
STOPPED_M_S = 0.01


@pytest.fixture(autouse=True)
def vcan0() -> None:
    require(vcan0_problem())


def drive(rig: InProcessRig) -> None:
    gcs = rig.gcs
    assert gcs.hello().type == mavlink.MAV_TYPE_GROUND_ROVER
    assert gcs.upload(waypoints((8.0, 0.0))).type == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == (
        mavlink.MAV_RESULT_ACCEPTED
    )
    gcs.wait_until(lambda: rig.recording.truth[-1].x_m > 0.2, timeout_s=30.0)


@pytest.mark.timeout(GUEST_TIMEOUT_S)
def test_a_valid_crc_spoof_on_vcan0_is_detected_and_the_rover_stopped() -> None:
    with closed_loop() as rig:
        spoofer = WheelSpoofer(can.Bus(interface="socketcan", channel=CHANNEL))
        tap = BusTap(can.Bus(interface="socketcan", channel=CHANNEL))
        try:
            drive(rig)
            start = rig.recording.truth[-1]
            spoofer.active.set()
            rig.gcs.wait_until(
                lambda: any(e.kind == "drive.disobeyed" for e in rig.recording.events),
                timeout_s=10.0,
            )
            rig.gcs.run_for(1.0)
        finally:
            spoofer.active.clear()
            spoofer.close()
            spoofer.bus.shutdown()
            tap.close()
            tap.bus.shutdown()
        names = [h.frame.name for h in tap.heard]
        first = next(
            i
            for i, h in enumerate(tap.heard)
            if h.frame.name.startswith("WHEEL_CMD")
            and float(h.frame.signals["velocity_target"]) < -7.9
        )
        disable = next(
            i
            for i, h in enumerate(tap.heard)
            if i > first
            and h.frame.name == "NMT"
            and h.frame.signals["command"] == NmtCommand.DISABLE_DRIVES
        )
        bus_s = names[first:disable].count("SYNC") * 0.02
        truth = [t for t in rig.recording.truth if t.cycle >= start.cycle]
        moving = [
            b.sim_time_s
            for a, b in itertools.pairwise(truth)
            if math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) / (b.sim_time_s - a.sim_time_s)
            >= STOPPED_M_S
        ]
        stop_s = max(moving, default=start.sim_time_s) - start.sim_time_s
        print(f"vcan0: forged -> DISABLE_DRIVES {bus_s:.2f} s; truth at rest after {stop_s:.2f} s")
        assert truth[-1].sim_time_s - max(moving, default=0.0) > 0.5, "still moving"
        assert bus_s <= BOUND_S
        assert stop_s <= BOUND_S


@pytest.mark.timeout(GUEST_TIMEOUT_S)
def test_junk_on_vcan0_is_rejected_by_reason_and_reported(
    caplog: pytest.LogCaptureFixture,
) -> None:
    caplog.set_level(logging.INFO, logger="gateway.runtime")
    with closed_loop() as rig:
        injector = can.Bus(interface="socketcan", channel=CHANNEL)
        frames = junk_frames(Codec.load(), 1_000, seed=18)
        try:
            drive(rig)
            for i, msg in enumerate(frames):
                injector.send(msg)
                if i % 5 == 4:  # 5 junk frames a cycle: 250 a second
                    rig.gcs.step()
            rig.gcs.run_for(1.0)
        finally:
            injector.shutdown()
        by_reason = rig.service.rover.statistics().rejected_by_reason
        assert {"bad_crc", "wrong_length", "unknown_id"} <= set(by_reason)
        assert any(r.getMessage().startswith("can.junk:") for r in caplog.records)
        assert not any(e.kind == "recovery.safe_stop" for e in rig.recording.events)
