"""Dense feasibility check of final plans."""

import json

import pytest
import torch

from torchiso.uav import Scenario, check_plan
from torchiso.uav.feasibility import densify
from torchiso.uav.ground import Terrain


def level_plan(sc: Scenario, z: float) -> torch.Tensor:
    s = torch.tensor([u.start for u in sc.uavs], dtype=torch.float64)
    e = torch.tensor([u.target for u in sc.uavs], dtype=torch.float64)
    t = torch.linspace(0, 1, sc.n_points, dtype=torch.float64)[:, None]
    p = s[:, None] + t * (e - s)[:, None]
    p[:, 1:-1, 2] = z
    return p


def test_high_plan_is_feasible_and_json_ready():
    sc = Scenario.paper_case(1)
    r = check_plan(sc, level_plan(sc, 450.0))
    assert r["feasible"], r["violations"]
    assert r["violations"] == []
    json.dumps(r, allow_nan=False)
    lo, hi = r["time_intersection_s"]
    assert lo < r["arrival_time_s"] < hi
    for u in r["uavs"]:
        assert sc.v_min <= u["speed_mps"] <= sc.v_max
        assert u["cones_entered"] == []
        assert u["length_m"] == pytest.approx(u["speed_mps"] * r["arrival_time_s"])


def test_ground_level_plan_violates_clearance_and_cones():
    sc = Scenario.paper_case(1)
    r = check_plan(sc, level_plan(sc, 0.0))
    assert not r["feasible"]
    assert not r["uavs"][1]["clearance_ok"]
    assert 2 in r["uavs"][1]["cones_entered"]  # the 300 m peak at (50, 45) km
    # the cone is threat exposure (a cost): a warning; the clearance is the violation
    assert any("threat cone of peak 3" in v for v in r["warnings"])
    assert not any("threat cone" in v for v in r["violations"])
    assert any("UAV 2: terrain clearance" in v for v in r["violations"])
    json.dumps(r, allow_nan=False)


def test_clearance_is_checked_between_waypoints():
    # waypoints far from the 300 m peak, but the segment between them crosses its summit
    sc = Scenario.make([(30000.0, 45000.0, 0.0)], [(70000.0, 45000.0, 0.0)], n_waypoints=2)
    p = torch.tensor([[[30000.0, 45000.0, 0.0], [31000.0, 45000.0, 250.0],
                       [69000.0, 45000.0, 250.0], [70000.0, 45000.0, 0.0]]], dtype=torch.float64)
    r = check_plan(sc, p)
    u = r["uavs"][0]
    assert not u["clearance_ok"]
    assert u["min_clearance_at"][0] == pytest.approx(50000.0, abs=100.0)
    assert u["min_clearance_m"] == pytest.approx(250.0 - sc.terrain.height(
        torch.tensor(50000.0, dtype=torch.float64), torch.tensor(45000.0)).item(), abs=1.0)


def test_disjoint_time_windows():
    sc = Scenario.make([(1000.0, 1000.0, 0.0), (1000.0, 90000.0, 0.0)],
                       [(11000.0, 1000.0, 0.0), (41000.0, 90000.0, 0.0)],
                       terrain=Terrain(peaks=()))
    r = check_plan(sc, level_plan(sc, 200.0))
    assert not r["time_ok"]
    assert not r["feasible"]
    assert any("time windows" in v for v in r["violations"])


def test_separation_of_crossing_uavs():
    sc = Scenario.make([(10000.0, 50000.0, 0.0), (50000.0, 10000.0, 0.0)],
                       [(90000.0, 50000.0, 0.0), (50000.0, 90000.0, 0.0)],
                       terrain=Terrain(peaks=()))
    same = check_plan(sc, level_plan(sc, 300.0))
    # same length, same schedule: both at (50, 50) km at the same time
    assert same["min_separation_m"] < 60.0
    assert same["min_separation_pair"] == [0, 1]
    assert not same["separation_ok"] and not same["feasible"]
    layered = level_plan(sc, 300.0)
    layered[1, 1:-1, 2] = 450.0
    r = check_plan(sc, layered)
    assert r["separation_ok"] and r["feasible"], r["violations"]
    assert r["min_separation_m"] >= 100.0


def test_explicit_arrival_time_outside_speeds():
    sc = Scenario.paper_case(1)
    r = check_plan(sc, level_plan(sc, 450.0), arrival_time=100.0)
    assert not r["speeds_ok"] and not r["feasible"]


def test_densify_spacing():
    p = torch.tensor([[0.0, 0, 0], [1000.0, 0, 0], [1000.0, 120.0, 0]], dtype=torch.float64)
    d, arc = densify(p, 50.0)
    assert torch.equal(d[0], p[0]) and torch.equal(d[-1], p[-1])
    assert (arc[1:] - arc[:-1]).max().item() <= 50.0 + 1e-9
    assert arc[-1].item() == pytest.approx(1120.0)


def test_wrong_shape():
    sc = Scenario.paper_case(1)
    with pytest.raises(ValueError, match="paths"):
        check_plan(sc, level_plan(sc, 1.0)[:2])


@pytest.mark.parametrize(("outside_m", "reported"), [(0.0005, False), (0.05, True)])
def test_planning_space_tolerates_float32_rounding_only(outside_m, reported):
    # a float32 run of case 3 decoded a waypoint of UAV 1 (start at y = 1 km) to y = -0.5 mm
    sc = Scenario.paper_case(3)
    paths = level_plan(sc, 450.0)
    paths[0, 1, 1] = -outside_m
    r = check_plan(sc, paths)
    assert r["uavs"][0]["inside_space"] is not reported
    leaves = [v for v in r["violations"] if "leaves the planning space" in v]
    assert bool(leaves) is reported
    if reported:
        assert leaves[0].startswith("UAV 1: leaves the planning space by 0.05 m at")
        assert r["uavs"][0]["space_excess_m"] == pytest.approx(outside_m)


def test_space_tolerance_is_two_float32_ulps_of_the_extent_with_a_1_mm_floor():
    from torchiso.uav.feasibility import space_tolerance

    tol = space_tolerance((100000.0, 100000.0, 500.0)).tolist()
    assert tol[0] == tol[1] == pytest.approx(2 * 2.0**-23 * 2.0**17)  # 1.6 cm at 100 km
    assert tol[2] == 1e-3
