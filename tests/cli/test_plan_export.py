"""``torchiso plan --export``: the mission files of a planned scenario, read back with pymavlink's
waypoint loader and MAVSDK's QGroundControl importer; a local plan cannot be exported."""

import json
import math

import numpy as np
import pytest

pytest.importorskip("pymap3d")

from torchiso.cli import main  # noqa: E402
from torchiso.uav.geo import GeoOrigin  # noqa: E402

ORIGIN = GeoOrigin(36.6, -84.25, 400.0)


def _scenario_file(directory):
    # ground rising 2 m per 100 m eastwards from 300 m, 8 km x 6 km around the origin
    xs = -4000.0 + 50.0 + 100.0 * np.arange(80)
    np.save(directory / "slope.npy", np.tile(300.0 + 0.02 * (xs + 4000.0), (60, 1)))

    def geo(x, y, agl):
        lat, lon, _ = ORIGIN.to_geodetic(x, y)
        return {"lat_deg": float(lat), "lon_deg": float(lon), "agl_m": agl}

    data = {
        "origin": {"lat_deg": ORIGIN.lat_deg, "lon_deg": ORIGIN.lon_deg, "alt_m": ORIGIN.alt_m},
        "terrain": {"source": "array", "path": "slope.npy",
                    "georef": {"west_m": -4000.0, "south_m": -3000.0, "dx_m": 100.0}},
        "v_min": 10.0, "v_max": 15.0, "n_waypoints": 4,
        "no_fly": [{"center": [0.0, 1800.0], "radius_m": 300.0, "name": "mast"}],
        "uavs": [
            {"start_geo": geo(-3500.0, 1500.0, 40.0), "target_geo": geo(3500.0, 2000.0, 40.0),
             "safe_altitude": 100.0},
            {"start_geo": geo(-3500.0, -1500.0, 40.0), "target_geo": geo(3000.0, -2000.0, 40.0),
             "safe_altitude": 150.0},
        ],
    }
    path = directory / "slope.json"
    path.write_text(json.dumps(data))
    return path


def _ground(x):
    # bilinear on the grid above equals the plane between the outer cell centres
    return 300.0 + 0.02 * (np.clip(x, -3950.0, 3950.0) + 4000.0)


@pytest.mark.parametrize(("frame", "mav_frame"), [("amsl", 0), ("relative", 3)])
def test_plan_export_reads_back(tmp_path, capsys, mission_raw, frame, mav_frame):
    mavwp = pytest.importorskip("pymavlink.mavwp")
    out, record_file = tmp_path / "missions", tmp_path / "result.json"
    rc = main(["plan", "--scenario", str(_scenario_file(tmp_path)), "--pop", "20", "--iters", "30",
               "--quiet", "--out", str(record_file), "--export", str(out), "--export-frame", frame])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "wrote 5 files to" in text
    assert sorted(p.name for p in out.iterdir()) == [
        "fleet.geojson", "uav1.plan", "uav1.waypoints", "uav2.plan", "uav2.waypoints"]
    record = json.loads(record_file.read_text())
    arrival = record["feasibility"]["arrival_time_s"]
    for u, info in enumerate(record["uavs"]):
        p = np.array(info["waypoints_m"])
        lat, lon, _ = ORIGIN.to_geodetic(p[:, 0], p[:, 1])
        home = _ground(p[0, 0])
        ref = home if mav_frame == 3 else 0.0
        expected = [(22, mav_frame, lat[0], lon[0], max(p[0, 2], p[1, 2]) - ref)]
        expected += [(16, mav_frame, lat[k], lon[k], p[k, 2] - ref) for k in range(1, len(p))]
        expected.append((21, mav_frame, lat[-1], lon[-1], _ground(p[-1, 0]) - ref))

        data = mission_raw.import_qgroundcontrol_mission(str(out / f"uav{u + 1}.plan"))
        items = [it for it in data.mission_items if it.command != 178]
        assert len(items) == len(expected) == 4 + 3  # take-off, 4 waypoints, target, land
        for it, (cmd, fr, la, lo, alt) in zip(items, expected, strict=True):
            assert (it.command, it.frame) == (cmd, fr)
            assert abs(it.x * 1e-7 - la) <= 1e-7 and abs(it.y * 1e-7 - lo) <= 1e-7
            assert abs(it.z - alt) < 0.01
        # ground speeds (horizontal, per leg) that bring this UAV to its target at the fleet's
        # common arrival time: the file's own legs over its own speeds
        speed, t, prev = None, 0.0, (lat[0], lon[0])
        for a, b in zip(data.mission_items, data.mission_items[1:], strict=False):
            if a.command == 178:
                assert a.param1 == 1
                speed = a.param2
            if b.command == 16:
                x0, y0, _ = ORIGIN.to_local(*prev)
                x1, y1, _ = ORIGIN.to_local(b.x * 1e-7, b.y * 1e-7)
                t += math.hypot(x1 - x0, y1 - y0) / speed
                prev = (b.x * 1e-7, b.y * 1e-7)
        # (MAVSDK's params are float32, its coordinates 1e-7 degree)
        assert t == pytest.approx(arrival, rel=1e-5)
        assert [f.command for f in data.geofence_items] == [5004]  # the no-fly circle

        w = mavwp.MAVWPLoader()
        w.load(str(out / f"uav{u + 1}.waypoints"))
        assert w.count() == len(data.mission_items) + 1  # line 0 is home, above sea level
        h = w.wp(0)
        assert abs(h.x - lat[0]) < 1e-7 and abs(h.y - lon[0]) < 1e-7 and abs(h.z - home) < 0.01
        nav = [w.wp(k) for k in range(1, w.count()) if w.wp(k).command != 178]
        for it, (cmd, fr, la, lo, alt) in zip(nav, expected, strict=True):
            assert (it.command, it.frame) == (cmd, fr)
            assert abs(it.x - la) < 1e-7 and abs(it.y - lo) < 1e-7 and abs(it.z - alt) < 0.01


def test_local_plan_cannot_be_exported(tmp_path, capsys):
    out = tmp_path / "missions"
    assert main(["plan", "--case", "1", "--export", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--export" in err and "no [origin]" in err and "\n" not in err
    assert not out.exists()


def test_a_start_in_a_no_fly_zone_exits_2_before_any_work(tmp_path, capsys):
    path = _scenario_file(tmp_path)
    data = json.loads(path.read_text())
    data["no_fly"][0]["center"] = [-3400.0, 1500.0]  # 100 m from UAV 1's start, radius 300 m
    path.write_text(json.dumps(data))
    out, record_file = tmp_path / "missions", tmp_path / "result.json"
    rc = main(["plan", "--scenario", str(path), "--iters", "1000", "--quiet", "--out", str(record_file),
               "--export", str(out)])
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert rc == 2 and captured.out == ""
    assert err.startswith(f"error: torchiso: --scenario {str(path)!r}: uavs[0].start") and "\n" not in err
    assert "uavs[0].start: lies inside no-fly zone 'mast'; no plan can avoid it" in err
    assert not out.exists() and not record_file.exists()
