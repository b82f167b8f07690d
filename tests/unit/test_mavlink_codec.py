"""Mission items <-> the pilot's planner commands, and the frame conventions (pure)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from gateway.geodesy import GeoOrigin
from gateway.mavlink.frames import LOCAL, Frames, wrap_pi
from gateway.mavlink.mission_codec import (
    CMD_BORDER,
    CMD_CLIMB,
    CMD_FOLLOW,
    CMD_REACH,
    MissionItemError,
    SpeedChange,
    WireItem,
    decode,
    encode,
)
from pilot.commands import Border, Climb, Follow, Landmark, MoveTo, PlannerCommand, Reach
from pilot.forward import Side
from pilot.types import Pose2D

bearing_deg_to_heading = LOCAL.bearing_deg_to_heading
enu_to_world = LOCAL.enu_to_world
heading_to_bearing_deg = LOCAL.heading_to_bearing_deg
heading_to_yaw = LOCAL.heading_to_yaw
ned_to_world = LOCAL.ned_to_world
world_to_ned = LOCAL.world_to_ned
LIMIT_M = 1000.0
NED = mavlink.MAV_FRAME_LOCAL_NED
NAN = math.nan
_coord = st.floats(-LIMIT_M, LIMIT_M).map(lambda v: round(v, 3))
_heading = st.floats(-math.pi + 1e-3, math.pi - 1e-4).map(lambda v: round(v, 4))
_length = st.floats(0.01, LIMIT_M).map(lambda v: round(v, 3))
_small = st.floats(0.01, 10.0).map(lambda v: round(v, 3))
_landmark = st.builds(Landmark, _coord, _coord, st.floats(0.0, 3.0).map(lambda v: round(v, 3)))
_planner = st.one_of(
    st.builds(MoveTo, _coord, _coord, tolerance_m=_small, seq=st.just(3)),
    st.builds(Follow, _heading, _length, seq=st.just(3)),
    st.builds(
        Border,
        _landmark,
        clearance_m=_small,
        side=st.sampled_from(Side),
        sweep_rad=st.floats(0.1, 6.0),
        seq=st.just(3),
    ),
    st.builds(
        Reach,
        _landmark,
        standoff_m=st.floats(0.0, 2.0),
        tolerance_m=_small,
        no_avoid_range_m=st.floats(0.0, 5.0),
        seq=st.just(3),
    ),
    st.builds(
        Climb,
        _heading,
        _length,
        speed_fraction=st.floats(0.05, 1.0),
        slope_detect_rad=st.floats(0.04, 0.5),
        seq=st.just(3),
    ),
)


def _fields(value: Any) -> dict[str, Any]:
    return {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}


def _close(a: Any, b: Any) -> None:
    assert type(a) is type(b)
    for name, va in _fields(a).items():
        vb = getattr(b, name)
        if dataclasses.is_dataclass(va):
            _close(va, vb)
        elif isinstance(va, float):
            assert vb == pytest.approx(va, abs=2e-4, rel=1e-6), name
        else:
            assert va == vb, name


def item(command: int, *params: float, x: int = 0, y: int = 0, frame: int = NED) -> WireItem:
    p = [*params, *[0.0] * (4 - len(params))]
    return WireItem(frame, command, p[0], p[1], p[2], p[3], x=x, y=y, z=0.0)


@given(_planner, st.sampled_from([NED, mavlink.MAV_FRAME_LOCAL_ENU]))
def test_decode_inverts_encode_in_both_local_frames(command: PlannerCommand, frame: int) -> None:
    _close(decode(encode(command, frame=frame), seq=3, max_distance_m=LIMIT_M), command)


def test_a_waypoint_in_ned_and_in_enu_is_the_same_world_point() -> None:
    ned = item(16, x=30_000, y=10_000)
    enu = item(16, x=10_000, y=30_000, frame=mavlink.MAV_FRAME_LOCAL_ENU)
    assert decode(ned, seq=0, max_distance_m=LIMIT_M) == MoveTo(3.0, -1.0, seq=0)  # east=right
    assert decode(enu, seq=0, max_distance_m=LIMIT_M) == MoveTo(3.0, -1.0, seq=0)


def test_nan_and_zero_take_the_pilots_defaults() -> None:
    assert decode(item(16, 0, NAN), seq=1, max_distance_m=LIMIT_M) == MoveTo(0.0, 0.0, seq=1)
    mark = Landmark(2.0, 0.0, 0.0)
    border = decode(item(CMD_BORDER, NAN, NAN, 0, NAN, x=20_000), seq=0, max_distance_m=LIMIT_M)
    assert border == Border(mark, seq=0)
    reach = decode(item(CMD_REACH, 0.5, 0.0, NAN, NAN, x=20_000), seq=0, max_distance_m=LIMIT_M)
    assert reach == Reach(Landmark(2.0, 0.0, 0.5), standoff_m=0.0, seq=0)
    climb = decode(item(CMD_CLIMB, 0.0, 3.0, 0, 0), seq=0, max_distance_m=LIMIT_M)
    assert climb == Climb(0.0, 3.0, seq=0)


def test_follow_takes_compass_bearings() -> None:
    east = item(CMD_FOLLOW, 90.0, 5.0, frame=mavlink.MAV_FRAME_MISSION)
    follow = decode(east, seq=0, max_distance_m=LIMIT_M)
    assert isinstance(follow, Follow)
    assert follow.heading_rad == pytest.approx(-math.pi / 2)  # east is world -y
    assert follow.distance_m == 5.0


@pytest.mark.parametrize(
    ("wire", "code"),
    [
        (item(22), mavlink.MAV_MISSION_UNSUPPORTED),
        (item(16, frame=3), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
        (item(16, frame=mavlink.MAV_FRAME_MISSION), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
        (item(CMD_BORDER, frame=mavlink.MAV_FRAME_MISSION), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
        (item(16, 2.0), mavlink.MAV_MISSION_INVALID_PARAM1),
        (item(16, 0, -1.0), mavlink.MAV_MISSION_INVALID_PARAM2),
        (item(16, 0, math.inf), mavlink.MAV_MISSION_INVALID_PARAM2),
        (item(16, x=50_000_000), mavlink.MAV_MISSION_INVALID_PARAM5_X),
        (item(16, y=-50_000_000), mavlink.MAV_MISSION_INVALID_PARAM6_Y),
        (item(CMD_FOLLOW, 0, 0), mavlink.MAV_MISSION_INVALID_PARAM2),
        (item(CMD_FOLLOW, NAN, 1.0), mavlink.MAV_MISSION_INVALID_PARAM1),
        (item(CMD_FOLLOW, 0, 2 * LIMIT_M), mavlink.MAV_MISSION_INVALID_PARAM2),
        (item(CMD_BORDER, -1.0), mavlink.MAV_MISSION_INVALID_PARAM1),
        (item(CMD_BORDER, 0, 0.5), mavlink.MAV_MISSION_INVALID_PARAM2),
        (item(CMD_REACH, 0, -0.1), mavlink.MAV_MISSION_INVALID_PARAM2),
        (item(CMD_CLIMB, 0, 1, 1.5), mavlink.MAV_MISSION_INVALID_PARAM3),
        (item(CMD_CLIMB, 0, 1, 0, 1.0), mavlink.MAV_MISSION_INVALID),  # below the level pitch
    ],
)
def test_bad_items_get_the_matching_mission_result(wire: WireItem, code: int) -> None:
    with pytest.raises(MissionItemError) as error:
        decode(wire, seq=0, max_distance_m=LIMIT_M)
    assert error.value.code == code


def test_a_float_item_is_scaled_to_the_int_form_and_back() -> None:
    msg = mavlink.MAVLink_mission_item_message(1, 1, 0, 1, 16, 1, 1, 0, 0, 0, 0, 2.5, -0.75, 0, 0)
    wire = WireItem.from_message(msg)
    assert (wire.x, wire.y) == (25_000, -7_500)
    assert wire.float_xy() == (2.5, -0.75)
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


ROTATED = Frames(GeoOrigin(47.397742, 8.545594, 488.0, heading_deg=30.0))
"""World +x points 30 degrees east of true north."""


@given(st.floats(-100.0, 100.0), st.floats(-100.0, 100.0), st.floats(-360.0, 360.0))
def test_a_rotated_frame_is_inverse_and_keeps_distances(x: float, y: float, h: float) -> None:
    frames = Frames(GeoOrigin(10.0, 20.0, 0.0, heading_deg=h))
    north, east = frames.world_to_ned(x, y)
    assert math.hypot(north, east) == pytest.approx(math.hypot(x, y), abs=1e-9)
    back = frames.ned_to_world(north, east)
    assert back == pytest.approx((x, y), abs=1e-9)
    assert frames.enu_to_world(east, north) == pytest.approx((x, y), abs=1e-9)


def test_a_rotated_frame_points_world_x_at_its_heading() -> None:
    north, east = ROTATED.world_to_ned(1.0, 0.0)
    assert (north, east) == pytest.approx((math.cos(math.radians(30)), math.sin(math.radians(30))))
    assert ROTATED.heading_to_bearing_deg(0.0) == pytest.approx(30.0)
    assert ROTATED.heading_to_yaw(0.0) == pytest.approx(math.radians(30.0))
    assert ROTATED.bearing_deg_to_heading(30.0) == pytest.approx(0.0)


def test_body_and_offset_targets() -> None:
    pose = Pose2D(1.0, 2.0, math.pi / 2)  # facing world +y
    assert Frames.body_to_world(pose, 1.0, 0.0) == pytest.approx((1.0, 3.0))
    assert Frames.body_to_world(pose, 0.0, 1.0) == pytest.approx((2.0, 2.0))  # right is +x
    assert LOCAL.offset_to_world(pose, 1.0, 1.0) == pytest.approx((2.0, 1.0))  # east is -y


@pytest.mark.parametrize("frame", [0, 3, 5, 6])
def test_a_global_waypoint_decodes_to_the_world_and_back_to_the_same_integers(frame: int) -> None:
    origin = ROTATED.origin
    assert origin is not None
    lat, lon, _ = origin.world_to_geodetic(12.5, -3.25)
    wire = WireItem(frame, 16, 0.0, 0.3, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), 0.0)
    command = decode(wire, seq=2, max_distance_m=LIMIT_M, frames=ROTATED)
    assert isinstance(command, MoveTo)
    assert (command.x_m, command.y_m) == pytest.approx((12.5, -3.25), abs=0.01)  # 1e-7 deg
    assert command.tolerance_m == pytest.approx(0.3)
    again = encode(command, frame=frame, frames=ROTATED)
    assert (again.x, again.y) == (wire.x, wire.y)


def test_a_global_item_without_an_origin_is_an_unsupported_frame() -> None:
    wire = WireItem(6, 16, 0.0, 0.0, 0.0, 0.0, 473977420, 85455940, 0.0)
    with pytest.raises(MissionItemError) as error:
        decode(wire, seq=0, max_distance_m=LIMIT_M)
    assert error.value.code == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    assert "origin" in str(error.value)


def test_a_global_item_far_from_the_origin_is_refused() -> None:
    wire = WireItem(6, 16, 0.0, 0.0, 0.0, 0.0, 483977420, 85455940, 0.0)  # 111 km north
    with pytest.raises(MissionItemError) as error:
        decode(wire, seq=0, max_distance_m=LIMIT_M, frames=ROTATED)
    assert error.value.code == mavlink.MAV_MISSION_INVALID_PARAM5_X


def test_rtl_drives_home_and_change_speed_decodes() -> None:
    rtl = WireItem(2, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0)
    assert decode(rtl, seq=3, max_distance_m=LIMIT_M, home_xy=(1.5, -2.0)) == MoveTo(
        1.5, -2.0, seq=3
    )
    speed = WireItem(2, mavlink.MAV_CMD_DO_CHANGE_SPEED, 1.0, 0.05, -1.0, 0.0, 0, 0, 0.0)
    assert decode(speed, seq=1, max_distance_m=LIMIT_M) == SpeedChange(0.05, seq=1)
    default = dataclasses.replace(speed, param2=-2.0)
    assert decode(default, seq=1, max_distance_m=LIMIT_M) == SpeedChange(
        None, restore_default=True, seq=1
    )
    for bad, code in (
        (dataclasses.replace(speed, param1=3.0), 1),
        (dataclasses.replace(speed, param2=0.0), 2),
    ):
        with pytest.raises(MissionItemError) as error:
            decode(bad, seq=1, max_distance_m=LIMIT_M)
        assert error.value.code == getattr(mavlink, f"MAV_MISSION_INVALID_PARAM{code}")
    assert encode(SpeedChange(0.05)) == WireItem(
        2, mavlink.MAV_CMD_DO_CHANGE_SPEED, 1.0, 0.05, -1.0, 0.0, 0, 0, 0.0
    )
