"""The geodetic origin of the world frame and home, kept in ``state.dir/geo.json``.

Written atomically (``gateway.state_dir``) whenever an operator moves either
(SET_GPS_GLOBAL_ORIGIN, MAV_CMD_DO_SET_HOME); read at start, where it takes precedence
over the configured origin (``[geo]``), so the mission's global waypoints keep their
place in the world frame across restarts.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from gateway.geodesy import GeoOrigin
from pilot.types import Pose2D

VERSION = 1


@dataclass(frozen=True, slots=True)
class GeoState:
    """The origin (None: none known) and home (world frame)."""

    origin: GeoOrigin | None
    home: Pose2D

    def encode(self) -> bytes:
        origin = self.origin
        return json.dumps(
            {
                "version": VERSION,
                "origin": None
                if origin is None
                else {
                    "lat_deg": origin.lat_deg,
                    "lon_deg": origin.lon_deg,
                    "alt_m": origin.alt_m,
                    "heading_deg": origin.heading_deg,
                },
                "home": {"x_m": self.home.x_m, "y_m": self.home.y_m},
            }
        ).encode()

    @staticmethod
    def decode(data: bytes) -> GeoState:
        """From ``encode``'s bytes; ValueError naming what is wrong."""
        try:
            raw = json.loads(data)
            if raw.get("version") != VERSION:
                raise ValueError(f"version {raw.get('version')!r}, expected {VERSION}")
            o = raw["origin"]
            origin = (
                None
                if o is None
                else GeoOrigin(
                    float(o["lat_deg"]),
                    float(o["lon_deg"]),
                    float(o["alt_m"]),
                    float(o["heading_deg"]),
                )
            )
            home = Pose2D(float(raw["home"]["x_m"]), float(raw["home"]["y_m"]), 0.0)
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"not a geo state file: {exc!r}") from exc
        return GeoState(origin, home)


__all__ = ["GeoState"]
