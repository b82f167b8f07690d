"""A ground station with a map (issue #19): the rover's global position, home and origin,
global missions and guided targets, honest status and modes it can name.

Real UDP sockets on 127.0.0.1, a real mavutil ground station, ``InMemoryVehicle`` as the
model (``test_mavlink_gcs``). The origin is 30 degrees off north so that every frame's
rotation is exercised; conversions are checked against ``gateway.geodesy`` (itself
checked against pymap3d in ``tests/unit/test_geodesy.py``).
"""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink
from pymavlink.dialects.v20 import development

from gateway.geodesy import GeoOrigin
from gateway.mavlink import wpl
from gateway.mavlink.commands import CMD_RESTART_HOLD
from gateway.mavlink.mission_codec import SpeedChange, WireItem
from gateway.mavlink.model import Sensors, SensorState, Snapshot
from pilot.commands import MoveTo
from pilot.outputs import Mode
from pilot.types import Pose2D
from tests.support.mavlink_link import open_link
from vcan_sim.harness.memory_vehicle import InMemoryVehicle

ORIGIN = GeoOrigin(34.2013, -118.1712, 350.0, heading_deg=30.0)
E7 = 1e7


def at(x_m: float, y_m: float) -> tuple[int, int]:
    lat, lon, _ = ORIGIN.world_to_geodetic(x_m, y_m)
    return round(lat * E7), round(lon * E7)


def decoded(msg: Any) -> Any:
    """A development-dialect message the common ground station saw as UNKNOWN_n."""
    return development.MAVLink(None).decode(bytearray(msg.get_msgbuf()))


def test_global_position_follows_the_pose_at_its_rate_without_added_error() -> None:
    model = InMemoryVehicle(pose=Pose2D(600.0, -800.0, 0.3), origin=ORIGIN)
    with open_link(model) as (_vehicle, gcs, _):
        gcs.hello()
        msg = gcs.wait("GLOBAL_POSITION_INT")
        lat, lon = at(600.0, -800.0)  # 1 km from the origin
        assert (msg.lat, msg.lon) == (lat, lon)  # the nearest 1e-7 degree
        assert msg.alt == 350_000
        bearing = (30.0 - math.degrees(0.3)) % 360.0
        assert msg.hdg == round(bearing * 100)
        local = gcs.wait("LOCAL_POSITION_NED")
        assert math.hypot(local.x, local.y) == pytest.approx(1000.0, abs=1e-3)
        home = gcs.wait("HOME_POSITION")  # sent when the ground station appears
        assert (home.latitude, home.longitude) == at(0.0, 0.0)
        origin = gcs.wait("GPS_GLOBAL_ORIGIN")
        assert (origin.latitude, origin.longitude, origin.altitude) == (
            342013000,
            -1181712000,
            350000,
        )


def test_without_an_origin_no_global_message_is_sent_and_home_fails() -> None:
    with open_link() as (_vehicle, gcs, _):
        gcs.hello()
        gcs.wait("LOCAL_POSITION_NED")
        ack = gcs.command(mavlink.MAV_CMD_GET_HOME_POSITION)
        assert ack.result == mavlink.MAV_RESULT_FAILED
        assert "no geodetic origin" in gcs.wait("STATUSTEXT").text
        assert not [
            m for m in gcs.inbox if m.get_type() in ("GLOBAL_POSITION_INT", "HOME_POSITION")
        ]


