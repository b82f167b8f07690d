"""COMMAND_LONG / COMMAND_INT, SET_MODE, SET_POSITION_TARGET_*, SET_GPS_GLOBAL_ORIGIN,
MISSION_SET_CURRENT.

Every COMMAND_* is answered with one COMMAND_ACK (params p1..p7; in COMMAND_INT x, y are
degrees * 1e7 in a global frame, as MAVLink defines them, and p5, p6 of COMMAND_LONG
degrees); a refusal also says why in a STATUSTEXT:

- COMPONENT_ARM_DISARM (400): p1 1 arm, 0 disarm; the model's result; DENIED for other p1.
- DO_SET_MODE (176): p1 base mode with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, p2 custom mode
  4 HOLD, 10 AUTO, 15 GUIDED; DENIED for anything else.
- MISSION_START (300): p1 first item, p2 last item (0 or the last); FAILED without a
  mission, DENIED for a bad range.
- DO_CHANGE_SPEED (178): p1 speed type 0 or 1, p2 speed m/s > 0 (-1 no change, -2 the
  default); DENIED for other values.
- DO_SET_MISSION_CURRENT (224): p1 item; DENIED out of range.
- SET_MESSAGE_INTERVAL (511): p1 message id, p2 interval µs (-1 off, 0 default); DENIED
  for a message that is not streamed or an interval below the minimum.
- GET_MESSAGE_INTERVAL (510): p1 message id; MESSAGE_INTERVAL follows the ACK.
- REQUEST_MESSAGE (512): p1 message id (a streamed one or AUTOPILOT_VERSION); the message
  follows the ACK; DENIED otherwise.
- REQUEST_AUTOPILOT_CAPABILITIES (520): AUTOPILOT_VERSION follows the ACK.
- GET_HOME_POSITION (410): HOME_POSITION follows; FAILED without a geodetic origin.
- DO_SET_HOME (179): p1 1 here, 0 at p5 latitude, p6 longitude.
- DO_REPOSITION (192): drive to p5 latitude, p6 longitude in GUIDED; p1 speed m/s (-1:
  unchanged); p2 MAV_DO_REPOSITION_FLAGS_CHANGE_MODE switches to GUIDED first.
- DO_SET_STANDARD_MODE (262): p1 a standard mode (``standard_modes``).
- EXTERNAL_POSITION_ESTIMATE (43003): the rover is at p5 latitude, p6 longitude (ends
  the hold after a restart; the heading is kept).
- USER_5 (31014), MORCA's restart hold: p1 1 accepts the restored pose as it is; p1 2
  says the rover is at p5 north, p6 east (m, LOCAL_NED) facing p4 (degrees, NaN: keep).
- anything else: UNSUPPORTED.

The model's refusals become TEMPORARILY_REJECTED / DENIED / FAILED as it says, with its
reason as a STATUSTEXT. Arming happens only through COMPONENT_ARM_DISARM: the armed bit
of a DO_SET_MODE / SET_MODE base mode is ignored.

Guided targets (no ACK in the protocol: a refusal is a STATUSTEXT):
SET_POSITION_TARGET_LOCAL_NED in LOCAL_NED (from the origin), LOCAL_OFFSET_NED (north,
east from the rover), BODY_NED and BODY_OFFSET_NED (forward, right from the rover, as
ArduPilot reads them); SET_POSITION_TARGET_GLOBAL_INT in a global frame. x and y must
be given (type_mask); velocity, acceleration and yaw are ignored. SET_GPS_GLOBAL_ORIGIN
moves the world frame's geodetic origin (the heading of the frame is kept).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gateway.geodesy import GeoOrigin
from gateway.mavlink import events as mavlink_events
from gateway.mavlink import standard_modes
from gateway.mavlink.frames import Frames
from gateway.mavlink.mission_codec import GLOBAL_FRAMES
from gateway.mavlink.model import Outcome, Result, VehicleModel
from gateway.mavlink.outbox import Outbox
from gateway.mavlink.streams import MODE_BY_CUSTOM, StreamSchedule
from gateway.mavlink.transport import Peer
from pilot.outputs import Mode
from pilot.types import Pose2D

READ_ONLY_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
        mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
        mavlink.MAV_CMD_REQUEST_MESSAGE,
        mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
        mavlink.MAV_CMD_GET_HOME_POSITION,
    }
)
"""Commands that cannot move the rover; every other command needs a good signature."""

CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
CMD_RESTART_HOLD: int = mavlink.MAV_CMD_USER_5
"""MORCA's command ending the hold after a restart (see the module docstring)."""
CMD_DO_SET_STANDARD_MODE = 262
"""MAV_CMD_DO_SET_STANDARD_MODE (development dialect)."""
_STANDARD_TO_MODE = {number: mode for mode, number in standard_modes.STANDARD_MODE.items()}
_GUIDED_LOCAL_FRAMES = (
    mavlink.MAV_FRAME_LOCAL_NED,
    mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
    mavlink.MAV_FRAME_BODY_NED,
    mavlink.MAV_FRAME_BODY_OFFSET_NED,
)
_ACCEPTED: int = mavlink.MAV_RESULT_ACCEPTED
_DENIED: int = mavlink.MAV_RESULT_DENIED
_FAILED: int = mavlink.MAV_RESULT_FAILED
_UNSUPPORTED: int = mavlink.MAV_RESULT_UNSUPPORTED
_POSITION_IGNORED = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
)

