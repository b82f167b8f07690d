"""MAVLink 2 signing on the link: refusals, acceptance, replays, restarts, the key file.

A mavutil ground station with (or without) the key, against ``MavlinkVehicle`` over
``InMemoryVehicle`` (honours the ``VehicleModel`` contract; see ``test_mavlink_gcs``), on
real UDP sockets on 127.0.0.1. A ground station holding the key uses pymavlink's own
signature checks on what it receives, so receiving anything at all proves the vehicle
signs correctly.
"""

from __future__ import annotations

import os
import stat
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import LinkSettings, MavlinkVehicle, SigningError, SigningPolicy
from tests.support.mavlink_link import open_link, station, write_key
from vcan_sim.harness.ground_station import mavlink2_common, waypoints
from vcan_sim.harness.memory_vehicle import InMemoryVehicle

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def signed(tmp_path: Path, policy: SigningPolicy = SigningPolicy.REQUIRED) -> dict[str, Any]:
    return {
        "signing": policy,
        "key_file": write_key(tmp_path / "mavlink.key", KEY),
        "state_file": tmp_path / "state" / "signing.json",
    }


def arm_message(on: bool) -> mavlink.MAVLink_command_long_message:
    return mavlink.MAVLink_command_long_message(1, 1, ARM, 0, float(on), 0, 0, 0, 0, 0, 0)


def test_unsigned_arm_is_refused_when_signing_is_required(tmp_path: Path) -> None:
    with open_link(**signed(tmp_path)) as (vehicle, gcs, model):
        ack = gcs.command(ARM, 1)
        assert ack.result == mavlink.MAV_RESULT_DENIED
        text = gcs.wait("STATUSTEXT")
        assert "COMMAND_LONG" in text.text
        assert "unsigned" in text.text
        assert model.calls == []
        assert vehicle.stats.refused_unauthenticated == 1
        assert [e.kind for e in vehicle.drain_events()] == ["mavlink.auth_refused"]


def test_signed_arm_is_accepted_and_the_vehicle_signs_its_replies(tmp_path: Path) -> None:
    with open_link(key=KEY, **signed(tmp_path)) as (vehicle, gcs, model):
        beat = gcs.hello()
        assert beat._signed  # checked by pymavlink with the key
        ack = gcs.command(ARM, 1)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert ack._signed
        assert model.armed
        assert vehicle.stats.bad_signature == vehicle.stats.replayed == 0


def test_a_wrong_key_is_refused(tmp_path: Path) -> None:
    with open_link(key=OTHER_KEY, **signed(tmp_path)) as (vehicle, gcs, model):
        gcs.send(arm_message(True))
        gcs.wait_until(lambda: vehicle.stats.bad_signature >= 1)
        gcs.wait_until(lambda: vehicle.stats.refused_unauthenticated == 1)
        assert model.calls == []


def test_a_replayed_signed_command_is_rejected(tmp_path: Path) -> None:
    with open_link(key=KEY, **signed(tmp_path)) as (vehicle, gcs, model):
        gcs.hello()
        captured_arm = gcs.packed(arm_message(True))
        gcs.send_raw(captured_arm)
        assert gcs.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_ACCEPTED
        assert gcs.command(ARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
        gcs.send_raw(captured_arm)
        assert gcs.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_DENIED
        assert "replayed" in gcs.wait("STATUSTEXT").text
        assert vehicle.stats.replayed == 1
        assert not model.armed
        assert [c for c in model.calls if c[0] == "arm"] == [("arm", True), ("arm", False)]


def test_unsigned_uploads_and_param_sets_are_refused_with_their_own_acks(tmp_path: Path) -> None:
    with open_link(**signed(tmp_path)) as (_vehicle, gcs, model):
        assert gcs.upload(waypoints((1.0, 1.0))).type == mavlink.MAV_MISSION_DENIED
        gcs.mav.param_set_send(1, 1, b"CRUISE_SPEED", 0.3, mavlink.MAV_PARAM_TYPE_REAL32)
        assert gcs.wait("PARAM_VALUE").param_value == pytest.approx(0.1)
        gcs.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10)
        gcs.wait("STATUSTEXT", lambda m: "SET_MODE" in m.text)
        assert model.calls == []


