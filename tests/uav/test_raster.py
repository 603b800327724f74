"""Elevation grids: pixel-centre convention by hand, border clamp, gradients, loaders."""

import math

import numpy as np
import pytest
import torch

from torchiso.uav.ground import ElevationGrid, RasterError, load_array

H = np.array([[10.0, 20.0, 40.0], [0.0, 30.0, 50.0]])  # row 0 north
# west edge 100 m, south edge 200 m, 10 m x 20 m cells: centres x = 105, 115, 125; y = 230 (row 0), 210
GRID = ElevationGrid.regular(H, 100.0, 200.0, 10.0, 20.0, source="hand")


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_hand_computed_values(dtype):
    s = GRID.surface(dtype=dtype)
    x = torch.tensor([105.0, 115.0, 125.0, 105.0, 110.0, 105.0, 110.0, 120.0, 112.5], dtype=dtype)
    y = torch.tensor([230.0, 230.0, 210.0, 210.0, 230.0, 220.0, 220.0, 225.0, 215.0], dtype=dtype)
    want = [
        10.0,
        20.0,
        50.0,
        0.0,  # cell centres: the cell values
        15.0,  # midpoint of two centres east-west: their mean
        5.0,  # midpoint north-south
        15.0,  # centre of four cells: their mean (10 + 20 + 0 + 30) / 4
        # x = 120 is halfway between columns 1 and 2, y = 225 a quarter of the way from row 0 to row 1
        0.75 * 30.0 + 0.25 * 40.0,
        # col 0.75, row 0.75: bilinear by hand
        0.25 * (0.25 * 10 + 0.75 * 20) + 0.75 * (0.25 * 0 + 0.75 * 30),
    ]
    tol = 1e-12 if dtype == torch.float64 else 1e-4
    torch.testing.assert_close(s.height(x, y), torch.tensor(want, dtype=dtype), atol=tol, rtol=0)


def test_border_clamp_and_broadcast():
    s = GRID.surface(dtype=torch.float64)
    # the outer half cell and beyond read the border values
    out = s.height(torch.tensor([100.0, 0.0, 1e6, 130.0]), torch.tensor([240.0, 230.0, 210.0, -1e6]))
    torch.testing.assert_close(out, torch.tensor([10.0, 10.0, 50.0, 50.0], dtype=torch.float64))
    h = s.height(
        torch.full((4, 1, 3), 115.0, dtype=torch.float64), torch.full((5, 1), 230.0, dtype=torch.float64)
    )
    assert h.shape == (4, 5, 3) and torch.all(h == 20.0)


def test_gradients_exist():
    s = GRID.surface(dtype=torch.float64)
    x = torch.tensor([110.0, 112.5], dtype=torch.float64, requires_grad=True)
    y = torch.tensor([225.0, 215.0], dtype=torch.float64, requires_grad=True)
    s.height(x, y).sum().backward()
    # d/dx at (110, 225): (20 - 10)/10 * 0.75 + (30 - 0)/10 * 0.25 = 1.5
    assert abs(float(x.grad[0]) - 1.5) < 1e-12
    assert torch.all(torch.isfinite(y.grad)) and float(y.grad.abs().sum()) > 0


def test_compiles():
    s = GRID.surface(dtype=torch.float32)
    f = torch.compile(s.height, dynamic=False)
    x, y = torch.tensor([105.0, 112.5]), torch.tensor([230.0, 215.0])
    torch.testing.assert_close(f(x, y), s.height(x, y))


