"""The export flies as planned, read back with the real clients (pymavlink's MAVWPLoader, MAVSDK's
QGroundControl plan importer): each leg's horizontal ground speed is the schedule's, the arrival
computed from the files' own items is the planned one, speed items sit only where the speed
changes, acceptance radii suit the turns, and a fixed-wing's take-off and landing keep to its
envelope."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

pytest.importorskip("pymap3d")
mavwp = pytest.importorskip("pymavlink.mavwp")

from torchiso.uav.geo import GeoOrigin  # noqa: E402
from torchiso.uav.ground import ElevationGrid  # noqa: E402
from torchiso.uav.mission import ExportError, export_mission, export_plan  # noqa: E402
from torchiso.uav.mission.legs import (  # noqa: E402
    ACCEPTANCE_FLOOR_M,
    CLIMB_OUT_HEIGHT_M,
    DEFAULT_BANK_DEG,
    LOITER_RADIUS_MIN_M,
    SPEED_TOLERANCE_MPS,
)
from torchiso.uav.vehicle import Envelope, Limit, schedule, vehicle_params  # noqa: E402

ORIGIN = GeoOrigin(36.6, -84.25, 0.0)
GROUND_M = 400.0
FLAT = ElevationGrid.regular(np.full((61, 61), GROUND_M), -3000, -3000, 100, 100).surface(dtype=torch.float64)
# 60 m above the ground at start and target; turns of about 25, 60 and 100 degrees; climbs and
# descents of up to about 4 degrees
PATHS = np.array(
    [
        [[0, 0, 460], [900, 0, 500], [1700, 380, 520], [2100, 1100, 490], [1500, 1800, 470],
         [600, 2000, 460]],
        [[0, 300, 460], [800, 320, 470], [1600, 700, 500], [2400, 720, 480], [2600, 1500, 475],
         [3000, 2200, 460]],
    ],
    dtype=np.float64,
)
FIXED_WING = Envelope(kind="fixed_wing", stall_speed_mps=9.0, max_bank_deg=30.0,
                      climb=Limit(angle_deg=(16.0,)),
                      descent=Limit(angle_deg=(3.3, 3.6, 4.6), speeds_mps=(12.0, 15.0, 18.0)))
V_MIN, V_MAX = 12.0, 18.0


def _read(path):
    """The items of a .waypoints file, home first."""
    w = mavwp.MAVWPLoader()
    w.load(str(path))
    return [w.wp(k) for k in range(w.count())]


def _legs(items):
    """From a file's own items: the horizontal length and commanded speed of each leg (home, then
    the waypoints) and the index of each speed item among the legs."""
    points, speeds, changes, v = [(items[0].x, items[0].y)], [], [], None
    for it in items[1:]:
        if it.command == 178 and it.param1 == 0:
            continue  # a fixed-wing's airspeed after each ground speed (its own test)
        if it.command == 178:
            assert it.param1 == 1  # ground speed
            v = it.param2
            changes.append(len(speeds))
        elif it.command == 16:
            points.append((it.x, it.y))
            speeds.append(v)
    lat, lon = np.array(points).T
    x, y, _ = ORIGIN.to_local(lat, lon)
    return np.hypot(np.diff(x), np.diff(y)), np.array(speeds), changes


def _schedule(paths, envelope):
    vp = vehicle_params([envelope] * len(paths), V_MIN, V_MAX)
    return schedule(torch.as_tensor(paths), vp)


@pytest.mark.parametrize(("vehicle", "envelope"), [("multirotor", None), ("fixed_wing", None),
                                                   ("fixed_wing", FIXED_WING)])
def test_speeds_and_arrival_from_the_files(tmp_path, mission_raw, vehicle, envelope):
    plan = _schedule(PATHS, envelope)
    planned = plan.ground_speed_mps.numpy()
    export_mission(PATHS, tmp_path, origin=ORIGIN, leg_speeds_mps=planned, vehicle=vehicle,
                   vehicles=[envelope] * 2, terrain=FLAT)
    for u in range(2):
        h, speeds, changes = _legs(_read(tmp_path / f"uav{u}.waypoints"))
        assert abs((h / speeds).sum() - plan.arrival_s) < 0.1
        assert np.abs(speeds - planned[u]).max() <= SPEED_TOLERANCE_MPS + 1e-6
        # a speed item starts every run, and no run could take the next leg in
        assert changes[0] == 0 and len(set(changes)) == len(changes)
        for a, b in zip(changes, [*changes[1:], len(h)], strict=True):
            assert np.ptp(speeds[a:b]) == 0
            if b < len(h):
                joined = h[a:b + 1].sum() / (h[a:b + 1] / planned[u, a:b + 1]).sum()
                assert np.abs(planned[u, a:b + 1] - joined).max() > SPEED_TOLERANCE_MPS
        # the .plan carries the same items
        got = mission_raw.import_qgroundcontrol_mission(str(tmp_path / f"uav{u}.plan")).mission_items
        written = [it.param2 for it in got if it.command == 178 and it.param1 == 1]
        assert written == pytest.approx(speeds[changes].tolist(), abs=1e-5)


def test_paper_speeds_bring_the_fleet_in_at_the_arrival_time(tmp_path):
    export_mission(PATHS, tmp_path, origin=ORIGIN, arrival_time_s=200.0, terrain=FLAT)
    for u in range(2):
        h, speeds, _ = _legs(_read(tmp_path / f"uav{u}.waypoints"))
        assert abs((h / speeds).sum() - 200.0) < 0.1


def _lead(paths, u, k, airspeed):
    d = np.diff(paths[u, :, :2], axis=0)
    psi = np.arctan2(d[:, 1], d[:, 0])
    turn = abs((psi[k] - psi[k - 1] + math.pi) % (2 * math.pi) - math.pi)
    return airspeed, turn, np.hypot(d[:, 0], d[:, 1])


def test_a_fixed_wing_is_commanded_the_airspeed_of_each_run_after_its_ground_speed(tmp_path):
    plan = _schedule(PATHS, FIXED_WING)
    export_mission(PATHS, tmp_path, origin=ORIGIN, leg_speeds_mps=plan.ground_speed_mps.numpy(),
                   vehicle="fixed_wing", vehicles=[FIXED_WING] * 2, terrain=FLAT)
    for u in range(2):
        items = _read(tmp_path / f"uav{u}.waypoints")
        h, speeds, changes = _legs(items)
        speed_items = [it for it in items if it.command == 178]
        assert [int(it.param1) for it in speed_items] == [1, 0] * len(changes)
        d = np.diff(PATHS[u], axis=0)
        slope = d[:, 2] / np.hypot(d[:, 0], d[:, 1])
        air = speeds * np.sqrt(1.0 + slope ** 2)  # calm air: the ground speed along the slope
        for k, (a, b) in enumerate(zip(changes, [*changes[1:], len(h)], strict=True)):
            t = h[a:b] / speeds[a:b]
            assert speed_items[2 * k + 1].param2 == pytest.approx((air[a:b] * t).sum() / t.sum(), rel=1e-5)


@pytest.mark.parametrize("envelope", [None, FIXED_WING])
def test_acceptance_radii_suit_the_turns(tmp_path, mission_raw, envelope):
    plan = _schedule(PATHS, envelope)
    planned = plan.ground_speed_mps.numpy()
    export_mission(PATHS, tmp_path, origin=ORIGIN, leg_speeds_mps=planned, vehicle="fixed_wing",
                   vehicles=[envelope] * 2, terrain=FLAT)
    needs_more = 0
    for u in range(2):
        items = _read(tmp_path / f"uav{u}.waypoints")
        h, speeds, _ = _legs(items)
        radii = [it.param2 for it in items if it.command == 16][1:]  # the home line is not a waypoint
        d = np.diff(PATHS[u], axis=0)
        psi = np.arctan2(d[:, 1], d[:, 0])
        for k in range(1, len(h)):  # the waypoint between leg k - 1 and leg k
            half = 0.5 * min(h[k - 1], h[k])
            assert min(ACCEPTANCE_FLOOR_M, half) - 1e-6 <= radii[k - 1] <= half + 1e-6
            turn = abs((psi[k] - psi[k - 1] + math.pi) % (2 * math.pi) - math.pi)
            # the airspeed of the faster leg in calm air: the ground speed along the slope
            air = max(speeds[j] * math.hypot(1.0, d[j, 2] / h[j]) for j in (k - 1, k))
            bank = math.radians(30.0 if envelope is None else envelope.max_bank_deg)
            lead = air * air / (9.80665 * math.tan(bank)) * math.tan(turn / 2)
            if ACCEPTANCE_FLOOR_M < lead < half:
                needs_more += 1
                assert radii[k - 1] == pytest.approx(lead, rel=1e-6, abs=1e-5)
        assert radii[-1] == ACCEPTANCE_FLOOR_M  # the arrival point: reached, not cut
        got = mission_raw.import_qgroundcontrol_mission(str(tmp_path / f"uav{u}.plan")).mission_items
        assert [it.param2 for it in got if it.command == 16] == pytest.approx(radii, abs=1e-5)
    assert needs_more >= 4 and DEFAULT_BANK_DEG == 30.0


def test_a_multirotor_takes_off_and_lands_vertically_with_small_radii(tmp_path):
    export_mission(PATHS, tmp_path, origin=ORIGIN, arrival_time_s=300.0, terrain=FLAT)
    items = _read(tmp_path / "uav0.waypoints")
    assert [it.command for it in items if it.command not in (16, 178)] == [22, 21]
    takeoff, land = items[1], items[-1]
    assert (takeoff.x, takeoff.y) == pytest.approx((items[0].x, items[0].y), abs=1e-9)
    assert takeoff.z == pytest.approx(500.0, abs=1e-4)  # the higher of the start and the first waypoint
    assert land.z == pytest.approx(GROUND_M, abs=1e-4)
    assert {it.param2 for it in items[1:] if it.command == 16} == {2.0}


def test_a_fixed_wing_takes_off_and_lands_within_its_envelope(tmp_path, mission_raw):
    plan = _schedule(PATHS, FIXED_WING)
    export_mission(PATHS, tmp_path, origin=ORIGIN, leg_speeds_mps=plan.ground_speed_mps.numpy(),
                   vehicle="fixed_wing", vehicles=[FIXED_WING] * 2, terrain=FLAT)
    for u in range(2):
        items = _read(tmp_path / f"uav{u}.waypoints")
        takeoff = items[1]
        assert takeoff.command == 22 and 0 < takeoff.param1 <= 16.0
        # the climb-out from the launch site at that angle meets the first leg at the take-off point
        x, y, _ = ORIGIN.to_local(takeoff.x, takeoff.y)
        run = math.hypot(x - PATHS[u, 0, 0], y - PATHS[u, 0, 1])
        leg = PATHS[u, 1] - PATHS[u, 0]
        assert 0 < run < math.hypot(*leg[:2])
        assert takeoff.z - GROUND_M == pytest.approx(run * math.tan(math.radians(takeoff.param1)), abs=1e-3)
        assert takeoff.z == pytest.approx(PATHS[u, 0, 2] + leg[2] * run / math.hypot(*leg[:2]), abs=1e-3)
        # landing: DO_LAND_START, a loiter down to the glide's height, the landing at the target
        start, loiter, land = items[-3:]
        assert [start.command, loiter.command, land.command] == [189, 31, 21]
        assert loiter.param1 == 1 and loiter.param4 == 1  # heading required, exit on the tangent
        lx, ly, _ = ORIGIN.to_local(loiter.x, loiter.y)
        tx, ty, _ = ORIGIN.to_local(land.x, land.y)
        assert (tx, ty) == pytest.approx(tuple(PATHS[u, -1, :2]), abs=1e-3)
        tangent = math.sqrt(math.hypot(lx - tx, ly - ty) ** 2 - loiter.param2 ** 2)
        glide = math.atan2(loiter.z - land.z, tangent)
        assert land.z == pytest.approx(GROUND_M, abs=1e-4)
        # within the descent limit at the slowest airspeed flown (calm air: along the slope)
        h, speeds, _ = _legs(items)
        slowest = (speeds * np.hypot(1.0, np.diff(PATHS[u, :, 2]) / h)).min()
        assert 0 < glide <= float(FIXED_WING.descent.angle_rad(np.array(slowest))) + 1e-6
        assert loiter.z < PATHS[u, -1, 2]
        fastest = (speeds * np.hypot(1.0, np.diff(PATHS[u, :, 2]) / h)).max()
        assert loiter.param2 >= 1.5 * FIXED_WING.turn_radius_m(fastest) - 1e-5
        got = mission_raw.import_qgroundcontrol_mission(str(tmp_path / f"uav{u}.plan")).mission_items
        assert [it.command for it in got][-3:] == [189, 31, 21]
        assert got[0].param1 == pytest.approx(takeoff.param1, abs=1e-5)


def test_a_first_leg_too_steep_to_join_is_reached_by_a_climbing_loiter_over_the_start(tmp_path):
    pytest.importorskip("pymavlink")
    from pymavlink import mavwp

    steep = PATHS.copy()
    steep[0, 1, 2] = 700.0  # a first leg climbing 240 m in 900 m: steeper than the climb-out
    export_mission(steep, tmp_path, origin=ORIGIN, arrival_time_s=300.0, vehicle="fixed_wing",
                   terrain=FLAT, formats=["wpl"])
    loader = mavwp.MAVWPLoader()
    loader.load(str(tmp_path / "uav0.waypoints"))
    items = [loader.wp(i) for i in range(loader.count())]
    assert [int(it.command) for it in items[1:3]] == [22, 31]  # take-off, then the loiter
    takeoff, loiter = items[1], items[2]
    assert takeoff.z == pytest.approx(GROUND_M + CLIMB_OUT_HEIGHT_M)
    x, y, z = ORIGIN.to_local(np.array([loiter.x]), np.array([loiter.y]), np.array([loiter.z]))
    np.testing.assert_allclose([x[0], y[0], z[0]], steep[0, 0], atol=1.0)  # over the start, at it
    assert loiter.param1 == 1.0 and loiter.param4 == 1.0  # heading required, exit on the tangent
    assert loiter.param2 >= LOITER_RADIUS_MIN_M


def test_refusals_write_nothing(tmp_path):
    plan = _schedule(PATHS, None)
    with pytest.raises(ExportError, match=r"^leg_speeds_mps: must have shape \(U, S\) = \(2, 5\)"):
        export_mission(PATHS, tmp_path / "a", origin=ORIGIN, leg_speeds_mps=plan.ground_speed_mps[:, :3])
    bad = plan.ground_speed_mps.numpy().copy()
    bad[1, 2] = -1.0
    with pytest.raises(ExportError, match="^leg_speeds_mps: must be finite and > 0, got -1.0 at uav 1 leg 2"):
        export_mission(PATHS, tmp_path / "a", origin=ORIGIN, leg_speeds_mps=bad)
    with pytest.raises(ExportError, match="give exactly one"):
        export_mission(PATHS, tmp_path / "a", origin=ORIGIN, leg_speeds_mps=bad, arrival_time_s=10.0)
    with pytest.raises(ExportError, match=r"^vehicles\[0\]: a fixed_wing envelope in a multirotor mission"):
        export_mission(PATHS, tmp_path / "a", origin=ORIGIN, arrival_time_s=300.0,
                       vehicles=[FIXED_WING, None])
    assert not (tmp_path / "a").exists()


def _scenario(envelopes):
    return SimpleNamespace(origin=ORIGIN, uavs=[SimpleNamespace(vehicle=e) for e in envelopes], v_min=V_MIN,
                           v_max=V_MAX, zones=(), n_uavs=len(envelopes),
                           terrain=SimpleNamespace(surface=lambda device, dtype: FLAT))


def test_export_plan_takes_the_kind_and_the_schedule_from_the_scenario(tmp_path):
    export_plan(_scenario([FIXED_WING, FIXED_WING]), PATHS, tmp_path / "fw")
    plan = _schedule(PATHS, FIXED_WING)
    for u in range(2):
        items = _read(tmp_path / "fw" / f"uav{u + 1}.waypoints")
        h, speeds, _ = _legs(items)
        assert abs((h / speeds).sum() - plan.arrival_s) < 0.1
        assert items[-2].command == 31  # a fixed-wing landing
    export_plan(_scenario([None, None]), PATHS, tmp_path / "mr", arrival_time_s=250.0)
    items = _read(tmp_path / "mr" / "uav1.waypoints")
    assert items[-2].command == 16 and abs((lambda h, v, _: (h / v).sum())(*_legs(items)) - 250.0) < 0.1
    with pytest.raises(ExportError, match="^arrival_time_s: 50.0 s is outside UAV uav1's window"):
        export_plan(_scenario([None, None]), PATHS, tmp_path / "x", arrival_time_s=50.0)
    with pytest.raises(ExportError, match="^vehicle: the fleet mixes kinds"):
        export_plan(_scenario([FIXED_WING, Envelope(kind="multirotor")]), PATHS, tmp_path / "x")
    assert not (tmp_path / "x").exists()
