"""Geography that cannot misplace a zone: latitude/longitude ranges wherever they are read, zones
within a margin of the planning area, simple polygons, starts and targets clear of no-fly zones,
and one-line messages with their prefix once (the round trip at export: test_export.py)."""

import copy
import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("pymap3d")

from torchiso.core.messages import MAX_VALUE_CHARS, plain, prefixed  # noqa: E402
from torchiso.uav import Scenario, ScenarioError  # noqa: E402
from torchiso.uav.geo import GeoError, GeoOrigin  # noqa: E402
from torchiso.uav.scenario import zone_margin_m  # noqa: E402
from torchiso.uav.zones import (  # noqa: E402
    CircleZone,
    PolygonZone,
    ZoneError,
    ZoneSet,
    distance_to_box_m,
    ring_problem,
    segments_meet,
    zones_from_geojson,
)

ORIGIN = GeoOrigin(36.6, -84.25, 300.0)
# a 10 km x 10 km area around the origin over the analytic terrain: margin 1 km
AREA = dict(space_min=[-5000.0, -5000.0], space=[10000.0, 10000.0, 1000.0])


def geo(x, y, **extra):
    lat, lon, _ = ORIGIN.to_geodetic(x, y)
    return {"lat_deg": float(lat), "lon_deg": float(lon), **extra}


def base():
    return {
        "origin": {"lat_deg": ORIGIN.lat_deg, "lon_deg": ORIGIN.lon_deg, "alt_m": ORIGIN.alt_m},
        **copy.deepcopy(AREA),
        "threats": [{"name": "radar", "center_geo": geo(2000.0, 2000.0), "radius_m": 500.0}],
        "no_fly": [{"center": [0.0, -2000.0], "radius_m": 300.0},
                   {"polygon": [[-1000.0, 1000.0], [0.0, 1000.0], [0.0, 2000.0]]}],
        "uavs": [{"start_geo": geo(-4000.0, -4000.0, alt_m=300.0),
                  "target_geo": geo(4000.0, 4000.0, alt_m=300.0)}],
    }


def refused(change, exc=ScenarioError, base_dir=None):
    d = base()
    change(d)
    with pytest.raises(exc) as err:
        Scenario.from_dict(d, base_dir=base_dir)
    msg = str(err.value)
    assert "\n" not in msg and "np.float64" not in msg and "tensor(" not in msg
    return msg


def test_the_base_scenario_loads():
    sc = Scenario.from_dict(base())
    assert [z.name for z in sc.zones] == ["radar", "no_fly[0]", "no_fly[1]"]
    assert sc.zones[0].center_m == pytest.approx((2000.0, 2000.0), abs=1e-6)


# -- 1. latitudes and longitudes, wherever they are read ---------------------------------------
@pytest.mark.parametrize(("change", "message"), [
    # lon 200 used to be taken as -160, 23 800 km away
    (lambda d: d["threats"][0]["center_geo"].update(lon_deg=200.0),
     "threats[0].center_geo.lon_deg: must lie in [-180, 180] degrees, got 200.0"),
    (lambda d: d["no_fly"].append({"center_geo": {"lat_deg": 36.6, "lon_deg": -200.0}, "radius_m": 9.0}),
     "no_fly[2].center_geo.lon_deg: must lie in [-180, 180] degrees, got -200.0"),
    (lambda d: d["threats"][0]["center_geo"].update(lat_deg=91.0),
     "threats[0].center_geo.lat_deg: must lie in [-90, 90] degrees, got 91.0"),
    (lambda d: d["uavs"][0]["start_geo"].update(lat_deg=91.0),
     "uavs[0].start_geo.lat_deg: must lie in [-90, 90] degrees, got 91.0"),
    (lambda d: d["uavs"][0]["target_geo"].update(lon_deg=180.5),
     "uavs[0].target_geo.lon_deg: must lie in [-180, 180] degrees, got 180.5"),
    (lambda d: d["uavs"][0]["target_geo"].update(lon_deg=float("nan")),
     "uavs[0].target_geo.lon_deg: must be finite, got nan"),
    (lambda d: d["origin"].update(lon_deg=200.0),
     "origin.lon_deg: must lie in [-180, 180] degrees, got 200.0"),
    (lambda d: d["origin"].update(lat_deg=np.float64(91.0)),
     "origin.lat_deg: must lie in [-89, 89] degrees, got 91.0"),
])
def test_latitude_and_longitude_ranges(change, message):
    assert refused(change) == message


