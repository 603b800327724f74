"""The ground room: both grounds implement the protocols, refuse with the scenario's one-line
messages, share the cones' offsets without changing a bit, load through the registry, and the 0.2
module paths still import."""

import importlib
import sys

import numpy as np
import pytest
import torch

from torchiso.uav import Scenario, ScenarioError
from torchiso.uav.ground import (
    LOADERS,
    PAPER_PEAKS,
    TERRAIN_SOURCES,
    ElevationGrid,
    Ground,
    GroundError,
    Peak,
    RasterError,
    RasterTerrain,
    Surface,
    Terrain,
    load_terrain,
)
from torchiso.uav.scenario import UAV

SLOPED = Terrain(peaks=(Peak(200.0, (5_000.0, 6_000.0), (3.0, 5.0)),
                        Peak(120.0, (9_000.0, 2_000.0), (4.0, 2.0))))


def _grid_terrain(west: float = 0.0, south: float = 0.0) -> RasterTerrain:
    rows, cols = 40, 50
    heights = 100.0 + np.add.outer(np.linspace(0.0, 80.0, rows), np.linspace(0.0, 40.0, cols))
    return RasterTerrain(ElevationGrid.regular(heights, west, south, 200.0, 200.0))


@pytest.mark.parametrize("old, name", [("torchiso.uav.raster", "RasterTerrain"),
                                       ("torchiso.uav.raster", "load_geotiff"),
                                       ("torchiso.uav.terrain", "Terrain"),
                                       ("torchiso.uav.terrain", "wants_grad")])
def test_old_paths_warn_and_give_the_same_objects(monkeypatch, old, name):
    monkeypatch.delitem(sys.modules, old, raising=False)
    with pytest.warns(DeprecationWarning, match=f"{old} moved to torchiso.uav.ground"):
        module = importlib.import_module(old)
    assert getattr(module, name) is getattr(importlib.import_module("torchiso.uav.ground"), name)


def test_both_grounds_implement_the_protocols():
    analytic, grid = Terrain.paper(), _grid_terrain()
    for ground in (analytic, grid):
        assert isinstance(ground, Ground) and isinstance(ground.surface(), Surface)
    assert analytic.cone_peaks == PAPER_PEAKS and grid.cone_peaks == ()
    assert analytic.area_m is None and grid.area_m == (0.0, 0.0, 10_000.0, 8_000.0)
    assert analytic.highest_m is None and grid.highest_m == 220.0
    assert analytic.surface().lowest_m == 0.0 and grid.surface().lowest_m == 100.0
    assert not analytic.ends_above_ground and grid.ends_above_ground
    h, xy = grid.surface("cpu", torch.float64).cone_peaks
    assert h.shape == (0,) and xy.shape == (0, 2) and h.dtype == torch.float64
    h, xy = analytic.surface().cone_peaks
    assert h.tolist() == [p.height for p in PAPER_PEAKS] and xy[2].tolist() == [50_000.0, 45_000.0]


def test_height_at_is_the_float64_height():
    x, y = 3_333.3, 4_444.4
    for ground in (Terrain.paper(), _grid_terrain()):
        t = ground.height(torch.tensor(x, dtype=torch.float64), torch.tensor(y, dtype=torch.float64))
        assert ground.height_at(x, y) == float(t)
    # the grid's bilinear surface between two centres: their mean (heights rise 2 m a row)
    assert _grid_terrain().height_at(100.0, 8_000.0 - 200.0) == pytest.approx(100.0 + 80.0 / 39 * 0.5)


def _scenario_error(**kw) -> str:
    with pytest.raises(ScenarioError) as err:
        Scenario(uavs=(UAV((500.0, 500.0, 400.0), (9_000.0, 7_000.0, 400.0), 100.0),), **kw)
    return str(err.value)


