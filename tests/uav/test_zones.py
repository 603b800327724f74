"""Zones: GeoJSON parsing, even-odd containment with holes, penetration depth, AGL limits, and the
batched evaluation against a point-by-point reference."""

import dataclasses
import json
import math

import pytest
import torch

pytest.importorskip("pymap3d")

from torchiso.uav.geo import GeoOrigin  # noqa: E402
from torchiso.uav.ground import ElevationGrid  # noqa: E402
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


# -- the batched evaluation against a point-by-point reference -----------------------------------
# three polygons of 3, 8 (a square with a square hole) and 6 edges (concave), so the padded edge
# layout pads two of them; a diamond whose vertices lie on the horizontal lines of grid points
TRIANGLE = PolygonZone((((200.0, 0.0), (300.0, 10.0), (250.0, 80.0)),), name="triangle")
ELL = PolygonZone(
    (((-300.0, -200.0), (-100.0, -200.0), (-100.0, -150.0), (-250.0, -150.0), (-250.0, 0.0), (-300.0, 0.0)),),
    floor_m=50.0,
    name="ell",
)
DIAMOND = PolygonZone((((0.0, -300.0), (100.0, -250.0), (0.0, -200.0), (-100.0, -250.0)),), name="diamond")
MIXED = [SQUARE, TRIANGLE, CIRCLE, ELL, DIAMOND]


def _reference_horizontal(zone, px, py):
    """Signed horizontal depth of one point, one edge at a time (even-odd, point-to-segment)."""
    if isinstance(zone, CircleZone):
        return zone.radius_m - math.hypot(px - zone.center_m[0], py - zone.center_m[1])
    inside, best = False, math.inf
    for ring in zone.rings_m:
        for (ax, ay), (bx, by) in zip(ring, ring[1:] + ring[:1], strict=True):
            if (ay > py) != (by > py) and px < ax + (py - ay) * (bx - ax) / (by - ay):
                inside = not inside
            ex, ey = bx - ax, by - ay
            t = min(max(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0), 1.0)
            best = min(best, math.hypot(px - ax - t * ex, py - ay - t * ey))
    return best if inside else -best


def _reference_depth(zones, pts):
    # circles first, then polygons: the order of ZoneSet.depth's last axis
    ordered = sorted(zones, key=lambda z: isinstance(z, PolygonZone))
    out = []
    for px, py, pz in pts.tolist():
        row = []
        for z in ordered:
            h = _reference_horizontal(z, px, py)
            floor = -math.inf if z.floor_m is None else z.floor_m
            ceiling = math.inf if z.ceiling_m is None else z.ceiling_m
            row.append(min(h, pz - floor, ceiling - pz))
        out.append(row)
    return torch.tensor(out, dtype=torch.float64)


def _points(n=3000, seed=0):
    g = torch.Generator().manual_seed(seed)
    lo, hi = torch.tensor([-350.0, -350.0, 0.0]), torch.tensor([600.0, 150.0, 350.0])
    rand = lo + torch.rand(n, 3, generator=g, dtype=torch.float64) * (hi - lo)
    # grid points: rays through vertices and along horizontal edges, points on edges and corners
    gx, gy = torch.meshgrid(
        torch.arange(-350.0, 601.0, 25.0), torch.arange(-350.0, 151.0, 25.0), indexing="ij"
    )
    grid = torch.stack([gx.flatten(), gy.flatten(), torch.full((gx.numel(),), 100.0)], -1).double()
    return torch.cat([rand, grid])


def test_depth_matches_a_point_by_point_reference():
    pts = _points()
    ref = _reference_depth(MIXED, pts)
    zs = ZoneSet(MIXED, dtype=torch.float64)
    torch.testing.assert_close(zs.depth(pts), ref, rtol=0, atol=1e-9)
    # containment exactly, on the boundary included (depth 0: outside)
    assert torch.equal(zs.inside(pts), (ref > 0).any(-1))
    assert zs.inside(pts).any() and not zs.inside(pts).all()
    torch.testing.assert_close(zs.penetration(pts), ref.amax(-1).clamp(min=0.0), rtol=0, atol=1e-9)
    h = zs.horizontal_depth(pts[:, :2])
    torch.testing.assert_close(h, _reference_depth([_unlimited(z) for z in MIXED], pts), rtol=0, atol=1e-9)


def _unlimited(zone):
    return dataclasses.replace(zone, floor_m=None, ceiling_m=None)


def test_float32_agrees_with_float64():
    pts = _points(seed=1)
    d64 = ZoneSet(MIXED, dtype=torch.float64).depth(pts)
    d32 = ZoneSet(MIXED, dtype=torch.float32).depth(pts.float())
    assert d32.dtype == torch.float32
    torch.testing.assert_close(d32.double(), d64, rtol=0, atol=1e-3)
    # containment agrees wherever the point is not within rounding of a boundary
    clear = (d64.abs() > 1e-2).all(-1)
    assert torch.equal(ZoneSet(MIXED).inside(pts.float())[clear], (d64 > 0).any(-1)[clear])


