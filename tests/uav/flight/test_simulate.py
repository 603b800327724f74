"""The batched flight simulation: what a point-mass aircraft under its autopilot does on simple
plans (straight, turning, descending, in wind), that a batch flies each aircraft as alone, the
gusts' seeding, the metrics (zones, clearance), the CLI and the flown tracks in a recording."""

from __future__ import annotations

import json
import math

import pytest
import torch

from torchiso.cli.main import main
from torchiso.uav.flight.pointmass import airframes
from torchiso.uav.flight.simulate import fly_plan, simulate
from torchiso.uav.flight.wind import steady_wind
from torchiso.uav.vehicle import Envelope, Limit
from torchiso.uav.zones import CircleZone, ZoneSet

F64 = torch.float64


def fly(points, speed=15.0, envelopes=(None,), dtype=F64, **kw):
    """One UAV (or several, equal lengths) over ``points`` at ``speed`` on every leg."""
    paths = torch.tensor(points, dtype=dtype)
    if paths.ndim == 2:
        paths = paths.unsqueeze(0)
    frame = airframes(list(envelopes), 12.0, 18.0, dtype=dtype)
    g = torch.full(paths.shape[:1] + (paths.shape[1] - 1,), speed, dtype=dtype)
    return simulate(paths, frame, g, **kw)


def test_a_straight_leg_arrives_at_its_length_over_its_speed():
    res = fly([[0.0, 0.0, 200.0], [1000.0, 0.0, 200.0], [3000.0, 0.0, 200.0]])
    assert res.arrival_s.item() == pytest.approx(3000.0 / 15.0, abs=0.02)
    assert res.max_cross_track_m.item() < 1e-6
    assert res.max_altitude_error_m.item() < 1e-6
    assert res.min_airspeed_mps.item() == pytest.approx(15.0, abs=1e-6)


def test_a_turn_wider_than_the_radius_is_flown_on_its_fillet():
    # 90 degrees at 15 m/s and 30 degrees of bank: R = 39.7 m; the fillet's farthest point from
    # the legs is R (sqrt(2) - 1) / sqrt(2) = 11.6 m
    radius = 15.0 ** 2 / (9.80665 * math.tan(math.radians(30.0)))
    res = fly([[0.0, 0.0, 200.0], [1500.0, 0.0, 200.0], [1500.0, 1500.0, 200.0]],
              record_every_s=0.1)
    fillet = radius * (math.sqrt(2.0) - 1.0) / math.sqrt(2.0)
    assert fillet * 0.5 < res.max_cross_track_m.item() < fillet + 0.25 * radius
    # settled on the second leg well before its end: x back on 1500 m
    end = res.track_m[res.times_s > 150.0, 0, 0]
    assert (end[:, 0] - 1500.0).abs().max() < 0.5
    assert res.arrival_s.item() == pytest.approx(3000.0 / 15.0, abs=2.0)


def small_uav(descent_deg=None):
    """A small fixed-wing; its idle descent at constant airspeed as measured in JSBSim
    (-3.3 / -3.6 / -4.6 / -6.7 / -10.5 degrees at 12 / 15 / 18 / 22 / 26 m/s), or one angle."""
    descent = (Limit(angle_deg=(3.3, 3.6, 4.6, 6.7, 10.5), speeds_mps=(12.0, 15.0, 18.0, 22.0, 26.0))
               if descent_deg is None else Limit(angle_deg=(descent_deg,)))
    return Envelope(stall_speed_mps=9.0, max_airspeed_mps=26.0, max_bank_deg=30.0,
                    climb=Limit(angle_deg=(16.0,)), descent=descent)


def descent(slope_deg):
    drop = 2000.0 * math.tan(math.radians(slope_deg))
    return [[0.0, 0.0, 600.0], [1000.0, 0.0, 600.0], [3000.0, 0.0, 600.0 - drop],
            [4000.0, 0.0, 600.0 - drop]]


def test_a_descent_steeper_than_the_glide_gains_speed_and_arrives_early():
    # the notes: holding the altitude profile of a dive steeper than the idle glide, the aircraft
    # speeds up and arrives early; within the glide it holds the plan
    planned = 4000.0 / 15.0
    within = fly(descent(3.0), envelopes=[small_uav()])
    steep = fly(descent(9.0), envelopes=[small_uav()])
    assert within.arrival_s.item() == pytest.approx(planned, abs=1.0)
    assert within.max_airspeed_mps.item() < 16.0
    assert steep.max_airspeed_mps.item() > 20.0
    assert steep.arrival_s.item() < planned - 5.0
    assert steep.max_altitude_error_m.item() < 10.0  # it holds the profile, not the speed
    # with a glide of 4 degrees at every speed it cannot hold the profile even at its top speed
    flat = fly(descent(9.0), envelopes=[small_uav(4.0)])
    assert flat.max_airspeed_mps.item() > 25.0
    assert flat.max_altitude_error_m.item() > 100.0


