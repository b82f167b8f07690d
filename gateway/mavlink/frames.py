"""World frame <-> MAVLink's frames, and angles at the operator edge.

The world frame (``pilot.geometry``) is x forward at the start, y left, z up; heading is
counter-clockwise from world x. ``Frames`` places it on the Earth with a
``gateway.geodesy.GeoOrigin`` (None: no geodetic origin is known, and only the local
frames work, with world x taken as north). World +x points at the origin's
``heading_deg`` (clockwise from true north); MAVLink's local frames are true north-east:

- MAV_FRAME_LOCAL_NED: x north, y east, z down, metres from the origin;
  yaw clockwise from north.
- MAV_FRAME_LOCAL_ENU: x east, y north, z up.
- MAV_FRAME_LOCAL_OFFSET_NED: north, east from the rover's position.
- MAV_FRAME_BODY_NED, MAV_FRAME_BODY_OFFSET_NED (positions): x forward, y right from the
  rover's position, as ArduPilot and MAVProxy use them.
- The global frames: WGS-84 latitude and longitude (``gateway.geodesy``).
- Body rates and angles: MAVLink uses x forward, y right, z down (FRD); the pilot uses
  x forward, y left, z up (FLU). Roll is the same (positive right side down); pitch,
  pitch rate, yaw and yaw rate change sign.

Compass bearings in mission items are degrees clockwise from true north.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gateway.geodesy import GeoOrigin
from pilot.types import Pose2D


def wrap_pi(angle_rad: float) -> float:
    """``angle_rad`` wrapped to (-pi, pi]."""
    wrapped = math.remainder(angle_rad, math.tau)
    return math.pi if wrapped == -math.pi else wrapped


@dataclass(frozen=True, slots=True)
class Frames:
    """The MAVLink frames of one rover, given its geodetic origin (see the module)."""

    origin: GeoOrigin | None = None

    @property
    def _heading_rad(self) -> float:
        return math.radians(self.origin.heading_deg) if self.origin is not None else 0.0

    def world_to_ned(self, x_m: float, y_m: float) -> tuple[float, float]:
        """World (x, y) -> local NED (north, east)."""
        h = self._heading_rad
        if h == 0.0:
            return x_m, -y_m
        return x_m * math.cos(h) + y_m * math.sin(h), x_m * math.sin(h) - y_m * math.cos(h)

    def ned_to_world(self, north_m: float, east_m: float) -> tuple[float, float]:
        """Local NED (north, east) -> world (x, y)."""
        h = self._heading_rad
        if h == 0.0:
            return north_m, -east_m
        return (
            east_m * math.sin(h) + north_m * math.cos(h),
            -east_m * math.cos(h) + north_m * math.sin(h),
        )

    def enu_to_world(self, east_m: float, north_m: float) -> tuple[float, float]:
        """Local ENU (east, north) -> world (x, y)."""
        return self.ned_to_world(north_m, east_m)

    def heading_to_yaw(self, heading_rad: float) -> float:
        """World heading (CCW from x) -> NED yaw (CW from north), in (-pi, pi]."""
        return wrap_pi(self._heading_rad - heading_rad)

    def bearing_deg_to_heading(self, bearing_deg: float) -> float:
        """Compass bearing (degrees CW from north) -> world heading (rad CCW from x)."""
        return wrap_pi(self._heading_rad - math.radians(bearing_deg))

    def heading_to_bearing_deg(self, heading_rad: float) -> float:
        """World heading (rad CCW from x) -> compass bearing in degrees, [0, 360)."""
        bearing = math.degrees(self._heading_rad - heading_rad) % 360.0
        return 0.0 if bearing >= 360.0 else bearing  # -1e-30 % 360 rounds to 360.0

    def offset_to_world(self, pose: Pose2D, north_m: float, east_m: float) -> tuple[float, float]:
        """MAV_FRAME_LOCAL_OFFSET_NED: (north, east) from the rover -> world (x, y)."""
        dx, dy = self.ned_to_world(north_m, east_m)
        return pose.x_m + dx, pose.y_m + dy

    @staticmethod
    def body_to_world(pose: Pose2D, forward_m: float, right_m: float) -> tuple[float, float]:
        """MAV_FRAME_BODY_(OFFSET_)NED: (forward, right) from the rover -> world (x, y)."""
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        return pose.x_m + forward_m * c + right_m * s, pose.y_m + forward_m * s - right_m * c

    def world_to_global(self, x_m: float, y_m: float) -> tuple[float, float]:
        """World (x, y) -> latitude, longitude (degrees); ValueError without an origin."""
        lat, lon, _alt = self._origin().world_to_geodetic(x_m, y_m)
        return lat, lon

    def global_to_world(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """Latitude, longitude (degrees) -> world (x, y); ValueError without an origin."""
        return self._origin().geodetic_to_world(lat_deg, lon_deg)

    def _origin(self) -> GeoOrigin:
        if self.origin is None:
            raise ValueError(
                "the rover has no geodetic origin (configure [geo] origin_lat_deg and "
                "origin_lon_deg, or send SET_GPS_GLOBAL_ORIGIN)"
            )
        return self.origin


LOCAL = Frames()
"""The frames without a geodetic origin: world x is north."""
