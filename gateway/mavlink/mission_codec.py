"""Mission items on the wire <-> the pilot's planner commands (pure: no I/O, no state).

A ``WireItem`` is one mission item as a ground station sent it, kept in MISSION_ITEM_INT
form (x, y as integers) so a download returns exactly what was uploaded. The scale is
the frame's, as MAVLink defines MISSION_ITEM_INT: in the global frames x, y are latitude
and longitude in degrees * 1e7, in the local frames metres * 1e4; a float MISSION_ITEM
(degrees, metres) is converted with that scale. Items decode into the specs of
``pilot.commands`` (world frame, through ``gateway.mavlink.frames.Frames``), with ``seq``
set to the item's number, or into a ``SpeedChange``.

Accepted items (``docs/mavlink.md`` is the operator's copy of this list). A param given
as NaN takes the pilot's default; so does 0 for a param that must be > 0.

- MAV_CMD_NAV_WAYPOINT (16), a global or local frame -> MOVE_TO: p1 hold time, must be
  0 (continuous driving); p2 acceptance radius m; x, y the waypoint.
- MAV_CMD_NAV_RETURN_TO_LAUNCH (20), any frame -> MOVE_TO home (with obstacle avoidance,
  as every MOVE_TO); x, y ignored.
- MAV_CMD_DO_CHANGE_SPEED (178), any frame -> ``SpeedChange``: p1 speed type 0 or 1
  (ground speed), p2 m/s > 0, -1 no change, -2 the configured default; in force from
  the next navigation item on.
- MAV_CMD_USER_1 (31010), MISSION / LOCAL_NED / LOCAL_ENU -> FOLLOW: p1 bearing, degrees
  clockwise from north (world +x); p2 distance m > 0.
- MAV_CMD_USER_2 (31011), a global or local frame -> BORDER: p1 landmark radius m >= 0;
  p2 side +1 landmark on the left, -1 on the right; p3 clearance m; p4 sweep around the
  landmark, degrees; x, y the landmark's centre.
- MAV_CMD_USER_3 (31012), a global or local frame -> REACH: p1 landmark radius m >= 0;
  p2 stand-off from its edge m >= 0; p3 arrival tolerance m; p4 range from the landmark
  within which obstacle avoidance is off, m >= 0; x, y the landmark's centre.
- MAV_CMD_USER_4 (31013), MISSION / LOCAL_NED / LOCAL_ENU -> CLIMB: p1 bearing up the
  slope, degrees clockwise from north; p2 distance m > 0; p3 speed as a fraction of
  cruise, (0, 1]; p4 pitch that detects the slope, degrees.

Global frames: MAV_FRAME_GLOBAL (0), GLOBAL_RELATIVE_ALT (3) and their _INT twins (5, 6);
they need the rover's geodetic origin. z is ignored (the rover is on the ground); so
are x, y of FOLLOW and CLIMB.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink.frames import LOCAL, Frames
from pilot.commands import Border, Climb, Follow, Landmark, MoveTo, PlannerCommand, Reach
from pilot.forward import Side

LOCAL_SCALE = 1e4
"""MISSION_ITEM_INT x, y in the local frames: metres * 1e4."""
GLOBAL_SCALE = 1e7
"""MISSION_ITEM_INT x, y in the global frames: degrees * 1e7."""

CMD_FOLLOW: int = mavlink.MAV_CMD_USER_1
CMD_BORDER: int = mavlink.MAV_CMD_USER_2
CMD_REACH: int = mavlink.MAV_CMD_USER_3
CMD_CLIMB: int = mavlink.MAV_CMD_USER_4

LOCAL_FRAMES: tuple[int, ...] = (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_ENU)
GLOBAL_FRAMES: tuple[int, ...] = (
    mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
)
_POSITION_FRAMES = (*GLOBAL_FRAMES, *LOCAL_FRAMES)
_ANY_FRAME = (mavlink.MAV_FRAME_MISSION, *_POSITION_FRAMES)
FRAMES_BY_COMMAND: dict[int, tuple[int, ...]] = {
    mavlink.MAV_CMD_NAV_WAYPOINT: _POSITION_FRAMES,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: _ANY_FRAME,
    mavlink.MAV_CMD_DO_CHANGE_SPEED: _ANY_FRAME,
    CMD_FOLLOW: _ANY_FRAME,
    CMD_BORDER: _POSITION_FRAMES,
    CMD_REACH: _POSITION_FRAMES,
    CMD_CLIMB: _ANY_FRAME,
}


def frame_scale(frame: int) -> float:
    """The factor from a MISSION_ITEM's x, y (degrees, metres) to MISSION_ITEM_INT's."""
    if frame in GLOBAL_FRAMES:
        return GLOBAL_SCALE
    return LOCAL_SCALE if frame in LOCAL_FRAMES else 1.0


@dataclass(frozen=True, slots=True)
class SpeedChange:
    """A DO_CHANGE_SPEED mission item: the cruise speed from the next navigation item on
    (m/s), or the configured default (``restore_default``); neither: no change."""

    speed_m_s: float | None
    restore_default: bool = False
    seq: int | None = None


MissionCommand = PlannerCommand | SpeedChange
"""What a mission item decodes into."""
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
            scale = frame_scale(int(msg.frame))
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
        """x, y as a MISSION_ITEM carries them (degrees or metres, by frame)."""
        scale = frame_scale(self.frame)
        return self.x / scale, self.y / scale


def _scaled(value: float, scale: float, code: int, name: str) -> int:
    if not math.isfinite(value) or abs(value * scale) >= 2**31:
        raise MissionItemError(code, f"{name}={value} is not a finite int32 after scaling")
    return round(value * scale)


def decode(
    item: WireItem,
    *,
    seq: int,
    max_distance_m: float,
    frames: Frames = LOCAL,
    home_xy: tuple[float, float] = (0.0, 0.0),
) -> MissionCommand:
    """The command item ``seq`` stands for, or ``MissionItemError``.

    ``frames`` places the global and local frames in the world; ``home_xy`` is where
    NAV_RETURN_TO_LAUNCH drives (world, m). ``max_distance_m`` bounds every position
    (from the world origin) and distance (metres): it catches an item scaled as latitude
    * 1e7 instead of metres * 1e4 (which would send the rover a thousand times further
    than meant) when that lands beyond the bound.
    """
    allowed = FRAMES_BY_COMMAND.get(item.command)
    if allowed is None:
        raise MissionItemError(
            mavlink.MAV_MISSION_UNSUPPORTED, f"command {item.command} is not supported"
        )
    if item.frame not in allowed:
        raise MissionItemError(
            mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
            f"frame {item.frame} is not supported for command {item.command}"
            f" (use {' or '.join(str(f) for f in allowed)})",
        )
    p = _Params(item)
    try:
        return _decode(
            item, p, seq=seq, max_distance_m=max_distance_m, frames=frames, home_xy=home_xy
        )
    except MissionItemError:
        raise
    except ValueError as exc:  # a spec refusing the combination of values
        raise MissionItemError(mavlink.MAV_MISSION_INVALID, str(exc)) from exc


def _decode(
    item: WireItem,
    p: _Params,
    *,
    seq: int,
    max_distance_m: float,
    frames: Frames,
    home_xy: tuple[float, float],
) -> MissionCommand:
    if item.command == mavlink.MAV_CMD_NAV_WAYPOINT:
        if p.value(0) != 0.0:
            raise MissionItemError(
                mavlink.MAV_MISSION_INVALID_PARAM1, "waypoint hold time must be 0 (no stops)"
            )
        x_m, y_m = _position(item, max_distance_m, frames)
        return MoveTo(x_m, y_m, seq=seq, **p.optional(1, "tolerance_m", positive=True))
    if item.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return MoveTo(*home_xy, seq=seq)
    if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
        speed = change_speed(p.value(0), p.value(1))
        return SpeedChange(
            None if speed is None or speed < 0 else speed, restore_default=speed is None, seq=seq
        )
    if item.command == CMD_FOLLOW:
        return Follow(p.bearing(0, frames), p.distance(1, max_distance_m), seq=seq)
    if item.command == CMD_CLIMB:
        options = p.optional(2, "speed_fraction", positive=True)
        if options.get("speed_fraction", 1.0) > 1.0:
            raise MissionItemError(_PARAM_CODES[2], "speed fraction must be in (0, 1]")
        options |= p.optional(3, "slope_detect_rad", positive=True, degrees=True)
        return Climb(p.bearing(0, frames), p.distance(1, max_distance_m), seq=seq, **options)
    x_m, y_m = _position(item, max_distance_m, frames)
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

    def bearing(self, index: int, frames: Frames) -> float:
        return frames.bearing_deg_to_heading(self.required(index, "bearing"))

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


def change_speed(speed_type: float, speed_m_s: float) -> float | None:
    """DO_CHANGE_SPEED's p1, p2 -> the speed to set, -1.0 (no change) or None (the
    default), or ``MissionItemError``."""
    if speed_type not in (0.0, 1.0):
        raise MissionItemError(
            mavlink.MAV_MISSION_INVALID_PARAM1, "speed type must be 0 or 1 (ground speed)"
        )
    if speed_m_s == -1.0:
        return -1.0
    if speed_m_s == -2.0:
        return None
    if not (math.isfinite(speed_m_s) and speed_m_s > 0.0):
        raise MissionItemError(
            mavlink.MAV_MISSION_INVALID_PARAM2, f"speed {speed_m_s:g} m/s must be > 0 (or -2)"
        )
    return speed_m_s


def _position(item: WireItem, max_distance_m: float, frames: Frames) -> tuple[float, float]:
    a, b = item.float_xy()
    if item.frame in GLOBAL_FRAMES:
        if not (-90.0 <= a <= 90.0 and -180.0 <= b <= 180.0):
            raise MissionItemError(
                mavlink.MAV_MISSION_INVALID_PARAM5_X,
                f"latitude {a:g}, longitude {b:g} are not degrees (* 1e7 in MISSION_ITEM_INT)",
            )
        try:
            x_m, y_m = frames.global_to_world(a, b)
        except ValueError as exc:
            raise MissionItemError(mavlink.MAV_MISSION_UNSUPPORTED_FRAME, str(exc)) from exc
        distance_m = math.hypot(x_m, y_m)
        if distance_m > max_distance_m:
            raise MissionItemError(
                mavlink.MAV_MISSION_INVALID_PARAM5_X,
                f"{a:.7f}, {b:.7f} is {distance_m:.0f} m from the origin, beyond "
                f"{max_distance_m:g} m",
            )
        return x_m, y_m
    if item.frame == mavlink.MAV_FRAME_LOCAL_ENU:
        x_m, y_m = frames.enu_to_world(a, b)
    else:
        x_m, y_m = frames.ned_to_world(a, b)
    for value, wire, code, name in (
        (a, a, mavlink.MAV_MISSION_INVALID_PARAM5_X, "x"),
        (b, b, mavlink.MAV_MISSION_INVALID_PARAM6_Y, "y"),
    ):
        if abs(value) > max_distance_m:
            raise MissionItemError(
                code,
                f"{name}={wire:g} m is beyond {max_distance_m:g} m"
                " (MISSION_ITEM_INT local x, y are metres*1e4)",
            )
    return x_m, y_m


def encode(
    command: MissionCommand,
    *,
    frame: int = mavlink.MAV_FRAME_LOCAL_NED,
    frames: Frames = LOCAL,
) -> WireItem:
    """The wire item for a command, all params explicit (``decode`` inverts it, except a
    landmark's name, which has no field). ``frame`` LOCAL_NED, LOCAL_ENU or a global one."""
    x = y = 0
    params: tuple[float, float, float, float]
    match command:
        case SpeedChange():
            speed = -2.0 if command.restore_default else command.speed_m_s or -1.0
            params = (1.0, speed, -1.0, 0.0)
            return WireItem(
                mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_CHANGE_SPEED, *params, x=0, y=0, z=0.0
            )
        case MoveTo():
            x, y = _wire_position(command.x_m, command.y_m, frame, frames)
            params = (0.0, command.tolerance_m, 0.0, 0.0)
            cmd = mavlink.MAV_CMD_NAV_WAYPOINT
        case Follow():
            bearing = frames.heading_to_bearing_deg(command.heading_rad)
            params = (bearing, command.distance_m, 0.0, 0.0)
            cmd = CMD_FOLLOW
        case Climb():
            bearing = frames.heading_to_bearing_deg(command.heading_rad)
            slope = math.degrees(command.slope_detect_rad)
            params = (bearing, command.distance_m, command.speed_fraction, slope)
            cmd = CMD_CLIMB
        case Reach():
            mark = command.landmark
            x, y = _wire_position(mark.x_m, mark.y_m, frame, frames)
            params = (
                mark.radius_m,
                command.standoff_m,
                command.tolerance_m,
                command.no_avoid_range_m,
            )
            cmd = CMD_REACH
        case Border():
            mark = command.landmark
            x, y = _wire_position(mark.x_m, mark.y_m, frame, frames)
            side = 1.0 if command.side is Side.LEFT else -1.0
            sweep = math.degrees(command.sweep_rad)
            params = (mark.radius_m, side, command.clearance_m, sweep)
            cmd = CMD_BORDER
    return WireItem(frame, cmd, *params, x=x, y=y, z=0.0)


def _wire_position(x_m: float, y_m: float, frame: int, frames: Frames) -> tuple[int, int]:
    if frame in GLOBAL_FRAMES:
        lat, lon = frames.world_to_global(x_m, y_m)
        return round(lat * GLOBAL_SCALE), round(lon * GLOBAL_SCALE)
    north, east = frames.world_to_ned(x_m, y_m)
    if frame == mavlink.MAV_FRAME_LOCAL_ENU:
        return round(east * LOCAL_SCALE), round(north * LOCAL_SCALE)
    return round(north * LOCAL_SCALE), round(east * LOCAL_SCALE)
