"""World frame <-> MAVLink local frames, and angles at the operator edge.

The world frame (``pilot.geometry``) is x forward at the start, y left, z up; heading is
counter-clockwise from world x. MAVLink's local frames are declared with world x as
"north":

- MAV_FRAME_LOCAL_NED: x north = world x, y east = -world y, z down = -world z;
  yaw (clockwise from north) = -heading.
- MAV_FRAME_LOCAL_ENU: x east = -world y, y north = world x, z up = world z.
- Body rates and angles: MAVLink uses x forward, y right, z down (FRD); the pilot uses
  x forward, y left, z up (FLU). Roll is the same (positive right side down); pitch,
  pitch rate, yaw and yaw rate change sign.

Compass bearings in mission items are degrees clockwise from north (world +x).
"""

from __future__ import annotations

import math


def wrap_pi(angle_rad: float) -> float:
    """``angle_rad`` wrapped to (-pi, pi]."""
    wrapped = math.remainder(angle_rad, math.tau)
    return math.pi if wrapped == -math.pi else wrapped


def world_to_ned(x_m: float, y_m: float) -> tuple[float, float]:
    """World (x, y) -> local NED (north, east)."""
    return x_m, -y_m


def ned_to_world(north_m: float, east_m: float) -> tuple[float, float]:
    """Local NED (north, east) -> world (x, y)."""
    return north_m, -east_m


def enu_to_world(east_m: float, north_m: float) -> tuple[float, float]:
    """Local ENU (east, north) -> world (x, y)."""
    return north_m, -east_m


def heading_to_yaw(heading_rad: float) -> float:
    """World heading (CCW from x) -> NED yaw (CW from north), in (-pi, pi]."""
    return wrap_pi(-heading_rad)


def bearing_deg_to_heading(bearing_deg: float) -> float:
    """Compass bearing (degrees CW from north) -> world heading (rad CCW from x)."""
    return wrap_pi(-math.radians(bearing_deg))


def heading_to_bearing_deg(heading_rad: float) -> float:
    """World heading (rad CCW from x) -> compass bearing in degrees, [0, 360)."""
    bearing = math.degrees(-heading_rad) % 360.0
    return 0.0 if bearing >= 360.0 else bearing  # -1e-30 % 360 rounds to 360.0
