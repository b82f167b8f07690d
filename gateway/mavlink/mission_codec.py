"""Mission items on the wire <-> planner commands (pure: no I/O, no state).

A ``WireItem`` is one mission item as a ground station sent it, kept in MISSION_ITEM_INT
form (x, y as integers) so a download returns exactly what was uploaded. In the local
frames x and y are metres * 1e4 (the MAVLink definition of MISSION_ITEM_INT); a float
MISSION_ITEM is converted with that scale.

Accepted items (``docs/mavlink.md`` is the operator's copy of this list):

- MAV_CMD_NAV_WAYPOINT (16) in LOCAL_NED or LOCAL_ENU -> MOVE_TO: p1 hold time, must be
  0 (continuous driving); p2 acceptance radius m (0: the pilot's); x, y the waypoint.
- MAV_CMD_USER_1 (31010) in MISSION, LOCAL_NED or LOCAL_ENU -> FOLLOW: p1 bearing in
  degrees clockwise from north; p2 distance m > 0.
- MAV_CMD_USER_2 (31011) in LOCAL_NED or LOCAL_ENU -> BORDER: p1 landmark id; p2 side
  -1 landmark on the left, +1 on the right; p3 clearance m (0: the pilot's); x, y the
  landmark.
- MAV_CMD_USER_3 (31012) in LOCAL_NED or LOCAL_ENU -> REACH: p1 landmark id; p2 stop
  distance m (0: the pilot's); x, y the landmark.
- MAV_CMD_USER_4 (31013) in MISSION, LOCAL_NED or LOCAL_ENU -> CLIMB: p1 bearing up the
  slope, degrees clockwise from north; p2 distance m > 0; p3 max slope deg (0: the
  pilot's).

Params not listed are ignored; z is ignored (the rover is on the ground).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink.frames import (
    bearing_deg_to_heading,
    enu_to_world,
    heading_to_bearing_deg,
    ned_to_world,
    world_to_ned,
)
from gateway.mavlink.model import (
    Border,
    BorderSide,
    Climb,
    Follow,
    MoveTo,
    PlannerCommand,
    Reach,
)

LOCAL_SCALE = 1e4
"""MISSION_ITEM_INT x, y in the local frames: metres * 1e4."""

CMD_FOLLOW = mavlink.MAV_CMD_USER_1
CMD_BORDER = mavlink.MAV_CMD_USER_2
CMD_REACH = mavlink.MAV_CMD_USER_3
CMD_CLIMB = mavlink.MAV_CMD_USER_4

LOCAL_FRAMES = (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_ENU)
_NO_POSITION_FRAMES = (mavlink.MAV_FRAME_MISSION, *LOCAL_FRAMES)
FRAMES_BY_COMMAND: dict[int, tuple[int, ...]] = {
    mavlink.MAV_CMD_NAV_WAYPOINT: LOCAL_FRAMES,
    CMD_FOLLOW: _NO_POSITION_FRAMES,
    CMD_BORDER: LOCAL_FRAMES,
    CMD_REACH: LOCAL_FRAMES,
    CMD_CLIMB: _NO_POSITION_FRAMES,
}
_MAX_LANDMARK_ID = 2**24  # exactly representable in a float32 param


class MissionItemError(ValueError):
    """An item the rover cannot accept; ``code`` is the MAV_MISSION_RESULT to send."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True, slots=True)
