"""Bad MAVLink input against the running service: the right answers, nothing changed.

The endpoint's own tests cover these on ``InMemoryVehicle``; here the vehicle is the
pilot, the CAN bus carries the plant's rover, and every refusal is judged on the state
that matters: the pilot's mission, mode and armed flag, the service still cycling, and
the rover (ground truth) not having moved. At the end the same ground station flies the
mission it uploaded first, so the link and the pilot are proven unharmed.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink.mission_codec import WireItem
from pilot.commands import MoveTo
from tests.support.service_rig import service_rig
from vcan_sim.harness.ground_station import mission_item_message, seq_is, waypoints
from vcan_sim.harness.in_process import InProcessRig

pytestmark = pytest.mark.sim

MISSION = ((1.0, 0.0),)
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
GET_INTERVAL = mavlink.MAV_CMD_GET_MESSAGE_INTERVAL


@dataclass(frozen=True)
class Snapshot:
    mission: tuple[Any, ...]
    mode: str
    armed: bool
    x_m: float
    y_m: float


def snapshot(rig: InProcessRig) -> Snapshot:
    pilot, truth = rig.service.pilot, rig.recording.truth[-1]
    return Snapshot(pilot.mission, pilot.mode.value, pilot.armed, truth.x_m, truth.y_m)


def unchanged(rig: InProcessRig, before: Snapshot) -> None:
    now = snapshot(rig)
    assert now.mission == before.mission
    assert (now.mode, now.armed) == (before.mode, before.armed)
    assert math.hypot(now.x_m - before.x_m, now.y_m - before.y_m) < 0.002


def barrier(rig: InProcessRig) -> None:
    """Everything sent before this has been handled: a harmless command is answered."""
    ack = rig.gcs.command(GET_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED


@pytest.fixture
def rig() -> Iterator[InProcessRig]:
    with service_rig("fig11") as rig:
        rig.gcs.hello()
        assert rig.gcs.upload(waypoints(*MISSION)).type == mavlink.MAV_MISSION_ACCEPTED
        assert rig.service.pilot.mission == (MoveTo(1.0, 0.0, seq=0),)
        rig.gcs.run_for(0.5)
        yield rig


def flies_its_mission(rig: InProcessRig) -> None:
    gcs = rig.gcs
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(ARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.wait("MISSION_ITEM_REACHED", timeout_s=60.0).seq == 0
    last = rig.recording.truth[-1]
    assert math.hypot(last.x_m - 1.0, last.y_m) < 0.15


def test_garbage_bytes_are_counted_and_the_service_flies_on(rig: InProcessRig) -> None:
    gcs, stats = rig.gcs, rig.service.mavlink.stats
    before, cycles, bad = snapshot(rig), rig.service.cycles, stats.bad_packets
    rng = random.Random(5)
    arm = bytearray(gcs.packed(mavlink.MAVLink_command_long_message(1, 1, ARM, 0, 1, *[0] * 6)))
    corrupt_crc = bytes(arm[:-2]) + bytes([arm[-2] ^ 0xFF, arm[-1]])
    noise = [bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))) for _ in range(20)]
    crafted = [b"\xfd", b"\xfd\x09\x00", bytes(arm[:12]), corrupt_crc, b"\xfe" * 280]
    for datagram in noise + crafted:
        gcs.send_raw(datagram)
    barrier(rig)
    assert stats.bad_packets > bad
    assert stats.handler_errors == 0
    assert rig.service.cycles > cycles
    assert not [m for m in gcs.inbox if m.get_type() == "COMMAND_ACK" and m.command == ARM]
    unchanged(rig, before)
    flies_its_mission(rig)


def test_messages_for_other_ids_are_ignored(rig: InProcessRig) -> None:
    gcs, stats = rig.gcs, rig.service.mavlink.stats
    before, ignored = snapshot(rig), stats.not_for_us
    for target in [(7, 1), (1, 99), (255, 0)]:
        gcs.mav.command_long_send(*target, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
        gcs.mav.command_long_send(*target, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 10, 0, 0, 0, 0, 0)
    gcs.mav.mission_count_send(7, 1, 3, mavlink.MAV_MISSION_TYPE_MISSION)
    gcs.mav.mission_clear_all_send(7, 1, mavlink.MAV_MISSION_TYPE_MISSION)
    gcs.mav.param_set_send(7, 1, b"CRUISE_SPEED", 0.3, mavlink.MAV_PARAM_TYPE_REAL32)
    barrier(rig)
    assert stats.not_for_us - ignored == 9
    kinds = {m.get_type() for m in gcs.inbox}
    assert not kinds & {"MISSION_REQUEST_INT", "MISSION_ACK", "PARAM_VALUE"}
    assert not [m for m in gcs.inbox if m.get_type() == "COMMAND_ACK"]
    assert rig.service.vehicle.get_param("CRUISE_SPEED") == pytest.approx(0.1)
    unchanged(rig, before)
    flies_its_mission(rig)


@pytest.mark.parametrize(
    ("item", "expected"),
    [
        (  # a global frame, and no geodetic origin is configured
            WireItem(mavlink.MAV_FRAME_GLOBAL_INT, 16, 0, 0, 0, 0, 473_977_420, 85_455_940, 10),
            mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
        ),
        (  # MAV_CMD_NAV_LAND: not a planner command
            WireItem(mavlink.MAV_FRAME_LOCAL_NED, 21, 0, 0, 0, 0, 20_000, 0, 0),
            mavlink.MAV_MISSION_UNSUPPORTED,
        ),
        (  # a waypoint with a hold time the pilot cannot honour
            WireItem(mavlink.MAV_FRAME_LOCAL_NED, 16, 5, 0, 0, 0, 20_000, 0, 0),
            mavlink.MAV_MISSION_INVALID_PARAM1,
        ),
    ],
    ids=["global-frame", "land-command", "hold-time"],
)
def test_a_mission_the_pilot_cannot_fly_is_refused_and_the_old_one_kept(
    rig: InProcessRig, item: WireItem, expected: int
) -> None:
    before = snapshot(rig)
    good = waypoints((2.0, 0.0))[0]
    ack = rig.gcs.upload([good, item])
    assert ack.type == expected
    assert [(i.x, i.y) for i in rig.gcs.download()] == [(10_000, 0)]
    unchanged(rig, before)
    flies_its_mission(rig)


def test_an_out_of_order_item_ends_the_upload_and_changes_nothing(rig: InProcessRig) -> None:
    gcs = rig.gcs
    before = snapshot(rig)
    items = waypoints((2.0, 0.0), (3.0, 0.0))
    gcs.mav.mission_count_send(1, 1, len(items), mavlink.MAV_MISSION_TYPE_MISSION)
    gcs.wait("MISSION_REQUEST_INT", seq_is(0))
    gcs.send(mission_item_message(items[1], 1))
    ack = gcs.wait("MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    # The upload is over: a late item 0 is not taken as the start of a new one.
    gcs.send(mission_item_message(items[0], 0))
    assert gcs.wait("MISSION_ACK").type == mavlink.MAV_MISSION_ERROR
    assert [(i.x, i.y) for i in gcs.download()] == [(10_000, 0)]
    unchanged(rig, before)
    flies_its_mission(rig)
