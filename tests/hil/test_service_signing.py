"""MAVLink 2 signing through the running service, judged on the rover (DESIGN §6, §10).

The service is configured as deployed (``mavlink.signing = "required"``, a 0600 key file,
the signing state in ``state.dir``); a ground station holding the key and one without it
talk to it while the plant's rover stands ready to drive a loaded mission. Whether a
command was obeyed is read from the plant's ground truth: refused means the rover did
not move.
"""

from __future__ import annotations

import stat
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink.commands import CMD_RESTART_HOLD
from gateway.runtime import SIGNING_STATE_FILE
from tests.support.service_rig import moved_m, service_rig
from vcan_sim.harness.ground_station import waypoints
from vcan_sim.harness.in_process import InProcessRig

pytestmark = pytest.mark.sim

KEY = bytes(range(32))
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def arm_message(on: bool) -> Any:
    return mavlink.MAVLink_command_long_message(1, 1, ARM, 0, float(on), 0, 0, 0, 0, 0, 0)


def ready_to_drive(rig: InProcessRig) -> None:
    """The signed ground station loads a mission and selects AUTO: only arming is left."""
    gcs = rig.gcs
    assert gcs.hello()._signed
    assert gcs.upload(waypoints((3.0, 0.0))).type == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == mavlink.MAV_RESULT_ACCEPTED


def test_unsigned_arm_is_refused_signed_accepted_replay_rejected(tmp_path: Path) -> None:
    with service_rig("fig11", key=KEY, state_dir=tmp_path) as rig:
        gcs, stats = rig.gcs, rig.service.mavlink.stats
        ready_to_drive(rig)
        intruder = rig.ground_station(key=None, system=200)
        try:
            ack = intruder.command(ARM, 1)
            assert ack.result == mavlink.MAV_RESULT_DENIED
            text = intruder.wait("STATUSTEXT", lambda m: "refused" in m.text)
            assert "unsigned" in text.text
            assert stats.refused_unauthenticated == 1
        finally:
            intruder.close()
        told = gcs.wait("STATUSTEXT", lambda m: "refused" in m.text)  # the operator is told
        assert "from 200/" in told.text
        still = len(rig.recording.truth) - 1
        rig.gcs.run_for(2.0)
        assert not rig.service.pilot.armed
        assert moved_m(rig, still) < 0.002

        captured_arm = gcs.packed(arm_message(True))
        gcs.send_raw(captured_arm)
        assert gcs.wait("COMMAND_ACK", lambda m: m.command == ARM).result == 0
        start = len(rig.recording.truth) - 1
        rig.gcs.run_for(2.0)
        assert moved_m(rig, start) > 0.1  # obeyed: the rover drives its mission
        assert gcs.command(ARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
        rig.gcs.run_for(1.0)

        gcs.send_raw(captured_arm)  # the same bytes again
        ack = gcs.wait("COMMAND_ACK", lambda m: m.command == ARM)
        assert ack.result == mavlink.MAV_RESULT_DENIED
        assert "400" in gcs.wait("STATUSTEXT", lambda m: "refused: replayed" in m.text).text
        assert stats.replayed == 1
        stopped = len(rig.recording.truth) - 1
        rig.gcs.run_for(2.0)
        assert not rig.service.pilot.armed
        assert moved_m(rig, stopped) < 0.002


def test_the_signing_state_in_state_dir_survives_a_service_restart(tmp_path: Path) -> None:
    state_file = tmp_path / SIGNING_STATE_FILE
    with service_rig("fig11", key=KEY, state_dir=tmp_path) as rig:
        ready_to_drive(rig)
        captured_arm = rig.gcs.packed(arm_message(True))
        rig.gcs.send_raw(captured_arm)
        assert rig.gcs.wait("COMMAND_ACK", lambda m: m.command == ARM).result == 0
        first_life = rig.service.mavlink.signing_timestamp
        assert first_life is not None
    assert stat.S_IMODE(state_file.stat().st_mode) == 0o600

    with service_rig("fig11", key=KEY, state_dir=tmp_path) as rig:
        vehicle = rig.service.mavlink
        assert vehicle.signing_timestamp is not None
        assert vehicle.signing_timestamp >= first_life
        # A stream never seen in this life would be accepted within a minute of our
        # timestamp: only the persisted stream timestamp refuses the captured arm.
        rig.gcs.send_raw(captured_arm)
        ack = rig.gcs.wait("COMMAND_ACK", lambda m: m.command == ARM)
        assert ack.result == mavlink.MAV_RESULT_DENIED
        assert vehicle.stats.replayed == 1
        start = len(rig.recording.truth) - 1
        rig.gcs.run_for(1.0)
        assert not rig.service.pilot.armed
        assert moved_m(rig, start) < 0.002
        # The operator's ground station, with fresh timestamps, is obeyed (it confirms the
        # pose the restarted pilot restored first: docs/deployment.md, restart).
        ready_to_drive(rig)
        assert rig.gcs.command(ARM, 1).result == mavlink.MAV_RESULT_DENIED  # the hold
        assert rig.gcs.command(CMD_RESTART_HOLD, 1).result == mavlink.MAV_RESULT_ACCEPTED
        assert rig.gcs.command(ARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
        rig.gcs.run_for(2.0)
        assert moved_m(rig, start) > 0.1
