"""A small mission flown in seconds: three UAVs crossing 10 km of the paper's terrain, with a
geographic origin (for the mission updates), and its events."""

from __future__ import annotations

import pytest

from torchiso.uav.closedloop import events_from_dict
from torchiso.uav.scenario import Scenario

SCENARIO = {
    "name": "small crossing",
    "space": [12000.0, 12000.0, 600.0],
    "v_min": 40.0,
    "v_max": 60.0,
    "n_waypoints": 4,
    "uavs": [
        {"start": [500.0, 2000.0, 100.0], "target": [11000.0, 2500.0, 100.0], "safe_altitude": 150.0},
        {"start": [500.0, 6000.0, 100.0], "target": [11000.0, 6000.0, 100.0], "safe_altitude": 200.0},
        {"start": [500.0, 10000.0, 100.0], "target": [11000.0, 9500.0, 100.0], "safe_altitude": 250.0},
    ],
}
ORIGIN = {"lat_deg": 36.5, "lon_deg": -84.2, "alt_m": 0.0}

EVENTS = {"events": [
    {"kind": "no_fly", "name": "pop-up", "at_s": 40.0, "known_s": 45.0, "center": [6500.0, 6000.0],
     "radius_m": 900.0},
    {"kind": "lose_uav", "uav": 3, "at_s": 60.0, "known_s": 70.0},
    {"kind": "move_target", "uav": 1, "at_s": 80.0, "target": [11000.0, 1500.0, 100.0]},
    {"kind": "wind", "at_s": 90.0, "speed_mps": 5.0, "from_deg": 270.0},
]}

#: A re-plan that ends at its generation cap, well inside its deadline: a deterministic mission.
QUICK = {"replan_budget_s": 2.0, "replan_iters": 4, "pop": 8, "plan_iters": 15}


@pytest.fixture
def scenario_dict() -> dict:
    return {**SCENARIO, "origin": ORIGIN}


@pytest.fixture
def events_dict() -> dict:
    return EVENTS


@pytest.fixture
def quick() -> dict:
    return dict(QUICK)


@pytest.fixture
def scenario(scenario_dict) -> Scenario:
    return Scenario.from_dict(scenario_dict)


@pytest.fixture
def events(scenario):
    return events_from_dict(EVENTS, scenario)
