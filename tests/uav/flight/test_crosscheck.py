"""The batched simulation against JSBSim: short missions exported with the aircraft's measured
envelope, read back from the ``.waypoints`` file and flown in both, agree on the arrival and the
track within the envelope, on the time gained on a descent steeper than the glide (the
simulation's energy model), and in a 5 m/s headwind and tailwind.

Tolerances, with the values measured beside them (JSBSim dt 1/60 s, simulation dt 0.05 s):
within the envelope the arrivals were 0.10-0.18 s after the plan and 0.04-0.22 s apart, the
tracks at most 2.4-2.9 m apart (etrainer25) and 19 m (c172x at 50 m/s, 0.4 s of flight); on a
-8 and -9 degree descent both were 5.5-6.5 s early, 0.6 s apart; in the wind the arrivals were
0.08 s (headwind) and 0.32 s (tailwind, both at the airspeed floor, 3.9-4.2 s early) apart and
the tracks 1.3 and 4.7 m.
"""

import math
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("jsbsim")
pytest.importorskip("pymavlink")

from torchiso.uav.flight.crosscheck import compare  # noqa: E402
from torchiso.uav.flight.jsbsim import legs_from_waypoints  # noqa: E402
from torchiso.uav.flight.jsbsim.envelopes import ENVELOPES, MARGIN_DEG, measured_envelope  # noqa: E402
from torchiso.uav.geo import GeoOrigin  # noqa: E402
from torchiso.uav.mission import export_mission  # noqa: E402

ORIGIN = GeoOrigin(36.6, -84.25, 300.0)


class _Flat:
    """Level ground at ``ground_m`` above sea level (the export's climb-out and landing)."""

    def __init__(self, ground_m: float) -> None:
        self.ground_m = ground_m

    def height(self, x_m, y_m):
        return torch.full_like(torch.as_tensor(x_m, dtype=torch.float64), self.ground_m)


def _path(speed_mps: float, legs: list[tuple[float, float, float]], z0_m: float) -> np.ndarray:
    """Waypoints ``(P, 3)`` from ``(seconds at speed, turn left degrees, slope degrees)`` legs."""
    pts, heading = [np.array([0.0, 0.0, z0_m])], 0.0
    for seconds, turn_deg, slope_deg in legs:
        heading += math.radians(turn_deg)
        d = seconds * speed_mps
        pts.append(pts[-1] + [d * math.cos(heading), d * math.sin(heading),
                              d * math.tan(math.radians(slope_deg))])
    return np.stack(pts)


def _fly(tmp_path, aircraft, speed_mps, legs, z0_m, agl_m, *, envelope=None, wind_mps=(0.0, 0.0)):
    """Export the mission with the aircraft's envelope, read it back and fly it in both."""
    ground = z0_m - agl_m
    files = export_mission(torch.tensor(_path(speed_mps, legs, z0_m))[None], tmp_path, origin=ORIGIN,
                           leg_speeds_mps=torch.full((1, len(legs)), speed_mps),
                           vehicles=[envelope or ENVELOPES[aircraft]], vehicle="fixed_wing",
                           terrain=_Flat(ground), formats=["wpl"])
    mission = legs_from_waypoints(files[0], origin=ORIGIN)
    np.testing.assert_allclose(mission.ground_speeds_mps, speed_mps)
    return compare(mission.waypoints_m, mission.ground_speeds_mps, aircraft=aircraft, origin=ORIGIN,
                   envelope=envelope, wind_mps=wind_mps, acceptance_radius_m=mission.acceptance_radius_m,
                   ground_elevation_m=ground, jsbsim_dt_s=1 / 60, sim_dt_s=0.05, skip_s=20.0)


# east level, 30 degrees left climbing 1.7 degrees, another 30 left level
TURNS = [(40.0, 0.0, 0.0), (30.0, 30.0, 1.7), (30.0, 30.0, 0.0)]