def test_to_local_refuses_a_wrapped_longitude():
    with pytest.raises(GeoError) as err:
        ORIGIN.to_local(36.6, 200.0)
    assert str(err.value) == "lon_deg: must lie in [-180, 180] degrees, got 200.0"
    with pytest.raises(GeoError) as err:
        ORIGIN.to_local([36.6, -91.0], [-84.25, -84.25])
    assert str(err.value) == "lat_deg: must lie in [-90, 90] degrees, got -91.0 at flat index 1"


def test_geojson_positions_are_range_checked():
    fc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"radius": 50},
         "geometry": {"type": "Point", "coordinates": [200.0, 36.6]}}]}
    with pytest.raises(ZoneError) as err:
        zones_from_geojson(fc, ORIGIN)
    msg = str(err.value)
    assert msg.startswith("zones: features[0].coordinates: position out of range") and "[200.0, 36.6]" in msg
    assert "\n" not in msg


# -- 2. every zone within a margin of the planning area ----------------------------------------
def test_margin_rule():
    assert zone_margin_m((10000.0, 10000.0, 500.0)) == 1000.0  # the floor
    assert zone_margin_m((100000.0, 40000.0, 500.0)) == 10000.0  # a tenth of the larger side
    box = (0.0, 0.0, 100.0, 100.0)
    assert distance_to_box_m(CircleZone((250.0, 50.0), 100.0), box) == pytest.approx(50.0)
    assert distance_to_box_m(CircleZone((150.0, 50.0), 100.0), box) == 0.0
    square = PolygonZone((((300.0, 0.0), (400.0, 0.0), (400.0, 100.0), (300.0, 100.0)),))
    assert distance_to_box_m(square, box) == pytest.approx(200.0)
    # a box inside a polygon, one crossing it, one inside its hole
    big = PolygonZone((((-500.0, -500.0), (500.0, -500.0), (500.0, 500.0), (-500.0, 500.0)),
                       ((-300.0, -300.0), (300.0, -300.0), (300.0, 300.0), (-300.0, 300.0))))
    assert distance_to_box_m(big, (-600.0, -10.0, 600.0, 10.0)) == 0.0
    assert distance_to_box_m(big, (-400.0, -400.0, -350.0, -350.0)) == 0.0
    assert distance_to_box_m(big, (0.0, 0.0, 100.0, 100.0)) == pytest.approx(200.0)
    # a diagonal edge nearest a corner of the box
    tri = PolygonZone((((200.0, 100.0), (100.0, 200.0), (300.0, 300.0)),))
    assert distance_to_box_m(tri, box) == pytest.approx(50.0 * 2**0.5)


def test_a_far_but_valid_longitude_is_refused():
    # 1 500 km east: a valid longitude, but no zone of a 10 km area
    msg = refused(lambda d: d["threats"][0]["center_geo"].update(lon_deg=-67.5))
    assert msg.startswith("threats[0]: lies 15") and "km outside the planning area x [-5000, 5000]" in msg
    assert "within 1.0 km of it" in msg


@pytest.mark.parametrize(("zone", "ok"), [
    ({"center": [5900.0, 0.0], "radius_m": 100.0}, True),  # 800 m outside: within the margin
    ({"center": [6200.0, 0.0], "radius_m": 100.0}, False),  # 1.1 km outside
    ({"center": [0.0, 0.0], "radius_m": 50000.0, "floor_m": 800.0}, True),  # covers the area and beyond
    ({"polygon": [[4000.0, 0.0], [60000.0, 0.0], [60000.0, 100.0]]}, True),  # reaches in
    ({"polygon": [[6500.0, 0.0], [9000.0, 0.0], [9000.0, 100.0]]}, False),  # 1.5 km outside
])
def test_zones_may_extend_beyond_the_area_but_must_reach_it(zone, ok):
    d = base()
    d["no_fly"].append(zone)
    if ok:
        assert len(Scenario.from_dict(d).no_fly_zones) == 3
    else:
        msg = refused(lambda d: d["no_fly"].append(zone))
        assert msg.startswith("no_fly[2]: lies 1.") and "km outside the planning area" in msg