class WireItem:
    """One mission item as uploaded (MISSION_ITEM_INT field meanings)."""

    frame: int
    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    autocontinue: int = 1

    @staticmethod
    def from_message(msg: Any) -> WireItem:
        """From a decoded MISSION_ITEM_INT or MISSION_ITEM (float x, y).

        Raises ``MissionItemError`` when a float x or y is not finite or overflows.
        """
        if msg.get_type() == "MISSION_ITEM_INT":
            x, y = int(msg.x), int(msg.y)
        else:
            scale = LOCAL_SCALE if msg.frame in LOCAL_FRAMES else 1.0
            x = _scaled(msg.x, scale, mavlink.MAV_MISSION_INVALID_PARAM5_X, "x")
            y = _scaled(msg.y, scale, mavlink.MAV_MISSION_INVALID_PARAM6_Y, "y")
        return WireItem(
            frame=int(msg.frame),
            command=int(msg.command),
            param1=float(msg.param1),
            param2=float(msg.param2),
            param3=float(msg.param3),
            param4=float(msg.param4),
            x=x,
            y=y,
            z=float(msg.z),
            autocontinue=int(msg.autocontinue),
        )

    def float_xy(self) -> tuple[float, float]:
        """x, y as a MISSION_ITEM carries them (metres in the local frames)."""
        scale = LOCAL_SCALE if self.frame in LOCAL_FRAMES else 1.0
        return self.x / scale, self.y / scale


def _scaled(value: float, scale: float, code: int, name: str) -> int:
    if not math.isfinite(value) or abs(value * scale) >= 2**31:
        raise MissionItemError(code, f"{name}={value} is not a finite int32 after scaling")
    return round(value * scale)


def decode(item: WireItem, *, max_distance_m: float) -> PlannerCommand:
    """The planner command an item stands for, or ``MissionItemError``.

    ``max_distance_m`` bounds every position (|x|, |y| in metres): it catches an item
    scaled as latitude * 1e7 instead of metres * 1e4, which would otherwise send the
    rover a thousand times further than meant.
    """
    frames = FRAMES_BY_COMMAND.get(item.command)
    if frames is None:
        raise MissionItemError(
            mavlink.MAV_MISSION_UNSUPPORTED, f"command {item.command} is not supported"
        )
    if item.frame not in frames:
        raise MissionItemError(
            mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
            f"frame {item.frame} is not supported for command {item.command}"
            f" (use {' or '.join(str(f) for f in frames)})",
        )
    _check_finite(item)
    if item.command == mavlink.MAV_CMD_NAV_WAYPOINT:
        if item.param1 != 0.0:
            raise MissionItemError(
                mavlink.MAV_MISSION_INVALID_PARAM1, "waypoint hold time must be 0 (no stops)"
            )
        x_m, y_m = _position(item, max_distance_m)
        radius = _optional_positive(item.param2, mavlink.MAV_MISSION_INVALID_PARAM2, "radius")
        return MoveTo(x_m, y_m, acceptance_radius_m=radius)
    if item.command == CMD_FOLLOW:
        return Follow(bearing_deg_to_heading(item.param1), _distance(item, max_distance_m))
    if item.command == CMD_CLIMB:
        max_slope = None
        if item.param3 != 0.0:
            if not 0.0 < item.param3 < 90.0:
                raise MissionItemError(
                    mavlink.MAV_MISSION_INVALID_PARAM3, "max slope must be in (0, 90) deg"
                )
            max_slope = math.radians(item.param3)
        return Climb(
            bearing_deg_to_heading(item.param1), _distance(item, max_distance_m), max_slope
        )
    landmark = _landmark_id(item.param1)
    x_m, y_m = _position(item, max_distance_m)
    if item.command == CMD_REACH:
        stop = _optional_positive(item.param2, mavlink.MAV_MISSION_INVALID_PARAM2, "stop distance")
        return Reach(landmark, x_m, y_m, stop_distance_m=stop)
    if item.param2 not in (-1.0, 1.0):
        raise MissionItemError(
            mavlink.MAV_MISSION_INVALID_PARAM2, "border side must be -1 (left) or +1 (right)"
        )
    clearance = _optional_positive(item.param3, mavlink.MAV_MISSION_INVALID_PARAM3, "clearance")
    return Border(landmark, x_m, y_m, BorderSide(int(item.param2)), clearance_m=clearance)


