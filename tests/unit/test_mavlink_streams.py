"""The stream schedule and the telemetry messages it sends (frames and signs)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import ParamSpec, Snapshot
from gateway.mavlink.streams import LinkStatus, StreamSchedule, build, heartbeat
from pilot.outputs import Mode, RoverStatus
from pilot.types import ImuSample, Pose2D

ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE
POSITION = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
LINK = LinkStatus(time_boot_ms=1234, mission_count=0, comm_errors=0)


def run(schedule: StreamSchedule, duration_s: float, step_s: float) -> dict[int, int]:
    counts: dict[int, int] = {}
    for i in range(round(duration_s / step_s)):
        for msg_id in schedule.due(100.0 + i * step_s):
            counts[msg_id] = counts.get(msg_id, 0) + 1
    return counts


def test_each_stream_runs_at_its_rate() -> None:
    schedule = StreamSchedule({"ATTITUDE": 25.0, "LOCAL_POSITION_NED": 2.0}, min_interval_s=0.02)
    counts = run(schedule, 4.0, 0.001)
    assert counts[ATTITUDE] == 100
    assert counts[POSITION] == 8
    assert counts[mavlink.MAVLINK_MSG_ID_HEARTBEAT] == 4


def test_late_polls_send_once_not_a_burst() -> None:
    schedule = StreamSchedule({"ATTITUDE": 50.0}, min_interval_s=0.02)
    assert ATTITUDE in schedule.due(0.0)
    assert schedule.due(1.0).count(ATTITUDE) == 1  # a second late: one message
    assert ATTITUDE not in schedule.due(1.001)


def test_set_interval_semantics() -> None:
    schedule = StreamSchedule({}, min_interval_s=0.02)
    assert schedule.set_interval(ATTITUDE, 500_000)
    assert schedule.interval_s(ATTITUDE) == 0.5
    assert schedule.set_interval(ATTITUDE, -1)
    assert schedule.interval_s(ATTITUDE) is None
    assert ATTITUDE not in run(schedule, 2.0, 0.01)
    assert schedule.set_interval(ATTITUDE, 0)
    assert schedule.interval_s(ATTITUDE) == pytest.approx(0.1)  # the default 10 Hz
    assert not schedule.set_interval(ATTITUDE, 10_000)  # faster than the minimum
    assert not schedule.set_interval(mavlink.MAVLINK_MSG_ID_HEARTBEAT, -1)
    assert not schedule.set_interval(mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, 100_000)
    assert not schedule.set_interval(ATTITUDE, math.nan)


def test_bad_configured_rates_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match="ATTITUDE"):
        StreamSchedule({"ATTITUDE": 200.0}, min_interval_s=0.02)
    with pytest.raises(ValueError, match="GPS_RAW_INT"):
        StreamSchedule({"GPS_RAW_INT": 1.0}, min_interval_s=0.02)


def test_attitude_and_position_convert_the_pilot_frames_to_ned() -> None:
    heading_rad = math.atan2(0.05, 0.1)
    speed_m_s = math.hypot(0.1, 0.05)  # world velocity (0.1, 0.05) m/s
    tel = Snapshot(
        status=RoverStatus(
            mode=Mode.AUTO, armed=True, pose=Pose2D(1.0, 2.0, heading_rad), speed_m_s=speed_m_s
        ),
        imu=ImuSample(
            rate_x_rad_s=0.0,
            rate_y_rad_s=0.0,
            rate_z_rad_s=0.5,  # turning left
            roll_rad=0.1,  # right side down
            pitch_rad=0.2,  # nose down
        ),
    )
    attitude = build(ATTITUDE, tel, LINK)
    assert (attitude.roll, attitude.pitch, attitude.yaw) == pytest.approx((0.1, -0.2, -heading_rad))
    assert attitude.yawspeed == pytest.approx(-0.5)
    assert attitude.time_boot_ms == 1234
    position = build(POSITION, tel, LINK)
    assert (position.x, position.y, position.vx, position.vy) == pytest.approx(
        (1.0, -2.0, 0.1, -0.05)
    )


def test_heartbeat_flags_follow_mode_and_arming() -> None:
    pose = Pose2D(0.0, 0.0, 0.0)
    hold = heartbeat(Snapshot(status=RoverStatus(mode=Mode.HOLD, armed=False, pose=pose)))
    assert (hold.custom_mode, hold.system_status) == (4, mavlink.MAV_STATE_STANDBY)
    auto = heartbeat(Snapshot(status=RoverStatus(mode=Mode.AUTO, armed=True, pose=pose)))
    assert auto.custom_mode == 10
    assert auto.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert auto.base_mode & mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    safe_stop = RoverStatus(mode=Mode.GUIDED, armed=True, pose=pose, healthy=False)
    sick = heartbeat(Snapshot(status=safe_stop))
    assert (sick.custom_mode, sick.system_status) == (15, mavlink.MAV_STATE_CRITICAL)


def test_param_names_and_ranges_are_checked_when_declared() -> None:
    ParamSpec("A_16_CHARS_NAME_", 1.0, 0.0, 2.0)
    with pytest.raises(ValueError, match="16 characters"):
        ParamSpec("SEVENTEEN_CHARS_X", 1.0, 0.0, 2.0)
    with pytest.raises(ValueError, match="A-Z"):
        ParamSpec("lower", 1.0, 0.0, 2.0)
    with pytest.raises(ValueError, match="outside"):
        ParamSpec("SPEED", 3.0, 0.0, 2.0)
