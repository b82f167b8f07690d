"""The periodic messages: their schedule and how each is built from a ``Snapshot``.

Rates come from configuration (``DEFAULT_RATES_HZ`` otherwise) and change at run time
through MAV_CMD_SET_MESSAGE_INTERVAL. A stream's next send time advances by its
interval; after a late poll it restarts from ``now`` (one message, not a burst). The
achievable rate is bounded by how often the runtime calls ``MavlinkVehicle.poll``.

Frames and signs: see ``gateway.mavlink.frames`` (true north from the snapshot's geodetic
origin; world x = north without one). A builder returns None when the snapshot cannot
give the message (the global ones without an origin): nothing is sent then.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import standard_modes
from gateway.mavlink.frames import Frames
from gateway.mavlink.model import MissionState, Snapshot
from pilot.outputs import Mode
from pilot.types import ImuSample

STREAM_IDS: dict[str, int] = {
    "HEARTBEAT": mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": mavlink.MAVLINK_MSG_ID_SYS_STATUS,
    "BATTERY_STATUS": mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,
    "EXTENDED_SYS_STATE": mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
    "LOCAL_POSITION_NED": mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "GLOBAL_POSITION_INT": mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "VFR_HUD": mavlink.MAVLINK_MSG_ID_VFR_HUD,
    "NAV_CONTROLLER_OUTPUT": mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
    "MISSION_CURRENT": mavlink.MAVLINK_MSG_ID_MISSION_CURRENT,
    "CURRENT_MODE": standard_modes.MSG_ID_CURRENT_MODE,
    "AVAILABLE_MODES_MONITOR": standard_modes.MSG_ID_AVAILABLE_MODES_MONITOR,
    "HOME_POSITION": mavlink.MAVLINK_MSG_ID_HOME_POSITION,
    "GPS_GLOBAL_ORIGIN": mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
}
DEFAULT_RATES_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 1.0,
    "BATTERY_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "ATTITUDE": 10.0,
    "LOCAL_POSITION_NED": 5.0,
    "GLOBAL_POSITION_INT": 5.0,
    "VFR_HUD": 2.0,
    "NAV_CONTROLLER_OUTPUT": 2.0,
    "MISSION_CURRENT": 1.0,
    "CURRENT_MODE": 1.0,
    "AVAILABLE_MODES_MONITOR": 0.2,
    "HOME_POSITION": 0.0,
    "GPS_GLOBAL_ORIGIN": 0.0,
}
"""HOME_POSITION and GPS_GLOBAL_ORIGIN are not streamed: they are sent on request and
when they change (a ground station may still stream them with SET_MESSAGE_INTERVAL)."""

CUSTOM_MODE = standard_modes.CUSTOM_MODE
"""HEARTBEAT custom_mode numbers: ArduPilot Rover's, so MAVProxy's mode names work."""
MODE_BY_CUSTOM: dict[int, Mode] = {number: mode for mode, number in CUSTOM_MODE.items()}

_ALWAYS = (
    mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_AHRS
)
"""The pilot's own functions: present and enabled always, healthy unless in a safe stop."""
_SENSOR_BITS = (
    ("gyro", mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO),
    ("drives", mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS),
    ("stereo", mavlink.MAV_SYS_STATUS_OBSTACLE_AVOIDANCE),
    ("battery", mavlink.MAV_SYS_STATUS_SENSOR_BATTERY),
    ("prearm", mavlink.MAV_SYS_STATUS_PREARM_CHECK),
)


class StreamSchedule:
    """When each streamed message is next due; intervals in seconds, None = off."""

    def __init__(self, rates_hz: Mapping[str, float], *, min_interval_s: float) -> None:
        unknown = set(rates_hz) - set(STREAM_IDS)
        if unknown:
            raise ValueError(
                f"unknown MAVLink stream(s) {sorted(unknown)}; streams are {sorted(STREAM_IDS)}"
            )
        self.min_interval_s = min_interval_s
        self._default: dict[int, float | None] = {}
        for name, msg_id in STREAM_IDS.items():
            rate = rates_hz.get(name, DEFAULT_RATES_HZ[name])
            if not (math.isfinite(rate) and rate >= 0.0):
                raise ValueError(f"MAVLink stream {name}: rate {rate} Hz must be >= 0")
            if rate > 0.0 and 1.0 / rate < min_interval_s:
                raise ValueError(
                    f"MAVLink stream {name}: {rate} Hz is above {1.0 / min_interval_s:g} Hz"
                )
            self._default[msg_id] = 1.0 / rate if rate > 0.0 else None
        self._interval = dict(self._default)
        self._next_s: dict[int, float] = {}

    def interval_s(self, msg_id: int) -> float | None:
        return self._interval.get(msg_id)

    def is_stream(self, msg_id: int) -> bool:
        return msg_id in self._interval

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """Apply a SET_MESSAGE_INTERVAL request: -1 off, 0 default, else microseconds.

        Returns False (and changes nothing) for a message that is not streamed, for the
        heartbeat being switched off, or for an interval below ``min_interval_s``.
        """
        if msg_id not in self._interval or not math.isfinite(interval_us):
            return False
        if interval_us == -1:
            if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
                return False
            self._interval[msg_id] = None
        elif interval_us == 0:
            self._interval[msg_id] = self._default[msg_id]
        elif interval_us * 1e-6 >= self.min_interval_s:
            self._interval[msg_id] = interval_us * 1e-6
        else:
            return False
        self._next_s.pop(msg_id, None)
        return True

    def due(self, now_s: float) -> list[int]:
        """The streams to send now; their next times move on."""
        due = []
        for msg_id, interval in self._interval.items():
            if interval is None:
                continue
            next_s = self._next_s.get(msg_id, now_s)
            if now_s >= next_s:
                due.append(msg_id)
                following = next_s + interval
                self._next_s[msg_id] = following if following > now_s else now_s + interval
        return due


