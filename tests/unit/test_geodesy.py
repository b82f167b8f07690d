"""The world frame on the Earth (``gateway.geodesy``) against pymap3d, a well-kept library.

The figure of issue #19: the conversion adds no error above 1 mm over 1 km. Measured here
as the distance (ECEF, m) between our geodetic point and pymap3d's for the same world
point, and the round trip world -> geodetic -> world, at latitudes from the equator to
near the pole and headings all round, out to 10 km.
"""

from __future__ import annotations

import math

import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gateway.geodesy import GeoOrigin, ecef_to_geodetic, geodetic_to_ecef

_origin = st.builds(
    GeoOrigin,
    st.floats(-85.0, 85.0),
    st.floats(-180.0, 180.0),
    st.floats(-500.0, 5000.0),
    st.floats(-180.0, 180.0),
)
_offset = st.floats(-10_000.0, 10_000.0)


@settings(max_examples=300, deadline=None)
@given(_origin, _offset, _offset)
def test_world_to_geodetic_agrees_with_pymap3d_to_a_micrometre(
    origin: GeoOrigin, x_m: float, y_m: float
) -> None:
    lat, lon, alt = origin.world_to_geodetic(x_m, y_m)
    east, north = origin.world_to_enu(x_m, y_m)
    want = pymap3d.enu2geodetic(east, north, 0.0, origin.lat_deg, origin.lon_deg, origin.alt_m)
    error_m = math.dist(geodetic_to_ecef(lat, lon, alt), geodetic_to_ecef(*want))
    assert error_m < 1e-6


@settings(max_examples=300, deadline=None)
@given(_origin, _offset, _offset)
def test_geodetic_to_world_agrees_with_pymap3d(origin: GeoOrigin, x_m: float, y_m: float) -> None:
    east, north = origin.world_to_enu(x_m, y_m)
    lat, lon, _alt = pymap3d.enu2geodetic(
        east, north, 0.0, origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    e, n, _u = pymap3d.geodetic2enu(lat, lon, origin.alt_m, *_ref(origin))
    got_x, got_y = origin.geodetic_to_world(lat, lon)
    want_x, want_y = origin.enu_to_world(e, n)
    assert math.hypot(got_x - want_x, got_y - want_y) < 1e-6


def _ref(origin: GeoOrigin) -> tuple[float, float, float]:
    return origin.lat_deg, origin.lon_deg, origin.alt_m


@pytest.mark.parametrize("lat0", [0.0, 34.2, 47.4, -77.8, 85.0])
def test_the_round_trip_over_a_kilometre_adds_under_a_millimetre(lat0: float) -> None:
    origin = GeoOrigin(lat0, 8.5, 400.0, heading_deg=30.0)
    worst_m = 0.0
    for i in range(360):
        bearing = math.radians(i)
        x, y = 1000.0 * math.cos(bearing), 1000.0 * math.sin(bearing)
        lat, lon, _alt = origin.world_to_geodetic(x, y)
        back = origin.geodetic_to_world(lat, lon)
        worst_m = max(worst_m, math.hypot(back[0] - x, back[1] - y))
    # The tangent plane and the ellipsoid part by 8 cm at 1 km; the horizontal position
    # still comes back to well under a millimetre.
    assert worst_m < 1e-3


@given(st.floats(-89.0, 89.0), st.floats(-180.0, 180.0), st.floats(-1000.0, 9000.0))
def test_ecef_round_trip(lat: float, lon: float, alt: float) -> None:
    back = ecef_to_geodetic(*geodetic_to_ecef(lat, lon, alt))
    assert back[0] == pytest.approx(lat, abs=1e-9)
    assert math.remainder(back[1] - lon, 360.0) == pytest.approx(0.0, abs=1e-9)
    assert back[2] == pytest.approx(alt, abs=1e-4)


def test_world_x_points_at_the_heading() -> None:
    origin = GeoOrigin(47.0, 8.0, 0.0, heading_deg=90.0)  # world +x is east
    east, north = origin.world_to_enu(10.0, 0.0)
    assert (east, north) == pytest.approx((10.0, 0.0))
    east, north = origin.world_to_enu(0.0, 10.0)  # world +y (left) is north
    assert (east, north) == pytest.approx((0.0, 10.0))


@pytest.mark.parametrize(
    ("lat", "lon", "alt"), [(90.0, 0.0, 0.0), (0.0, 181.0, 0.0), (math.nan, 0.0, 0.0)]
)
def test_a_bad_origin_is_refused(lat: float, lon: float, alt: float) -> None:
    with pytest.raises(ValueError, match="origin"):
        GeoOrigin(lat, lon, alt)