# aircraft, speed, start altitude, above the ground, arrival tolerance s, track gap tolerance m
@pytest.mark.parametrize(("aircraft", "speed", "z0", "agl", "dt_tol", "gap_tol"), [
    ("etrainer25", 13.0, 360.0, 40.0, 0.5, 10.0),
    ("etrainer25", 17.0, 360.0, 40.0, 0.5, 10.0),
    ("c172x", 50.0, 500.0, 100.0, 0.75, 40.0),
])
def test_within_the_envelope_both_arrive_on_time_on_the_same_track(tmp_path, aircraft, speed, z0, agl,
                                                                  dt_tol, gap_tol):
    c = _fly(tmp_path, aircraft, speed, TURNS, z0, agl)
    assert c.jsbsim.arrived and bool(c.sim.arrived.all())
    assert abs(c.jsbsim_s - c.planned_s) <= dt_tol
    assert abs(c.sim_s - c.planned_s) <= dt_tol
    assert abs(c.difference_s) <= dt_tol
    assert c.track_gap_m <= gap_tol
    # both held the commanded speed: the airspeeds flown within 1.5 m/s of it (calm air)
    assert c.jsbsim.airspeed_mps.min() > speed - 1.5 and c.jsbsim.airspeed_mps.max() < speed + 1.5
    assert float(c.sim.min_airspeed_mps) > speed - 1.5 and float(c.sim.max_airspeed_mps) < speed + 1.5


@pytest.mark.parametrize(("speed", "slope_deg"), [(15.0, -9.0), (14.0, -8.0)])
def test_a_descent_steeper_than_the_glide_gains_the_same_time_in_both(tmp_path, speed, slope_deg):
    # the simulation's energy bounds are the envelope's limits: flown with the measured glide
    # (no control margin) they are the aircraft's own
    env = measured_envelope("etrainer25", 0.0)
    glide = float(np.degrees(env.descent.angle_rad(np.array(speed))))
    assert -slope_deg > glide + 2.0
    c = _fly(tmp_path, "etrainer25", speed, [(40.0, 0.0, 0.0), (30.0, 0.0, slope_deg), (30.0, 0.0, 0.0)],
             460.0, 120.0, envelope=env)
    early_jsbsim, early_sim = c.planned_s - c.jsbsim_s, c.planned_s - c.sim_s
    assert early_jsbsim > 4.0 and early_sim > 4.0
    assert abs(c.difference_s) <= 1.5
    # both sped up in the dive by about as much
    assert c.jsbsim.airspeed_mps.max() > speed + 3.0
    assert float(c.sim.max_airspeed_mps) == pytest.approx(c.jsbsim.airspeed_mps.max(), abs=1.5)
    assert MARGIN_DEG > 0  # the shipped envelope keeps its margin; the energy check flies without


@pytest.mark.parametrize("wind", [(-5.0, 0.0), (5.0, 0.0)], ids=["headwind", "tailwind"])
def test_a_steady_wind_gives_the_same_arrival_in_both(tmp_path, wind):
    c = _fly(tmp_path, "etrainer25", 15.0, [(40.0, 0.0, 0.0), (30.0, 20.0, 0.0), (30.0, 20.0, 0.0)],
             360.0, 40.0, wind_mps=wind)
    assert abs(c.difference_s) <= 1.0
    assert c.track_gap_m <= 15.0
    if wind[0] < 0:
        assert abs(c.jsbsim_s - c.planned_s) <= 0.5  # the ground speed held
    else:
        # 10 m/s of airspeed would be below the floor: both fly the floor and arrive early
        floor = ENVELOPES["etrainer25"].lowest_airspeed_mps
        assert float(c.sim.min_airspeed_mps) == pytest.approx(floor, abs=0.2)
        assert np.median(c.jsbsim.airspeed_mps) == pytest.approx(floor, abs=0.7)
        assert c.planned_s - c.jsbsim_s > 2.0 and c.planned_s - c.sim_s > 2.0


def test_the_envelopes_keep_their_margin_inside_what_was_measured():
    for name, env in ENVELOPES.items():
        raw = measured_envelope(name, 0.0)
        v = np.asarray(raw.descent.speeds_mps)
        np.testing.assert_allclose(np.degrees(raw.descent.angle_rad(v) - env.descent.angle_rad(v)),
                                   MARGIN_DEG, atol=1e-9)
        np.testing.assert_allclose(np.degrees(raw.climb.angle_rad(v) - env.climb.angle_rad(v)),
                                   MARGIN_DEG, atol=1e-9)
        assert env.lowest_airspeed_mps > env.stall_speed_mps
        assert env.source.startswith("measured in JSBSim")


def test_the_jacksboro_example_flies_etrainer25s_measured_envelope():
    from torchiso.uav import Scenario
    from torchiso.uav.flight.jsbsim.envelopes import ENVELOPES

    sc = Scenario.from_file(Path(__file__).resolve().parents[3] / "examples" / "jacksboro.toml")
    assert all(u.vehicle == ENVELOPES["etrainer25"] for u in sc.uavs)  # the source text aside
