"""COMMAND_LONG / COMMAND_INT, SET_MODE, SET_POSITION_TARGET_LOCAL_NED, MISSION_SET_CURRENT.

Every COMMAND_* is answered with one COMMAND_ACK (params p1..p7):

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
- anything else: UNSUPPORTED.

The model's refusals become TEMPORARILY_REJECTED / DENIED / FAILED as it says, with its
reason as a STATUSTEXT. Arming happens only through COMPONENT_ARM_DISARM: the armed bit
of a DO_SET_MODE / SET_MODE base mode is ignored.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import events as mavlink_events
from gateway.mavlink.frames import ned_to_world
from gateway.mavlink.model import Outcome, Result, VehicleModel
from gateway.mavlink.outbox import Outbox
from gateway.mavlink.streams import MODE_BY_CUSTOM, StreamSchedule
from gateway.mavlink.transport import Peer
from pilot.outputs import Mode

READ_ONLY_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
        mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
        mavlink.MAV_CMD_REQUEST_MESSAGE,
        mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
        mavlink.MAV_CMD_GET_HOME_POSITION,  # MAVProxy asks; answered UNSUPPORTED
    }
)
"""Commands that cannot move the rover; every other command needs a good signature."""

CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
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
            result = self._command(int(msg.command), (*params, *extra), peer)
            if result is not None:
                self.ack(peer, int(msg.command), result)
        elif kind == "SET_MODE":
            self._mode(int(msg.base_mode), int(msg.custom_mode))
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._guided(msg)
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
            return self._request_message(p[0], peer)
        if command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.ack(peer, command, _ACCEPTED)
            self._out.reply(autopilot_version(), peer)
            return None
        return _UNSUPPORTED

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
        result = self._apply(f"mode {mode.value}", self._model.set_mode(mode))
        if result == Result.ACCEPTED:
            self._send_now(mavlink.MAVLINK_MSG_ID_HEARTBEAT, None)
        return result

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

    def _request_message(self, msg_id: float, peer: Peer) -> int | None:
        if not math.isfinite(msg_id):
            return _DENIED
        if int(msg_id) == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.ack(peer, mavlink.MAV_CMD_REQUEST_MESSAGE, _ACCEPTED)
            self._out.reply(autopilot_version(), peer)
            return None
        if not self._schedule.is_stream(int(msg_id)):
            return _DENIED
        self.ack(peer, mavlink.MAV_CMD_REQUEST_MESSAGE, _ACCEPTED)
        self._send_now(int(msg_id), peer)
        return None

    def _guided(self, msg: Any) -> None:
        refuse = None
        x_m, y_m = ned_to_world(float(msg.x), float(msg.y))
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            refuse = f"frame {msg.coordinate_frame} (use MAV_FRAME_LOCAL_NED)"
        elif msg.type_mask & _POSITION_IGNORED:
            refuse = "the target must give x and y (type_mask)"
        elif not all(math.isfinite(v) and abs(v) <= self._max_distance_m for v in (x_m, y_m)):
            refuse = f"x, y must be finite and within {self._max_distance_m:g} m"
        elif self._model.snapshot().status.mode is not Mode.GUIDED:
            refuse = "not in GUIDED"
        if refuse is not None:
            self._out.note(mavlink_events.COMMAND_REFUSED, f"guided target refused: {refuse}")
            return
        self._apply("guided target", self._model.set_guided_target(x_m, y_m))


def autopilot_version() -> Any:
    return mavlink.MAVLink_autopilot_version_message(
        CAPABILITIES, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0
    )
