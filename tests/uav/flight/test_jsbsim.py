"""The JSBSim cross-check: torchiso's small UAV and the wheel's c172x fly a straight-then-turn
mission on time and on track, calm air repeats bit for bit, the ground-speed hold keeps time in a
headwind and the airspeed floor keeps a tailwind above stall, and the pymavlink reader gives back
what torchiso's export wrote."""

import math
from importlib import resources

import numpy as np
import pytest
import torch

pytest.importorskip("jsbsim")
pytest.importorskip("pymap3d")

from torchiso.uav.flight.jsbsim import (  # noqa: E402
    AIRCRAFT,
    FlightError,
    fly_mission,
    legs_from_waypoints,
)
from torchiso.uav.flight.jsbsim.runner import _Plane  # noqa: E402
from torchiso.uav.geo import GeoOrigin  # noqa: E402

ORIGIN = GeoOrigin(36.6, -84.25, 300.0)


def _mission(speed_mps: float) -> np.ndarray:
    """Three legs of about 40, 30 and 30 s: east level, 30 degrees left climbing 3 %, another 30
    degrees left level (turns like the plans', at most 30 degrees)."""
    s = 40.0 * speed_mps
    t = 30.0 * speed_mps
    a, b = math.radians(30.0), math.radians(60.0)
    p1 = np.array([s, 0.0, 600.0])
    p2 = p1 + [t * math.cos(a), t * math.sin(a), 0.03 * t]
    p3 = p2 + [t * math.cos(b), t * math.sin(b), 0.0]
    return np.stack([np.array([0.0, 0.0, 600.0]), p1, p2, p3])


# aircraft, speed, |arrival - planned| bound s, cross-track bound m, altitude-error bound m
CASES = [("etrainer25", 15.0, 1.0, 8.0, 3.0), ("c172x", 50.0, 1.0, 35.0, 8.0)]


@pytest.mark.parametrize(("aircraft", "speed", "dt_tol", "xt_tol", "dz_tol"), CASES)
def test_a_three_leg_mission_is_flown_on_time_and_on_track(aircraft, speed, dt_tol, xt_tol, dz_tol):
    pts = _mission(speed)
    r = fly_mission(pts, [speed] * 3, aircraft=aircraft, origin=ORIGIN, dt=1 / 60)
    legs_h = np.hypot(*np.diff(pts[:, :2], axis=0).T)
    assert r.planned_time_s == pytest.approx(float(np.sum(legs_h / speed)))
    assert r.arrived
    assert abs(r.arrival_time_s - r.planned_time_s) <= dt_tol
    np.testing.assert_allclose(r.leg_times_s, legs_h / speed, atol=dt_tol)
    assert r.leg_times_s.sum() == pytest.approx(r.arrival_time_s)
    assert r.max_cross_track_m <= xt_tol
    assert r.max_altitude_error_m <= dz_tol
    assert r.min_airspeed_mps > AIRCRAFT[aircraft].stall_mps * 1.2
    # the turns are flown banked, within the bank limit and toward the turn (left)
    assert r.bank_rad.min() < -0.15
    assert np.abs(r.bank_rad).max() <= AIRCRAFT[aircraft].gains.bank_limit_rad + 0.05
    # the series start at the first waypoint and end at the last, every 0.1 s
    assert r.t_s[0] >= 0 and r.t_s[0] < 0.1 and r.t_s[-1] <= r.arrival_time_s
    np.testing.assert_allclose(np.diff(r.t_s), 0.1, atol=1e-9)
    assert np.hypot(r.x_m[-1] - pts[-1, 0], r.y_m[-1] - pts[-1, 1]) < 0.1 * speed + 3.0
    assert np.hypot(r.x_m[0] - pts[0, 0], r.y_m[0] - pts[0, 1]) < 0.1 * speed + 3.0


