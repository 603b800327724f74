"""Scenarios over elevation data with a geographic origin and declared zones: the file keys, the
cost on the raster ground, no-fly zones as violations, the Jacksboro example."""

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("pymap3d")

from torchiso.uav import PlanningProblem, Scenario, ScenarioError, check_plan  # noqa: E402
from torchiso.uav.geo import GeoOrigin  # noqa: E402
from torchiso.uav.ground import RasterTerrain  # noqa: E402
from torchiso.uav.zones import CircleZone, PolygonZone  # noqa: E402

ORIGIN = GeoOrigin(36.6, -84.25, 400.0)
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "jacksboro.toml"


def ridge(x, y):
    """The synthetic DEM: a north-south ridge 200 m above a 300 m plain, at x = 0."""
    return 300.0 + 200.0 * np.exp(-((np.asarray(x) / 1500.0) ** 2)) + 0.0 * np.asarray(y)


def write_dem(directory: Path) -> Path:
    # 100 x 80 cells of 100 m, west edge -5000 m, south edge -4000 m; row 0 north; centres
    xs = -5000.0 + 50.0 + 100.0 * np.arange(100)
    ys = 4000.0 - 50.0 - 100.0 * np.arange(80)
    gx, gy = np.meshgrid(xs, ys)
    path = directory / "ridge.npy"
    np.save(path, ridge(gx, gy))
    return path


def geo(x, y, **alt):
    lat, lon, _ = ORIGIN.to_geodetic(x, y)
    return {"lat_deg": float(lat), "lon_deg": float(lon), **alt}


def scenario_dict(directory: Path) -> dict:
    return {
        "name": "ridge",
        "origin": {"lat_deg": ORIGIN.lat_deg, "lon_deg": ORIGIN.lon_deg, "alt_m": ORIGIN.alt_m},
        "terrain": {"source": "array", "path": str(write_dem(directory)),
                    "georef": {"west_m": -5000.0, "south_m": -4000.0, "dx_m": 100.0}},
        "v_min": 10.0, "v_max": 15.0, "n_waypoints": 6, "samples_per_segment": 10,
        "clearance_m": 20.0,
        "no_fly": [{"center": [0.0, 2500.0], "radius_m": 600.0, "name": "tower"}],
        "threats": [{"center_geo": geo(0.0, -1000.0), "radius_m": 800.0, "name": "radar"}],
        "uavs": [
            {"start_geo": geo(-4000.0, 2000.0, agl_m=50.0), "target_geo": geo(4000.0, 2500.0, agl_m=50.0),
             "safe_altitude": 120.0},
            {"start": [-4000.0, -2000.0, 400.0], "target": [4000.0, -1500.0, 400.0],
             "safe_altitude": 170.0},
        ],
    }


@pytest.fixture()
def ridge_scenario(tmp_path) -> Scenario:
    return Scenario.from_dict(scenario_dict(tmp_path))


def test_raster_scenario_keys(ridge_scenario):
    sc = ridge_scenario
    assert isinstance(sc.terrain, RasterTerrain) and sc.raster and sc.cone_peaks == ()
    # the space is the data's area, the ceiling 500 m above its highest ground (rounded up)
    assert sc.space_min == (-5000.0, -4000.0)
    assert sc.space == (10000.0, 8000.0, 1000.0)
    s = sc.uavs[0].start
    assert s[0] == pytest.approx(-4000.0, abs=1e-6) and s[1] == pytest.approx(2000.0, abs=1e-6)
    assert s[2] == pytest.approx(float(sc.terrain.grid.height(s[0], s[1])) + 50.0, abs=1e-9)
    (tower,) = sc.no_fly_zones
    (radar,) = sc.threat_zones
    assert isinstance(tower, CircleZone) and tower.name == "tower"
    assert radar.center_m == pytest.approx((0.0, -1000.0), abs=1e-6)
    again = Scenario.from_dict(json.loads(json.dumps(sc.to_dict())))
    assert again == sc


def test_relative_paths_and_geojson(tmp_path):
    d = scenario_dict(tmp_path)
    d["terrain"]["path"] = "ridge.npy"
    ring = [geo(x, y) for x, y in ((-500, -3500), (500, -3500), (500, -2500), (-500, -2500))]
    coords = [[p["lon_deg"], p["lat_deg"]] for p in ring]
    (tmp_path / "zones.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "depot"},
         "geometry": {"type": "Polygon", "coordinates": [coords + coords[:1]]}}]}))
    d["zones"] = {"geojson": "zones.geojson"}
    f = tmp_path / "s.json"
    f.write_text(json.dumps(d))
    sc = Scenario.from_file(f)
    names = [z.name for z in sc.no_fly_zones]
    assert names == ["depot", "tower"]  # the GeoJSON first, then the tables
    assert isinstance(sc.no_fly_zones[0], PolygonZone)
    assert Scenario.from_dict(sc.to_dict()) == sc


