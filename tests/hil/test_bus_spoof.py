"""Issue 18's spoof on the real service and plant (python-can ``virtual``, lockstep): a
node with a valid CRC and the next counter drives every wheel at -8 rad/s while the
pilot commands forward. The pilot sees that it is not obeyed (``drive.disobeyed``),
releases the drives (NMT DISABLE_DRIVES: a de-energised drive ignores any command) and
the rover stops — within 0.5 s of the first forged frame, on the bus and in the truth.
The same case across processes: ``tests/e2e/test_bus_spoof_processes.py``."""

from __future__ import annotations

import math
from pathlib import Path

import can
import pytest

from drivers.codec import Frame
from drivers.protocol import NmtCommand
from pilot.reaction_table import ReactionState
from tests.support.fault_campaign import Campaign, campaign, fly, nmt_frames
from tests.support.spoofer import WheelSpoofer
from vcan_sim.harness.ground_station import waypoints
from vcan_sim.scenarios.reader import scenario_dir

pytestmark = pytest.mark.sim

PERIOD_S = 0.02
BOUND_S = 0.5
STOPPED_M_S = 0.01
"""The rover counts as stopped when its truth moves slower than this over 0.1 s."""
SPOOF_AFTER_M = 0.3


def stopped_at_s(c: Campaign, after_s: float) -> float:
    """Sim time from which the truth stays slower than ``STOPPED_M_S`` (over 0.1 s
    windows) to the end of the log, the first cycle after ``after_s`` being the earliest."""
    log = [r for r in c.log if r.sim_time_s >= after_s]
    span = round(0.1 / PERIOD_S)
    moving = [
        a.sim_time_s
        for a, b in zip(log, log[span:], strict=False)
        if math.dist(a.truth_xy, b.truth_xy) / (b.sim_time_s - a.sim_time_s) >= STOPPED_M_S
    ]
    assert log[-1].sim_time_s - (moving[-1] if moving else after_s) > 0.5, "still moving"
    return moving[-1] + PERIOD_S if moving else after_s


def test_a_valid_crc_spoof_is_detected_and_the_rover_stopped_within_half_a_second(
    tmp_path: Path,
) -> None:
    with campaign(str(scenario_dir() / "fig11.toml")) as c:
        spoofer = WheelSpoofer(can.Bus(interface="virtual", channel=c.rig.channel))
        try:
            fly(c, waypoints((8.0, 0.0)))
            c.rig.gcs.wait_until(lambda: bool(c.log) and c.log[-1].truth_xy[0] > SPOOF_AFTER_M)
            start_s, start_x_m = c.log[-1].sim_time_s, c.log[-1].truth_xy[0]
            spoofer.active.set()
            bad = c.wait_for_event("drive.disobeyed", timeout_s=10.0)
            c.rig.gcs.run_for(1.0)
        finally:
            spoofer.bus.shutdown()
            spoofer.close()
        assert "recovery.safe_stop" in bad.kinds
        assert c.rig.service.pilot.state is ReactionState.SAFE_STOP
        detected_s = bad.sim_time_s - start_s
        # On the bus: SYNCs from the first forged frame to the pilot's DISABLE_DRIVES.
        forged = [
            s
            for name in ("WHEEL_CMD_LF",)
            for s in c.frames(name)
            if isinstance(s.frame, Frame) and float(s.frame.signals["velocity_target"]) < -7.9
        ]
        assert forged
        assert spoofer.sent > 0
        disabled = nmt_frames(c, NmtCommand.DISABLE_DRIVES)
        disable = [s for s in disabled if s.cycle >= forged[0].cycle]
        assert disable
        bus_s = (disable[0].cycle - forged[0].cycle) * PERIOD_S
        stop_s = stopped_at_s(c, start_s) - start_s
        print(
            f"spoof at truth x = {start_x_m:.2f} m: drive.disobeyed after "
            f"{detected_s:.2f} s; on the bus forged WHEEL_CMD -> NMT DISABLE_DRIVES "
            f"{bus_s:.2f} s; truth stopped (< {STOPPED_M_S * 100:.0f} cm/s) after "
            f"{stop_s:.2f} s; {spoofer.sent} forged frames"
        )
        assert bus_s <= BOUND_S
        assert stop_s <= BOUND_S