@dataclass(frozen=True, slots=True)
class LinkStatus:
    """What the streams report about the link itself."""

    time_boot_ms: int
    mission_count: int
    comm_errors: int


def build(msg_id: int, snap: Snapshot, link: LinkStatus) -> Any:
    """The pymavlink message ``msg_id`` (one of ``STREAM_IDS``) for this snapshot, or
    None when the snapshot cannot give it."""
    return _BUILDERS[msg_id](snap, link)


_LEVEL = ImuSample(0.0, 0.0, 0.0, 0.0, 0.0)
"""What ATTITUDE says before the first IMU sample: level, not turning."""


def heartbeat(snap: Snapshot, _link: LinkStatus | None = None) -> Any:
    tel = snap.status
    base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if tel.armed:
        base_mode |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if tel.mode in (Mode.AUTO, Mode.GUIDED):
        base_mode |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    if tel.mode is Mode.AUTO:
        base_mode |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    if not tel.healthy:
        state = mavlink.MAV_STATE_CRITICAL
    else:
        state = mavlink.MAV_STATE_ACTIVE if tel.armed else mavlink.MAV_STATE_STANDBY
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GROUND_ROVER,
        mavlink.MAV_AUTOPILOT_GENERIC,
        base_mode,
        CUSTOM_MODE[tel.mode],
        state,
        3,
    )


def _sensor_bits(snap: Snapshot) -> tuple[int, int, int]:
    present = enabled = _ALWAYS
    health = _ALWAYS if snap.status.healthy else 0
    for name, bit in _SENSOR_BITS:
        state = getattr(snap.sensors, name)
        present |= bit if state.present else 0
        enabled |= bit if state.enabled else 0
        health |= bit if state.healthy else 0
    return present, enabled, health


def _voltage_mv(snap: Snapshot) -> int:
    volts = snap.battery_voltage_v
    if volts is None or not math.isfinite(volts) or volts < 0.0:
        return 65535  # unknown
    return min(65534, round(volts * 1e3))


def _sys_status(snap: Snapshot, link: LinkStatus) -> Any:
    present, enabled, health = _sensor_bits(snap)
    load = 0 if snap.load is None else round(min(max(snap.load, 0.0), 1.0) * 1000)
    return mavlink.MAVLink_sys_status_message(
        present,
        enabled,
        health,
        load,
        _voltage_mv(snap),
        -1,  # no current sensor on the bus
        -1,  # no fuel gauge: remaining capacity unknown
        0,
        min(link.comm_errors, 65535),
        0,
        0,
        0,
        0,
    )


def _battery_status(snap: Snapshot, _link: LinkStatus) -> Any:
    cells = [_voltage_mv(snap)] + [65535] * 9  # the pack's voltage in cell 0: no cell data
    return mavlink.MAVLink_battery_status_message(
        0,
        mavlink.MAV_BATTERY_FUNCTION_ALL,
        mavlink.MAV_BATTERY_TYPE_UNKNOWN,
        32767,  # temperature unknown
        cells,
        -1,
        -1,
        -1,
        -1,
        0,
        mavlink.MAV_BATTERY_CHARGE_STATE_UNDEFINED,
        [0, 0, 0, 0],
        0,
        0,
    )


def _extended_sys_state(_snap: Snapshot, _link: LinkStatus) -> Any:
    return mavlink.MAVLink_extended_sys_state_message(
        mavlink.MAV_VTOL_STATE_UNDEFINED, mavlink.MAV_LANDED_STATE_ON_GROUND
    )


