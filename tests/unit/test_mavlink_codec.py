"""Mission items <-> planner commands, and the frame conventions (pure functions)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import Border, BorderSide, Climb, Follow, MoveTo, PlannerCommand, Reach
from gateway.mavlink.frames import (
    bearing_deg_to_heading,
    enu_to_world,
    heading_to_bearing_deg,
    heading_to_yaw,
    ned_to_world,
    world_to_ned,
    wrap_pi,
)
from gateway.mavlink.mission_codec import (
    CMD_BORDER,
    CMD_FOLLOW,
    MissionItemError,
    WireItem,
    decode,
    encode,
)

LIMIT_M = 1000.0
_coord = st.floats(-LIMIT_M, LIMIT_M).map(lambda v: round(v, 3))
_heading = st.floats(-math.pi + 1e-3, math.pi).map(lambda v: round(v, 4))
_length = st.floats(0.01, LIMIT_M).map(lambda v: round(v, 3))
_optional = st.one_of(st.none(), st.floats(0.01, 10.0).map(lambda v: round(v, 3)))
_planner = st.one_of(
    st.builds(MoveTo, _coord, _coord, _optional),
    st.builds(Follow, _heading, _length),
    st.builds(
        Border, st.integers(0, 10_000), _coord, _coord, st.sampled_from(BorderSide), _optional
    ),
    st.builds(Reach, st.integers(0, 10_000), _coord, _coord, _optional),
    st.builds(Climb, _heading, _length, st.one_of(st.none(), st.floats(0.05, 1.5))),
)


def _close(a: PlannerCommand, b: PlannerCommand) -> None:
    assert type(a) is type(b)
    for name in a.__slots__:
        va, vb = getattr(a, name), getattr(b, name)
        if isinstance(va, float):
            assert vb == pytest.approx(va, abs=2e-4, rel=1e-6), name
        else:
            assert va == vb, name


@given(_planner, st.sampled_from([mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_ENU]))
def test_decode_inverts_encode_in_both_local_frames(command: PlannerCommand, frame: int) -> None:
    _close(decode(encode(command, frame=frame), max_distance_m=LIMIT_M), command)


def test_a_waypoint_in_ned_and_in_enu_is_the_same_world_point() -> None:
    ned = WireItem(mavlink.MAV_FRAME_LOCAL_NED, 16, 0, 0, 0, 0, 30_000, 10_000, 0)
    enu = WireItem(mavlink.MAV_FRAME_LOCAL_ENU, 16, 0, 0, 0, 0, 10_000, 30_000, 0)
    assert decode(ned, max_distance_m=LIMIT_M) == MoveTo(3.0, -1.0)  # 1 m east = right
    assert decode(enu, max_distance_m=LIMIT_M) == MoveTo(3.0, -1.0)


def test_follow_takes_compass_bearings() -> None:
    east = WireItem(mavlink.MAV_FRAME_MISSION, CMD_FOLLOW, 90.0, 5.0, 0, 0, 0, 0, 0)
    follow = decode(east, max_distance_m=LIMIT_M)
    assert isinstance(follow, Follow)
    assert follow.heading_rad == pytest.approx(-math.pi / 2)  # east is world -y
    assert follow.distance_m == 5.0


@pytest.mark.parametrize(
    ("item", "code"),
    [
        (WireItem(1, 22, 0, 0, 0, 0, 0, 0, 0), mavlink.MAV_MISSION_UNSUPPORTED),
        (WireItem(3, 16, 0, 0, 0, 0, 0, 0, 0), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
        (WireItem(2, 16, 0, 0, 0, 0, 0, 0, 0), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
        (WireItem(2, CMD_BORDER, 1, 1, 0, 0, 0, 0, 0), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
        (WireItem(1, 16, 2.0, 0, 0, 0, 0, 0, 0), mavlink.MAV_MISSION_INVALID_PARAM1),
        (WireItem(1, 16, 0, -1.0, 0, 0, 0, 0, 0), mavlink.MAV_MISSION_INVALID_PARAM2),
        (WireItem(1, 16, 0, 0, math.inf, 0, 0, 0, 0), mavlink.MAV_MISSION_INVALID_PARAM3),
        (WireItem(1, 16, 0, 0, 0, 0, 50_000_000, 0, 0), mavlink.MAV_MISSION_INVALID_PARAM5_X),
        (WireItem(1, 16, 0, 0, 0, 0, 0, -50_000_000, 0), mavlink.MAV_MISSION_INVALID_PARAM6_Y),
        (WireItem(2, CMD_FOLLOW, 0, 0, 0, 0, 0, 0, 0), mavlink.MAV_MISSION_INVALID_PARAM2),
        (WireItem(1, CMD_BORDER, 1.5, 1, 0, 0, 0, 0, 0), mavlink.MAV_MISSION_INVALID_PARAM1),
        (WireItem(1, CMD_BORDER, 1, 0, 0, 0, 0, 0, 0), mavlink.MAV_MISSION_INVALID_PARAM2),
        (
            WireItem(1, mavlink.MAV_CMD_USER_4, 0, 1, 95, 0, 0, 0, 0),
            mavlink.MAV_MISSION_INVALID_PARAM3,
        ),
    ],
)
def test_bad_items_get_the_matching_mission_result(item: WireItem, code: int) -> None:
    with pytest.raises(MissionItemError) as error:
        decode(item, max_distance_m=LIMIT_M)
    assert error.value.code == code


def test_a_float_item_is_scaled_to_the_int_form_and_back() -> None:
    msg = mavlink.MAVLink_mission_item_message(1, 1, 0, 1, 16, 1, 1, 0, 0, 0, 0, 2.5, -0.75, 0, 0)
    item = WireItem.from_message(msg)
    assert (item.x, item.y) == (25_000, -7_500)
    assert item.float_xy() == (2.5, -0.75)
    msg.x = math.nan
    with pytest.raises(MissionItemError) as error:
        WireItem.from_message(msg)
    assert error.value.code == mavlink.MAV_MISSION_INVALID_PARAM5_X


@given(st.floats(-100.0, 100.0), st.floats(-100.0, 100.0))
def test_ned_and_world_are_inverse(x: float, y: float) -> None:
    assert ned_to_world(*world_to_ned(x, y)) == (x, y)
    north, east = world_to_ned(x, y)
    assert enu_to_world(east, north) == (x, y)


@given(st.floats(-10.0, 10.0))
def test_heading_yaw_and_bearing_agree(heading: float) -> None:
    yaw = heading_to_yaw(heading)
    assert -math.pi < yaw <= math.pi
    assert math.cos(yaw) == pytest.approx(math.cos(heading), abs=1e-9)
    assert math.sin(yaw) == pytest.approx(-math.sin(heading), abs=1e-9)
    bearing = heading_to_bearing_deg(heading)
    assert 0.0 <= bearing < 360.0
    back = bearing_deg_to_heading(bearing)
    assert wrap_pi(back - heading) == pytest.approx(0.0, abs=1e-9)


def test_the_compass_points() -> None:
    assert heading_to_bearing_deg(0.0) == 0.0  # world +x is north
    assert heading_to_bearing_deg(math.pi / 2) == pytest.approx(270.0)  # left is west
    assert bearing_deg_to_heading(90.0) == pytest.approx(-math.pi / 2)
    assert wrap_pi(-math.pi) == math.pi
