"""Mission export, read back with the real clients: pymavlink's MAVWPLoader and MAVSDK's
QGroundControl plan importer (offline, through a raw connection fed one heartbeat)."""

import json
import math

import numpy as np
import pytest
import torch

pytest.importorskip("pymap3d")

from torchiso.uav.geo import GeoOrigin  # noqa: E402
from torchiso.uav.ground import ElevationGrid  # noqa: E402
from torchiso.uav.mission import ExportError, export_mission  # noqa: E402
from torchiso.uav.zones import CircleZone, PolygonZone, zones_from_geojson  # noqa: E402

ORIGIN = GeoOrigin(36.6, -84.25, 0.0)
# ground rising 1 m per 100 m eastwards, 400 m at x = 0
TERRAIN = ElevationGrid.regular(
    np.tile(400.0 + 0.01 * (np.arange(101) * 100.0 - 5000.0 + 50.0), (101, 1)), -5000, -5000, 100, 100
).surface(dtype=torch.float64)
PATHS = np.array(
    [
        [[0, 0, 400], [500, 300, 520.25], [1500, 800, 560.5], [2500, 1000, 430]],
        [[0, 200, 400], [600, 600, 540], [1400, 1300, 580], [2400, 1600, 430]],
    ],
    dtype=np.float64,
)
ZONES = (
    CircleZone((1000.0, -800.0), 150.0, name="tower"),
    PolygonZone((((-800, 1500), (-300, 1500), (-300, 2200), (-800, 2200)),), ceiling_m=900.0, name="village"),
    CircleZone((2000.0, 3000.0), 400.0, kind="threat", name="radar"),
)


def _ground(x, y):
    return float(TERRAIN.height(torch.tensor(float(x)), torch.tensor(float(y))))


def _expected(frame):
    """(command, frame, lat, lon, alt) per navigation item, from the plan, independent of the
    writer (the speed items: tests/uav/test_export_legs.py)."""
    out = []
    for u in range(2):
        p = PATHS[u]
        lat, lon, _ = ORIGIN.to_geodetic(p[:, 0], p[:, 1])
        home = _ground(*p[0, :2])
        ref = home if frame == 3 else 0.0
        items = [(22, frame, lat[0], lon[0], max(p[0, 2], p[1, 2]) - ref)]
        items += [(16, frame, lat[k], lon[k], p[k, 2] - ref) for k in range(1, len(p))]
        items.append((21, frame, lat[-1], lon[-1], _ground(*p[-1, :2]) - ref))
        out.append((items, (lat[0], lon[0], home)))
    return out