def test_a_ground_speed_hold_arrives_on_time_in_a_steady_headwind():
    path = [[0.0, 0.0, 200.0], [1500.0, 500.0, 200.0], [3000.0, 0.0, 200.0]]
    planned = 2 * math.hypot(1500.0, 500.0) / 14.0
    calm = fly(path, speed=14.0)
    wind = fly(path, speed=14.0, wind_mps=steady_wind(4.0, 90.0))  # from the east: a headwind
    assert wind.arrival_s.item() == pytest.approx(planned, abs=1.0)
    assert wind.arrival_s.item() == pytest.approx(calm.arrival_s.item(), abs=0.5)
    assert wind.min_airspeed_mps.item() > 14.0 + 4.0 * 0.9  # it flies faster through the air


def fleet():
    paths = [[[0.0, 0.0, 200.0], [800.0, 300.0, 230.0], [1600.0, 0.0, 180.0]],
             [[0.0, 500.0, 300.0], [900.0, 900.0, 300.0], [1700.0, 600.0, 250.0]],
             [[0.0, -500.0, 150.0], [700.0, -900.0, 180.0], [1500.0, -600.0, 150.0]]]
    envelopes = [None, small_uav(5.0), Envelope(kind="multirotor", max_airspeed_mps=20.0)]
    return torch.tensor(paths, dtype=F64), envelopes


def test_a_batch_flies_each_uav_as_it_flies_alone():
    paths, envelopes = fleet()
    frame = airframes(envelopes, 12.0, 18.0)
    speeds = torch.tensor([[15.0, 15.0], [14.0, 16.0], [13.0, 13.0]], dtype=F64)
    wind = steady_wind(3.0, 200.0)
    batch = simulate(paths, frame, speeds, draws=2, wind_mps=wind)
    for u in range(3):
        alone = simulate(paths[u:u + 1], frame.select([u]), speeds[u:u + 1], wind_mps=wind)
        for name in ("arrival_s", "max_cross_track_m", "max_altitude_error_m", "min_airspeed_mps"):
            got, want = getattr(batch, name)[:, u], getattr(alone, name)[0, 0]
            torch.testing.assert_close(got, want.expand(2), rtol=1e-12, atol=1e-9, msg=name)


def test_the_same_seed_flies_the_same_gusts():
    paths, envelopes = fleet()
    frame = airframes(envelopes, 12.0, 18.0)
    speeds = torch.full((3, 2), 15.0, dtype=F64)
    a, b, c = (simulate(paths, frame, speeds, draws=3, gust_mps=2.0, seed=s) for s in (7, 7, 8))
    assert torch.equal(a.arrival_s, b.arrival_s)
    assert not torch.equal(a.arrival_s, c.arrival_s)
    assert len(set(a.arrival_s[:, 0].tolist())) == 3  # each draw its own gusts
    assert (a.spread_s > 0).all()


def test_float32_on_the_cpu_flies_as_float64():
    path = [[0.0, 0.0, 200.0], [1500.0, 0.0, 200.0], [1500.0, 1500.0, 260.0]]
    lo, hi = fly(path, dtype=torch.float32), fly(path)
    assert lo.arrival_s.dtype == torch.float32
    assert lo.arrival_s.item() == pytest.approx(hi.arrival_s.item(), abs=0.05)
    assert lo.max_cross_track_m.item() == pytest.approx(hi.max_cross_track_m.item(), abs=0.05)


def test_a_path_through_a_zone_enters_it_and_one_beside_does_not():
    zones = ZoneSet([CircleZone(center_m=(1000.0, 0.0), radius_m=200.0)], "cpu", F64)
    through = fly([[0.0, 0.0, 200.0], [2000.0, 0.0, 200.0]], zones=zones)
    beside = fly([[0.0, 300.0, 200.0], [2000.0, 300.0, 200.0]], zones=zones)
    assert through.zone_entered.all()
    assert through.zone_depth_m.item() == pytest.approx(200.0, abs=1.0)
    assert not beside.zone_entered.any()
    assert through.to_dict()["fleet"]["zone_entries"] == 1


SCENARIO = """
name = "two small UAVs"
space = [4000.0, 4000.0, 600.0]
v_min = 12.0
v_max = 18.0
n_waypoints = 2
clearance_m = 10.0
[terrain]
peaks = []
[[uavs]]
start = [500.0, 1000.0, 200.0]
target = [3500.0, 1200.0, 200.0]
safe_altitude = 100.0
[[uavs]]
start = [500.0, 3000.0, 250.0]
target = [3500.0, 2800.0, 250.0]
safe_altitude = 100.0
"""


@pytest.fixture
def planned(tmp_path):
    sc = tmp_path / "small.toml"
    sc.write_text(SCENARIO)
    out = tmp_path / "result.json"
    assert main(["plan", "--scenario", str(sc), "--pop", "4", "--iters", "2", "--quiet",
                 "--out", str(out)]) in (0, 1)
    return sc, out