def test_a_far_geojson_feature_is_refused_by_its_index(tmp_path):
    near = [geo(x, y) for x, y in ((0, 0), (500, 0), (500, 500))]
    far = [{"lat_deg": p["lat_deg"], "lon_deg": p["lon_deg"] + 17.0} for p in near]

    def feature(ring, name):
        coords = [[p["lon_deg"], p["lat_deg"]] for p in ring]
        return {"type": "Feature", "properties": {"name": name},
                "geometry": {"type": "Polygon", "coordinates": [coords + coords[:1]]}}

    path = tmp_path / "z.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection",
                                "features": [feature(near, "depot"), feature(far, "typo")]}))
    with warnings.catch_warnings():  # refused without the flat-map warning for the far points
        warnings.simplefilter("error")
        msg = refused(lambda d: d.update(zones={"geojson": "z.geojson"}), base_dir=tmp_path)
    assert msg.startswith(f"zones.geojson: {path}: features[1]: lies 15")


def test_direct_construction_is_checked_too():
    sc = Scenario.from_dict(base())
    far = CircleZone((1_500_000.0, 0.0), 500.0, kind="threat", name="far radar")
    with pytest.raises(ScenarioError) as err:
        Scenario(uavs=sc.uavs, space=sc.space, space_min=sc.space_min, origin=sc.origin, zones=(far,))
    assert str(err.value).startswith("zones[0] (threat 'far radar'): lies 1494.5 km outside")


def test_starts_and_targets_lie_in_the_space():
    # a far start_geo: outside the space, before anything else
    msg = refused(lambda d: d["uavs"][0]["start_geo"].update(lon_deg=-67.5))
    assert msg.startswith("uavs[0].start[0]: x outside the planning space [-5000.0, 5000.0] m, got 15")


# -- 4. simple polygons -------------------------------------------------------------------------
SQUARE = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0))


@pytest.mark.parametrize(("rings", "message"), [
    ([((0, 0), (2, 2), (2, 0), (0, 2))],  # bow-tie
     "outer ring is not simple: its edges 0-1 ((0.0, 0.0) to (2.0, 2.0) m) and 2-3 ((2.0, 0.0) to "
     "(0.0, 2.0) m) cross or touch"),
    ([((0, 0), (2, 0), (1, 1), (2, 2), (0, 2), (1, 1))],  # touching itself at a vertex
     "outer ring is not simple: its edges 1-2 ((2.0, 0.0) to (1.0, 1.0) m) and 4-5 ((0.0, 2.0) to "
     "(1.0, 1.0) m) cross or touch"),
    ([((0, 0), (4, 0), (4, -1), (5, -1), (5, 0), (2, 0), (2, 3), (0, 3))],  # collinear overlap
     "outer ring is not simple: its edges 0-1 ((0.0, 0.0) to (4.0, 0.0) m) and 4-5 ((5.0, 0.0) to "
     "(2.0, 0.0) m) cross or touch"),
    ([((0, 0), (4, 0), (4, 2), (4, 1))],  # an edge back along the one before
     "outer ring folds back on itself at vertex 2 (4.0, 2.0) m: an edge runs back along the one before"),
    ([((0, 0), (1, 0), (1, 0), (0, 0))],  # repeated vertices collapse it
     "outer ring needs at least 3 distinct vertices, got 2"),
    ([((0, 0), (1, 0), (2, 0))], "outer ring has zero area (its vertices lie on one line)"),
    ([SQUARE, ((1, 1), (3, 1), (3, 3), (1, 3)), ((1.5, 1.5), (2.5, 1.5), (2.0, 2.5))],
     "hole 1 lies inside hole 0"),
    ([SQUARE, ((5, 1), (6, 1), (6, 2))], "hole 0 lies outside the outer ring"),
    ([SQUARE, ((3, 1), (5, 1), (5, 2))],
     "outer ring and hole 0 cross or touch: edges 1-2 ((4.0, 0.0) to (4.0, 4.0) m) and 0-1 ((3.0, 1.0) "
     "to (5.0, 1.0) m)"),
    ([SQUARE, ((0, 2), (2, 1), (2, 3))],  # a hole touching the outer ring
     "outer ring and hole 0 cross or touch: edges 3-0 ((0.0, 4.0) to (0.0, 0.0) m) and 0-1 ((0.0, 2.0) "
     "to (2.0, 1.0) m)"),
    ([SQUARE, ((1, 1), (3, 3), (3, 1), (1, 3))],  # a bow-tie hole
     "hole 0 is not simple: its edges 0-1 ((1.0, 1.0) to (3.0, 3.0) m) and 2-3 ((3.0, 1.0) to "
     "(1.0, 3.0) m) cross or touch"),
])
def test_polygons_must_be_simple(rings, message):
    assert ring_problem(rings) == message
    with pytest.raises(ZoneError) as err:
        PolygonZone(tuple(rings), name="field")
    assert str(err.value) == f"field: {message}"