def test_deepest_is_the_largest_depth_and_shapes():
    zs = ZoneSet(MIXED, dtype=torch.float64)
    pts = _points(600, seed=2)[:600].reshape(20, 30, 3)
    d = zs.depth(pts)
    assert d.shape == (20, 30, len(MIXED))
    x, y, z = pts.unbind(-1)
    assert torch.equal(zs.deepest(x, y, z), d.amax(-1))
    # one kind at a time, and none
    for kind in ("no_fly", "threat"):
        sub = zs.select(kind)
        assert torch.equal(sub.deepest(x, y, z), sub.depth(pts).amax(-1))
    empty = ZoneSet([], dtype=torch.float64)
    assert empty.depth(pts).shape == (20, 30, 0) and empty.horizontal_depth(pts[..., :2]).shape == (20, 30, 0)
    assert torch.equal(empty.penetration(pts), torch.zeros(20, 30, dtype=torch.float64))
    assert not empty.inside(pts).any() and torch.isneginf(empty.deepest(x, y, z)).all()
    # a single point
    assert zs.depth(torch.tensor([10.0, 10.0, 100.0])).shape == (len(MIXED),)


def test_gradcheck_through_the_padded_layout():
    zs = ZoneSet(MIXED, dtype=torch.float64)
    # points off every boundary and off the circle's centre, where the depth is smooth
    pts = _points(200, seed=4)[:200]
    ref = _reference_depth(MIXED, pts)
    pts = pts[(ref.abs() > 1.0).all(-1)][:40].clone().requires_grad_(True)
    assert pts.shape[0] == 40
    assert torch.autograd.gradcheck(zs.depth, (pts,))
    assert torch.autograd.gradcheck(zs.penetration, (pts,))
    assert torch.autograd.gradgradcheck(zs.penetration, (pts,))
    centre = torch.tensor([[500.0, 0.0, 10.0]], dtype=torch.float64, requires_grad=True)
    zs.penetration(centre).sum().backward()
    assert torch.equal(centre.grad, torch.zeros_like(centre))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_points_in_blocks_give_the_depths_of_one_block(dtype, monkeypatch):
    """A polygon of many edges (a real airspace's) takes its points in blocks: the depths of all
    points at once bit for bit, their gradients to rounding (the backward sums each point's
    share over the polygons' edges in an order that follows the block's size)."""
    import torchiso.uav.zones as zones_module

    k = 700  # a wavy outer ring and a square hole
    ring = tuple((3000 * (1 + 0.1 * math.sin(14 * math.pi * i / k)) * math.cos(2 * math.pi * i / k),
                  3000 * (1 + 0.1 * math.sin(14 * math.pi * i / k)) * math.sin(2 * math.pi * i / k))
                 for i in range(k))
    hole = ((-500, -500), (-500, 500), (500, 500), (500, -500))
    zs = ZoneSet([PolygonZone((ring, hole), floor_m=0.0, ceiling_m=300.0), SQUARE], dtype=dtype)
    g = torch.Generator().manual_seed(3)
    pts = (torch.rand(5000, 3, generator=g, dtype=dtype) * torch.tensor([8000.0, 8000.0, 400.0], dtype=dtype)
           - torch.tensor([4000.0, 4000.0, 50.0], dtype=dtype))
    rows = zones_module.block_rows((2,), 704, pts.device)
    assert rows < pts.shape[0]  # several blocks

    def depths():
        p = pts.clone().requires_grad_(True)
        d = zs.depth(p)
        d.sum().backward()
        return d.detach(), p.grad

    blocked, blocked_grad = depths()
    monkeypatch.setattr(zones_module, "block_rows", lambda *a: 10**9)
    whole, whole_grad = depths()
    assert torch.equal(blocked, whole)
    torch.testing.assert_close(blocked_grad, whole_grad)
    assert blocked_grad.abs().sum() > 0
    assert 0 < (blocked[:, 0] > 0).sum() < pts.shape[0]  # points inside and outside the airspace


def test_no_points_give_no_depths():
    zs = ZoneSet([SQUARE, CIRCLE])
    assert zs.depth(torch.zeros(0, 3)).shape == (0, 2)
    assert zs.horizontal_depth(torch.zeros(0, 2)).shape == (0, 2)
    assert zs.inside(torch.zeros(0, 3)).shape == (0,)


def test_a_graph_being_compiled_takes_the_points_at_once():
    """Compiled, the points go in one block: the block loop, and the block arithmetic before it,
    would make a graph for each count of points (a guard on N). Dynamo with its eager backend
    (no code generation): one graph, then one with a dynamic size, however many points."""
    from torch._dynamo.utils import counters

    zs = ZoneSet([SQUARE])
    torch._dynamo.reset()
    counters.clear()
    compiled = torch.compile(zs.depth, backend="eager")
    g = torch.Generator().manual_seed(0)
    for n in (1000, 1200, 100_000, 150_000, 170_000):  # from 65,536 points eager takes blocks
        p = torch.rand(n, 3, generator=g) * 200
        torch.testing.assert_close(compiled(p), zs.depth(p))
    assert counters["stats"]["unique_graphs"] == 2
    torch._dynamo.reset()
