"""The scenario package: the record reads no file, the file format is attached to it, and no
module outside the ground asks which kind of ground it holds."""

import ast
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

import torchiso.uav.scenario as scenario_pkg
from torchiso.uav import Scenario as FaceScenario
from torchiso.uav.ground import RasterTerrain
from torchiso.uav.scenario import UAV, Scenario, files, record
from torchiso.uav.zones import CircleZone

PACKAGE = Path(scenario_pkg.__file__).parent

_opened: list[str] | None = None  # the paths opened while watched, or None: not watching


def _audit(event: str, args: tuple) -> None:
    if _opened is not None and event == "open":
        _opened.append(str(args[0]))


sys.addaudithook(_audit)


def _watched(build):
    """``build()`` and the files Python opened while it ran."""
    global _opened
    _opened = []
    try:
        return build(), list(_opened)
    finally:
        _opened = None


@pytest.fixture()
def dem_file(tmp_path):
    path = tmp_path / "plain.npy"
    np.save(path, np.full((40, 40), 300.0) + np.arange(40.0)[None, :])  # 300-339 m, 100 m cells
    return path


def _raster_record(terrain: RasterTerrain) -> Scenario:
    return Scenario(
        uavs=(UAV((500.0, 500.0, 400.0), (3500.0, 3000.0, 400.0), 100.0),),
        terrain=terrain, space=(4000.0, 4000.0, 900.0), clearance_m=20.0,
        zones=(CircleZone((2000.0, 2000.0), 300.0, kind="no_fly", name="mast"),),
    )


def test_record_construction_reads_no_file(dem_file, monkeypatch):
    terrain = RasterTerrain.load("array", path=str(dem_file), georef={"west_m": 0.0, "south_m": 0.0,
                                                                      "dx_m": 100.0})
    first = _raster_record(terrain)  # imports and caches warmed up outside the watch
    monkeypatch.setattr(RasterTerrain, "load", lambda *a, **k: pytest.fail("the record loaded data"))
    sc, opened = _watched(lambda: _raster_record(terrain))
    assert opened == [] and sc == first and sc.raster and sc.cone_peaks == ()
    moved, opened = _watched(lambda: dataclasses.replace(sc, name="moved"))
    assert opened == [] and moved.name == "moved"


def test_the_file_reader_is_what_opens_files(dem_file, tmp_path):
    path = tmp_path / "plain.toml"
    path.write_text(
        'space = [4000.0, 4000.0, 900.0]\nclearance_m = 20.0\n'
        '[terrain]\nsource = "array"\npath = "plain.npy"\n'
        'georef = { west_m = 0.0, south_m = 0.0, dx_m = 100.0 }\n'
        '[[no_fly]]\ncenter = [2000.0, 2000.0]\nradius_m = 300.0\nname = "mast"\n'
        '[[uavs]]\nstart = [500.0, 500.0, 400.0]\ntarget = [3500.0, 3000.0, 400.0]\nsafe_altitude = 100.0\n'
    )
    sc, opened = _watched(lambda: Scenario.from_file(path))
    assert str(path) in opened and str(dem_file) in opened
    assert sc.to_dict()["terrain"]["path"] == str(dem_file)
    assert Scenario.from_dict(sc.to_dict()) == sc


def test_the_face_keeps_its_names_and_methods():
    assert FaceScenario is Scenario is record.Scenario
    for name in scenario_pkg.__all__:
        assert getattr(scenario_pkg, name) is not None
    assert Scenario.from_dict.__func__ is files.from_dict
    assert Scenario.from_file.__func__ is files.from_file
    assert Scenario.to_dict is files.to_dict
    case = Scenario.paper_case(2)
    assert files.from_dict(Scenario, case.to_dict()) == case


GROUND_KINDS = {"Terrain", "RasterTerrain", "AnalyticSurface", "RasterSurface", "ElevationGrid"}


def _kind_tests(source: str, name: str) -> list[str]:
    """``isinstance`` calls on a ground's class in ``source``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "isinstance":
            names = {n.id for n in ast.walk(node.args[1]) if isinstance(n, ast.Name)}
            if names & GROUND_KINDS:
                found.append(f"{name}:{node.lineno}")
    return found


def test_no_module_outside_the_ground_asks_its_kind():
    root = PACKAGE.parents[1]  # torchiso/
    modules = sorted(p for p in root.rglob("*.py") if "ground" not in p.relative_to(root).parts)
    assert len(modules) > 100
    assert [hit for m in modules for hit in _kind_tests(m.read_text(), str(m.relative_to(root)))] == []
    # the check can find one
    assert _kind_tests("isinstance(t, (Terrain, RasterTerrain))", "probe") == ["probe:1"]
