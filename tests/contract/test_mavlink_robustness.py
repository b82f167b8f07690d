"""Bad input on the MAVLink link: garbage, wrong target ids, bad missions, timeouts.

Real UDP sockets on 127.0.0.1 and a mavutil ground station; the model is
``InMemoryVehicle`` (honours the ``VehicleModel`` contract, records every call), so "state
unchanged" is checked on the model's calls and on the stored mission. A garbage datagram
is followed by a parameter read: loopback UDP keeps the order of one sender, so its
answer proves the garbage was processed first.
"""

from __future__ import annotations

import math
import struct
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink.mission_codec import WireItem
from tests.support.mavlink_link import SimClock, moves, open_link, station
from vcan_sim.harness.ground_station import GroundStation, mission_item_message, waypoints

MISSION = mavlink.MAV_MISSION_TYPE_MISSION


def sentinel(gcs: GroundStation) -> None:
    """Ask for a parameter and wait for the answer: everything sent before is handled."""
    gcs.mav.param_request_read_send(1, 1, b"", 0)
    gcs.wait("PARAM_VALUE")


def good_packet(gcs: GroundStation) -> bytes:
    return gcs.packed(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))


def test_garbage_is_counted_and_changes_nothing() -> None:
    with open_link() as (vehicle, gcs, model):
        gcs.hello()
        arm = good_packet(gcs)
        bad_crc = arm[:-2] + bytes([arm[-2] ^ 0xFF, arm[-1]])
        for junk in (
            b"\x00" * 40,
            b"hello rover",
            b"\xfd",
            arm[:9],  # a truncated header
            arm[:-3],  # a truncated packet
            bad_crc,
            b"\xfe\x09\x00\x01\x01\x00" + bytes(11),  # MAVLink 1 with a bad CRC
            bytes(range(256)) * 4,
        ):
            gcs.send_raw(junk)
        sentinel(gcs)
        assert vehicle.stats.bad_packets >= 8
        assert vehicle.stats.handler_errors == 0
        assert model.calls == []
        assert not model.armed
        assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0  # still answers