@pytest.mark.parametrize(("frame", "mav_frame"), [("amsl", 0), ("relative", 3)])
def test_plan_and_waypoints_read_back(tmp_path, mission_raw, frame, mav_frame):
    mavwp = pytest.importorskip("pymavlink.mavwp")
    out = tmp_path / "mission"
    files = export_mission(
        PATHS,
        out,
        origin=ORIGIN,
        arrival_time_s=100.0,
        zones=ZONES,
        frame=frame,
        terrain=TERRAIN,
        rally_m=[[0, 0, 500.0]],
    )
    assert [f.name for f in files] == [
        "uav0.plan",
        "uav0.waypoints",
        "uav1.plan",
        "uav1.waypoints",
        "fleet.geojson",
    ]
    lengths = np.linalg.norm(np.diff(PATHS, axis=1), axis=-1).sum(-1)
    for u, (items, home) in enumerate(_expected(mav_frame)):
        # MAVSDK: mission items, integer degE7 coordinates, fence and rally
        data = mission_raw.import_qgroundcontrol_mission(str(out / f"uav{u}.plan"))
        got = [it for it in data.mission_items if it.command != 178]
        assert len(got) == len(items) == 5
        for it, (cmd, fr, lat, lon, alt) in zip(got, items, strict=True):
            assert (it.command, it.frame) == (cmd, fr)
            assert abs(it.x * 1e-7 - lat) <= 1e-7 and abs(it.y * 1e-7 - lon) <= 1e-7
            assert abs(it.z - alt) < 0.01
        # each leg at the horizontal part of the UAV's one 3-D speed, L / T
        speeds = [it for it in data.mission_items if it.command == 178]
        assert speeds[0].param1 == 1 and data.mission_items[1].command == 178
        d = np.diff(PATHS[u], axis=0)
        first = lengths[u] / 100.0 * math.hypot(*d[0, :2]) / np.linalg.norm(d[0])
        assert speeds[0].param2 == pytest.approx(first, abs=1e-5)
        assert math.isnan(got[1].param4)  # yaw: null in the file, NaN for the autopilot
        fence = data.geofence_items
        assert sorted({f.command for f in fence}) == [
            5002,
            5004,
        ]  # exclusion polygon vertices, exclusion circle
        assert sum(f.command == 5002 for f in fence) == 4 and len(fence) == 5  # threats are not fences
        (rally,) = data.rally_items
        assert abs(rally.z - (500.0 - home[2])) < 0.01  # relative to this UAV's home

        # pymavlink: home line 0 (AMSL), then the same items
        w = mavwp.MAVWPLoader()
        w.load(str(out / f"uav{u}.waypoints"))
        assert w.count() == len(data.mission_items) + 1
        h = w.wp(0)
        assert (h.command, h.frame) == (16, 0)
        assert abs(h.x - home[0]) < 1e-7 and abs(h.y - home[1]) < 1e-7 and abs(h.z - home[2]) < 0.01
        nav = [w.wp(k) for k in range(1, w.count()) if w.wp(k).command != 178]
        assert [wp.seq for wp in (w.wp(k) for k in range(w.count()))] == list(range(w.count()))
        for wp, (cmd, fr, lat, lon, alt) in zip(nav, items, strict=True):
            assert (wp.command, wp.frame) == (cmd, fr)
            assert abs(wp.x - lat) < 1e-7 and abs(wp.y - lon) < 1e-7 and abs(wp.z - alt) < 0.01
        for line in (out / f"uav{u}.waypoints").read_text().splitlines()[1:]:
            assert len(line.split("\t")) == 12

    plan = json.loads((out / "uav0.plan").read_text())
    assert plan["fileType"] == "Plan" and plan["version"] == 1 and plan["mission"]["version"] == 2
    assert plan["mission"]["firmwareType"] == 12 and plan["rallyPoints"]["version"] == 2
    poly = plan["geoFence"]["polygons"][0]["polygon"]
    assert len(poly) == 4 and poly[0] != poly[-1]
    # clockwise on the map: negative shoelace area in (lon, lat)
    area = sum(a[1] * b[0] - b[1] * a[0] for a, b in zip(poly, poly[1:] + poly[:1], strict=False))
    assert area < 0
    assert "NaN" not in (out / "uav0.plan").read_text()


def test_fleet_geojson(tmp_path):
    with pytest.warns(UserWarning, match="does not arrive together"):
        export_mission(PATHS, tmp_path, origin=ORIGIN, speeds_mps=[30.0, 31.0], zones=ZONES, terrain=TERRAIN)
    fc = json.loads((tmp_path / "fleet.geojson").read_text())
    lines = [f for f in fc["features"] if f["geometry"]["type"] == "LineString"]
    assert len(lines) == 2 and len(lines[0]["geometry"]["coordinates"]) == 4
    lon, lat, alt = lines[0]["geometry"]["coordinates"][1]
    x, y, z = ORIGIN.to_local(lat, lon, alt)
    assert abs(x - 500) < 1e-6 and abs(y - 300) < 1e-6 and z == 520.25
    zone_features = [f for f in fc["features"] if f["properties"].get("kind")]
    back = zones_from_geojson({"type": "FeatureCollection", "features": zone_features}, ORIGIN)
    assert [z.name for z in back] == ["tower", "village", "radar"] and back[1].ceiling_m == 900.0


def test_errors_and_atomicity(tmp_path):
    with pytest.raises(ExportError, match="^origin: required"):
        export_mission(PATHS, tmp_path / "a", origin=None, arrival_time_s=100.0)
    bad = PATHS.copy()
    bad[1, 2, 1] = np.nan
    with pytest.raises(ExportError, match="paths: non-finite value nan at uav 1 point 2 axis 1"):
        export_mission(bad, tmp_path / "a", origin=ORIGIN, arrival_time_s=100.0)
    crossing = (CircleZone((1500.0, 800.0), 100.0, floor_m=0.0, ceiling_m=300.0, name="low"),)
    with pytest.raises(ExportError, match="crosses the footprint of no-fly 'low'"):
        export_mission(PATHS, tmp_path / "a", origin=ORIGIN, arrival_time_s=100.0, zones=crossing)
    with pytest.raises(ExportError, match="give exactly one"):
        export_mission(PATHS, tmp_path / "a", origin=ORIGIN)
    assert not (tmp_path / "a").exists()
    # an existing directory: a failure leaves what was there untouched and no temporary files
    d = tmp_path / "b"
    d.mkdir()
    (d / "uav0.plan").write_text("old")
    with pytest.raises(ExportError):
        export_mission(PATHS, d, origin=ORIGIN, arrival_time_s=100.0, names=["x", "x"])
    assert [p.name for p in d.iterdir()] == ["uav0.plan"] and (d / "uav0.plan").read_text() == "old"
    export_mission(torch.as_tensor(PATHS), d, origin=ORIGIN, arrival_time_s=100.0)
    assert sorted(p.name for p in d.iterdir()) == sorted(
        ["uav0.plan", "uav0.waypoints", "uav1.plan", "uav1.waypoints", "fleet.geojson"]
    )


