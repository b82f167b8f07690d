"""A pymavlink ground station flies the endpoint: missions, modes, arming, parameters,
GUIDED targets, streams and their rates, STATUSTEXT, MISSION_ITEM_REACHED.

Real UDP sockets on 127.0.0.1 and a real mavutil ground station; the vehicle model is
``InMemoryVehicle``, which honours the ``VehicleModel`` contract without a pilot (see
``test_mavlink_gcs``). Rates are counted on a simulated clock, so machine load cannot
change them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink.mission_codec import encode
from pilot import events
from pilot.commands import Border, Climb, Follow, Landmark, MoveTo, PlannerCommand, Reach
from pilot.forward import Side
from pilot.outputs import Mode
from pilot.types import EventSpec, Pose2D, Severity
from tests.support.mavlink_link import SimClock, collect_all_sent, moves, open_link
from vcan_sim.harness.ground_station import waypoints
from vcan_sim.harness.memory_vehicle import InMemoryVehicle

MISSION = mavlink.MAV_MISSION_TYPE_MISSION


def test_upload_moveto_waypoints_then_download_them_identical() -> None:
    items = waypoints((1.0, 0.0), (2.5, -1.25), (6.0, 3.0))
    with open_link() as (vehicle, gcs, model):
        gcs.hello()
        ack = gcs.upload(items)
        assert ack.type == mavlink.MAV_MISSION_ACCEPTED
        assert model.mission == moves((1.0, 0.0), (2.5, -1.25), (6.0, 3.0))
        back = gcs.download()
        sent = [(i.frame, i.command, i.x, i.y, i.param1, i.param2) for i in items]
        got = [(m.frame, m.command, m.x, m.y, m.param1, m.param2) for m in back]
        assert got == sent
        assert [m.current for m in back] == [1, 0, 0]
        assert back[1].y == 12500  # world y -1.25 m is 1.25 m east: NED y * 1e4
        assert len(vehicle.missions.items) == 3


def test_every_planner_command_travels_through_the_user_range() -> None:
    rock = Landmark(4.0, 2.0, 0.25)
    commands: list[PlannerCommand] = [
        MoveTo(3.0, 1.0, tolerance_m=0.5, seq=0),
        Follow(math.pi / 2, 4.0, seq=1),
        Border(rock, clearance_m=0.3, side=Side.RIGHT, sweep_rad=math.pi / 2, seq=2),
        Reach(Landmark(5.0, -2.0, 0.5), standoff_m=0.0, seq=3),
        Climb(0.0, 2.0, speed_fraction=0.25, seq=4),
    ]
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        ack = gcs.upload([encode(c) for c in commands])
        assert ack.type == mavlink.MAV_MISSION_ACCEPTED
        assert len(model.mission) == 5
        for got, want in zip(model.mission, commands, strict=True):
            assert type(got) is type(want)
            assert got.seq == want.seq
        follow = model.mission[1]
        assert isinstance(follow, Follow)
        assert follow.heading_rad == pytest.approx(math.pi / 2)  # bearing 270 = world +y
        border = model.mission[2]
        assert isinstance(border, Border)
        assert border.side is Side.RIGHT
        assert (border.landmark.x_m, border.landmark.y_m) == pytest.approx((4.0, 2.0))
        assert border.sweep_rad == pytest.approx(math.pi / 2, rel=1e-6)
        reach = model.mission[3]
        assert isinstance(reach, Reach)
        assert reach.standoff_m == 0.0  # 0 is a value here, not "the default"
        climb = model.mission[4]
        assert isinstance(climb, Climb)
        assert climb.speed_fraction == pytest.approx(0.25)


def test_float_mission_items_are_accepted_and_downloaded_as_floats() -> None:
    items = waypoints((1.5, 0.5), (3.0, -2.0))
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        ack = gcs.upload(items, as_int=False)
        assert ack.type == mavlink.MAV_MISSION_ACCEPTED
        assert model.mission == moves((1.5, 0.5), (3.0, -2.0))
        back = gcs.download(as_int=False)
        assert [(m.x, m.y) for m in back] == [(1.5, -0.5), (3.0, 2.0)]


def test_clear_all_empties_the_mission() -> None:
    with open_link() as (vehicle, gcs, model):
        gcs.hello()
        gcs.upload(waypoints((1.0, 1.0)))
        gcs.mav.mission_clear_all_send(1, 1, MISSION)
        assert gcs.wait("MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED
        assert model.mission == ()
        assert vehicle.missions.items == ()
        assert gcs.download() == []


def test_mission_start_switches_to_auto_and_set_current_moves_the_item() -> None:
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        assert gcs.command(mavlink.MAV_CMD_MISSION_START).result == mavlink.MAV_RESULT_FAILED
        gcs.upload(waypoints((1.0, 0.0), (2.0, 0.0), (3.0, 0.0)))
        ack = gcs.command(mavlink.MAV_CMD_MISSION_START, 1, 2)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert (model.mode, model.mission_index) == (Mode.AUTO, 1)
        gcs.mav.mission_set_current_send(1, 1, 2)
        current = gcs.wait("MISSION_CURRENT", lambda m: m.seq == 2)
        assert (current.total, current.mission_state) == (3, mavlink.MISSION_STATE_ACTIVE)
        assert model.mission_index == 2
        ack = gcs.command(mavlink.MAV_CMD_MISSION_START, 5)
        assert ack.result == mavlink.MAV_RESULT_DENIED
        assert model.mission_index == 2


def test_modes_and_arming_through_command_long_and_set_mode() -> None:
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, flag, 15).result == 0
        assert model.mode is Mode.GUIDED
        gcs.mav.set_mode_send(1, flag, 4)
        gcs.wait("HEARTBEAT", lambda m: m.custom_mode == 4)
        assert model.calls[-1] == ("set_mode", Mode.HOLD)
        unknown = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, flag, 0)  # MANUAL: not offered
        assert unknown.result == mavlink.MAV_RESULT_DENIED
        no_custom = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 0, 10)
        assert no_custom.result == mavlink.MAV_RESULT_DENIED
        assert model.snapshot().status.mode is Mode.HOLD
        text = gcs.wait("STATUSTEXT", lambda m: "mode" in m.text)
        assert text.severity == mavlink.MAV_SEVERITY_WARNING
        arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        assert gcs.command(arm, 1).result == mavlink.MAV_RESULT_ACCEPTED
        assert model.armed
        assert gcs.command(arm, 0).result == mavlink.MAV_RESULT_ACCEPTED
        assert not model.snapshot().status.armed
        assert gcs.command(arm, 3).result == mavlink.MAV_RESULT_DENIED
        assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF).result == mavlink.MAV_RESULT_UNSUPPORTED


def test_a_refusal_of_the_model_reaches_the_operator() -> None:
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        gcs.upload(waypoints((1.0, 0.0)))
        gcs.command(mavlink.MAV_CMD_MISSION_START)
        gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        ack = gcs.upload(waypoints((9.0, 9.0)))
        assert ack.type == mavlink.MAV_MISSION_ERROR
        assert model.mission == moves((1.0, 0.0))
        assert "disarm or leave AUTO" in gcs.wait("STATUSTEXT", lambda m: "refused" in m.text).text


def test_change_speed_reaches_the_model() -> None:
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        speed = mavlink.MAV_CMD_DO_CHANGE_SPEED
        assert gcs.command(speed, 1, 0.25).result == mavlink.MAV_RESULT_ACCEPTED
        assert model.speed_m_s == pytest.approx(0.25)
        assert gcs.command(speed, 1, -2).result == mavlink.MAV_RESULT_ACCEPTED
        assert model.speed_m_s == pytest.approx(0.1)  # the CRUISE_SPEED default
        assert gcs.command(speed, 1, -5).result == mavlink.MAV_RESULT_DENIED
        assert gcs.command(speed, 2, 1.0).result == mavlink.MAV_RESULT_DENIED
        assert model.speed_m_s == pytest.approx(0.1)


def test_read_and_set_a_parameter_and_the_model_sees_it() -> None:
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        gcs.mav.param_request_list_send(1, 1)
        values: dict[str, Any] = {}
        while len(values) < len(model.specs):
            msg = gcs.wait("PARAM_VALUE")
            values[msg.param_id] = msg
        assert set(values) == {s.name for s in model.specs}
        assert all(m.param_count == len(model.specs) for m in values.values())
        gcs.mav.param_request_read_send(1, 1, b"CRUISE_SPEED", -1)
        assert gcs.wait("PARAM_VALUE").param_value == pytest.approx(0.1)
        gcs.mav.param_set_send(1, 1, b"CRUISE_SPEED", 0.2, mavlink.MAV_PARAM_TYPE_REAL32)
        echo = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "CRUISE_SPEED")
        assert echo.param_value == pytest.approx(0.2)
        assert model.values["CRUISE_SPEED"] == pytest.approx(0.2)


def test_an_out_of_range_parameter_is_refused_and_echoed_unchanged() -> None:
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        gcs.mav.param_set_send(1, 1, b"CRUISE_SPEED", 9.0, mavlink.MAV_PARAM_TYPE_REAL32)
        echo = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "CRUISE_SPEED")
        assert echo.param_value == pytest.approx(0.1)
        assert "outside" in gcs.wait("STATUSTEXT").text
        gcs.mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, mavlink.MAV_PARAM_TYPE_REAL32)
        assert "NO_SUCH_PARAM" in gcs.wait("STATUSTEXT").text
        assert model.values["CRUISE_SPEED"] == pytest.approx(0.1)
        assert not [c for c in model.calls if c[0] == "set_param"]


def test_a_guided_target_reaches_the_model_in_the_world_frame() -> None:
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        mask = 0b0000_1111_1111_1000  # position only
        gcs.mav.set_position_target_local_ned_send(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, 4.0, 1.5, 0, 0, 0, 0, 0, 0, 0, 0, 0
        )
        assert "not in GUIDED" in gcs.wait("STATUSTEXT").text
        assert model.guided_target is None
        gcs.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 15)
        gcs.mav.set_position_target_local_ned_send(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, 4.0, 1.5, 0, 0, 0, 0, 0, 0, 0, 0, 0
        )
        gcs.wait_until(lambda: model.guided_target is not None)
        assert model.guided_target == pytest.approx((4.0, -1.5))  # 1.5 m east = world y -1.5
        gcs.mav.set_position_target_local_ned_send(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_FRD, mask, 1.0, 1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0
        )
        assert "frame 20" in gcs.wait("STATUSTEXT").text
        assert model.guided_target == pytest.approx((4.0, -1.5))
        # BODY_NED and BODY_OFFSET_NED as MAVProxy's `guided forward` / `position` mean
        # them: forward and right of the rover (at the origin, facing world +x).
        for frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
            model.guided_target = None
            gcs.mav.set_position_target_local_ned_send(
                0, 1, 1, frame, mask, 1.0, 0.5, 0, 0, 0, 0, 0, 0, 0, 0, 0
            )
            gcs.wait_until(lambda: model.guided_target is not None)
            assert model.guided_target == pytest.approx((1.0, -0.5))
        model.guided_target = None
        gcs.mav.set_position_target_local_ned_send(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_OFFSET_NED, mask, 2.0, 1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0
        )
        gcs.wait_until(lambda: model.guided_target is not None)
        assert model.guided_target == pytest.approx((2.0, -1.0))


def test_streams_carry_the_pose_in_ned() -> None:
    model = InMemoryVehicle(pose=Pose2D(2.0, 1.0, math.pi / 2))
    with open_link(model) as (_vehicle, gcs, _model):
        gcs.hello()
        position = gcs.wait("LOCAL_POSITION_NED")
        assert (position.x, position.y, position.z) == pytest.approx((2.0, -1.0, 0.0))
        attitude = gcs.wait("ATTITUDE")
        assert attitude.yaw == pytest.approx(-math.pi / 2)  # facing world +y = west
        nav = gcs.wait("NAV_CONTROLLER_OUTPUT")
        assert nav.nav_bearing == 270
        gcs.wait("SYS_STATUS")
        assert gcs.wait("MISSION_CURRENT").total == 65535  # no mission


def test_streams_arrive_at_their_configured_rates_and_set_message_interval_changes_one() -> None:
    clock = SimClock(step_s=0.01)
    rates = {"ATTITUDE": 20.0, "LOCAL_POSITION_NED": 5.0, "SYS_STATUS": 2.0}
    with open_link(clock=clock, stream_rates_hz=rates) as (vehicle, gcs, _model):
        gcs.hello()

        def count_over(duration_s: float) -> dict[str, int]:
            gcs.inbox.clear()
            start = clock.now_s
            while clock.now_s - start < duration_s:
                gcs.step()
            collect_all_sent(gcs, vehicle)
            counts: dict[str, int] = {}
            for m in gcs.inbox:
                counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
            return counts

        counts = count_over(2.0)
        assert 38 <= counts["ATTITUDE"] <= 42
        assert 9 <= counts["LOCAL_POSITION_NED"] <= 11
        assert 3 <= counts["SYS_STATUS"] <= 5
        assert 1 <= counts["HEARTBEAT"] <= 3

        ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 200_000)  # ATTITUDE 5 Hz
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        gcs.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 30)
        assert gcs.wait("MESSAGE_INTERVAL").interval_us == 200_000
        off = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 32, -1)  # LOCAL_POSITION_NED
        assert off.result == mavlink.MAV_RESULT_ACCEPTED
        counts = count_over(2.0)
        assert 9 <= counts["ATTITUDE"] <= 11
        assert "LOCAL_POSITION_NED" not in counts

        too_fast = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 1000)
        assert too_fast.result == mavlink.MAV_RESULT_DENIED
        not_streamed = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 24, 100_000)
        assert not_streamed.result == mavlink.MAV_RESULT_DENIED
        beat_off = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, -1)
        assert beat_off.result == mavlink.MAV_RESULT_DENIED


def test_request_message_sends_one_and_autopilot_version_declares_capabilities() -> None:
    with open_link(stream_rates_hz={"NAV_CONTROLLER_OUTPUT": 0.0}) as (_v, gcs, _model):
        gcs.hello()
        ack = gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 62)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        gcs.wait("NAV_CONTROLLER_OUTPUT")
        gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        version = gcs.wait("AUTOPILOT_VERSION")
        assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        unknown = gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 24)
        assert unknown.result == mavlink.MAV_RESULT_DENIED


def chunk_is(seq: int) -> Callable[[Any], bool]:
    return lambda msg: bool(msg.chunk_seq == seq)


def test_events_become_statustext_and_items_reached_are_announced() -> None:
    with open_link() as (vehicle, gcs, _model):
        gcs.hello()
        vehicle.report_event(events.LARGE_TILT.make(1.0, "tilt 0.41 rad"))
        text = gcs.wait("STATUSTEXT")
        assert (text.severity, text.text) == (
            mavlink.MAV_SEVERITY_CRITICAL,
            "tilt.large: tilt 0.41 rad",
        )
        long = "x" * 120
        vehicle.report_event(EventSpec("test.long", Severity.INFO, "a long text").make(1.0, long))
        chunks = [gcs.wait("STATUSTEXT", chunk_is(s)) for s in range(3)]
        assert len({c.id for c in chunks}) == 1
        assert chunks[0].id != 0
        assert "".join(c.text for c in chunks) == f"test.long: {long}"
        vehicle.report_item_reached(2)
        assert gcs.wait("MISSION_ITEM_REACHED").seq == 2


def test_the_endpoint_declares_and_drains_its_events() -> None:
    with open_link() as (vehicle, gcs, _model):
        gcs.hello()
        gcs.mav.param_set_send(1, 1, b"CRUISE_SPEED", 0.3, mavlink.MAV_PARAM_TYPE_REAL32)
        gcs.wait("PARAM_VALUE")
        events = vehicle.drain_events()
        assert [e.kind for e in events] == ["mavlink.param_set"]
        assert events[0].severity is Severity.INFO
        assert vehicle.drain_events() == []