def test_messages_for_another_system_or_component_are_ignored() -> None:
    with open_link() as (vehicle, gcs, model):
        gcs.hello()
        gcs.mav.command_long_send(2, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        gcs.mav.command_long_send(1, 5, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        gcs.mav.param_set_send(2, 1, b"CRUISE_SPEED", 0.3, mavlink.MAV_PARAM_TYPE_REAL32)
        gcs.mav.mission_count_send(7, 1, 3, MISSION)
        gcs.mav.set_mode_send(9, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10)
        sentinel(gcs)
        assert vehicle.stats.not_for_us == 5
        answers = {"COMMAND_ACK", "MISSION_REQUEST_INT", "MISSION_ACK", "STATUSTEXT"}
        assert not [m for m in gcs.inbox if m.get_type() in answers]
        assert model.calls == []
        broadcast = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(0, 0))
        assert broadcast.result == mavlink.MAV_RESULT_ACCEPTED  # 0 is everyone


def test_a_global_frame_without_an_origin_is_refused_and_the_mission_kept() -> None:
    global_wp = WireItem(
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 16, 0, 0, 0, 0, 473_977_418, 85_455_939, 10
    )
    with open_link() as (vehicle, gcs, model):
        gcs.hello()
        gcs.upload(waypoints((1.0, 2.0)))
        ack = gcs.upload([*waypoints((5.0, 5.0)), global_wp])
        assert ack.type == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
        assert model.mission == moves((1.0, 2.0))
        assert [m.x for m in gcs.download()] == [10_000]
        assert "geodeti" in gcs.wait("STATUSTEXT", lambda m: "rejected" in m.text).text
        assert vehicle.stats.handler_errors == 0


def test_an_unsupported_command_is_refused() -> None:
    takeoff = WireItem(
        mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0
    )
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        assert gcs.upload([takeoff]).type == mavlink.MAV_MISSION_UNSUPPORTED
        assert model.mission == ()


def test_bad_item_params_get_their_codes() -> None:
    hold = WireItem(mavlink.MAV_FRAME_LOCAL_NED, 16, 5.0, 0, 0, 0, 10_000, 10_000, 0)
    scaled_like_latitude = WireItem(mavlink.MAV_FRAME_LOCAL_NED, 16, 0, 0, 0, 0, 5 * 10**7, 0, 0)
    infinite_radius = WireItem(mavlink.MAV_FRAME_LOCAL_NED, 16, 0, math.inf, 0, 0, 0, 0, 0)
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        assert gcs.upload([hold]).type == mavlink.MAV_MISSION_INVALID_PARAM1
        assert gcs.upload([scaled_like_latitude]).type == mavlink.MAV_MISSION_INVALID_PARAM5_X
        assert gcs.upload([infinite_radius]).type == mavlink.MAV_MISSION_INVALID_PARAM2
        assert model.mission == ()


def test_an_out_of_order_item_ends_the_upload_with_invalid_sequence() -> None:
    items = waypoints((1.0, 0.0), (2.0, 0.0), (3.0, 0.0))
    with open_link() as (vehicle, gcs, model):
        gcs.hello()
        gcs.upload(waypoints((9.0, 9.0)))
        gcs.mav.mission_count_send(1, 1, 3, MISSION)
        assert gcs.wait("MISSION_REQUEST_INT").seq == 0
        gcs.send(mission_item_message(items[2], 2))
        assert gcs.wait("MISSION_ACK").type == mavlink.MAV_MISSION_INVALID_SEQUENCE
        assert not vehicle.missions.uploading
        assert model.mission == moves((9.0, 9.0))
        gcs.send(mission_item_message(items[0], 0))  # too late: no upload any more
        assert gcs.wait("MISSION_ACK").type == mavlink.MAV_MISSION_ERROR
        assert model.mission == moves((9.0, 9.0))


def test_a_duplicate_item_is_re_requested_not_refused() -> None:
    items = waypoints((1.0, 0.0), (2.0, 0.0))
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        gcs.mav.mission_count_send(1, 1, 2, MISSION)
        gcs.wait("MISSION_REQUEST_INT", lambda m: m.seq == 0)
        gcs.send(mission_item_message(items[0], 0))
        gcs.wait("MISSION_REQUEST_INT", lambda m: m.seq == 1)
        gcs.send(mission_item_message(items[0], 0))
        gcs.wait("MISSION_REQUEST_INT", lambda m: m.seq == 1)
        gcs.send(mission_item_message(items[1], 1))
        assert gcs.wait("MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED
        assert model.mission == moves((1.0, 0.0), (2.0, 0.0))


def test_too_many_items_is_no_space_and_fence_is_unsupported() -> None:
    with open_link(mission_max_items=10) as (_vehicle, gcs, model):
        gcs.hello()
        gcs.mav.mission_count_send(1, 1, 11, MISSION)
        assert gcs.wait("MISSION_ACK").type == mavlink.MAV_MISSION_NO_SPACE
        gcs.mav.mission_count_send(1, 1, 2, mavlink.MAV_MISSION_TYPE_FENCE)
        ack = gcs.wait("MISSION_ACK")
        assert (ack.type, ack.mission_type) == (
            mavlink.MAV_MISSION_UNSUPPORTED,
            mavlink.MAV_MISSION_TYPE_FENCE,
        )
        gcs.mav.mission_request_list_send(1, 1, mavlink.MAV_MISSION_TYPE_RALLY)
        assert gcs.wait("MISSION_COUNT").count == 0
        gcs.mav.mission_request_int_send(1, 1, 0, MISSION)
        assert gcs.wait("MISSION_ACK").type == mavlink.MAV_MISSION_INVALID_SEQUENCE
        assert model.calls == []


def test_a_silent_ground_station_is_re_requested_then_the_upload_cancelled() -> None:
    clock = SimClock(step_s=0.05)
    with open_link(clock=clock, mission_timeout_s=1.0, mission_max_retries=3) as (
        vehicle,
        gcs,
        model,
    ):
        gcs.hello()
        gcs.mav.mission_count_send(1, 1, 2, MISSION)
        gcs.wait("MISSION_REQUEST_INT")
        ack = gcs.wait("MISSION_ACK", timeout_s=30.0)
        assert ack.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
        retries = [m for m in gcs.inbox if m.get_type() == "MISSION_REQUEST_INT"]
        assert [m.seq for m in retries] == [0, 0, 0]
        assert "timed out" in gcs.wait("STATUSTEXT").text
        assert not vehicle.missions.uploading
        assert model.calls == []


def test_a_second_ground_station_cannot_interleave_an_upload() -> None:
    with open_link() as (vehicle, gcs, model):
        other = station(vehicle, system=254)
        try:
            gcs.hello()
            other.hello()
            gcs.mav.mission_count_send(1, 1, 1, MISSION)
            gcs.wait("MISSION_REQUEST_INT")
            other.mav.mission_count_send(1, 1, 1, MISSION)
            assert other.wait("MISSION_ACK").type == mavlink.MAV_MISSION_DENIED
            other.send(mission_item_message(waypoints((5.0, 5.0))[0], 0))
            assert other.wait("MISSION_ACK").type == mavlink.MAV_MISSION_DENIED
            gcs.send(mission_item_message(waypoints((1.0, 1.0))[0], 0))
            assert gcs.wait("MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED
            assert model.mission == moves((1.0, 1.0))
        finally:
            other.close()


_PROBE = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@_PROBE
@given(st.lists(st.binary(min_size=0, max_size=300), min_size=1, max_size=8))
def test_random_datagrams_never_crash_or_change_state(datagrams: list[bytes]) -> None:
    with open_link() as (vehicle, gcs, model):
        for data in datagrams:
            gcs.send_raw(data)
        sentinel(gcs)
        assert vehicle.stats.handler_errors == 0
        assert model.calls == []


_finite_or_not = st.one_of(
    st.floats(width=32, allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, 1.0, -1.0, -2.0, 4.0, 10.0, 15.0, 21196.0]),
)
_u8 = st.integers(0, 255)
_u16 = st.integers(0, 65535)
_i32 = st.integers(-(2**31), 2**31 - 1)
_commands = st.one_of(st.sampled_from([176, 178, 224, 300, 400, 510, 511, 512, 520]), _u16)
_messages = st.one_of(
    st.builds(
        mavlink.MAVLink_command_long_message,
        st.just(1),
        st.just(1),
        _commands,
        _u8,
        *[_finite_or_not] * 7,
    ),
    st.builds(
        mavlink.MAVLink_command_int_message,
        st.just(1),
        st.just(1),
        _u8,
        _commands,
        _u8,
        _u8,
        *[_finite_or_not] * 4,
        _i32,
        _i32,
        _finite_or_not,
    ),
    st.builds(
        mavlink.MAVLink_mission_item_int_message,
        st.just(1),
        st.just(1),
        _u16,
        _u8,
        st.one_of(st.sampled_from([16, 31010, 31011, 31012, 31013]), _u16),
        _u8,
        _u8,
        *[_finite_or_not] * 4,
        _i32,
        _i32,
        _finite_or_not,
        st.integers(0, 3),
    ),
    st.builds(mavlink.MAVLink_mission_count_message, st.just(1), st.just(1), _u16, _u8),
    st.builds(mavlink.MAVLink_mission_request_int_message, st.just(1), st.just(1), _u16, _u8),
    st.builds(mavlink.MAVLink_set_mode_message, st.just(1), _u8, st.integers(0, 2**32 - 1)),
    st.builds(
        mavlink.MAVLink_param_set_message,
        st.just(1),
        st.just(1),
        st.sampled_from([b"CRUISE_SPEED", b"WP_RADIUS", b"X" * 16, b"", b"\xff\xfe"]),
        _finite_or_not,
        _u8,
    ),
    st.builds(
        mavlink.MAVLink_set_position_target_local_ned_message,
        st.just(0),
        st.just(1),
        st.just(1),
        _u8,
        _u16,
        *[_finite_or_not] * 11,
    ),
    st.builds(mavlink.MAVLink_mission_set_current_message, st.just(1), st.just(1), _u16),
)


@_PROBE
@given(st.lists(_messages, min_size=1, max_size=10))
def test_well_formed_messages_with_any_values_never_crash_the_handlers(
    messages: list[Any],
) -> None:
    with open_link() as (vehicle, gcs, _model):
        gcs.hello()
        gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 15)  # GUIDED, so targets are handled
        for msg in messages:
            try:
                gcs.send(msg)
            except struct.error:
                continue  # pymavlink itself cannot encode it: nothing reaches the wire
        sentinel(gcs)
        assert vehicle.stats.handler_errors == 0
        assert vehicle.stats.encode_errors == 0