@pytest.mark.parametrize(("change", "needle"), [
    (lambda d: d.update(space=[20000.0, 8000.0, 1000.0]), "ridge.npy: the file covers only part of the"),
    (lambda d: d.update(space=[10000.0, 8000.0, 450.0], space_min=[-5000.0, -4000.0]), "space[2]"),
    (lambda d: d["uavs"][1].update(start=[-4000.0, -2000.0, 310.0]), "uavs[1].start[2]"),
    (lambda d: d.pop("origin"), "needs the scenario's [origin]"),
    (lambda d: d["uavs"][0]["start_geo"].update(alt_m=500.0), "uavs[0].start_geo"),
    (lambda d: d["terrain"].update(source="srtm"), "terrain: source"),
    (lambda d: d["terrain"].update(path="missing.npy"), "missing.npy: no such file"),
    (lambda d: d["no_fly"][0].update(radius_m=-1.0), "no_fly[0]"),
    (lambda d: d["threats"][0].update(polygon=[[0, 0], [1, 0], [0, 1]]), "threats[0]"),
    (lambda d: d.update(zones={"geojson": "z.geojson"}) or d.pop("origin"), "origin"),
])
def test_errors_are_one_line_naming_the_field(tmp_path, change, needle):
    d = scenario_dict(tmp_path)
    change(d)
    with pytest.raises(ScenarioError) as err:
        Scenario.from_dict(d, base_dir=tmp_path)
    msg = str(err.value)
    assert needle in msg and "\n" not in msg


def test_far_origin_warns(tmp_path):
    d = scenario_dict(tmp_path)
    d["terrain"]["georef"] = {"west_m": 20000.0, "south_m": -4000.0, "dx_m": 100.0}
    d["uavs"] = [{"start": [21000.0, -2000.0, 400.0], "target": [29000.0, -1500.0, 400.0]}]
    d.pop("threats")
    d.pop("no_fly")
    with pytest.warns(UserWarning, match="km from the origin"):
        Scenario.from_dict(d)
    d.pop("origin")  # a plain metric frame: nothing to warn about
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Scenario.from_dict(d)


def test_cost_and_encoding_read_the_raster_ground(ridge_scenario):
    pb = PlanningProblem(ridge_scenario, dtype=torch.float64)
    grid = ridge_scenario.terrain.grid
    # the above-terrain encoding stands the waypoints on the grid's bilinear surface
    x = torch.zeros(2, pb.dim, dtype=torch.float64)
    x[:, pb.scenario.n_waypoints:] = 77.0
    paths = pb.decode(x)
    wp = paths[:, 1:-1].numpy()
    assert np.allclose(wp[..., 2], grid.height(wp[..., 0], wp[..., 1]) + 77.0, atol=1e-9)
    # a straight line at 400 m goes through the 500 m ridge: a collision; at 900 m it clears
    def straight(z):
        s = torch.tensor([u.start for u in pb.scenario.uavs], dtype=torch.float64)
        e = torch.tensor([u.target for u in pb.scenario.uavs], dtype=torch.float64)
        t = torch.linspace(0, 1, pb.scenario.n_points, dtype=torch.float64)[:, None]
        p = s[:, None] + t * (e - s)[:, None]
        p[:, 1:-1, 2] = z
        return p
    low, high = pb.evaluate(straight(400.0)), pb.evaluate(straight(900.0))
    assert (low.collision > 0).all() and (high.collision == 0).all()
    assert (low.single > 1).all()


def straight_above_the_ridge(sc):
    """Every UAV on its straight line, the free waypoints at 800 m: above the ridge, so that only
    the zones matter; ``(U, n+2, 3)`` float64."""
    s = torch.tensor([u.start for u in sc.uavs], dtype=torch.float64)
    e = torch.tensor([u.target for u in sc.uavs], dtype=torch.float64)
    t = torch.linspace(0, 1, sc.n_points, dtype=torch.float64)[:, None]
    paths = s[:, None] + t * (e - s)[:, None]
    paths[:, 1:-1, 2] = 800.0
    return paths


