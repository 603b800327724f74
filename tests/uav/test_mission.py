"""The mission room: one validated mission, then one writer per format from the registry. A toy
format goes through the registry like the real ones; a refused mission reaches no writer; a
writer that fails leaves nothing behind; the 0.2 module path still imports."""

import csv
import importlib
import re
import sys

import numpy as np
import pytest

pytest.importorskip("pymap3d")

from torchiso.uav.geo import GeoOrigin  # noqa: E402
from torchiso.uav.mission import (  # noqa: E402
    ExportError,
    Format,
    build_mission,
    export_mission,
    registry,
)
from torchiso.uav.mission import export as export_module  # noqa: E402
from torchiso.uav.zones import CircleZone  # noqa: E402

ORIGIN = GeoOrigin(36.6, -84.25, 0.0)
PATHS = np.array(
    [
        [[0, 0, 400], [500, 300, 520.25], [1500, 800, 560.5], [2500, 1000, 430]],
        [[0, 200, 400], [600, 600, 540], [1400, 1300, 580], [2400, 1600, 430]],
    ],
    dtype=np.float64,
)
# crossed by UAV 1's second leg only, so UAV 0's mission is complete before the refusal
ON_UAV1 = (CircleZone((1000.0, 950.0), 60.0, ceiling_m=300.0, name="mast"),)
DEFAULT = ["uav0.plan", "uav0.waypoints", "uav1.plan", "uav1.waypoints", "fleet.geojson"]


def _csv(mission, uav):
    rows = [f"{it.command},{it.params[4]!r},{it.params[5]!r},{it.params[6]!r}" for it in uav.items]
    return "command,lat_deg,lon_deg,alt_m\n" + "\n".join(rows) + "\n"


@pytest.fixture
def formats(monkeypatch):
    """The registry, restored after the test."""
    monkeypatch.setattr(registry, "FORMATS", dict(registry.FORMATS))
    return registry.FORMATS