def encode(command: PlannerCommand, *, frame: int = mavlink.MAV_FRAME_LOCAL_NED) -> WireItem:
    """The wire item for a planner command (the inverse of ``decode``), in ``frame``
    (LOCAL_NED by default; MISSION is used for FOLLOW and CLIMB only if asked)."""
    x, y = 0, 0
    if isinstance(command, MoveTo | Border | Reach):
        x, y = _wire_position(command.x_m, command.y_m, frame)
    match command:
        case MoveTo():
            params = (0.0, command.acceptance_radius_m or 0.0, 0.0, 0.0)
            cmd = mavlink.MAV_CMD_NAV_WAYPOINT
        case Follow():
            params = (heading_to_bearing_deg(command.heading_rad), command.distance_m, 0.0, 0.0)
            cmd = CMD_FOLLOW
        case Climb():
            slope = math.degrees(command.max_slope_rad) if command.max_slope_rad else 0.0
            params = (heading_to_bearing_deg(command.heading_rad), command.distance_m, slope, 0.0)
            cmd = CMD_CLIMB
        case Reach():
            params = (float(command.landmark_id), command.stop_distance_m or 0.0, 0.0, 0.0)
            cmd = CMD_REACH
        case Border():
            side, clearance = float(command.side), command.clearance_m or 0.0
            params = (float(command.landmark_id), side, clearance, 0.0)
            cmd = CMD_BORDER
    return WireItem(frame, cmd, *params, x=x, y=y, z=0.0)


def _wire_position(x_m: float, y_m: float, frame: int) -> tuple[int, int]:
    north, east = world_to_ned(x_m, y_m)
    if frame == mavlink.MAV_FRAME_LOCAL_ENU:
        return round(east * LOCAL_SCALE), round(north * LOCAL_SCALE)
    return round(north * LOCAL_SCALE), round(east * LOCAL_SCALE)


def _check_finite(item: WireItem) -> None:
    codes = (
        mavlink.MAV_MISSION_INVALID_PARAM1,
        mavlink.MAV_MISSION_INVALID_PARAM2,
        mavlink.MAV_MISSION_INVALID_PARAM3,
        mavlink.MAV_MISSION_INVALID_PARAM4,
    )
    for index, (value, code) in enumerate(
        zip((item.param1, item.param2, item.param3, item.param4), codes, strict=True), start=1
    ):
        if not math.isfinite(value):
            raise MissionItemError(code, f"param{index} is not finite")


def _position(item: WireItem, max_distance_m: float) -> tuple[float, float]:
    a, b = item.float_xy()
    x_m, y_m = (
        enu_to_world(a, b) if item.frame == mavlink.MAV_FRAME_LOCAL_ENU else ned_to_world(a, b)
    )
    for value, wire, code, name in (
        (x_m, a, mavlink.MAV_MISSION_INVALID_PARAM5_X, "x"),
        (y_m, b, mavlink.MAV_MISSION_INVALID_PARAM6_Y, "y"),
    ):
        if abs(value) > max_distance_m:
            raise MissionItemError(
                code,
                f"{name}={wire:g} m is beyond {max_distance_m:g} m"
                " (MISSION_ITEM_INT local x, y are metres*1e4)",
            )
    return x_m, y_m


def _distance(item: WireItem, max_distance_m: float) -> float:
    if not 0.0 < item.param2 <= max_distance_m:
        raise MissionItemError(
            mavlink.MAV_MISSION_INVALID_PARAM2, f"distance must be in (0, {max_distance_m:g}] m"
        )
    return item.param2


def _optional_positive(value: float, code: int, name: str) -> float | None:
    if value < 0.0:
        raise MissionItemError(code, f"{name} must be >= 0 m (0: pilot default)")
    return value or None


def _landmark_id(value: float) -> int:
    if not (float(value).is_integer() and 0 <= value < _MAX_LANDMARK_ID):
        raise MissionItemError(
            mavlink.MAV_MISSION_INVALID_PARAM1, "landmark id must be an integer >= 0"
        )
    return int(value)
