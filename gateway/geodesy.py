"""The rover's world frame on the Earth: WGS-84 geodetic <-> local tangent plane.

``GeoOrigin`` anchors the pilot's world frame (``pilot.geometry``: x forward at the start,
y left, heading counter-clockwise from x) at a geodetic point: ``lat_deg``, ``lon_deg``
(WGS-84), ``alt_m`` (height above the ellipsoid, as MAVLink's ``GPS_GLOBAL_ORIGIN``
carries it) and ``heading_deg``, the compass bearing of world +x (degrees clockwise from
true north). World (x, y) and local ENU (east, north) differ by that rotation only; the
conversion to and from latitude and longitude goes through Earth-centred, Earth-fixed
coordinates (the standard local-tangent-plane formulas, exact on the ellipsoid, with
Bowring's closed form for the way back), so it adds no error of its own over any
distance the rover drives: ``tests/unit/test_geodesy.py`` checks it against pymap3d to
well under 1 mm at 1 km and more (``docs/mavlink.md``, "Frames").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

WGS84_A_M = 6378137.0
"""WGS-84 semi-major axis."""
WGS84_F = 1.0 / 298.257223563
"""WGS-84 flattening."""
_B_M = WGS84_A_M * (1.0 - WGS84_F)
_E2 = WGS84_F * (2.0 - WGS84_F)
_EP2 = _E2 / (1.0 - _E2)


def geodetic_to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    """WGS-84 latitude, longitude (degrees), ellipsoidal height (m) -> ECEF x, y, z (m)."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    sin_lat = math.sin(lat)
    n = WGS84_A_M / math.sqrt(1.0 - _E2 * sin_lat * sin_lat)
    r = (n + alt_m) * math.cos(lat)
    return r * math.cos(lon), r * math.sin(lon), (n * (1.0 - _E2) + alt_m) * sin_lat


def ecef_to_geodetic(x_m: float, y_m: float, z_m: float) -> tuple[float, float, float]:
    """ECEF (m) -> WGS-84 latitude, longitude (degrees), ellipsoidal height (m).

    Bowring's formula with one refinement of the parametric latitude: sub-millimetre
    near the surface (heights of a few km and less), which is all a rover needs.
    """
    p = math.hypot(x_m, y_m)
    lon = math.atan2(y_m, x_m)
    beta = math.atan2(z_m * WGS84_A_M, p * _B_M)
    for _ in range(2):
        lat = math.atan2(
            z_m + _EP2 * _B_M * math.sin(beta) ** 3, p - _E2 * WGS84_A_M * math.cos(beta) ** 3
        )
        beta = math.atan2(_B_M * math.sin(lat), WGS84_A_M * math.cos(lat))
    sin_lat = math.sin(lat)
    n = WGS84_A_M / math.sqrt(1.0 - _E2 * sin_lat * sin_lat)
    at_pole = abs(math.cos(lat)) <= 1e-9
    alt = abs(z_m) - _B_M if at_pole else p / math.cos(lat) - n
    return math.degrees(lat), math.degrees(lon), alt


