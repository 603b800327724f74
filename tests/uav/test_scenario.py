"""Scenario construction, files and validation."""

import copy
import json
from pathlib import Path

import pytest

from torchiso.uav import Scenario, ScenarioError, default_safe_altitudes
from torchiso.uav.scenario import UAV

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "scenario_example.toml"


def base_dict():
    return {
        "uavs": [
            {"start": [1000.0, 1000.0, 0.0], "target": [100000.0, 30000.0, 70.0]},
            {"start": [1000.0, 30000.0, 0.0], "target": [100000.0, 40000.0, 70.0]},
        ]
    }


def test_paper_cases_in_metres():
    c1 = Scenario.paper_case(1)
    assert c1.n_uavs == 3
    assert c1.uavs[0].start == (1000.0, 1000.0, 0.0)
    assert c1.uavs[2].target == (100000.0, 50000.0, 70.0)
    c2 = Scenario.paper_case(2)
    assert c2.n_uavs == 4 and c2.uavs[3].target == (80000.0, 85000.0, 100.0)
    c3 = Scenario.paper_case(3)
    assert c3.n_uavs == 6 and c3.uavs[4].start == (1000.0, 75000.0, 0.0)
    for sc in (c1, c2, c3):
        assert sc.space == (100000.0, 100000.0, 500.0)
        assert sc.weights == (0.4, 0.2, 0.1, 0.2, 0.1)
        assert (sc.v_min, sc.v_max, sc.n_waypoints) == (40.0, 60.0, 10)
        alts = [u.safe_altitude for u in sc.uavs]
        assert len(set(alts)) == len(alts)  # one altitude layer per UAV
    with pytest.raises(ValueError, match="case"):
        Scenario.paper_case(4)


def test_default_layers():
    assert default_safe_altitudes(3) == (100.0, 150.0, 200.0)
    assert default_safe_altitudes(6) == (100.0, 150.0, 200.0, 250.0, 300.0, 350.0)
    ten = default_safe_altitudes(10)
    assert ten[0] == 100.0 and ten[-1] == pytest.approx(350.0)
    assert all(b > a for a, b in zip(ten, ten[1:], strict=False))


def test_example_file_is_case_1(tmp_path):
    sc = Scenario.from_file(EXAMPLE)
    assert sc == Scenario.paper_case(1)
    p = tmp_path / "s.json"
    p.write_text(json.dumps(sc.to_dict()))
    assert Scenario.from_file(p) == sc
    assert Scenario.from_dict(sc.to_dict()) == sc


def test_defaults_from_minimal_dict():
    sc = Scenario.from_dict(base_dict())
    assert sc.n_uavs == 2 and sc.terrain == Scenario.paper_case(1).terrain
    assert [u.safe_altitude for u in sc.uavs] == [100.0, 150.0]
    d = base_dict()
    d["terrain"] = {"peaks": []}
    assert Scenario.from_dict(d).terrain.peaks == ()


def _raises(d, field):
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(d)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(field), msg
    return msg


def test_start_and_target_outside_space():
    d = base_dict()
    d["uavs"][0]["start"] = [-5.0, 1000.0, 0.0]
    assert "-5.0" in _raises(d, "uavs[0].start[0]")
    d = base_dict()
    d["uavs"][1]["target"] = [100000.0, 40000.0, 600.0]
    assert "600.0" in _raises(d, "uavs[1].target[2]")
    d = base_dict()
    d["space"] = [50000.0, 50000.0, 500.0]
    _raises(d, "uavs[0].target[0]")


def test_speeds():
    d = base_dict()
    d["v_min"], d["v_max"] = 60.0, 40.0
    assert "40.0" in _raises(d, "v_max")
    d["v_min"], d["v_max"] = 50.0, 50.0
    _raises(d, "v_max")
    d["v_min"], d["v_max"] = -1.0, 40.0
    assert "-1.0" in _raises(d, "v_min")


def test_weights():
    d = base_dict()
    d["weights"] = [0.5, 0.2, 0.1, 0.3, -0.1]
    assert "-0.1" in _raises(d, "weights[4]")
    d["weights"] = [0.4, 0.2, 0.1, 0.2, 0.2]
    assert "sum" in _raises(d, "weights")
    d["weights"] = [0.4, 0.2, 0.1, 0.2 + 5e-7, 0.1]  # within tolerance
    Scenario.from_dict(d)
    d["weights"] = [0.5, 0.5]
    _raises(d, "weights")


def test_non_finite_numbers():
    for bad in (float("nan"), float("inf"), -float("inf")):
        d = base_dict()
        d["d_t_min"] = bad
        _raises(d, "d_t_min")
    d = base_dict()
    d["uavs"][0]["start"] = [1000.0, float("nan"), 0.0]
    assert "nan" in _raises(d, "uavs[0].start[1]")
    d = base_dict()
    d["terrain"] = {"peaks": [{"height": float("inf"), "center": [0, 0], "slope_km": [1, 1]}]}
    _raises(d, "terrain.peaks[0].height")


