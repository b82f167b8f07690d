"""Mission items on the wire <-> the pilot's planner commands (pure: no I/O, no state).

A ``WireItem`` is one mission item as a ground station sent it, kept in MISSION_ITEM_INT
form (x, y as integers) so a download returns exactly what was uploaded. In the local
frames x and y are metres * 1e4 (the MAVLink definition of MISSION_ITEM_INT); a float
MISSION_ITEM is converted with that scale. Items decode into the specs of
``pilot.commands`` (world frame), with ``seq`` set to the item's number.

Accepted items (``docs/mavlink.md`` is the operator's copy of this list). A param given
as NaN takes the pilot's default; so does 0 for a param that must be > 0.

- MAV_CMD_NAV_WAYPOINT (16), LOCAL_NED or LOCAL_ENU -> MOVE_TO: p1 hold time, must be 0
  (continuous driving); p2 acceptance radius m; x, y the waypoint.
- MAV_CMD_USER_1 (31010), MISSION / LOCAL_NED / LOCAL_ENU -> FOLLOW: p1 bearing, degrees
  clockwise from north (world +x); p2 distance m > 0.
- MAV_CMD_USER_2 (31011), LOCAL_NED or LOCAL_ENU -> BORDER: p1 landmark radius m >= 0;
  p2 side +1 landmark on the left, -1 on the right; p3 clearance m; p4 sweep around the
  landmark, degrees; x, y the landmark's centre.
- MAV_CMD_USER_3 (31012), LOCAL_NED or LOCAL_ENU -> REACH: p1 landmark radius m >= 0;
  p2 stand-off from its edge m >= 0; p3 arrival tolerance m; p4 range from the landmark
  within which obstacle avoidance is off, m >= 0; x, y the landmark's centre.
- MAV_CMD_USER_4 (31013), MISSION / LOCAL_NED / LOCAL_ENU -> CLIMB: p1 bearing up the
  slope, degrees clockwise from north; p2 distance m > 0; p3 speed as a fraction of
  cruise, (0, 1]; p4 pitch that detects the slope, degrees.

z is ignored (the rover is on the ground); so are x, y of FOLLOW and CLIMB.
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
from pilot.commands import Border, Climb, Follow, Landmark, MoveTo, PlannerCommand, Reach
from pilot.forward import Side

LOCAL_SCALE = 1e4
"""MISSION_ITEM_INT x, y in the local frames: metres * 1e4."""

CMD_FOLLOW: int = mavlink.MAV_CMD_USER_1
CMD_BORDER: int = mavlink.MAV_CMD_USER_2
CMD_REACH: int = mavlink.MAV_CMD_USER_3
CMD_CLIMB: int = mavlink.MAV_CMD_USER_4

LOCAL_FRAMES: tuple[int, ...] = (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_ENU)
_ANY_FRAME = (mavlink.MAV_FRAME_MISSION, *LOCAL_FRAMES)
FRAMES_BY_COMMAND: dict[int, tuple[int, ...]] = {
    mavlink.MAV_CMD_NAV_WAYPOINT: LOCAL_FRAMES,
    CMD_FOLLOW: _ANY_FRAME,
    CMD_BORDER: LOCAL_FRAMES,
    CMD_REACH: LOCAL_FRAMES,
    CMD_CLIMB: _ANY_FRAME,
}
_PARAM_CODES = (
    mavlink.MAV_MISSION_INVALID_PARAM1,
    mavlink.MAV_MISSION_INVALID_PARAM2,
    mavlink.MAV_MISSION_INVALID_PARAM3,
    mavlink.MAV_MISSION_INVALID_PARAM4,
)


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

    @property
    def params(self) -> tuple[float, float, float, float]:
        return self.param1, self.param2, self.param3, self.param4

    def float_xy(self) -> tuple[float, float]:
        """x, y as a MISSION_ITEM carries them (metres in the local frames)."""
        scale = LOCAL_SCALE if self.frame in LOCAL_FRAMES else 1.0
        return self.x / scale, self.y / scale


def _scaled(value: float, scale: float, code: int, name: str) -> int:
    if not math.isfinite(value) or abs(value * scale) >= 2**31:
        raise MissionItemError(code, f"{name}={value} is not a finite int32 after scaling")
    return round(value * scale)


def decode(item: WireItem, *, seq: int, max_distance_m: float) -> PlannerCommand:
    """The planner command item ``seq`` stands for, or ``MissionItemError``.

    ``max_distance_m`` bounds every position and distance (metres): it catches an item
    scaled as latitude * 1e7 instead of metres * 1e4 (which would send the rover a
    thousand times further than meant) when that lands beyond the bound.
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
    p = _Params(item)
    try:
        return _decode(item, p, seq, max_distance_m)
    except MissionItemError:
        raise
    except ValueError as exc:  # a spec refusing the combination of values
        raise MissionItemError(mavlink.MAV_MISSION_INVALID, str(exc)) from exc