@pytest.mark.parametrize("terrain, field", [
    (Terrain(peaks=(Peak(-1.0, (0.0, 0.0), (1.0, 1.0)),)), "terrain.peaks[0].height"),
    (Terrain(peaks=(Peak(1.0, (0.0, 0.0), (1.0, 0.0)),)), "terrain.peaks[0].slope_km[1]"),
    (Terrain(peaks=(Peak(1.0, (0.0,), (1.0, 1.0)),)), "terrain.peaks[0].center"),
    (Terrain(a=float("nan")), "terrain.a"),
    (Terrain(b="1"), "terrain.b"),
])
def test_analytic_refusals_are_the_scenarios(terrain, field):
    with pytest.raises(GroundError) as err:
        terrain.validate((0.0, 0.0, 0.0), (10_000.0, 8_000.0, 500.0))
    msg = str(err.value)
    assert msg.startswith(f"{field}: ") and "\n" not in msg
    assert msg == _scenario_error(terrain=terrain, space=(10_000.0, 8_000.0, 500.0))


def test_grid_refusals_are_the_scenarios():
    grid = _grid_terrain()
    # the space reaches 1 km east of the data
    low, high = (0.0, 0.0, 0.0), (11_000.0, 8_000.0, 600.0)
    with pytest.raises(GroundError) as err:
        grid.validate(low, high, clearance_m=10.0)
    assert str(err.value) == _scenario_error(terrain=grid, space=(11_000.0, 8_000.0, 600.0))
    assert str(err.value).startswith("space: the planning space x [0.0, 11000.0]")
    # the ceiling 5 m above the highest ground (220 m): below the 10 m clearance
    with pytest.raises(GroundError) as err:
        grid.validate(low, (10_000.0, 8_000.0, 225.0), clearance_m=10.0)
    assert str(err.value) == ("space[2]: the ceiling must lie above the highest ground (220.0 m) plus "
                              "clearance_m, got 225.0")
    grid.validate(low, (10_000.0, 8_000.0, 231.0), clearance_m=10.0)
    Terrain.paper().validate(low, high)


@pytest.mark.parametrize("terrain", [Terrain.paper(), SLOPED])
def test_shared_cone_offsets_give_the_same_bits(terrain):
    s = terrain.surface("cpu", torch.float32)
    g = torch.Generator().manual_seed(0)
    x = torch.rand(3, 7, 5, generator=g) * 100_000.0
    y = torch.rand(3, 7, 5, generator=g) * 100_000.0
    h, xy = s.cone_peaks
    col = (-1, 1, 1, 1)
    dx, dy = x.unsqueeze(0) - xy[:, 0].view(col), y.unsqueeze(0) - xy[:, 1].view(col)
    want_d2 = dx * dx + dy * dy
    d2, z2 = s.share_cone_offsets(dx.clone(), dy.clone())
    assert torch.allclose(d2, want_d2, rtol=1e-6) and d2.shape == (len(h), 3, 7, 5)
    assert torch.equal(z2, s.peaks_height(x, y))
    assert torch.equal(s.sample_height(x, y, z2), s.height(x, y))
    assert torch.equal(s.sample_height(x, y, None), s.height(x, y))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("margin", [0.0, 1e-3, 10.0])