def test_zones_in_cost_and_check(ridge_scenario):
    sc = ridge_scenario
    pb = PlanningProblem(sc, dtype=torch.float64)
    paths = straight_above_the_ridge(sc)
    cost = pb.evaluate(paths)
    # UAV 1's straight line crosses the tower's no-fly circle; UAV 2's the radar site
    assert cost.no_fly[0] > 0 and cost.no_fly[1] == 0
    assert cost.single[0] > 1 > cost.single[1]
    assert cost.threat[1] > 0 and cost.threat[0] == 0
    report = check_plan(sc, paths)
    assert not report["feasible"]
    assert any("no-fly zone 'tower'" in v for v in report["violations"])
    assert any("threat site 'radar'" in w for w in report["warnings"])
    assert report["uavs"][0]["no_fly_depth_m"][0] == pytest.approx(600.0 - 250.0, abs=5.0)
    # the autograd twin gives the same cost, and gradients through the grid and the zones
    xp = paths.clone().requires_grad_(True)
    twin = pb.evaluate(xp)
    torch.testing.assert_close(twin.total, cost.total)
    torch.testing.assert_close(twin.no_fly, cost.no_fly)
    twin.total.backward()
    assert torch.isfinite(xp.grad).all() and xp.grad.abs().sum() > 0


def test_zone_terms_against_the_zone_set(ridge_scenario):
    """The cost's zone terms are the depths of ZoneSet summed: the threat sites' penetration over
    the samples, the no-fly depth plus the margin over the samples and the free waypoints."""
    from torchiso.uav.cost import sample_points

    sc = ridge_scenario
    pb = PlanningProblem(sc, dtype=torch.float64)
    paths = straight_above_the_ridge(sc)
    paths[0, 3, :2] = torch.tensor([0.0, 2500.0], dtype=torch.float64)  # a waypoint in the tower
    cost = pb.evaluate(paths)
    cp = pb.params
    samples = sample_points(paths, sc.samples_per_segment)  # (U, S, m, 3)
    no_fly = torch.relu(cp.no_fly.depth(samples).amax(-1) + cp.no_fly_margin_m).sum((-2, -1))
    no_fly = no_fly + torch.relu(cp.no_fly.depth(paths[:, 1:-1]).amax(-1) + cp.no_fly_margin_m).sum(-1)
    torch.testing.assert_close(cost.no_fly, no_fly)
    assert cost.no_fly[0] > 0
    torch.testing.assert_close(cost.threat, cp.threat_zones.penetration(samples).sum((-2, -1)))


def test_jacksboro_example_plan_is_feasible():
    pytest.importorskip("matplotlib")
    from torchiso.uav.planner import plan

    sc = Scenario.from_file(EXAMPLE)
    assert sc.raster and sc.origin is not None and len(sc.no_fly_zones) == 1 and len(sc.threat_zones) == 2
    result = plan(sc, "iso", 50, 100, seed=0)
    report = check_plan(sc, result.paths)
    assert report["feasible"], report["violations"]
    assert all(max(u["no_fly_depth_m"]) == 0.0 for u in report["uavs"])
    assert all(u["min_clearance_m"] > 0 for u in report["uavs"])
    straight = [math.dist(u.start, u.target) for u in sc.uavs]
    assert all(u["length_m"] >= d for u, d in zip(report["uavs"], straight, strict=True))


def test_recording_meshes_the_dem_and_maps_the_plan(tmp_path):
    pytest.importorskip("rerun")
    pytest.importorskip("matplotlib")
    from torchiso.monitors.rerun import RerunRecorder, read_rows, read_static
    from torchiso.uav.planner import Planner

    sc = Scenario.from_file(EXAMPLE)
    path = tmp_path / "plan.rrd"
    planner = Planner(sc, "iso", 8, 3, seed=0)
    with RerunRecorder(path, vertical_exaggeration=1.0) as rec:
        rec.attach(planner)
        result = planner.run()
    # the terrain mesh is the DEM as the cost sees it (display units: km)
    v = np.array(read_static(path, "world/terrain", "Mesh3D:vertex_positions"), dtype=np.float64) * 1e3
    assert v[:, 0].min() == pytest.approx(-12000.0, abs=1.0)
    assert v[:, 1].max() == pytest.approx(12000.0, abs=1.0)
    np.testing.assert_allclose(v[:, 2], sc.terrain.grid.height(v[:, 0], v[:, 1]), atol=0.1)
    assert len(read_static(path, "world/zones/no_fly", "LineStrips3D:strips")) == 2  # floor, ceiling
    assert len(read_static(path, "world/zones/threat", "LineStrips3D:strips")) == 4
    # the map view: starts and the best paths per logged generation in latitude/longitude
    starts = np.array(read_static(path, "map/starts", "GeoPoints:positions"))
    lat, lon, _ = sc.origin.to_geodetic(*np.array([u.start for u in sc.uavs])[:, :2].T)
    np.testing.assert_allclose(starts, np.column_stack([lat, lon]), atol=1e-9)
    gens, rows = read_rows(path, "map/paths", "GeoLineStrings:line_strings")
    assert gens.tolist() == [1, 2, 3]
    p = result.paths.double().numpy()
    lat, lon, _ = sc.origin.to_geodetic(p[..., 0], p[..., 1])
    np.testing.assert_allclose(np.array(rows[-1]), np.stack([lat, lon], -1), atol=1e-7)