def test_unknown_keys():
    d = base_dict()
    d["v_mni"] = 40.0
    assert "v_mni" in _raises(d, "v_mni")
    d = base_dict()
    d["uavs"][1]["speed"] = 3
    _raises(d, "uavs[1].speed")
    d = base_dict()
    d["terrain"] = {"h": 1.0}
    _raises(d, "terrain.h")
    d = base_dict()
    d["terrain"] = {"peaks": [{"height": 1.0, "center": [0, 0], "slope_km": [1, 1], "x": 0}]}
    _raises(d, "terrain.peaks[0].x")


def test_uav_count():
    d = base_dict()
    d["uavs"] = []
    _raises(d, "uavs")
    del d["uavs"]
    _raises(d, "uavs")
    with pytest.raises(ScenarioError, match="^uavs"):
        Scenario(uavs=())


def test_wrong_types():
    d = base_dict()
    d["v_min"] = "40"
    assert "'40'" in _raises(d, "v_min")
    d = base_dict()
    d["n_waypoints"] = 2.5
    _raises(d, "n_waypoints")
    d["n_waypoints"] = True
    _raises(d, "n_waypoints")
    d["n_waypoints"] = 0
    _raises(d, "n_waypoints")
    d = base_dict()
    d["uavs"][0]["start"] = "here"
    _raises(d, "uavs[0].start")
    d = base_dict()
    d["uavs"] = {"start": [0, 0, 0]}
    _raises(d, "uavs")
    d = base_dict()
    d["space"] = [1.0, 2.0]
    _raises(d, "space")
    d = base_dict()
    d["terrain"] = [1, 2]
    _raises(d, "terrain")
    d = base_dict()
    d["uavs"][0]["safe_altitude"] = None
    _raises(d, "uavs[0].safe_altitude")


def test_other_ranges():
    d = base_dict()
    d["cone_slope_deg"] = 90.0
    _raises(d, "cone_slope_deg")
    d = base_dict()
    d["uavs"][0]["safe_altitude"] = 900.0
    _raises(d, "uavs[0].safe_altitude")
    d = base_dict()
    d["uavs"][0]["target"] = [1000.0, 1000.0, 70.0]
    _raises(d, "uavs[0].target")


def test_constructor_validates_too():
    good = Scenario.paper_case(1)
    with pytest.raises(ScenarioError, match=r"^v_min"):
        Scenario(uavs=good.uavs, v_min=0.0)
    with pytest.raises(ScenarioError, match=r"^uavs\[0\].start\[1\]"):
        Scenario(uavs=(UAV((0.0, 1e6, 0.0), (1.0, 2.0, 3.0), 100.0),))


def test_file_errors(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("x")
    with pytest.raises(ScenarioError, match="path"):
        Scenario.from_file(p)
    p = tmp_path / "s.toml"
    p.write_text("v_min = = 3")
    with pytest.raises(ScenarioError, match="invalid TOML"):
        Scenario.from_file(p)
    p = tmp_path / "s.json"
    d = copy.deepcopy(base_dict())
    d["weights"] = [1, 0, 0, 0, 0.5]
    p.write_text(json.dumps(d))
    with pytest.raises(ScenarioError, match="^weights"):
        Scenario.from_file(p)


def test_clearance_round_trip_and_validation():
    assert Scenario.paper_case(1).clearance_m == 10.0  # the default
    assert Scenario.paper_case(1).to_dict()["clearance_m"] == 10.0
    d = base_dict()
    d["clearance_m"] = 25.0
    sc = Scenario.from_dict(d)
    assert sc.clearance_m == 25.0 and sc.to_dict()["clearance_m"] == 25.0
    assert Scenario.from_dict(sc.to_dict()) == sc
    d["clearance_m"] = 0.0  # no margin is allowed
    assert Scenario.from_dict(d).clearance_m == 0.0
    for bad in (-1.0, 500.0, 900.0, float("nan")):
        d["clearance_m"] = bad
        assert repr(bad) in _raises(d, "clearance_m")
    d["clearance_m"] = "10"
    _raises(d, "clearance_m")
    with pytest.raises(ScenarioError, match="^clearance_m"):
        Scenario.paper_case(1, clearance_m=-5.0)


def test_scenario_is_data_only():
    sc = Scenario.paper_case(1)
    for name in ("encoding", "evaluate", "path_terms", "fleet_fitness", "objective"):
        with pytest.raises(AttributeError, match="PlanningProblem") as info:
            getattr(sc, name)
        assert "\n" not in str(info.value)
    with pytest.raises(AttributeError, match="no attribute"):
        sc.no_such_thing  # noqa: B018