@pytest.mark.parametrize("rings", [
    [((0, 0), (4, 0), (4, 4), (2, 1), (0, 4))],  # concave
    [SQUARE, ((1, 1), (2, 1), (2, 2), (1, 2)), ((2.5, 2.5), (3, 2.5), (3, 3))],  # two holes
    [SQUARE + ((0.0, 0.0),)],  # closed, as copied from GeoJSON: the repeated vertex merges
    [((0, 0), (1, 0), (1, 0), (1, 1))],  # a repeated vertex that leaves a triangle
    [((0, 0), (1, 0), (0, 1))],
])
def test_valid_polygons_pass(rings):
    assert ring_problem(rings) is None
    PolygonZone(tuple(rings))


def test_segments_meet():
    seg = np.array
    cases = [
        ((0, 0), (2, 2), (0, 2), (2, 0), True),  # crossing
        ((0, 0), (2, 0), (1, 0), (3, 0), True),  # collinear overlap
        ((0, 0), (1, 0), (2, 0), (3, 0), False),  # collinear, apart
        ((0, 0), (1, 0), (1, 0), (1, 5), True),  # touching at an end
        ((0, 0), (2, 0), (1, 0), (1, 5), True),  # T-junction
        ((0, 0), (2, 0), (1, 0.001), (1, 5), False),  # just apart
        ((0, 0), (1, 1), (0, 1), (1, 2), False),  # parallel
    ]
    for p, q, r, s, want in cases:
        assert bool(segments_meet(seg(p), seg(q), seg(r), seg(s))) is want, (p, q, r, s)
        assert bool(segments_meet(seg(r), seg(s), seg(q), seg(p))) is want
    # broadcast: every pair at once
    p, q, r, s = (np.array([c[k] for c in cases], dtype=float) for k in range(4))
    assert segments_meet(p, q, r, s).tolist() == [c[4] for c in cases]



@pytest.mark.parametrize("pairs_per_block", [64, 1 << 20])
def test_the_first_meeting_pair_is_the_one_of_every_pair_tested(pairs_per_block, monkeypatch):
    """The bounding-box filter keeps the first pair (row-major) that the exact test of every pair
    finds: random zig-zag rings, on integer vertices so that touching and collinear pairs occur."""
    import torchiso.uav.zones as zones_module

    monkeypatch.setattr(zones_module, "_PAIRS_PER_BLOCK", pairs_per_block)
    rng = np.random.default_rng(5)
    found = 0
    for trial in range(60):
        n = int(rng.integers(4, 60))
        angle = np.sort(rng.uniform(0, 2 * np.pi, n))
        radius = rng.uniform(20, 100, n) if trial % 2 else 60 + rng.uniform(-3, 3, n)
        a = np.round(np.stack([radius * np.cos(angle), radius * np.sin(angle)], 1))
        if trial % 3 == 0:  # a vertex pulled across the ring: crossings
            a[rng.integers(n)] *= -0.5
        b = np.roll(a, -1, axis=0)
        i, j = np.arange(n)[:, None], np.arange(n)[None, :]

        def adjacent(i, j, n=n):
            step = (j - i) % n
            return (step == 1) | (step == n - 1)

        every = segments_meet(a[:, None], b[:, None], a[None], b[None]) & (j > i) & ~adjacent(i, j)
        want = tuple(int(v) for v in np.argwhere(every)[0]) if every.any() else None
        assert zones_module._first_meeting(a, b, adjacent) == want, trial
        found += want is not None
    assert 10 < found < 60  # simple rings and crossed ones both


