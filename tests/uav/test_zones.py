"""Zones: GeoJSON parsing, even-odd containment with holes, penetration depth, AGL limits."""

import json

import pytest
import torch

pytest.importorskip("pymap3d")

from torchiso.uav.geo import GeoOrigin  # noqa: E402
from torchiso.uav.raster import ElevationGrid  # noqa: E402
from torchiso.uav.zones import CircleZone, PolygonZone, ZoneError, ZoneSet, load_zones, zones_from_geojson  # noqa: E402

ORIGIN = GeoOrigin(36.6, -84.25)
SQUARE = PolygonZone(
    (((0, 0), (100, 0), (100, 100), (0, 100)), ((40, 40), (60, 40), (60, 60), (40, 60))),
    floor_m=0.0,
    ceiling_m=300.0,
    name="square",
)
CIRCLE = CircleZone((500.0, 0.0), 50.0, kind="threat", name="radar")


def test_containment_and_depth():
    zs = ZoneSet([SQUARE, CIRCLE], dtype=torch.float64)
    pts = torch.tensor(
        [
            [10, 10, 100],  # in the square, 10 m from its edge
            [50, 50, 100],  # in the hole
            [10, 10, 350],  # above the ceiling
            [520, 0, 1000],  # in the circle (no limits), 30 m from its edge
            [-5, 50, 100],  # outside
            [98, 50, 299],  # in, 1 m below the ceiling
        ],
        dtype=torch.float64,
    )
    assert zs.inside(pts).tolist() == [True, False, False, True, False, True]
    torch.testing.assert_close(zs.penetration(pts), torch.tensor([10, 0, 0, 30, 0, 1.0], dtype=torch.float64))


def test_vectorised_over_batch_shapes_and_grad():
    zs = ZoneSet([SQUARE])
    pts = torch.rand(7, 5, 3) * torch.tensor([200.0, 200.0, 400.0]) - torch.tensor([50.0, 50.0, 0.0])
    pts.requires_grad_(True)
    pen = zs.penetration(pts)
    assert pen.shape == (7, 5)
    pen.sum().backward()
    assert torch.all(torch.isfinite(pts.grad))


def test_agl_limits_need_and_use_terrain():
    zone = CircleZone((0.0, 0.0), 100.0, floor_m=None, ceiling_m=120.0, altitude_ref="agl")
    ground = ElevationGrid.regular([[500.0, 500.0], [500.0, 500.0]], -1000, -1000, 1000, 1000).surface(
        dtype=torch.float64
    )
    zs = ZoneSet([zone], dtype=torch.float64)
    with pytest.raises(ZoneError, match="needs the terrain"):
        zs.inside(torch.zeros(1, 3))
    pts = torch.tensor([[0, 0, 600.0], [0, 0, 630.0]], dtype=torch.float64)
    assert zs.inside(pts, terrain=ground).tolist() == [True, False]


def _fc(*features):
    return {"type": "FeatureCollection", "features": list(features)}


def _feature(geometry, **props):
    return {"type": "Feature", "geometry": geometry, "properties": props}


def test_geojson_round_trip(tmp_path):
    lat, lon, _ = ORIGIN.to_geodetic([0, 1000, 1000, 0], [0, 0, 1000, 1000])
    ring = [[float(a), float(b)] for a, b in zip(lon, lat, strict=False)] + [[float(lon[0]), float(lat[0])]]
    data = _fc(
        _feature(
            {"type": "Point", "coordinates": [-84.25, 36.6]},
            radius=250,
            kind="threat",
            name="sam",
            floor_m=0,
            ceiling_m=3000,
            altitude_ref="agl",
        ),
        _feature({"type": "Polygon", "coordinates": [ring]}, name="field"),
    )
    p = tmp_path / "z.geojson"
    p.write_text(json.dumps(data))
    sam, field = load_zones(p, ORIGIN)
    assert (
        isinstance(sam, CircleZone)
        and sam.radius_m == 250
        and sam.kind == "threat"
        and sam.altitude_ref == "agl"
    )
    assert abs(sam.center_m[0]) < 1e-6 and abs(sam.center_m[1]) < 1e-6
    assert isinstance(field, PolygonZone) and len(field.outer_m) == 4
    assert (
        max(
            abs(a - b)
            for v, w in zip(field.outer_m, [(0, 0), (1000, 0), (1000, 1000), (0, 1000)], strict=False)
            for a, b in zip(v, w, strict=False)
        )
        < 1e-6
    )


@pytest.mark.parametrize(
    ("feature", "match"),
    [
        (
            _feature({"type": "Point", "coordinates": [-84.25, 36.6]}),
            r"features\[1\]: a Point zone needs a positive 'radius'",
        ),
        (
            _feature({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 0.5]]]}),
            r"features\[1\].*not closed",
        ),
        (
            _feature({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 0]]]}),
            r"features\[1\].*at least 4 positions",
        ),
        (
            _feature({"type": "Point", "coordinates": [36.6, -184.25]}, radius=5),
            r"features\[1\].*\[lon, lat\]",
        ),
        (
            _feature({"type": "LineString", "coordinates": [[0, 0], [1, 1]]}),
            r"features\[1\]: geometry type 'LineString'",
        ),
        (
            _feature({"type": "Point", "coordinates": [-84.25, 36.6]}, radius=5, height=3),
            r"features\[1\]: unknown property 'height'",
        ),
        (
            _feature({"type": "Point", "coordinates": [-84.25, 36.6]}, radius=5, floor_m=9, ceiling_m=3),
            r"features\[1\].*floor_m must be below",
        ),
    ],
)
def test_geojson_errors_name_the_feature(feature, match):
    ok = _feature({"type": "Point", "coordinates": [-84.25, 36.6]}, radius=10)
    with pytest.raises(ZoneError, match=match):
        zones_from_geojson(_fc(ok, feature), ORIGIN)