def _decode(item: WireItem, p: _Params, seq: int, max_distance_m: float) -> PlannerCommand:
    if item.command == mavlink.MAV_CMD_NAV_WAYPOINT:
        if p.value(0) != 0.0:
            raise MissionItemError(
                mavlink.MAV_MISSION_INVALID_PARAM1, "waypoint hold time must be 0 (no stops)"
            )
        x_m, y_m = _position(item, max_distance_m)
        return MoveTo(x_m, y_m, seq=seq, **p.optional(1, "tolerance_m", positive=True))
    if item.command == CMD_FOLLOW:
        return Follow(p.bearing(0), p.distance(1, max_distance_m), seq=seq)
    if item.command == CMD_CLIMB:
        options = p.optional(2, "speed_fraction", positive=True)
        if options.get("speed_fraction", 1.0) > 1.0:
            raise MissionItemError(_PARAM_CODES[2], "speed fraction must be in (0, 1]")
        options |= p.optional(3, "slope_detect_rad", positive=True, degrees=True)
        return Climb(p.bearing(0), p.distance(1, max_distance_m), seq=seq, **options)
    x_m, y_m = _position(item, max_distance_m)
    landmark = Landmark(x_m, y_m, p.at_least_zero(0, "landmark radius"))
    if item.command == CMD_REACH:
        options = p.optional(1, "standoff_m", positive=False)
        options |= p.optional(2, "tolerance_m", positive=True)
        options |= p.optional(3, "no_avoid_range_m", positive=False)
        return Reach(landmark, seq=seq, **options)
    options = p.optional(2, "clearance_m", positive=True)
    options |= p.optional(3, "sweep_rad", positive=True, degrees=True)
    side = p.value(1)
    if not math.isnan(side):
        if side not in (1.0, -1.0):
            raise MissionItemError(_PARAM_CODES[1], "border side must be +1 (left) or -1 (right)")
        options["side"] = Side.LEFT if side == 1.0 else Side.RIGHT
    return Border(landmark, seq=seq, **options)


class _Params:
    """Reads p1..p4 of an item with the NaN-means-default rule; errors name the param."""

    def __init__(self, item: WireItem) -> None:
        self._values = item.params

    def value(self, index: int) -> float:
        value = self._values[index]
        if math.isinf(value):
            raise MissionItemError(_PARAM_CODES[index], f"param{index + 1} is infinite")
        return value

    def required(self, index: int, name: str) -> float:
        value = self.value(index)
        if math.isnan(value):
            raise MissionItemError(_PARAM_CODES[index], f"param{index + 1} ({name}) is needed")
        return value

    def bearing(self, index: int) -> float:
        return bearing_deg_to_heading(self.required(index, "bearing"))

    def distance(self, index: int, max_distance_m: float) -> float:
        value = self.required(index, "distance")
        if not 0.0 < value <= max_distance_m:
            raise MissionItemError(
                _PARAM_CODES[index], f"distance must be in (0, {max_distance_m:g}] m"
            )
        return value

    def at_least_zero(self, index: int, name: str) -> float:
        value = self.value(index)
        if math.isnan(value):
            return 0.0
        if value < 0.0:
            raise MissionItemError(_PARAM_CODES[index], f"{name} must be >= 0")
        return value

    def optional(
        self, index: int, field: str, *, positive: bool, degrees: bool = False
    ) -> dict[str, Any]:
        """``{field: value}``, or ``{}`` for the pilot's default (NaN; 0 if positive)."""
        value = self.value(index)
        if math.isnan(value) or (positive and value == 0.0):
            return {}
        if value < 0.0:
            raise MissionItemError(
                _PARAM_CODES[index], f"param{index + 1} ({field}) must not be negative"
            )
        return {field: math.radians(value) if degrees else value}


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


def encode(command: PlannerCommand, *, frame: int = mavlink.MAV_FRAME_LOCAL_NED) -> WireItem:
    """The wire item for a planner command, all params explicit (``decode`` inverts it,
    except a landmark's name, which has no field). ``frame`` LOCAL_NED or LOCAL_ENU."""
    x = y = 0
    params: tuple[float, float, float, float]
    match command:
        case MoveTo():
            x, y = _wire_position(command.x_m, command.y_m, frame)
            params = (0.0, command.tolerance_m, 0.0, 0.0)
            cmd = mavlink.MAV_CMD_NAV_WAYPOINT
        case Follow():
            params = (heading_to_bearing_deg(command.heading_rad), command.distance_m, 0.0, 0.0)
            cmd = CMD_FOLLOW
        case Climb():
            bearing = heading_to_bearing_deg(command.heading_rad)
            slope = math.degrees(command.slope_detect_rad)
            params = (bearing, command.distance_m, command.speed_fraction, slope)
            cmd = CMD_CLIMB
        case Reach():
            mark = command.landmark
            x, y = _wire_position(mark.x_m, mark.y_m, frame)
            params = (
                mark.radius_m,
                command.standoff_m,
                command.tolerance_m,
                command.no_avoid_range_m,
            )
            cmd = CMD_REACH
        case Border():
            mark = command.landmark
            x, y = _wire_position(mark.x_m, mark.y_m, frame)
            side = 1.0 if command.side is Side.LEFT else -1.0
            sweep = math.degrees(command.sweep_rad)
            params = (mark.radius_m, side, command.clearance_m, sweep)
            cmd = CMD_BORDER
    return WireItem(frame, cmd, *params, x=x, y=y, z=0.0)


def _wire_position(x_m: float, y_m: float, frame: int) -> tuple[int, int]:
    north, east = world_to_ned(x_m, y_m)
    if frame == mavlink.MAV_FRAME_LOCAL_ENU:
        return round(east * LOCAL_SCALE), round(north * LOCAL_SCALE)
    return round(north * LOCAL_SCALE), round(east * LOCAL_SCALE)