def test_validation_messages(tmp_path):
    with pytest.raises(RasterError, match=r"^hand2: 1 nodata/non-finite cells \(first at row 0, col 1\)"):
        ElevationGrid.regular([[1.0, np.nan], [1.0, 2.0]], 0, 0, 1, 1, source="hand2")
    with pytest.raises(RasterError, match="dx_m=0"):
        ElevationGrid.regular(H, 0, 0, 0, 1)
    with pytest.raises(RasterError, match="not the planning space"):
        GRID.require_covers(0, 0, 100_000, 100_000)
    GRID.require_covers(100, 200, 130, 240)
    p = tmp_path / "dem.npz"
    np.savez(p, elevation=np.array([[5, -9999], [3, 4]], dtype=np.int16))
    with pytest.raises(RasterError, match="dem.npz: 1 nodata"):
        load_array(p, {"west_m": 0, "south_m": 0, "dx_m": 30, "nodata": -9999})
    with pytest.raises(RasterError, match="needs 'south_m'"):
        load_array(p, {"west_m": 0, "dx_m": 30})
    bad = tmp_path / "bad.npy"
    bad.write_bytes(b"not a numpy file")
    with pytest.raises(RasterError, match=r"bad.npy: not a readable \.npy/\.npz"):
        load_array(bad, {"west_m": 0, "south_m": 0, "dx_m": 30})


def test_load_array_south_first(tmp_path):
    p = tmp_path / "h.npy"
    np.save(p, H[::-1])
    g = load_array(p, {"west_m": 100, "south_m": 200, "dx_m": 10, "dy_m": 20, "first_row": "south"})
    np.testing.assert_array_equal(g.heights, H)
    assert g.bounds_m == (100.0, 200.0, 130.0, 240.0)


def test_jacksboro_dem():
    pytest.importorskip("pymap3d")
    pytest.importorskip("matplotlib")
    from torchiso.uav.ground import jacksboro_dem_path, load_jacksboro_dem

    grid, origin = load_jacksboro_dem()
    assert grid.heights.shape == (344, 403)
    assert grid.heights.min() == 236.0 and grid.heights.max() == 1076.0
    assert abs(grid.heights.mean() - 531.03) < 0.01
    w, s, e, n = grid.bounds_m
    assert 29_900 < e - w < 30_100 and 31_700 < n - s < 31_900  # about 30.0 x 31.8 km
    with np.load(jacksboro_dem_path()) as d:
        z, west, north, step = d["elevation"], float(d["xmin"]), float(d["ymin"]), float(d["dx"])
    surf = grid.surface(dtype=torch.float64)
    # native pixel centres, from lon/lat, read back their own values (row 0 north, bounds are edges)
    rc = [(0, 0), (172, 201), (100, 300), (343, 402), (50, 20)]
    lat = np.array([north - (r + 0.5) * step for r, _ in rc])
    lon = np.array([west + (c + 0.5) * step for _, c in rc])
    x, y, _ = origin.to_local(lat, lon, warn_beyond_m=None)
    got = surf.height(torch.as_tensor(x), torch.as_tensor(y)).numpy()
    np.testing.assert_allclose(got, [z[r, c] for r, c in rc], atol=1e-3)
    assert [z[r, c] for r, c in rc[:4]] == [483, 583, 537, 272]
    # midway between two native centres east-west: their mean
    la, lo = north - 100.5 * step, west + 301.0 * step
    xm, ym, _ = origin.to_local(la, lo, warn_beyond_m=None)
    mid = float(surf.height(torch.tensor(xm), torch.tensor(ym)))
    assert math.isclose(mid, 0.5 * (z[100, 300] + z[100, 301]), abs_tol=1e-3)
    with pytest.raises(RasterError, match="the file covers only part of the planning area"):
        load_jacksboro_dem(origin, bounds_m=(-20_000, 0, 0, 1000))


def _write_tif(path, data, transform, crs, nodata=None):
    rasterio = pytest.importorskip("rasterio")
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        height=data.shape[0],
        width=data.shape[1],
        count=1,
        dtype=data.dtype,
        crs=crs,
        transform=transform,
        nodata=nodata,
    ) as ds:
        ds.write(data, 1)