@dataclass(frozen=True, slots=True)
class GeoOrigin:
    """The geodetic anchor of the world frame (see the module docstring)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    heading_deg: float = 0.0

    def __post_init__(self) -> None:
        values = (self.lat_deg, self.lon_deg, self.alt_m, self.heading_deg)
        if not all(math.isfinite(v) for v in values):
            raise ValueError("origin: latitude, longitude, altitude and heading must be finite")
        if not -90.0 < self.lat_deg < 90.0:
            raise ValueError(f"origin latitude {self.lat_deg} is not in (-90, 90) degrees")
        if not -180.0 <= self.lon_deg <= 180.0:
            raise ValueError(f"origin longitude {self.lon_deg} is not in [-180, 180] degrees")
        if not -1e4 <= self.alt_m <= 1e5:
            raise ValueError(f"origin altitude {self.alt_m} m is not in [-10 km, 100 km]")

    # -- world <-> local ENU (a rotation by the frame's heading) ------------------------

    def world_to_enu(self, x_m: float, y_m: float) -> tuple[float, float]:
        """World (x, y) -> (east, north), metres from the origin."""
        h = math.radians(self.heading_deg)
        # world +x points at bearing h: east = sin h, north = cos h; world +y is 90° left.
        east = x_m * math.sin(h) - y_m * math.cos(h)
        north = x_m * math.cos(h) + y_m * math.sin(h)
        return east, north

    def enu_to_world(self, east_m: float, north_m: float) -> tuple[float, float]:
        """(east, north) from the origin -> world (x, y)."""
        h = math.radians(self.heading_deg)
        x = east_m * math.sin(h) + north_m * math.cos(h)
        y = -east_m * math.cos(h) + north_m * math.sin(h)
        return x, y

    def heading_to_yaw(self, heading_rad: float) -> float:
        """World heading (CCW from world x) -> yaw clockwise from true north, rad."""
        return math.remainder(math.radians(self.heading_deg) - heading_rad, math.tau)

    def yaw_to_heading(self, yaw_rad: float) -> float:
        """Yaw clockwise from true north (rad) -> world heading."""
        return math.remainder(math.radians(self.heading_deg) - yaw_rad, math.tau)

    # -- local ENU <-> geodetic ---------------------------------------------------------

    def enu_to_geodetic(
        self, east_m: float, north_m: float, up_m: float = 0.0
    ) -> tuple[float, float, float]:
        """(east, north, up) from the origin -> latitude, longitude (deg), height (m)."""
        lat0, lon0 = math.radians(self.lat_deg), math.radians(self.lon_deg)
        x0, y0, z0 = geodetic_to_ecef(self.lat_deg, self.lon_deg, self.alt_m)
        sl, cl = math.sin(lat0), math.cos(lat0)
        so, co = math.sin(lon0), math.cos(lon0)
        dx = -so * east_m - sl * co * north_m + cl * co * up_m
        dy = co * east_m - sl * so * north_m + cl * so * up_m
        dz = cl * north_m + sl * up_m
        return ecef_to_geodetic(x0 + dx, y0 + dy, z0 + dz)

    def geodetic_to_enu(
        self, lat_deg: float, lon_deg: float, alt_m: float | None = None
    ) -> tuple[float, float, float]:
        """Latitude, longitude (deg), height (m; None: the origin's) -> (east, north, up)."""
        alt = self.alt_m if alt_m is None else alt_m
        x, y, z = geodetic_to_ecef(lat_deg, lon_deg, alt)
        x0, y0, z0 = geodetic_to_ecef(self.lat_deg, self.lon_deg, self.alt_m)
        dx, dy, dz = x - x0, y - y0, z - z0
        lat0, lon0 = math.radians(self.lat_deg), math.radians(self.lon_deg)
        sl, cl = math.sin(lat0), math.cos(lat0)
        so, co = math.sin(lon0), math.cos(lon0)
        east = -so * dx + co * dy
        north = -sl * co * dx - sl * so * dy + cl * dz
        up = cl * co * dx + cl * so * dy + sl * dz
        return east, north, up

    # -- world <-> geodetic -------------------------------------------------------------

    def world_to_geodetic(
        self, x_m: float, y_m: float, z_m: float = 0.0
    ) -> tuple[float, float, float]:
        """World (x, y, z up) -> latitude, longitude (deg), ellipsoidal height (m)."""
        east, north = self.world_to_enu(x_m, y_m)
        return self.enu_to_geodetic(east, north, z_m)

    def geodetic_to_world(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """Latitude, longitude (deg) -> world (x, y) on the origin's tangent plane."""
        east, north, _up = self.geodetic_to_enu(lat_deg, lon_deg)
        return self.enu_to_world(east, north)


__all__ = ["GeoOrigin", "ecef_to_geodetic", "geodetic_to_ecef"]