def test_the_depth_below_the_ground_skips_eq_1_only_where_it_cannot_matter(dtype, margin, monkeypatch):
    s = Terrain.paper().surface("cpu", dtype)
    g = torch.Generator().manual_seed(1)
    n = 60_000
    x = torch.rand(n, generator=g, dtype=dtype) * 100_000.0
    y = torch.rand(n, generator=g, dtype=dtype) * 100_000.0
    ground = s.height(x, y)
    ceiling = s.base_bound_m + margin
    # a third around the ground, a third at the ceiling's rounding, a third low above the datum
    k = n // 3
    z = torch.cat([ground[:k] + 3.0 * torch.randn(k, generator=g, dtype=dtype),
                   torch.full((k,), ceiling, dtype=dtype).nextafter(
                       torch.randn(k, generator=g, dtype=dtype)),
                   torch.rand(n - 2 * k, generator=g, dtype=dtype) * 50.0])
    z2 = s.peaks_height(x, y)
    want = torch.maximum(s.base(x, y), z2).add_(margin).sub_(z).relu_()
    points = []
    base = s.base
    monkeypatch.setattr(s, "base", lambda xm, ym: points.append(xm.numel()) or base(xm, ym))
    got = s.depth_below(x, y, z, margin, z2.clone())
    assert torch.equal(got, want)
    assert (want > 0).any() and (want == 0).any()
    # eq. (1) ran once, at the points below the bound on both counts, and not at the others
    ceiling_t = torch.full((), s.base_bound_m, dtype=dtype).add_(margin)  # in the dtype's rounding
    need = int(((z2 < s.base_bound_m) & (z < ceiling_t)).sum())
    assert points == [need] and 0 < need < n // 2
    assert torch.equal(s.depth_below(x, y, z, margin, None), want)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_eq_1_with_the_surfaces_numbers_is_eq_1_with_python_numbers(dtype):
    t = Terrain.paper()
    s = t.surface("cpu", dtype)
    g = torch.Generator().manual_seed(2)
    x, y = (torch.rand(3, 7, 11, generator=g, dtype=torch.float64) * 100_000.0 for _ in range(2))

    def written(x_m, y_m):  # eq. (1) as written, in the points' own dtype
        x_km, y_km = x_m * 1e-3, y_m * 1e-3
        r = torch.sqrt(x_km * x_km + y_km * y_km)
        return (torch.sin(y_km + t.a) + torch.sin(x_km) * t.b + torch.cos(r * t.d) * t.c
                + torch.cos(y_km) * (t.e + t.g) + torch.sin(r * t.f) * t.f)

    xd, yd = x.to(dtype), y.to(dtype)
    with torch.inference_mode():
        assert torch.equal(s.base(xd, yd), written(xd, yd))
    # points of another dtype than the surface's keep their own precision
    other = torch.float32 if dtype == torch.float64 else torch.float64
    assert torch.equal(s.base(x.to(other), y.to(other)), written(x.to(other), y.to(other)))
    # and a gradient runs through the Python numbers
    xg = xd.clone().requires_grad_()
    s.base(xg, yd).sum().backward()
    assert torch.isfinite(xg.grad).all()


def test_a_grid_ignores_the_cones_offsets():
    s = _grid_terrain().surface("cpu", torch.float64)
    x = torch.tensor([1_000.0, 5_000.0], dtype=torch.float64)
    y = torch.tensor([7_000.0, 100.0], dtype=torch.float64)
    assert s.share_cone_offsets(x[None], y[None]) == (None, None)
    assert torch.equal(s.sample_height(x, y, None), s.height(x, y))
    z = torch.tensor([2_000.0, 0.0], dtype=torch.float64)
    assert torch.equal(s.depth_below(x, y, z, 5.0, None), (s.height(x, y) + 5.0 - z).clamp(min=0.0))


def test_sources_are_the_registry_rows(tmp_path):
    assert TERRAIN_SOURCES == tuple(LOADERS) == ("jacksboro", "geotiff", "array")
    with pytest.raises(RasterError, match=r"^source: must be one of jacksboro, geotiff, array, got 'srtm'$"):
        load_terrain("srtm")
    needs = r"^geotiff: a geographic elevation source needs the scenario's \[origin\]$"
    with pytest.raises(RasterError, match=needs):
        load_terrain("geotiff", path=tmp_path / "dem.tif")
    heights = np.arange(12.0).reshape(3, 4)
    np.save(tmp_path / "dem.npy", heights)
    georef = {"west_m": 0.0, "south_m": 0.0, "dx_m": 10.0}
    t = load_terrain("array", path=tmp_path / "dem.npy", georef=georef)
    assert t == RasterTerrain.load("array", path=tmp_path / "dem.npy", georef=georef)
    assert t.grid.heights.tolist() == heights.tolist() and t.to_dict()["source"] == "array"
    assert t.area_m == (0.0, 0.0, 40.0, 30.0)