def test_calm_air_repeats_bit_for_bit():
    pts = _mission(14.0)[:3]
    a = fly_mission(pts, [14.0, 14.0], aircraft="etrainer25", origin=ORIGIN, dt=1 / 60)
    b = fly_mission(pts, [14.0, 14.0], aircraft="etrainer25", origin=ORIGIN, dt=1 / 60)
    assert a.arrival_time_s == b.arrival_time_s
    for name in ("t_s", "x_m", "y_m", "z_m", "airspeed_mps", "bank_rad", "leg_times_s"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_a_headwind_still_arrives_on_time_and_a_tailwind_stays_above_stall():
    pts = _mission(15.0)[:3]
    stall = AIRCRAFT["etrainer25"].stall_mps
    calm = fly_mission(pts, [15.0, 15.0], aircraft="etrainer25", origin=ORIGIN, dt=1 / 60)
    # the first leg flies east: a wind toward the west is a headwind of 5 m/s
    head = fly_mission(pts, [15.0, 15.0], aircraft="etrainer25", origin=ORIGIN, wind_mps=(-5.0, 0.0),
                       dt=1 / 60)
    assert abs(head.arrival_time_s - head.planned_time_s) <= 1.0
    assert abs(head.arrival_time_s - calm.arrival_time_s) <= 1.0
    # the ground-speed hold: the airspeed rises by the headwind on the first leg
    first = head.t_s < 35
    assert np.median(head.airspeed_mps[first]) == pytest.approx(20.0, abs=0.5)
    assert np.median(head.ground_speed_mps[first]) == pytest.approx(15.0, abs=0.3)
    assert head.min_airspeed_mps > stall
    # a 5 m/s tailwind would ask for 10 m/s of airspeed: the floor (1.25 stall) holds instead,
    # faster over the ground, so the aircraft is early
    tail = fly_mission(pts, [15.0, 15.0], aircraft="etrainer25", origin=ORIGIN, wind_mps=(5.0, 0.0),
                       dt=1 / 60)
    floor = AIRCRAFT["etrainer25"].min_airspeed_mps
    assert np.median(tail.airspeed_mps[tail.t_s < 35]) == pytest.approx(floor, abs=0.5)
    assert tail.min_airspeed_mps > stall
    assert tail.arrival_time_s < calm.arrival_time_s - 1.0


def test_a_diverging_flight_stops_in_one_line(monkeypatch):
    from torchiso.uav.flight.jsbsim import autopilot

    # an autopilot gone wrong: the surfaces at NaN make every force and the state NaN
    monkeypatch.setattr(autopilot.Autopilot, "step",
                        lambda self, s: autopilot.Commands(math.nan, math.nan, 0.0, 0.5))
    with pytest.raises(FlightError, match="etrainer25: the state became non-finite") as err:
        fly_mission(_mission(15.0)[:3], [15.0, 15.0], aircraft="etrainer25", origin=ORIGIN, dt=1 / 60)
    assert "\n" not in str(err.value)


def test_the_local_map_matches_the_geo_origin():
    plane = _Plane(ORIGIN)
    x = np.array([0.0, 1500.0, -8000.0, 20000.0, 3.0])
    y = np.array([0.0, -700.0, 12000.0, -15000.0, 19000.0])
    lat, lon, _ = ORIGIN.to_geodetic(x, y, warn_beyond_m=None)
    xy = np.array([plane.xy(math.radians(a), math.radians(b)) for a, b in zip(lat, lon, strict=True)])
    np.testing.assert_allclose(xy, np.stack([x, y], 1), atol=0.02)


def test_the_aircraft_files_ship_with_the_package():
    root = resources.files("torchiso.uav.flight.jsbsim") / "aircraft" / "etrainer25"
    for name in ("etrainer25.xml", "Engines/motor_600W.xml", "Engines/prop_15x8_fixed.xml", "README.md"):
        assert (root / name).is_file(), name


class FlatGround:
    def height(self, x_m, y_m):
        return torch.full_like(x_m, 300.0)


def test_the_reader_gives_back_what_the_export_wrote(tmp_path):
    pytest.importorskip("pymavlink")
    from torchiso.uav.mission import export_mission

    # the starts are above the first waypoints, so the take-off climbs to the start itself

    paths = np.array([[[0.0, 0.0, 650.0], [900.0, 200.0, 640.0], [1800.0, 900.0, 700.0]],
                      [[0.0, 300.0, 660.0], [800.0, 700.0, 655.0], [1700.0, 1300.0, 690.0]]])
    for frame in ("amsl", "relative"):
        out = tmp_path / frame
        export_mission(paths, out, origin=ORIGIN, arrival_time_s=150.0, frame=frame, vehicle="multirotor",
                       terrain=FlatGround(), formats=["wpl"])
        for u in range(2):
            m = legs_from_waypoints(out / f"uav{u}.waypoints", ORIGIN)
            np.testing.assert_allclose(m.waypoints_m, paths[u], atol=1.0)
            # the horizontal part of the one 3-D speed L / T on each leg: back at T from the file
            h = np.linalg.norm(np.diff(paths[u, :, :2], axis=0), axis=1)
            assert (h / m.ground_speeds_mps).sum() == pytest.approx(150.0, abs=1e-3)
            assert np.all(m.acceptance_radius_m[1:] > 0)
            assert m.home[2] == pytest.approx(300.0)
            assert m.land_alt_m == pytest.approx(300.0)
    # the default origin is the home: the take-off point is the local frame's (0, 0)
    m = legs_from_waypoints(tmp_path / "amsl" / "uav1.waypoints")
    np.testing.assert_allclose(m.waypoints_m[0, :2], 0.0, atol=1e-6)
    np.testing.assert_allclose(np.diff(m.waypoints_m[:, :2], axis=0), np.diff(paths[1, :, :2], axis=0),
                               atol=1.0)


def _wpl(tmp_path, rows):
    text = "QGC WPL 110\n" + "".join(
        "\t".join([str(k), "1" if k == 0 else "0", *map(str, r), "1"]) + "\n" for k, r in enumerate(rows))
    f = tmp_path / "m.waypoints"
    f.write_text(text)
    return f


def test_several_speed_items_and_acceptance_radii(tmp_path):
    pytest.importorskip("pymavlink")
    lat, lon = ORIGIN.lat_deg, ORIGIN.lon_deg
    d = 0.01  # about 890 m of longitude
    f = _wpl(tmp_path, [
        (0, 16, 0, 0, 0, 0, lat, lon, 300),
        (0, 22, 0, 0, 0, 0, lat, lon, 600),
        (2, 178, 1, 14.0, -1, 0, 0, 0, 0),        # from the take-off point: leg 0
        (3, 16, 0, 25.0, 0, 0, lat, lon + d, 300),  # relative to home: 600 m above sea level
        (2, 178, 1, -1, -1, 0, 0, 0, 0),          # no change
        (0, 16, 0, 40.0, 0, 0, lat, lon + 2 * d, 610),
        (2, 178, 1, 16.5, -1, 0, 0, 0, 0),        # from waypoint 2: legs 2 and 3
        (0, 16, 0, 0, 0, 0, lat, lon + 3 * d, 620),
        (0, 16, 0, 30.0, 0, 0, lat + d, lon + 3 * d, 620),
        (0, 21, 0, 0, 0, 0, lat + d, lon + 3 * d, 280),
    ])
    m = legs_from_waypoints(f, ORIGIN)
    np.testing.assert_array_equal(m.ground_speeds_mps, [14.0, 14.0, 16.5, 16.5])
    np.testing.assert_array_equal(m.acceptance_radius_m, [0.0, 25.0, 40.0, 0.0, 30.0])
    np.testing.assert_allclose(m.waypoints_m[:, 2], [600.0, 600.0, 610.0, 620.0, 620.0])
    assert m.land_alt_m == 280.0
    # 0.01 degree of longitude east: about 111.3 km cos(lat) per degree
    assert m.waypoints_m[1, 0] == pytest.approx(d * 111_320 * math.cos(math.radians(lat)), rel=0.01)
    np.testing.assert_allclose(m.waypoints_m[:4, 1], 0.0, atol=1.0)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"waypoints_m": np.zeros((3, 2))}, "waypoints_m: must have shape (n, 3), got (3, 2)"),
    ({"waypoints_m": np.zeros((1, 3))}, "waypoints_m: need at least 2 waypoints"),
    ({"waypoints_m": [[0, 0, 600], [0, 0.5, 650], [100, 0, 600]]}, "waypoints_m: leg 0 is 0.5 m long"),
    ({"waypoints_m": [[0, 0, np.nan], [900, 0, 600], [900, 900, 600]]}, "waypoints_m: must be finite"),
    ({"ground_speeds_mps": [15.0]}, "ground_speeds_mps: must have shape (2,), got (1,)"),
    ({"ground_speeds_mps": [15.0, 0.0]}, "ground_speeds_mps: must be > 0, got [15.0, 0.0]"),
    ({"ground_speeds_mps": [15.0, -3.0]}, "ground_speeds_mps: must be > 0"),
    ({"aircraft": "rascal"}, "aircraft: unknown 'rascal' (known: c172x, etrainer25)"),
    ({"origin": (36.6, -84.25)}, "origin: must be a GeoOrigin, got tuple"),
    ({"wind_mps": (1.0, 2.0, 3.0)}, "wind_mps: must have shape (2,), got (3,)"),
    ({"dt": 0.2}, "dt: must be at most 0.05 s"),
    ({"dt": 0}, "dt: must be a finite number > 0, got 0"),
    ({"max_time_s": -1.0}, "max_time_s: must be a finite number > 0"),
    ({"ground_elevation_m": 700.0}, "ground_elevation_m: 700 m is not below the lowest waypoint (600 m)"),
    ({"acceptance_radius_m": [1.0, 2.0]}, "acceptance_radius_m: must be >= 0, one number or one per"),
    ({"acceptance_radius_m": -5.0}, "acceptance_radius_m: must be >= 0"),
])
def test_bad_input_is_one_line_before_any_work(kwargs, message):
    args = {"waypoints_m": [[0, 0, 600], [900, 0, 600], [900, 900, 600]], "ground_speeds_mps": [15.0, 15.0],
            "aircraft": "etrainer25", "origin": ORIGIN, **kwargs}
    with pytest.raises(FlightError) as err:
        fly_mission(args.pop("waypoints_m"), args.pop("ground_speeds_mps"), **args)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_the_reader_refuses_what_it_cannot_fly_in_one_line(tmp_path):
    pytest.importorskip("pymavlink")
    lat, lon = ORIGIN.lat_deg, ORIGIN.lon_deg
    cases = [
        ([(0, 16, 0, 0, 0, 0, lat, lon, 300), (0, 22, 0, 0, 0, 0, lat, lon, 600),
          (0, 16, 0, 0, 0, 0, lat, lon + 0.01, 600)], "sets no ground speed (DO_CHANGE_SPEED) before its"),
        ([(0, 16, 0, 0, 0, 0, lat, lon, 300), (2, 178, 2, 15.0, -1, 0, 0, 0, 0),
          (0, 16, 0, 0, 0, 0, lat, lon + 0.01, 600)], "DO_CHANGE_SPEED of speed type 2"),
        ([(0, 16, 0, 0, 0, 0, lat, lon, 300), (0, 22, 0, 0, 0, 0, lat, lon, 600)], "has 1 waypoints"),
        ([(0, 16, 0, 0, 0, 0, lat, lon, 300), (10, 16, 0, 0, 0, 0, lat, lon, 600)], "frame 10 is not flown"),
        ([(0, 16, 0, 0, 0, 0, lat, lon, 300), (0, 17, 0, 0, 0, 0, lat, lon, 600)], "navigation command 17"),
    ]
    for rows, message in cases:
        with pytest.raises(FlightError) as err:
            legs_from_waypoints(_wpl(tmp_path, rows), ORIGIN)
        assert message in str(err.value) and "\n" not in str(err.value), str(err.value)
    bad = tmp_path / "bad.waypoints"
    bad.write_text("not a mission\n")
    with pytest.raises(FlightError, match="cannot read") as err:
        legs_from_waypoints(bad)
    assert "\n" not in str(err.value)


def test_the_reader_flies_a_fixed_wing_export_from_its_climb_out_to_its_target(tmp_path):
    pytest.importorskip("pymavlink")
    from torchiso.uav.mission import export_mission

    paths = np.array([[[0.0, 0.0, 330.0], [900.0, 200.0, 360.0], [1800.0, 900.0, 380.0]]])
    export_mission(paths, tmp_path, origin=ORIGIN, arrival_time_s=120.0, vehicle="fixed_wing",
                   terrain=FlatGround(), formats=["wpl"])
    m = legs_from_waypoints(tmp_path / "uav0.waypoints", ORIGIN)
    # the take-off ends on the first leg; the landing loiter after the target is not a leg
    np.testing.assert_allclose(m.waypoints_m[1:], paths[0, 1:], atol=1.0)
    first = m.waypoints_m[0] - paths[0, 0]
    leg = paths[0, 1] - paths[0, 0]
    assert 0 < first[:2] @ leg[:2] / (leg[:2] @ leg[:2]) < 1
    assert abs(first[0] * leg[1] - first[1] * leg[0]) / np.linalg.norm(leg[:2]) < 1.0
    assert m.land_alt_m == pytest.approx(300.0)