def test_first_waypoint_below_the_launch_site_takes_off_to_the_start(tmp_path):
    mavwp = pytest.importorskip("pymavlink.mavwp")
    valley = np.array(PATHS, dtype=np.float64).copy()
    home = _ground(valley[0, 0, 0], valley[0, 0, 1])
    valley[0, 0, 2] = home + 50.0  # the start, 50 m above its launch site
    valley[0, 1, 2] = home - 5.0  # the first waypoint lower than the launch site (a valley)
    export_mission(valley, tmp_path / "m", origin=ORIGIN, arrival_time_s=2000.0, terrain=TERRAIN)
    w = mavwp.MAVWPLoader()
    w.load(str(tmp_path / "m" / "uav0.waypoints"))
    takeoff = w.wp(1)
    assert takeoff.command == 22 and takeoff.z == pytest.approx(home + 50.0, abs=0.01)
    valley[0, 0, 2] = valley[0, 1, 2] = home - 1.0
    with pytest.raises(ExportError, match="take-off altitude .* is not above its start ground"):
        export_mission(valley, tmp_path / "n", origin=ORIGIN, arrival_time_s=2000.0, terrain=TERRAIN)


FAR_POINT = PATHS.copy()
FAR_POINT[1, 2, 1] += 3e6  # 3000 km north


@pytest.mark.parametrize(("paths", "zones", "message"), [
    (PATHS, (CircleZone((3e6, 0.0), 100.0, name="far"),), "zones: no-fly 'far' centre: (3000000.0, 0.0) m"),
    (PATHS, (PolygonZone((((0.0, -500.0), (3e6, -500.0), (0.0, -490.0)),), name="sliver"),),
     "zones: no-fly 'sliver' vertices[1]: (3000000.0, -500.0) m"),
    (PATHS, (CircleZone((3e6, 0.0), 100.0, kind="threat", name="site"),), "zones: threat 'site' centre"),
    (FAR_POINT, (), "paths[1, 2]: (1400.0, 3001300.0) m"),
])
def test_a_point_that_would_move_through_lat_lon_is_refused(tmp_path, paths, zones, message):
    d = tmp_path / "missions"
    d.mkdir()
    (d / "uav0.plan").write_text("the mission flown yesterday")
    with pytest.raises(ExportError) as err:
        export_mission(paths, d, origin=ORIGIN, arrival_time_s=100.0, zones=zones, terrain=TERRAIN)
    msg = str(err.value)
    assert msg.startswith(message) and "\n" not in msg
    assert "through latitude/longitude and back (more than 1 m)" in msg
    assert msg.endswith("nothing was written")
    # nothing overwritten, nothing left behind
    assert [p.name for p in d.iterdir()] == ["uav0.plan"]
    assert (d / "uav0.plan").read_text() == "the mission flown yesterday"
    assert [p.name for p in tmp_path.iterdir()] == ["missions"]


def test_fence_vertices_come_back_to_the_micrometre(tmp_path):
    export_mission(PATHS, tmp_path / "m", origin=ORIGIN, arrival_time_s=100.0, zones=ZONES, terrain=TERRAIN)
    plan = json.loads((tmp_path / "m" / "uav0.plan").read_text())
    lat, lon = np.array(plan["geoFence"]["polygons"][0]["polygon"]).T
    x, y, _ = ORIGIN.to_local(lat, lon)
    # clockwise: the counter-clockwise ring given, reversed
    ring = np.array(ZONES[1].outer_m)[::-1]
    assert np.abs(x - ring[:, 0]).max() < 1e-6 and np.abs(y - ring[:, 1]).max() < 1e-6
    (circle,) = plan["geoFence"]["circles"]
    x, y, _ = ORIGIN.to_local(*circle["circle"]["center"])
    assert abs(x - 1000.0) < 1e-6 and abs(y + 800.0) < 1e-6