SendNow = Callable[[int, Peer | None], bool]
"""Send streamed message ``id`` now, to one peer or (None) to all; False if not offered."""


class CommandService:
    """Dispatches commands to the model and answers them."""

    def __init__(
        self,
        model: VehicleModel,
        outbox: Outbox,
        *,
        schedule: StreamSchedule,
        mission_count: Callable[[], int],
        send_now: SendNow,
        max_distance_m: float,
    ) -> None:
        self._model = model
        self._out = outbox
        self._schedule = schedule
        self._mission_count = mission_count
        self._send_now = send_now
        self._max_distance_m = max_distance_m

    def ack(self, peer: Peer, command: int, result: int) -> None:
        self._out.reply(
            mavlink.MAVLink_command_ack_message(command, result, 0, 0, peer.system, peer.component),
            peer,
        )

    def handle(self, msg: Any, peer: Peer) -> None:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            params = (msg.param1, msg.param2, msg.param3, msg.param4)
            extra = (
                (msg.param5, msg.param6, msg.param7)
                if kind == "COMMAND_LONG"
                else (float(msg.x), float(msg.y), msg.z)
            )
            if kind == "COMMAND_INT" and msg.frame in GLOBAL_FRAMES:
                extra = (extra[0] / 1e7, extra[1] / 1e7, extra[2])  # degrees * 1e7
            result = self._command(int(msg.command), (*params, *extra), peer)
            if result is not None:
                self.ack(peer, int(msg.command), result)
        elif kind == "SET_MODE":
            self._mode(int(msg.base_mode), int(msg.custom_mode))
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._guided_local(msg)
        elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
            self._guided_global(msg)
        elif kind == "SET_GPS_GLOBAL_ORIGIN":
            self._set_origin(msg)
        elif kind == "MISSION_SET_CURRENT":
            self._set_current(float(msg.seq))

    def _command(self, command: int, p: tuple[float, ...], peer: Peer) -> int | None:
        """The MAV_RESULT for a command, or None when it already answered itself."""
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] not in (0.0, 1.0):
                return _DENIED
            return self._apply("arm" if p[0] else "disarm", self._model.arm(p[0] == 1.0))
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            return self._mode(int(p[0]) if math.isfinite(p[0]) else 0, p[1])
        if command == mavlink.MAV_CMD_MISSION_START:
            return self._mission_start(p[0], p[1])
        if command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            return self._speed(p[0], p[1])
        if command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            return self._set_current(p[0])
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            ok = math.isfinite(p[0]) and self._schedule.set_interval(int(p[0]), p[1])
            return _ACCEPTED if ok else _DENIED
        if command == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            return self._get_interval(p[0], peer)
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            return self._request_message(p[0], p[1], peer)
        if command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.ack(peer, command, _ACCEPTED)
            self._out.reply(autopilot_version(), peer)
            return None
        if command == mavlink.MAV_CMD_GET_HOME_POSITION:
            if self._model.snapshot().origin is None:
                return self._refuse("home position", "no geodetic origin", _FAILED)
            self.ack(peer, command, _ACCEPTED)
            self._send_now(mavlink.MAVLINK_MSG_ID_HOME_POSITION, peer)
            return None
        if command == mavlink.MAV_CMD_DO_SET_HOME:
            return self._set_home(p)
        if command == mavlink.MAV_CMD_DO_REPOSITION:
            return self._reposition(p)
        if command == CMD_DO_SET_STANDARD_MODE:
            mode = _STANDARD_TO_MODE.get(int(p[0])) if math.isfinite(p[0]) else None
            if mode is None or mode is Mode.GUIDED:
                return self._refuse("standard mode", f"{p[0]:g} is not one of the rover's")
            return self._switch(mode)
        if command == mavlink.MAV_CMD_EXTERNAL_POSITION_ESTIMATE:
            return self._relocalize_global(p[4], p[5])
        if command == CMD_RESTART_HOLD:
            return self._restart_hold(p)
        return _UNSUPPORTED

    def _refuse(self, what: str, reason: str, result: int = _DENIED) -> int:
        self._out.note(mavlink_events.COMMAND_REFUSED, f"{what} refused: {reason}")
        return result

    def _frames(self) -> Frames:
        return Frames(self._model.snapshot().origin)

    def _world_of(self, what: str, lat_deg: float, lon_deg: float) -> tuple[float, float] | str:
        """World (x, y) of a latitude and longitude, or why there is none."""
        if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
            return "latitude and longitude must be finite"
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
            return f"{lat_deg:g}, {lon_deg:g} are not degrees"
        try:
            x_m, y_m = self._frames().global_to_world(lat_deg, lon_deg)
        except ValueError as exc:
            return str(exc)
        if math.hypot(x_m, y_m) > self._max_distance_m:
            return f"{what} is {math.hypot(x_m, y_m):.0f} m away, beyond {self._max_distance_m:g} m"
        return x_m, y_m

    def _set_home(self, p: tuple[float, ...]) -> int:
        if p[0] == 1.0:
            pose = self._model.snapshot().status.pose
            return self._apply("set home", self._model.set_home(pose.x_m, pose.y_m))
        if p[0] != 0.0:
            return self._refuse("set home", f"p1 {p[0]:g} must be 0 or 1")
        where = self._world_of("home", p[4], p[5])
        if isinstance(where, str):
            return self._refuse("set home", where)
        return self._apply("set home", self._model.set_home(*where))

    def _switch(self, mode: Mode) -> int:
        result = self._apply(f"mode {mode.value}", self._model.set_mode(mode))
        if result == Result.ACCEPTED:
            self._send_now(mavlink.MAVLINK_MSG_ID_HEARTBEAT, None)
        return result

    def _reposition(self, p: tuple[float, ...]) -> int:
        where = self._world_of("the target", p[4], p[5])
        if isinstance(where, str):
            return self._refuse("reposition", where)
        flags = int(p[1]) if math.isfinite(p[1]) else 0
        if self._model.snapshot().status.mode is not Mode.GUIDED:
            if not flags & mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE:
                return self._refuse("reposition", "not in GUIDED (and p2 asks for no mode change)")
            result = self._switch(Mode.GUIDED)
            if result != Result.ACCEPTED:
                return result
        if math.isfinite(p[0]) and p[0] > 0.0:
            result = self._apply("reposition speed", self._model.set_speed(p[0]))
            if result != Result.ACCEPTED:
                return result
        return self._apply("reposition", self._model.set_guided_target(*where))

    def _relocalize_global(self, lat_deg: float, lon_deg: float) -> int:
        where = self._world_of("the position", lat_deg, lon_deg)
        if isinstance(where, str):
            return self._refuse("position estimate", where)
        heading = self._model.snapshot().status.pose.heading_rad
        return self._apply("position estimate", self._model.relocalize(Pose2D(*where, heading)))

    def _restart_hold(self, p: tuple[float, ...]) -> int:
        if p[0] == 1.0:
            return self._apply("confirm pose", self._model.confirm_pose())
        if p[0] != 2.0:
            return self._refuse("restart hold", f"p1 {p[0]:g}: 1 confirms, 2 re-localizes")
        if not all(math.isfinite(v) and abs(v) <= self._max_distance_m for v in p[4:6]):
            return self._refuse("re-localize", f"p5, p6 must be within {self._max_distance_m:g} m")
        frames = self._frames()
        x_m, y_m = frames.ned_to_world(p[4], p[5])
        heading = self._model.snapshot().status.pose.heading_rad
        if math.isfinite(p[3]):
            heading = frames.bearing_deg_to_heading(p[3])
        return self._apply("re-localize", self._model.relocalize(Pose2D(x_m, y_m, heading)))

    def _apply(self, what: str, outcome: Outcome) -> int:
        if not outcome.accepted:
            reason = outcome.reason or outcome.result.name
            self._out.note(mavlink_events.COMMAND_REFUSED, f"{what} refused: {reason}")
        return int(outcome.result)

    def _mode(self, base_mode: int, custom_mode: float) -> int:
        mode = MODE_BY_CUSTOM.get(int(custom_mode)) if math.isfinite(custom_mode) else None
        if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED or mode is None:
            self._out.note(
                mavlink_events.COMMAND_REFUSED,
                f"mode {custom_mode:g} refused: modes are custom 4 HOLD, 10 AUTO, 15 GUIDED",
            )
            return _DENIED
        return self._switch(mode)

    def _mission_start(self, first: float, last: float) -> int:
        count = self._mission_count()
        if count == 0:
            self._out.note(mavlink_events.COMMAND_REFUSED, "mission start: no mission")
            return _FAILED
        if not (
            math.isfinite(first)
            and first.is_integer()
            and 0 <= first < count
            and last in (0.0, float(count - 1))
        ):
            self._out.note(
                mavlink_events.COMMAND_REFUSED,
                f"mission start: items {first:g}..{last:g} not in 0..{count - 1}",
            )
            return _DENIED
        result = self._apply("mission start", self._model.start_mission(int(first)))
        if result == Result.ACCEPTED:
            self._send_now(mavlink.MAVLINK_MSG_ID_HEARTBEAT, None)
        return result

    def _speed(self, speed_type: float, speed_m_s: float) -> int:
        if speed_type not in (0.0, 1.0):
            return _DENIED
        if speed_m_s == -1.0:
            return _ACCEPTED
        if speed_m_s == -2.0:
            return self._apply("speed", self._model.set_speed(None))
        if not (math.isfinite(speed_m_s) and speed_m_s > 0.0):
            return _DENIED
        return self._apply("speed", self._model.set_speed(speed_m_s))

    def _set_current(self, seq: float) -> int:
        count = self._mission_count()
        if not (math.isfinite(seq) and seq.is_integer() and 0 <= seq < count):
            self._out.note(mavlink_events.COMMAND_REFUSED, f"set current: no mission item {seq:g}")
            result = _DENIED
        else:
            result = self._apply(f"set current {seq:g}", self._model.set_current_index(int(seq)))
        self._send_now(mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, None)
        return result

    def _get_interval(self, msg_id: float, peer: Peer) -> int | None:
        if not (math.isfinite(msg_id) and self._schedule.is_stream(int(msg_id))):
            return _DENIED
        interval = self._schedule.interval_s(int(msg_id))
        interval_us = -1 if interval is None else round(interval * 1e6)
        self.ack(peer, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, _ACCEPTED)
        self._out.reply(mavlink.MAVLink_message_interval_message(int(msg_id), interval_us), peer)
        return None

    def _request_message(self, msg_id: float, index: float, peer: Peer) -> int | None:
        if not math.isfinite(msg_id):
            return _DENIED
        if int(msg_id) == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.ack(peer, mavlink.MAV_CMD_REQUEST_MESSAGE, _ACCEPTED)
            self._out.reply(autopilot_version(), peer)
            return None
        if int(msg_id) == standard_modes.MSG_ID_AVAILABLE_MODES:
            return self._available_modes(index, peer)
        if not self._schedule.is_stream(int(msg_id)):
            return _DENIED
        self.ack(peer, mavlink.MAV_CMD_REQUEST_MESSAGE, _ACCEPTED)
        if not self._send_now(int(msg_id), peer):
            return None
        return None

    def _available_modes(self, index: float, peer: Peer) -> int | None:
        count = len(standard_modes.MODES)
        if not (math.isfinite(index) and index.is_integer() and 0 <= index <= count):
            return _DENIED
        self.ack(peer, mavlink.MAV_CMD_REQUEST_MESSAGE, _ACCEPTED)
        for i in range(1, count + 1) if index == 0 else (int(index),):
            self._out.reply(standard_modes.available_modes(i), peer)
        return None

    def _guided_local(self, msg: Any) -> None:
        frame = int(msg.coordinate_frame)
        if frame not in _GUIDED_LOCAL_FRAMES:
            self._guided_refused(
                f"frame {frame} (use LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED or BODY_OFFSET_NED)"
            )
            return
        x, y = float(msg.x), float(msg.y)
        if msg.type_mask & _POSITION_IGNORED:
            self._guided_refused("the target must give x and y (type_mask)")
            return
        if not all(math.isfinite(v) and abs(v) <= self._max_distance_m for v in (x, y)):
            self._guided_refused(f"x, y must be finite and within {self._max_distance_m:g} m")
            return
        snap = self._model.snapshot()
        frames, pose = Frames(snap.origin), snap.status.pose
        if frame == mavlink.MAV_FRAME_LOCAL_NED:
            target = frames.ned_to_world(x, y)
        elif frame == mavlink.MAV_FRAME_LOCAL_OFFSET_NED:
            target = frames.offset_to_world(pose, x, y)
        else:
            target = frames.body_to_world(pose, x, y)
        self._guided_to(target)

    def _guided_global(self, msg: Any) -> None:
        frame = int(msg.coordinate_frame)
        if frame not in GLOBAL_FRAMES:
            self._guided_refused(f"frame {frame} (use GLOBAL_INT or GLOBAL_RELATIVE_ALT_INT)")
            return
        if msg.type_mask & _POSITION_IGNORED:
            self._guided_refused("the target must give latitude and longitude (type_mask)")
            return
        where = self._world_of("the target", msg.lat_int / 1e7, msg.lon_int / 1e7)
        if isinstance(where, str):
            self._guided_refused(where)
            return
        self._guided_to(where)

    def _guided_to(self, target: tuple[float, float]) -> None:
        if self._model.snapshot().status.mode is not Mode.GUIDED:
            self._guided_refused("not in GUIDED")
            return
        self._apply("guided target", self._model.set_guided_target(*target))

    def _guided_refused(self, reason: str) -> None:
        self._out.note(mavlink_events.COMMAND_REFUSED, f"guided target refused: {reason}")

    def _set_origin(self, msg: Any) -> None:
        current = self._model.snapshot().origin
        heading = current.heading_deg if current is not None else 0.0
        try:
            origin = GeoOrigin(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1e3, heading)
        except ValueError as exc:
            self._out.note(mavlink_events.COMMAND_REFUSED, f"origin refused: {exc}")
            return
        self._apply("origin", self._model.set_origin(origin))


def autopilot_version() -> Any:
    return mavlink.MAVLink_autopilot_version_message(
        CAPABILITIES, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0
    )