def test_required_drops_unsigned_reads_and_unsigned_telemetry_answers_them(
    tmp_path: Path,
) -> None:
    with open_link(**signed(tmp_path)) as (vehicle, gcs, _model):
        gcs.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        gcs.mav.param_request_list_send(1, 1)
        gcs.wait_until(lambda: vehicle.stats.dropped_unauthenticated == 2)
        gcs.command(ARM, 1)  # answered (DENIED), so everything before it was handled
        assert not [m for m in gcs.inbox if m.get_type() in ("HEARTBEAT", "PARAM_VALUE")]
    policy = SigningPolicy.UNSIGNED_TELEMETRY
    with open_link(**signed(tmp_path, policy)) as (_vehicle, gcs, model):
        gcs.hello()
        gcs.mav.param_request_read_send(1, 1, b"WP_RADIUS", -1)
        assert gcs.wait("PARAM_VALUE").param_id == "WP_RADIUS"
        assert gcs.download() == []
        assert gcs.command(ARM, 1).result == mavlink.MAV_RESULT_DENIED
        assert gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 1).result == 0  # read-only
        assert model.calls == []


def test_the_timestamp_and_replay_protection_survive_a_restart(tmp_path: Path) -> None:
    options = signed(tmp_path)
    state_file = options["state_file"]
    assert isinstance(state_file, Path)
    with open_link(key=KEY, **options) as (vehicle, gcs, model):
        gcs.hello()
        captured_arm = gcs.packed(arm_message(True))
        gcs.send_raw(captured_arm)
        assert gcs.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_ACCEPTED
        first_life = vehicle.signing_timestamp
        assert first_life is not None
    assert stat.S_IMODE(state_file.stat().st_mode) == 0o600
    # The second life starts with a clock one hour behind: the persisted timestamp wins.
    behind = InMemoryVehicle()
    with open_link(behind, key=KEY, wall_clock_s=lambda: time.time() - 3600, **options) as (
        vehicle,
        gcs,
        model,
    ):
        assert vehicle.signing_timestamp is not None
        assert vehicle.signing_timestamp >= first_life
        # First thing from that stream in this life, and within the one-minute window
        # a new stream gets: only the persisted stream timestamp refuses it.
        gcs.send_raw(captured_arm)
        assert gcs.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_DENIED
        assert vehicle.stats.replayed == 1
        assert not model.armed
        beat = gcs.hello()
        assert int.from_bytes(beat.get_msgbuf()[-12:-6], "little") > first_life


def test_a_key_file_readable_by_others_is_refused(tmp_path: Path) -> None:
    options = signed(tmp_path)
    key_file = options["key_file"]
    assert isinstance(key_file, Path)
    os.chmod(key_file, 0o644)
    settings = LinkSettings(address="udpin:127.0.0.1:0", **options)
    with mavlink2_common(), pytest.raises(SigningError, match=r"mode 0644.*chmod 600"):
        MavlinkVehicle(InMemoryVehicle(), settings)


def test_signing_needs_a_key_file(tmp_path: Path) -> None:
    settings = LinkSettings(address="udpin:127.0.0.1:0", signing=SigningPolicy.REQUIRED)
    with pytest.raises(SigningError, match="key file"):
        MavlinkVehicle(InMemoryVehicle(), settings)


def test_two_signed_ground_stations_are_separate_streams(tmp_path: Path) -> None:
    with open_link(key=KEY, **signed(tmp_path)) as (vehicle, gcs, model):
        other = station(vehicle, key=KEY, system=254, link_id=2)
        try:
            assert gcs.command(ARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
            assert other.command(ARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
            assert gcs.command(ARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
            assert model.armed
            assert vehicle.stats.replayed == 0
        finally:
            other.close()