def test_home_and_origin_on_request_and_on_change() -> None:
    model = InMemoryVehicle(pose=Pose2D(3.0, 4.0, 0.0), origin=ORIGIN)
    with open_link(model) as (_vehicle, gcs, _):
        gcs.hello()
        assert gcs.command(mavlink.MAV_CMD_GET_HOME_POSITION).result == mavlink.MAV_RESULT_ACCEPTED
        gcs.wait("HOME_POSITION")
        ack = gcs.command(mavlink.MAV_CMD_DO_SET_HOME, 1)  # here
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert model.home == Pose2D(3.0, 4.0, 0.0)
        home = gcs.wait("HOME_POSITION", lambda m: (m.latitude, m.longitude) == at(3.0, 4.0))
        assert (home.x, home.y) == pytest.approx(ORIGIN and _ned(3.0, 4.0), abs=1e-4)
        lat, lon = at(-10.0, 2.0)
        gcs.mav.command_int_send(
            1,
            1,
            mavlink.MAV_FRAME_GLOBAL,
            mavlink.MAV_CMD_DO_SET_HOME,
            0,
            0,
            0,
            0,
            0,
            0,
            lat,
            lon,
            0,
        )
        gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_SET_HOME)
        assert (model.home.x_m, model.home.y_m) == pytest.approx((-10.0, 2.0), abs=0.02)
        gcs.mav.set_gps_global_origin_send(1, 342000000, -1181700000, 400000, 0)
        gcs.wait("GPS_GLOBAL_ORIGIN", lambda m: m.latitude == 342000000)
        assert model.origin == GeoOrigin(34.2, -118.17, 400.0, heading_deg=30.0)


def _ned(x_m: float, y_m: float) -> tuple[float, float]:
    from gateway.mavlink.frames import Frames  # noqa: PLC0415

    return Frames(ORIGIN).world_to_ned(x_m, y_m)


def test_a_global_mission_with_speed_and_rtl_is_decoded_and_round_trips() -> None:
    model = InMemoryVehicle(origin=ORIGIN)
    points = [(2.0, 0.0), (2.0, 2.0), (0.0, 2.0)]
    items = [
        WireItem(mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 16, 0, 0.25, 0, 0, *at(x, y), 0)
        for x, y in points
    ]
    items.insert(1, WireItem(mavlink.MAV_FRAME_MISSION, 178, 1, 0.05, -1, 0, 0, 0, 0))
    items.append(WireItem(mavlink.MAV_FRAME_MISSION, 20, 0, 0, 0, 0, 0, 0, 0))
    with open_link(model) as (_vehicle, gcs, _):
        gcs.hello()
        assert gcs.upload(items).type == mavlink.MAV_MISSION_ACCEPTED
        moves = [c for c in model.mission if isinstance(c, MoveTo)]
        got = [coordinate for c in moves for coordinate in (c.x_m, c.y_m)]
        want = [coordinate for xy in (*points, (0.0, 0.0)) for coordinate in xy]  # RTL: home
        assert got == pytest.approx(want, abs=0.01)  # 1e-7 degree
        assert [c.tolerance_m for c in moves[:3]] == pytest.approx([0.25] * 3)
        change = model.mission[1]
        assert isinstance(change, SpeedChange)
        assert change.speed_m_s == pytest.approx(0.05)
        assert change.seq == 1
        back = gcs.download()
        assert [(m.frame, m.command, m.x, m.y) for m in back] == [
            (i.frame, i.command, i.x, i.y) for i in items
        ]
        float_items = gcs.download(as_int=False)  # MISSION_ITEM: degrees
        assert float_items[0].x == pytest.approx(items[0].x / E7, abs=1e-5)


def test_guided_global_targets_and_reposition() -> None:
    model = InMemoryVehicle(origin=ORIGIN)
    with open_link(model) as (_vehicle, gcs, _):
        gcs.hello()
        lat, lon = at(5.0, -1.0)
        # MAVProxy's `guided LAT LON ALT`: DO_REPOSITION in COMMAND_INT, change mode.
        gcs.mav.command_int_send(
            1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_DO_REPOSITION, 0, 0,
            -1, mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, 0, lat, lon, 0,
        )  # fmt: skip
        ack = gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_REPOSITION)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert model.mode is Mode.GUIDED
        assert model.guided_target == pytest.approx((5.0, -1.0), abs=0.01)
        lat, lon = at(-3.0, 7.0)
        mask = 0b0000_1111_1111_1000
        gcs.mav.set_position_target_global_int_send(
            0, 1, 1, mavlink.MAV_FRAME_GLOBAL_INT, mask, lat, lon, 0, 0, 0, 0, 0, 0, 0, 0, 0
        )
        gcs.wait_until(lambda: model.guided_target != pytest.approx((5.0, -1.0), abs=0.01))
        assert model.guided_target == pytest.approx((-3.0, 7.0), abs=0.01)
        gcs.mav.set_position_target_global_int_send(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, lat, lon, 0, 0, 0, 0, 0, 0, 0, 0, 0
        )
        assert "frame 1" in gcs.wait("STATUSTEXT").text
        far = at(5000.0, 0.0)
        gcs.mav.command_int_send(
            1,
            1,
            mavlink.MAV_FRAME_GLOBAL,
            mavlink.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            0,
            0,
            0,
            *far,
            0,
        )
        ack = gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_REPOSITION)
        assert ack.result == mavlink.MAV_RESULT_DENIED
        assert "5000 m away" in gcs.wait("STATUSTEXT", lambda m: "reposition" in m.text).text