def test_polygon_problems_name_the_feature(tmp_path):
    bow = [[0.0, 0.0], [500.0, 500.0], [500.0, 0.0], [0.0, 500.0]]
    msg = refused(lambda d: d["no_fly"].append({"polygon": bow}))
    assert msg.startswith("no_fly[2]: outer ring is not simple: its edges 0-1")
    msg = refused(lambda d: d["threats"].append({"polygon": [[0, 0], [10, 0], [10, 10], [0, 10]],
                                                 "holes": [[[20, 1], [30, 1], [30, 5]]], "name": "x"}))
    assert msg == "threats[1]: x: hole 0 lies outside the outer ring"
    ring = [geo(x, y) for x, y in bow]
    coords = [[p["lon_deg"], p["lat_deg"]] for p in ring]
    (tmp_path / "z.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "bow"},
         "geometry": {"type": "Polygon", "coordinates": [coords + coords[:1]]}}]}))
    msg = refused(lambda d: d.update(zones={"geojson": "z.geojson"}), base_dir=tmp_path)
    assert msg.startswith(f"zones.geojson: {tmp_path / 'z.geojson'}: features[0]: bow: outer ring is not "
                          "simple")
    # unnamed, a feature is named by its index alone
    fc = json.loads((tmp_path / "z.geojson").read_text())
    fc["features"][0]["properties"] = {}
    with pytest.raises(ZoneError) as err:
        zones_from_geojson(fc, ORIGIN)
    assert str(err.value).startswith("zones: features[0]: outer ring is not simple: its edges 0-1")


# -- 5. infeasible before any work: starts and targets clear of no-fly zones -----------------
def test_a_start_inside_a_no_fly_zone():
    msg = refused(lambda d: d["no_fly"].append({"center": [-4000.0, -4000.0], "radius_m": 200.0,
                                                "name": "mast"}))
    assert msg.startswith("uavs[0].start: lies inside no-fly zone 'mast'; no plan can avoid it, got [")


def test_a_target_inside_a_no_fly_polygon():
    sq = [[3500.0, 3500.0], [4500.0, 3500.0], [4500.0, 4500.0], [3500.0, 4500.0]]
    msg = refused(lambda d: d["no_fly"].append({"polygon": sq}))
    assert msg.startswith("uavs[0].target: lies inside no-fly zone 'no_fly[2]'; no plan can avoid it")
    # the same over the target's hole is clear, where a path can pass over the zone (below the
    # space's ceiling of 1000 m); a zone up to it walls the target off
    d = base()
    d["no_fly"].append({"polygon": [[3000.0, 3000.0], [4900.0, 3000.0], [4900.0, 4900.0], [3000.0, 4900.0]],
                        "holes": [sq], "ceiling_m": 900.0})
    Scenario.from_dict(d)


def test_a_launch_site_under_a_no_fly_zone():
    # the start is above the zone's ceiling, but the vertical climb from the ground crosses it
    zone = {"center": [-4000.0, -4000.0], "radius_m": 200.0, "name": "low", "floor_m": 0.0,
            "ceiling_m": 50.0, "altitude_ref": "agl"}
    msg = refused(lambda d: d["no_fly"].append(zone))
    assert msg.startswith("uavs[0].start: the vertical climb from its launch site (ground ")
    assert "passes through no-fly zone 'low'" in msg
    # a zone above the start (a floor above it) leaves the climb clear
    d = base()
    d["no_fly"].append({**zone, "floor_m": 500.0, "ceiling_m": 900.0, "altitude_ref": "amsl"})
    Scenario.from_dict(d)
    # the landing site likewise
    d = base()
    d["no_fly"].append({**zone, "center": [4000.0, 4000.0]})
    with pytest.raises(ScenarioError, match=r"^uavs\[0\]\.target: the vertical descent to its landing site"):
        Scenario.from_dict(d)