def test_fly_a_planned_result_over_its_ground(planned, tmp_path, capsys):
    sc, out = planned
    summary = tmp_path / "flight.json"
    assert main(["fly", str(out), "--scenario", str(sc), "--draws", "3", "--gust", "1.5",
                 "--out", str(summary)]) == 0
    text = capsys.readouterr().out
    assert "Arrival spread" in text
    got = json.loads(summary.read_text())
    assert got["draws"] == 3 and got["fleet"]["all_arrived"]
    record = json.loads(out.read_text())
    assert got["planned_arrival_s"] == pytest.approx(record["feasibility"]["arrival_time_s"])
    for u in got["uavs"]:
        assert abs(u["arrival_error_s"]["median"]) < 10.0
        assert u["min_clearance_m"] > 0.0


def test_fly_records_the_flown_tracks_on_the_mission_time_timeline(planned, tmp_path):
    pytest.importorskip("rerun")
    from torchiso.monitors.rerun.read import read_rows, read_static, timeline_values

    sc, out = planned
    rrd = tmp_path / "fly.rrd"
    assert main(["fly", str(out), "--scenario", str(sc), "--draws", "2", "--gust", "1",
                 "--rrd", str(rrd), "--quiet"]) == 0
    times = timeline_values(rrd, "mission_time")
    assert times[0] == 0 and len(times) > 100
    t, rows = read_rows(rrd, "world/flown/uav1", "Points3D:positions", timeline="mission_time")
    assert len(rows) == len(t) and all(len(r) == 2 for r in rows)  # the two draws
    assert read_static(rrd, "world/planned", "LineStrips3D:strips") is not None
    # the first row is the start, in display units (km)
    start = json.loads(out.read_text())["uavs"][0]["waypoints_m"][0]
    assert rows[0][0][:2] == pytest.approx([start[0] / 1e3, start[1] / 1e3], abs=1e-4)


def test_plan_fly_adds_the_flight_to_its_output_and_recording(planned, tmp_path, capsys):
    pytest.importorskip("rerun")
    from torchiso.monitors.rerun.read import read_rows

    sc, _ = planned
    out, rrd = tmp_path / "r.json", tmp_path / "plan.rrd"
    main(["plan", "--scenario", str(sc), "--pop", "4", "--iters", "2", "--quiet", "--fly", "2",
          "--fly-gust", "1", "--out", str(out), "--rrd", str(rrd)])
    assert "Arrival spread" in capsys.readouterr().out
    assert json.loads(out.read_text())["flight"]["draws"] == 2
    _, rows = read_rows(rrd, "world/flown/uav2", "Points3D:positions", timeline="mission_time")
    assert rows
    gens, _ = read_rows(rrd, "world/paths/best", "LineStrips3D:strips")
    assert len(gens) == 2  # the plan's generations are still there


@pytest.mark.parametrize("argv, says", [
    (["fly", "missing.json"], "the file does not exist"),
    (["fly", "{result}"], "name the scenario it planned with --scenario"),
    (["fly", "{result}", "--case", "3"], "paths for the scenario's 6 UAVs"),
    (["fly", "{result}", "--scenario", "{scenario}", "--dt", "0.5"], "--dt: must be in [0.01, 0.1]"),
    (["fly", "{result}", "--scenario", "{scenario}", "--wind", "5", "360"], "FROM must be in"),
    (["fly", "{result}", "--scenario", "{scenario}", "--draws", "0"], "--draws"),
    (["fly", "{result}", "--scenario", "{scenario}", "--gust", "-1"], "--gust"),
    (["plan", "--scenario", "{scenario}", "--fly", "-1"], "--fly"),
])
def test_bad_input_is_one_line_and_exit_2(planned, capsys, argv, says):
    sc, out = planned
    argv = [a.format(result=out, scenario=sc) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and "\n" not in err


def test_fly_plan_flies_a_scenario_with_its_envelopes(planned):
    from torchiso.uav import Scenario

    sc = Scenario.from_file(planned[0])
    paths = torch.tensor([u["waypoints_m"] for u in json.loads(planned[1].read_text())["uavs"]])
    calm = fly_plan(sc, paths)
    slow = fly_plan(sc, paths, envelopes=[small_uav(15.0)] * 2, arrival_s=calm.planned_arrival_s + 20)
    assert slow.planned_arrival_s == pytest.approx(calm.planned_arrival_s + 20)
    assert (slow.arrival_s - calm.arrival_s).min() > 15.0
    # the schedule of the planning envelope, the climb and glide of the aircraft's own
    own = fly_plan(sc, paths, envelopes=[small_uav(15.0)] * 2, airframe_envelopes=[small_uav(15.0)] * 2,
                   arrival_s=calm.planned_arrival_s + 20)
    assert torch.equal(own.arrival_s, slow.arrival_s)
    with pytest.raises(ValueError, match=r"^airframe_envelopes: need one per UAV \(2\), got 1$"):
        fly_plan(sc, paths, airframe_envelopes=[small_uav(15.0)])