def test_status_carries_voltage_load_health_speed_and_battery() -> None:
    class Measured(InMemoryVehicle):
        def snapshot(self) -> Snapshot:
            snap = super().snapshot()
            ok = SensorState(True, True, True)
            return Snapshot(
                status=snap.status,
                battery_voltage_v=12.04,
                load=0.237,
                sensors=Sensors(gyro=ok, drives=ok, stereo=SensorState(True, True, False)),
                origin=ORIGIN,
            )

    with open_link(Measured(pose=Pose2D(0.0, 0.0, math.pi / 2))) as (_vehicle, gcs, _):
        gcs.hello()
        status = gcs.wait("SYS_STATUS")
        assert status.voltage_battery == 12040
        assert status.load == 237
        gyro, drives = (
            mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO,
            mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS,
        )
        stereo = mavlink.MAV_SYS_STATUS_OBSTACLE_AVOIDANCE
        assert (
            status.onboard_control_sensors_present & (gyro | drives | stereo)
            == gyro | drives | stereo
        )
        assert status.onboard_control_sensors_health & (gyro | drives) == gyro | drives
        assert not status.onboard_control_sensors_health & stereo
        battery = gcs.wait("BATTERY_STATUS")
        assert battery.voltages[0] == 12040
        assert battery.voltages[1:] == [65535] * 9
        hud = gcs.wait("VFR_HUD")
        assert hud.heading == round(30.0 - 90.0) % 360  # facing world +y, 30 deg off north
        assert gcs.wait("EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND


def test_the_standard_modes_name_the_rovers_modes() -> None:
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        ack = gcs.command(
            mavlink.MAV_CMD_REQUEST_MESSAGE, development.MAVLINK_MSG_ID_AVAILABLE_MODES, 0
        )
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        modes = [decoded(gcs.wait("UNKNOWN_435")) for _ in range(3)]
        assert [
            (m.mode_index, m.number_modes, m.mode_name, m.custom_mode, m.standard_mode)
            for m in modes
        ] == [
            (1, 3, "HOLD", 4, development.MAV_STANDARD_MODE_POSITION_HOLD),
            (2, 3, "AUTO", 10, development.MAV_STANDARD_MODE_MISSION),
            (3, 3, "GUIDED", 15, development.MAV_STANDARD_MODE_NON_STANDARD),
        ]
        current = decoded(gcs.wait("UNKNOWN_436"))
        assert (current.custom_mode, current.standard_mode) == (
            4,
            development.MAV_STANDARD_MODE_POSITION_HOLD,
        )
        ack = gcs.command(262, development.MAV_STANDARD_MODE_MISSION)  # DO_SET_STANDARD_MODE
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert model.mode is Mode.AUTO
        decoded(gcs.wait("UNKNOWN_437"))  # AVAILABLE_MODES_MONITOR is streamed


def test_the_restart_hold_commands_reach_the_model() -> None:
    model = InMemoryVehicle(origin=ORIGIN, held=True)
    with open_link(model) as (_vehicle, gcs, _):
        gcs.hello()
        assert gcs.command(CMD_RESTART_HOLD, 1).result == mavlink.MAV_RESULT_ACCEPTED
        assert ("confirm_pose", None) in model.calls
        assert gcs.command(CMD_RESTART_HOLD, 2, 0, 0, math.nan, 3.0, 4.0).result == 0
        assert model.pose.x_m == pytest.approx(_world(3.0, 4.0)[0])
        lat, lon = at(1.0, 2.0)
        ack = gcs.command(
            mavlink.MAV_CMD_EXTERNAL_POSITION_ESTIMATE, 0, 0, math.nan, 0, lat / E7, lon / E7
        )
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        # COMMAND_LONG carries degrees as float32: 34.2 degrees to 2e-6 degree, 0.2 m.
        assert (model.pose.x_m, model.pose.y_m) == pytest.approx((1.0, 2.0), abs=0.3)
        gcs.mav.command_int_send(
            1, 1, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_EXTERNAL_POSITION_ESTIMATE, 0, 0,
            0, 0, math.nan, 0, lat, lon, 0,
        )  # fmt: skip
        gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_EXTERNAL_POSITION_ESTIMATE)
        assert (model.pose.x_m, model.pose.y_m) == pytest.approx((1.0, 2.0), abs=0.01)
        assert gcs.command(CMD_RESTART_HOLD, 7).result == mavlink.MAV_RESULT_DENIED


