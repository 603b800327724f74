"""Local frame <-> geodetic: round trips, the map-plane convention, validation."""

import numpy as np
import pytest

pm = pytest.importorskip("pymap3d")

from torchiso.uav.geo import GeoError, GeoOrigin  # noqa: E402

ORIGIN = GeoOrigin(36.59, -84.25, 300.0)


def test_round_trip_micrometres():
    rng = np.random.default_rng(0)
    x, y, z = rng.uniform(-14e3, 14e3, 500), rng.uniform(-14e3, 14e3, 500), rng.uniform(200, 1500, 500)
    lat, lon, alt = ORIGIN.to_geodetic(x, y, z)
    x2, y2, z2 = ORIGIN.to_local(lat, lon, alt)
    assert np.abs(x2 - x).max() < 1e-6 and np.abs(y2 - y).max() < 1e-6
    np.testing.assert_array_equal(z2, z)  # z is altitude above sea level, passed through


def test_map_plane_matches_enu_horizontally():
    # lat/lon of a plane point are those of ENU (x, y, 0); altitude is not ENU "up"
    lat, lon, alt = ORIGIN.to_geodetic(1000.0, -2000.0, 777.0)
    lat2, lon2, _ = pm.enu2geodetic(1000.0, -2000.0, 0.0, 36.59, -84.25, 300.0)
    assert abs(lat - lat2) < 1e-12 and abs(lon - lon2) < 1e-12 and alt == 777.0
    x, y, _ = ORIGIN.to_local(36.59, -84.25)
    assert abs(x) < 1e-9 and abs(y) < 1e-9


def test_far_points_warn():
    with pytest.warns(UserWarning, match="from the origin"):
        ORIGIN.to_geodetic(25_000.0, 0.0)
    ORIGIN.to_geodetic(25_000.0, 0.0, warn_beyond_m=None)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((91.0, 0.0), "lat_deg"),
        ((0.0, 181.0), "lon_deg"),
        ((float("nan"), 0.0), "finite"),
        (("1", 0.0), "number"),
    ],
)
def test_origin_validation(args, match):
    with pytest.raises(GeoError, match=match):
        GeoOrigin(*args)


def test_from_mapping_errors():
    assert GeoOrigin.from_mapping({"lat_deg": 1, "lon_deg": 2}) == GeoOrigin(1.0, 2.0, 0.0)
    with pytest.raises(GeoError, match="origin.lon_deg: missing"):
        GeoOrigin.from_mapping({"lat_deg": 1})
    with pytest.raises(GeoError, match="origin.alt: unknown key"):
        GeoOrigin.from_mapping({"lat_deg": 1, "lon_deg": 2, "alt": 3})