def _attitude(snap: Snapshot, link: LinkStatus) -> Any:
    imu = snap.imu if snap.imu is not None else _LEVEL
    return mavlink.MAVLink_attitude_message(
        link.time_boot_ms,
        imu.roll_rad,
        -imu.pitch_rad,
        Frames(snap.origin).heading_to_yaw(snap.status.pose.heading_rad),
        imu.rate_x_rad_s,
        -imu.rate_y_rad_s,
        -imu.rate_z_rad_s,
    )


def _velocity_ned(snap: Snapshot) -> tuple[float, float]:
    pose, speed = snap.status.pose, snap.status.speed_m_s
    frames = Frames(snap.origin)
    return frames.world_to_ned(
        speed * math.cos(pose.heading_rad), speed * math.sin(pose.heading_rad)
    )


def _local_position_ned(snap: Snapshot, link: LinkStatus) -> Any:
    pose = snap.status.pose
    north, east = Frames(snap.origin).world_to_ned(pose.x_m, pose.y_m)
    v_north, v_east = _velocity_ned(snap)
    return mavlink.MAVLink_local_position_ned_message(
        link.time_boot_ms, north, east, 0.0, v_north, v_east, 0.0
    )


def degrees_e7(value_deg: float) -> int:
    """Degrees -> MAVLink's int32 degrees * 1e7 (rounded to the nearest)."""
    return round(value_deg * 1e7)


def _global_position_int(snap: Snapshot, link: LinkStatus) -> Any:
    origin = snap.origin
    if origin is None:
        return None
    pose = snap.status.pose
    lat, lon = Frames(origin).world_to_global(pose.x_m, pose.y_m)
    v_north, v_east = _velocity_ned(snap)
    bearing = Frames(origin).heading_to_bearing_deg(pose.heading_rad)
    return mavlink.MAVLink_global_position_int_message(
        link.time_boot_ms,
        degrees_e7(lat),
        degrees_e7(lon),
        round(origin.alt_m * 1e3),
        0,  # on the ground, at home's height
        round(v_north * 100),
        round(v_east * 100),
        0,
        round(bearing * 100) % 36000,
    )


def _vfr_hud(snap: Snapshot, _link: LinkStatus) -> Any:
    bearing = Frames(snap.origin).heading_to_bearing_deg(snap.status.pose.heading_rad)
    alt = snap.origin.alt_m if snap.origin is not None else 0.0
    return mavlink.MAVLink_vfr_hud_message(
        0.0, abs(snap.status.speed_m_s), round(bearing) % 360, 0, alt, 0.0
    )


def _home_position(snap: Snapshot, _link: LinkStatus) -> Any:
    origin = snap.origin
    if origin is None:
        return None
    home = snap.home
    frames = Frames(origin)
    lat, lon = frames.world_to_global(home.x_m, home.y_m)
    north, east = frames.world_to_ned(home.x_m, home.y_m)
    return mavlink.MAVLink_home_position_message(
        degrees_e7(lat),
        degrees_e7(lon),
        round(origin.alt_m * 1e3),
        north,
        east,
        0.0,
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        0,
    )


def _gps_global_origin(snap: Snapshot, _link: LinkStatus) -> Any:
    origin = snap.origin
    if origin is None:
        return None
    return mavlink.MAVLink_gps_global_origin_message(
        degrees_e7(origin.lat_deg), degrees_e7(origin.lon_deg), round(origin.alt_m * 1e3), 0
    )


def _nav_controller_output(snap: Snapshot, _link: LinkStatus) -> Any:
    # The pilot steers no trajectory: desired heading and target bearing are the heading.
    bearing = round(Frames(snap.origin).heading_to_bearing_deg(snap.status.pose.heading_rad)) % 360
    distance = snap.status.distance_to_goal_m
    return mavlink.MAVLink_nav_controller_output_message(
        0.0,
        0.0,
        bearing,
        bearing,
        0 if distance is None else min(65535, max(0, round(distance))),
        0.0,
        0.0,
        0.0,
    )


def mission_current(snap: Snapshot, link: LinkStatus) -> Any:
    total = link.mission_count if link.mission_count else 65535
    state = snap.mission_state if link.mission_count else MissionState.NO_MISSION
    mission_mode = 1 if snap.status.mode is Mode.AUTO else 2
    return mavlink.MAVLink_mission_current_message(
        snap.status.mission_index or 0, total, int(state), mission_mode
    )


_BUILDERS: dict[int, Callable[[Snapshot, LinkStatus], Any]] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: _sys_status,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: _battery_status,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: _extended_sys_state,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: _attitude,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _local_position_ned,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _global_position_int,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: _vfr_hud,
    mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: _nav_controller_output,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
    standard_modes.MSG_ID_CURRENT_MODE: lambda snap, _link: standard_modes.current_mode(
        snap.status.mode
    ),
    standard_modes.MSG_ID_AVAILABLE_MODES_MONITOR: lambda _snap, _link: (
        standard_modes.available_modes_monitor()
    ),
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: _home_position,
    mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: _gps_global_origin,
}