def _world(north_m: float, east_m: float) -> tuple[float, float]:
    from gateway.mavlink.frames import Frames  # noqa: PLC0415

    return Frames(ORIGIN).ned_to_world(north_m, east_m)


def test_moving_home_keeps_the_current_item() -> None:
    model = InMemoryVehicle(origin=ORIGIN)
    items = [
        WireItem(mavlink.MAV_FRAME_GLOBAL_INT, 16, 0, 0, 0, 0, *at(float(i), 0.0), 0)
        for i in range(1, 4)
    ]
    items.append(WireItem(mavlink.MAV_FRAME_MISSION, 20, 0, 0, 0, 0, 0, 0, 0))
    with open_link(model) as (_vehicle, gcs, _):
        gcs.hello()
        assert gcs.upload(items).type == mavlink.MAV_MISSION_ACCEPTED
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 2).result == 0
        model.pose = Pose2D(5.0, 5.0, 0.0)
        assert gcs.command(mavlink.MAV_CMD_DO_SET_HOME, 1).result == 0
        gcs.wait("HOME_POSITION", lambda m: (m.latitude, m.longitude) == at(5.0, 5.0))
        rtl = model.mission[-1]
        assert isinstance(rtl, MoveTo)
        assert (rtl.x_m, rtl.y_m, rtl.seq) == (5.0, 5.0, 3)
        assert model.mission_index == 2


def test_a_wpl_file_uploaded_and_downloaded_writes_the_same_file() -> None:
    lines = ["QGC WPL 110"]
    for seq, (x, y) in enumerate([(2.0, 0.0), (2.0, 2.5), (-1.25, 3.0)]):
        lat, lon, _ = ORIGIN.world_to_geodetic(x, y)
        lines.append(
            f"{seq}\t{int(seq == 0)}\t6\t16\t0.0\t0.2\t0.0\t0.0\t{lat:.7f}\t{lon:.7f}\t0.0\t1"
        )
    lines.append("3\t0\t2\t178\t1.0\t0.05\t-1.0\t0.0\t0.0\t0.0\t0.0\t1")
    lines.append("4\t0\t1\t16\t0.0\t0.1\t0.0\t0.0\t1.5000\t-0.2500\t0.0\t1")
    lines.append("5\t0\t2\t20\t0.0\t0.0\t0.0\t0.0\t0.0\t0.0\t0.0\t1")
    text = "\n".join(lines) + "\n"
    with open_link(InMemoryVehicle(origin=ORIGIN)) as (_vehicle, gcs, _):
        gcs.hello()
        assert gcs.upload(list(wpl.loads(text))).type == mavlink.MAV_MISSION_ACCEPTED
        back = [WireItem.from_message(m) for m in gcs.download()]
        assert wpl.dumps(back) == text