def test_column_hits_against_inside():
    zs = ZoneSet([CircleZone((0.0, 0.0), 10.0, floor_m=100.0, ceiling_m=200.0)], dtype=torch.float64)
    x, y = torch.tensor([0.0, 0.0, 0.0, 0.0, 20.0]), torch.zeros(5)
    lo = torch.tensor([0.0, 150.0, 0.0, 210.0, 0.0])
    hi = torch.tensor([90.0, 150.0, 120.0, 300.0, 300.0])
    assert zs.column_hits(x, y, lo, hi)[:, 0].tolist() == [False, True, True, False, False]
    pts = torch.stack([x, y, lo], -1).double()
    assert torch.equal(zs.column_hits(x, y, lo, lo)[:, 0], zs.inside(pts))


@pytest.mark.parametrize(("change", "field"), [
    (lambda d: d["uavs"][0].update(target_geo=geo(4000.0, 4000.0, alt_m=1200.0)),
     "uavs[0].target[2]: z outside the planning space [0.0, 1000.0] m, got 1200.0"),
    (lambda d: d["uavs"][0].update(target_geo=geo(6000.0, 4000.0, alt_m=300.0)),
     "uavs[0].target[0]: x outside the planning space [-5000.0, 5000.0] m, got 5999.99"),
])
def test_an_unreachable_target_is_refused(change, field):
    assert refused(change).startswith(field)


# -- 6. messages ---------------------------------------------------------------------------------
def test_prefix_once_and_plain_values():
    msg = refused(lambda d: d["no_fly"][0].update(radius_m=-5.0))
    assert msg == "no_fly[0]: radius_m must be > 0, got -5.0"
    msg = refused(lambda d: d["no_fly"][1].update(floor_m=9.0, ceiling_m=3.0))
    assert msg == "no_fly[1]: floor_m must be below ceiling_m, got 9.0 >= 3.0"
    assert plain(np.float64(91.0)) == "91.0" and plain(torch.tensor(2.5)) == "2.5"
    assert plain([np.int64(1), (np.float32(0.5),), {"a": np.arange(2)}]) == "[1, (0.5,), {'a': [0, 1]}]"
    assert len(plain(list(range(1000)))) == MAX_VALUE_CHARS and plain(list(range(1000))).endswith("...")
    assert prefixed("no_fly[0]", "no_fly[0]: bad") == "no_fly[0]: bad"
    assert prefixed("no_fly[0]", "no_fly[0].center: bad") == "no_fly[0].center: bad"
    assert prefixed("no_fly", "no_fly[3]: bad") == "no_fly[3]: bad"
    assert prefixed("no_fly[0]", "radar: bad") == "no_fly[0]: radar: bad"


def test_the_jacksboro_example_passes_the_rules():
    sc = Scenario.from_file(Path(__file__).resolve().parents[2] / "examples" / "jacksboro.toml")
    (x0, y0, _), (x1, y1, _) = sc.space_box
    assert zone_margin_m(sc.space) == pytest.approx(2400.0)
    # both radars and the settlement lie inside the area, the settlement's ring is simple
    assert [distance_to_box_m(z, (x0, y0, x1, y1)) for z in sc.zones] == [0.0, 0.0, 0.0]
    assert ring_problem(sc.no_fly_zones[0].rings_m) is None


def test_a_target_walled_off_in_a_hole_of_a_no_fly_zone():
    """A target inside a hole of a zone that spans every altitude, its start outside: every path
    crosses the zone. A ceiling below the space's leaves a way over it, and is accepted."""
    outer = [[3000.0, 3000.0], [5000.0, 3000.0], [5000.0, 5000.0], [3000.0, 5000.0]]
    hole = [[3800.0, 3800.0], [4200.0, 3800.0], [4200.0, 4200.0], [3800.0, 4200.0]]
    walled = {"polygon": outer, "holes": [hole], "name": "ring"}
    msg = refused(lambda d: d["no_fly"].append(walled))
    assert msg.startswith("uavs[0].target: lies in hole 0 of no-fly zone 'ring', which walls off every "
                          "altitude up to the space's ceiling, and its start lies outside that hole")
    top = base()["space"][2]
    d = base()
    d["no_fly"].append({**walled, "ceiling_m": top - 50.0})
    Scenario.from_dict(d)
    d = base()
    d["no_fly"].append({**walled, "floor_m": 50.0, "altitude_ref": "agl"})
    Scenario.from_dict(d)