def test_a_registered_format_is_written_with_the_others(tmp_path, formats):
    registry.register(Format("csv", "{uav}.csv", _csv, "items as CSV"))
    files = export_mission(PATHS, tmp_path / "m", origin=ORIGIN, arrival_time_s=100.0)
    assert [f.name for f in files] == ["uav0.plan", "uav0.waypoints", "uav0.csv", "uav1.plan",
                                       "uav1.waypoints", "uav1.csv", "fleet.geojson"]
    lat, lon, _ = ORIGIN.to_geodetic(PATHS[1, :, 0], PATHS[1, :, 1])
    with open(tmp_path / "m" / "uav1.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    # a speed item before each leg whose horizontal speed differs (the legs' slopes differ)
    assert [int(r["command"]) for r in rows] == [22, 178, 16, 178, 16, 178, 16, 21]
    # take-off at the start, climbing to the first waypoint's altitude; the target's waypoint
    assert float(rows[0]["lat_deg"]) == lat[0] and float(rows[0]["alt_m"]) == 540.0
    assert float(rows[6]["lon_deg"]) == lon[3] and float(rows[6]["alt_m"]) == 430.0
    # the mission's own formats are unchanged beside it
    alone = export_mission(PATHS, tmp_path / "n", origin=ORIGIN, arrival_time_s=100.0,
                           formats=["qgc-plan", "wpl", "geojson"])
    assert [f.name for f in alone] == DEFAULT
    for f in alone:
        assert f.read_bytes() == (tmp_path / "m" / f.name).read_bytes()


def test_formats_can_be_chosen_and_a_fleet_format_comes_last(tmp_path, formats):
    registry.register(Format("names", "fleet.txt", lambda m: "\n".join(u.name for u in m.uavs) + "\n",
                             "UAV names"))
    files = export_mission(PATHS, tmp_path, origin=ORIGIN, arrival_time_s=100.0, names=["a", "b"],
                           formats=["names", "wpl"])
    assert [f.name for f in files] == ["a.waypoints", "b.waypoints", "fleet.txt"]
    assert (tmp_path / "fleet.txt").read_text() == "a\nb\n"
    known = "known: qgc-plan, wpl, geojson, names"
    with pytest.raises(ExportError, match=re.escape(f"formats: unknown 'kml' ({known})") + "$"):
        export_mission(PATHS, tmp_path / "x", origin=ORIGIN, arrival_time_s=100.0, formats=["kml"])
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(("fmt", "message"), [
    (Format("wpl", "{uav}.wpl", _csv, ""), "format name: 'wpl' is already registered"),
    (Format("plan2", "{uav}.plan", _csv, ""),
     "format 'plan2': pattern '{uav}.plan' is already written by 'qgc-plan'"),
    (Format("kml", "{name}.kml", _csv, ""), "format 'kml': pattern '{name}.kml' is not"),
    (Format("kml", "../fleet.kml", _csv, ""), "format 'kml': pattern '../fleet.kml' is not"),
    (Format("KML", "fleet.kml", _csv, ""), "format name: 'KML' is not lower-case"),
])
def test_register_refuses_a_clash(formats, fmt, message):
    before = dict(formats)
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        registry.register(fmt)
    assert formats == before


def test_a_refused_mission_reaches_no_writer(tmp_path, formats, monkeypatch):
    calls = []
    registry.register(Format("spy", "{uav}.spy", lambda m, u: calls.append((id(m), u.name)) or "", "spy"))
    builds = []

    def counted(*args, **kwargs):
        builds.append(1)
        return build_mission(*args, **kwargs)

    monkeypatch.setattr(export_module, "build_mission", counted)
    d = tmp_path / "missions"
    d.mkdir()
    (d / "uav0.plan").write_text("the mission flown yesterday")
    with pytest.raises(ExportError, match="^zones: UAV uav1 crosses the footprint of no-fly 'mast'"):
        export_mission(PATHS, d, origin=ORIGIN, arrival_time_s=100.0, zones=ON_UAV1)
    assert calls == [] and builds == [1]
    assert [p.name for p in d.iterdir()] == ["uav0.plan"]
    assert (d / "uav0.plan").read_text() == "the mission flown yesterday"
    # accepted: one build, and every writer call sees that one mission
    export_mission(PATHS, d, origin=ORIGIN, arrival_time_s=100.0, zones=ON_UAV1, fence=False)
    assert builds == [1, 1]
    assert [name for _, name in calls] == ["uav0", "uav1"] and len({m for m, _ in calls}) == 1


def test_a_failing_writer_leaves_nothing(tmp_path, formats):
    def late_failure(mission, uav):
        if uav.name == "uav1":
            raise OSError("disk full")
        return "ok\n"

    registry.register(Format("late", "{uav}.late", late_failure, "fails on the second UAV"))
    with pytest.raises(OSError, match="disk full"):
        export_mission(PATHS, tmp_path / "m", origin=ORIGIN, arrival_time_s=100.0)
    assert list(tmp_path.iterdir()) == []


def test_the_mission_holds_what_the_writers_write():
    m = build_mission(PATHS, origin=ORIGIN, arrival_time_s=100.0, frame="relative",
                      rally_m=[[0.0, 0.0, 450.0]], firmware="ardupilot")
    lengths = np.linalg.norm(np.diff(PATHS, axis=1), axis=-1).sum(-1)
    lat, lon, _ = ORIGIN.to_geodetic(PATHS[0, :, 0], PATHS[0, :, 1])
    u = m.uavs[0]
    assert u.home == (lat[0], lon[0], 400.0)  # no terrain: the start is on the ground
    assert u.speed_mps == pytest.approx(lengths[0] / 100.0, rel=1e-12)
    assert u.duration_s == pytest.approx(100.0, abs=1e-12)
    d = np.diff(PATHS[0], axis=0)
    assert u.leg_speeds_mps == pytest.approx(lengths[0] / 100.0 * np.hypot(d[:, 0], d[:, 1])
                                             / np.linalg.norm(d, axis=-1), rel=1e-12)
    assert [it.frame for it in u.items] == [3, 2, 3, 2, 3, 2, 3, 3]
    assert u.items[0].params[6] == 120.25 and u.items[-1].params[6] == 30.0  # above home
    assert u.rally == ((lat[0], lon[0], 50.0),)
    assert u.track[2] == (lat[2], lon[2], 560.5)
    assert m.firmware == "ardupilot" and m.fence == () and m.zones == ()


def test_the_0_2_path_warns_and_gives_the_same_objects(monkeypatch):
    import torchiso.uav.mission as mission

    monkeypatch.delitem(sys.modules, "torchiso.uav.export", raising=False)
    with pytest.warns(DeprecationWarning, match=r"^torchiso.uav.export moved to torchiso.uav.mission;"):
        old = importlib.import_module("torchiso.uav.export")
    names_0_2 = ["ExportError", "check_export_dir", "export_mission", "export_plan", "mission_items",
                 "FIRMWARE", "ROUND_TRIP_TOLERANCE_M", "VEHICLE"]
    assert set(names_0_2) <= set(old.__all__)  # what "from torchiso.uav.export import *" gave
    for name in names_0_2:
        assert getattr(old, name) is getattr(mission, name), name
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        old.nothing  # noqa: B018