def test_geotiff_geographic_and_utm(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    pytest.importorskip("pymap3d")
    from rasterio.transform import from_origin
    from rasterio.warp import transform as warp

    from torchiso.uav.geo import GeoOrigin
    from torchiso.uav.ground import load_geotiff

    origin = GeoOrigin(36.6, -84.25, 0.0)
    # a plane in lon/lat is reproduced exactly by bilinear sampling: any error is georeferencing
    step = 1 / 1200
    west, north = -84.30, 36.65
    cols, rows = 120, 120
    lon_c = west + (np.arange(cols) + 0.5) * step
    lat_c = north - (np.arange(rows) + 0.5) * step
    plane = 300.0 + 2000.0 * (lon_c[None, :] - west) + 5000.0 * (north - lat_c[:, None])
    p = tmp_path / "geo.tif"
    _write_tif(p, plane.astype(np.float64), from_origin(west, north, step, step), "EPSG:4326")
    g = load_geotiff(p, origin)
    assert g.crs == "EPSG:4326"
    rng = np.random.default_rng(0)
    # inside the outer native centres: the outer half cell reads clamped border values
    w, s, e, n = (b + m for b, m in zip(g.bounds_m, (100, 100, -100, -100), strict=False))
    x, y = rng.uniform(w, e, 200), rng.uniform(s, n, 200)
    lat, lon, _ = origin.to_geodetic(x, y)
    want = 300.0 + 2000.0 * (lon - west) + 5000.0 * (north - lat)
    np.testing.assert_allclose(g.height(x, y), want, atol=1e-4)

    # the same area in UTM zone 16N, heights a plane in easting/northing
    e0, n0 = warp("EPSG:4326", "EPSG:32616", [west], [north])
    px = 90.0
    ee = e0[0] + (np.arange(cols) + 0.5) * px
    nn = n0[0] - (np.arange(rows) + 0.5) * px
    utm = 100.0 + 0.01 * (ee[None, :] - e0[0]) + 0.02 * (n0[0] - nn[:, None])
    q = tmp_path / "utm.tif"
    _write_tif(q, utm, from_origin(e0[0], n0[0], px, px), "EPSG:32616")
    g2 = load_geotiff(q, origin)
    w, s, e, n = (b + m for b, m in zip(g2.bounds_m, (100, 100, -100, -100), strict=False))
    x, y = rng.uniform(w, e, 200), rng.uniform(s, n, 200)
    lat, lon, _ = origin.to_geodetic(x, y)
    ex, ny = warp("EPSG:4326", "EPSG:32616", lon.tolist(), lat.tolist())
    want = 100.0 + 0.01 * (np.asarray(ex) - e0[0]) + 0.02 * (n0[0] - np.asarray(ny))
    np.testing.assert_allclose(g2.height(x, y), want, atol=1e-4)
    assert rasterio is not None


def test_geotiff_errors(tmp_path):
    pytest.importorskip("rasterio")
    pytest.importorskip("pymap3d")
    from rasterio.transform import from_origin

    from torchiso.uav.geo import GeoOrigin
    from torchiso.uav.ground import load_geotiff

    origin = GeoOrigin(36.6, -84.25)
    data = np.full((20, 20), 400.0, dtype=np.float32)
    data[10, 10] = -32768
    p = tmp_path / "nodata.tif"
    _write_tif(p, data, from_origin(-84.26, 36.61, 0.001, 0.001), "EPSG:4326", nodata=-32768)
    with pytest.raises(RasterError, match=r"nodata.tif: 1 nodata/non-finite cells in the cells the planning"):
        load_geotiff(p, origin)
    q = tmp_path / "nocrs.tif"
    _write_tif(q, data, from_origin(-84.26, 36.61, 0.001, 0.001), None)
    with pytest.raises(RasterError, match="nocrs.tif: no CRS"):
        load_geotiff(q, origin)
    r = tmp_path / "corrupt.tif"
    r.write_bytes(b"II*\x00garbage" * 10)
    with pytest.raises(RasterError, match="corrupt.tif: cannot read as a GeoTIFF"):
        load_geotiff(r, origin)
