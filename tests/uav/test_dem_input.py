"""Elevation data as input: only real, finite heights where the planning reads them; only the
window of the planning area is read; every refusal is one line naming the file."""

import tracemalloc

import numpy as np
import pytest
import torch

from torchiso.uav.ground import RasterError, RasterTerrain, load_array

GEOREF = {"west_m": 0.0, "south_m": 0.0, "dx_m": 100.0}


def _one_line(err: pytest.ExceptionInfo, path) -> str:
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg and "\x1b" not in msg
    return msg


@pytest.mark.parametrize("suffix", [".npy", ".npz"])
def test_complex_heights_are_refused(tmp_path, suffix):
    h = np.full((4, 5), 300.0) + 1j
    p = tmp_path / f"dem{suffix}"
    np.save(p, h) if suffix == ".npy" else np.savez(p, elevation=h)
    with pytest.raises(RasterError) as err:
        load_array(p, GEOREF)
    assert "heights are complex (dtype complex128); a DEM must be real-valued" in _one_line(err, p)


@pytest.mark.parametrize("dtype", ["<U5", object, bool])
def test_non_numeric_heights_name_the_file(tmp_path, dtype):
    p = tmp_path / "dem.npy"
    np.save(p, np.full((3, 3), 1, dtype=dtype), allow_pickle=True)
    with pytest.raises(RasterError) as err:
        load_array(p, GEOREF)
    assert "heights must be numbers, got dtype" in _one_line(err, p)


def test_integer_heights_convert(tmp_path):
    p = tmp_path / "dem.npy"
    np.save(p, np.array([[300, 310], [320, 330]], dtype=np.int16))
    g = load_array(p, GEOREF)
    assert g.heights.dtype == np.float64 and g.heights.tolist() == [[300.0, 310.0], [320.0, 330.0]]


def test_nodata_refused_inside_the_window_only(tmp_path):
    h = np.full((50, 60), 300.0)
    h[5, 50] = np.nan  # in the north-east, far from the area below
    h[20:22, 3] = -9999.0  # centres 2950 m and 2850 m north
    p = tmp_path / "dem.npy"
    np.save(p, h)
    georef = {**GEOREF, "nodata": -9999.0}
    # 0-1000 m east, 0-1500 m north: centre rows 34.5-49.5 and cols -0.5-9.5, so rows 33-49 and
    # cols 0-11 with the margin (row = (5000 m - y) / 100 m - 1/2, col = x / 100 m - 1/2)
    g = load_array(p, georef, window_m=(0.0, 0.0, 1000.0, 1500.0))
    assert g.heights.shape == (17, 12) and np.all(g.heights == 300.0)
    with pytest.raises(RasterError) as err:
        load_array(p, georef, window_m=(0.0, 0.0, 1000.0, 3000.0))
    msg = _one_line(err, p)
    assert "2 nodata/non-finite cells in the cells the planning area uses (rows 18-49, cols 0-11)" in msg
    assert "(first at row 20, col 3)" in msg
    with pytest.raises(RasterError) as err:  # the whole array: the NaN counts as well
        load_array(p, georef)
    assert "3 nodata/non-finite cells (first at row 5, col 50)" in _one_line(err, p)


def test_array_coverage_messages(tmp_path):
    p = tmp_path / "dem.npy"
    np.save(p, np.full((20, 30), 300.0))  # x [0, 3000] y [0, 2000] m
    with pytest.raises(RasterError) as err:
        load_array(p, GEOREF, window_m=(2000.0, 1000.0, 4000.0, 3000.0))
    assert _one_line(err, p).endswith(
        "dem.npy: the file covers only part of the planning area x [2000.0, 4000.0] y [1000.0, 3000.0] m; "
        "the file spans x [0.0, 3000.0] y [0.0, 2000.0] m"
    )
    with pytest.raises(RasterError) as err:
        load_array(p, GEOREF, window_m=(5000.0, 0.0, 6000.0, 1000.0))
    assert "dem.npy: the file does not cover the planning area x [5000.0, 6000.0]" in _one_line(err, p)


def test_npy_window_matches_the_full_array(tmp_path):
    rng = np.random.default_rng(1)
    h = rng.uniform(200.0, 900.0, (300, 400))
    p = tmp_path / "dem.npy"
    np.save(p, h)
    georef = {"west_m": -20000.0, "south_m": -15000.0, "dx_m": 100.0, "dy_m": 90.0}
    full = load_array(p, georef)
    box = (-12345.0, -3210.0, -9876.0, 1234.0)
    win = load_array(p, georef, window_m=box)
    # cols (x + 20000) / 100 - 1/2 in [76.05, 100.74], rows (12000 - y) / 90 - 1/2 in [119.6, 168.5]
    assert win.bounds_m == box and win.heights.shape == (53, 28)
    # the window's cell indices differ from the full grid's by whole cells
    dc, dr = (a - b for a, b in zip(full.pixel_map(-11000.0, 0.0), win.pixel_map(-11000.0, 0.0), strict=True))
    c0, r0 = round(dc), round(dr)
    assert abs(dc - c0) < 1e-9 and abs(dr - r0) < 1e-9
    assert (r0, c0) == (118, 75)
    np.testing.assert_array_equal(win.heights, h[r0 : r0 + 53, c0 : c0 + 28])
    x, y = rng.uniform(box[0], box[2], 500), rng.uniform(box[1], box[3], 500)
    np.testing.assert_allclose(win.height(x, y), full.height(x, y), rtol=0, atol=1e-9)


def test_large_npy_is_memory_mapped(tmp_path):
    # 20000 x 20000 int16 (800 MB, sparse on disk): only the south-west corner holds heights
    p = tmp_path / "big.npy"
    big = np.lib.format.open_memmap(p, mode="w+", dtype=np.int16, shape=(20_000, 20_000))
    big[-100:, :100] = np.arange(100, dtype=np.int16)[None, :] + 300
    big.flush()
    del big
    tracemalloc.start()
    try:
        g = load_array(p, {**GEOREF, "dx_m": 30.0}, window_m=(0.0, 0.0, 1500.0, 1500.0))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert g.heights.shape == (52, 52) and peak < 8_000_000  # a full read: 800 MB (3.2 GB as float64)
    # column c's centre lies at x = 30 c + 15 m
    np.testing.assert_array_equal(g.height(np.array([15.0, 615.0]), np.array([15.0, 1000.0])), [300.0, 320.0])


# -- GeoTIFF ------------------------------------------------------------------------------
STEP = 1 / 3600  # 1 arc-second
WEST, NORTH = -84.30, 36.65


def _tif(path, data=None, *, shape=None, dtype=None, west=WEST, north=NORTH, nodata=None):
    """A tiled, compressed, sparse GeoTIFF in WGS 84 lon/lat: ``data`` written at its north-west
    corner, the rest of ``shape`` left unwritten (read back as nodata)."""
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import from_origin
    from rasterio.windows import Window

    rows, cols = shape or data.shape
    with rasterio.open(
        path, "w", driver="GTiff", height=rows, width=cols, count=1,
        dtype=dtype or data.dtype, crs="EPSG:4326", transform=from_origin(west, north, STEP, STEP),
        nodata=nodata, tiled=True, blockxsize=256, blockysize=256, compress="deflate", SPARSE_OK=True,
    ) as ds:
        if data is not None:
            ds.write(data, 1, window=Window(0, 0, data.shape[1], data.shape[0]))
    return path


@pytest.fixture()
def origin():
    pytest.importorskip("pymap3d")
    from torchiso.uav.geo import GeoOrigin

    return GeoOrigin(36.63, -84.28, 0.0)


def _window_shape(origin, box):
    """Rows and columns of the native cells a local box needs: those its boundary falls in, plus
    one of margin on each side (from the exact lon/lat of the boundary)."""
    w, s, e, n = box
    t = np.linspace(0.0, 1.0, 65)
    x = np.concatenate([np.full(65, w), w + t * (e - w), np.full(65, e), w + t * (e - w)])
    y = np.concatenate([s + t * (n - s), np.full(65, s), s + t * (n - s), np.full(65, n)])
    lat, lon, _ = origin.to_geodetic(x, y, warn_beyond_m=None)
    col, row = (lon - WEST) / STEP - 0.5, (NORTH - lat) / STEP - 0.5
    return (int(np.ceil(row.max())) - int(np.floor(row.min())) + 3,
            int(np.ceil(col.max())) - int(np.floor(col.min())) + 3)


def _cell_xy(origin, r, c):
    """Local metres of the centre of native cell (row r, col c)."""
    x, y, _ = origin.to_local(NORTH - (np.asarray(r) + 0.5) * STEP, WEST + (np.asarray(c) + 0.5) * STEP,
                              warn_beyond_m=None)
    return x, y


def test_large_geotiff_reads_only_the_window(tmp_path, origin):
    from torchiso.uav.ground import load_geotiff

    r, c = np.mgrid[0:512, 0:512]
    p = _tif(tmp_path / "big.tif", (300 + r + 2 * c).astype(np.int16), shape=(20_000, 20_000), nodata=-32768)
    assert p.stat().st_size < 1_000_000
    tracemalloc.start()
    try:
        g = load_geotiff(p, origin, window_m=(-500.0, -500.0, 1500.0, 800.0))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # about 2 km x 1.3 km of 25 m x 31 m cells plus a cell of margin, of a 20000 x 20000 file whose
    # unwritten blocks are nodata: they lie outside the window and do not matter
    box = (-500.0, -500.0, 1500.0, 800.0)
    assert g.heights.shape == _window_shape(origin, box) and g.bounds_m == box
    # 1300 m / 30.9 m and 2000 m / 24.8 m, plus the margins
    assert 44 <= g.heights.shape[0] <= 47 and 81 <= g.heights.shape[1] <= 84
    assert peak < 8_000_000  # a full read: 800 MB as int16
    # at native cell centres inside the area the surface reads the file's own cells (the origin
    # lies at the centre of cell (72, 72); cells are 24.8 m x 30.9 m)
    rr, cc = np.mgrid[50:85, 55:130]
    x, y = _cell_xy(origin, rr, cc)
    assert x.min() > -500 and x.max() < 1500 and y.min() > -500 and y.max() < 800
    np.testing.assert_allclose(g.height(x, y), 300.0 + rr + 2.0 * cc, rtol=0, atol=1e-6)


def test_geotiff_window_matches_the_full_read(tmp_path, origin):
    rasterio = pytest.importorskip("rasterio")
    from torchiso.uav.ground import load_geotiff

    data = np.random.default_rng(2).uniform(250.0, 700.0, (500, 600)).astype(np.float32)
    p = _tif(tmp_path / "dem.tif", data)
    full = load_geotiff(p, origin)  # the whole file
    with rasterio.open(p) as ds:
        whole = ds.read(1)
    np.testing.assert_array_equal(full.heights, whole)
    box = (-1000.0, -2000.0, 500.0, -500.0)
    win = load_geotiff(p, origin, window_m=box)
    assert win.bounds_m == box and win.heights.shape == _window_shape(origin, box)
    # the window's cell indices differ from the whole file's by whole cells (up to the two fits)
    dc, dr = (a - b for a, b in zip(full.pixel_map(0.0, -1000.0), win.pixel_map(0.0, -1000.0), strict=True))
    c0, r0 = round(dc), round(dr)
    assert abs(dc - c0) < 1e-3 and abs(dr - r0) < 1e-3
    rows, cols = win.heights.shape
    np.testing.assert_array_equal(win.heights, whole[r0 : r0 + rows, c0 : c0 + cols])
    # over the same fitted area, the window samples the surface of the cells it keeps
    bounds = (-1500.0, -3000.0, 3500.0, 1000.0)
    ref = load_geotiff(p, origin, bounds_m=bounds)
    win = load_geotiff(p, origin, bounds_m=bounds, window_m=box)
    assert ref.heights.shape == _window_shape(origin, bounds) and win.heights.size < ref.heights.size / 5
    rng = np.random.default_rng(3)
    x, y = rng.uniform(box[0], box[2], 500), rng.uniform(box[1], box[3], 500)
    np.testing.assert_allclose(win.height(x, y), ref.height(x, y), rtol=0, atol=1e-9)
    with pytest.raises(RasterError) as err:
        load_geotiff(p, origin, bounds_m=bounds, window_m=(-1000.0, -2000.0, 4000.0, -500.0))
    msg = _one_line(err, p)
    assert "the planning area x [-1000.0, 4000.0] y [-2000.0, -500.0] m is not inside bounds_m" in msg


def test_geotiff_nodata_in_the_window(tmp_path, origin):
    from torchiso.uav.ground import load_geotiff

    data = np.full((300, 300), 400, dtype=np.int16)
    data[130, 110] = data[131, 110] = -32768
    p = _tif(tmp_path / "holes.tif", data, nodata=-32768)
    load_geotiff(p, origin, window_m=(-700.0, 1000.0, 700.0, 2000.0))  # north of the holes
    with pytest.raises(RasterError) as err:  # rows 120-137, cols 92-132
        load_geotiff(p, origin, window_m=(500.0, -2000.0, 1500.0, -1500.0))
    msg = _one_line(err, p)
    assert "holes.tif: 2 nodata/non-finite cells in the cells the planning area uses" in msg
    assert "(first at row 130, col 110)" in msg


def test_complex_geotiff_is_refused(tmp_path, origin):
    from torchiso.uav.ground import load_geotiff

    p = _tif(tmp_path / "complex.tif", np.full((50, 50), 300 + 1j, dtype=np.complex64))
    with pytest.raises(RasterError) as err:
        load_geotiff(p, origin)
    assert "complex.tif: band 1 is complex (complex64); a DEM must be real-valued" in _one_line(err, p)


def test_geotiff_coverage_messages(tmp_path, origin):
    from torchiso.uav.ground import load_geotiff

    data = np.full((360, 360), 500.0, dtype=np.float32)  # 0.1 deg square
    far = _tif(tmp_path / "far.tif", data, west=10.0, north=50.0)
    with pytest.raises(RasterError) as err:
        load_geotiff(far, origin, bounds_m=(-1000.0, -1000.0, 1000.0, 1000.0))
    msg = _one_line(err, far)
    # 1 km is 0.00901 deg of latitude and 0.01118 deg of longitude there
    assert "far.tif: the file does not cover the planning area lat [36.62099, 36.63901] " in msg
    assert "lon [-84.29118, -84.26882] deg (x [-1000.0, 1000.0] y [-1000.0, 1000.0] m from the origin)" in msg
    assert msg.endswith("; the file spans lat [49.90000, 50.00000] lon [10.00000, 10.10000] deg")
    with pytest.raises(RasterError) as err:  # no area given: the file itself is out of reach
        load_geotiff(far, origin)
    assert "far.tif: the file does not cover the planning area: it spans lat [49.90000, 50.00000] " \
        "lon [10.00000, 10.10000] deg, too far from the origin (lat 36.63, lon -84.28)" in _one_line(err, far)
    near = _tif(tmp_path / "near.tif", data)  # lat [36.55, 36.65] lon [-84.30, -84.20]
    with pytest.raises(RasterError) as err:
        load_geotiff(near, origin, window_m=(-500.0, -500.0, 500.0, 5000.0))
    msg = _one_line(err, near)
    assert "near.tif: the file covers only part of the planning area lat [36.62549, 36.67506]" in msg
    assert msg.endswith("the file spans lat [36.55000, 36.65000] lon [-84.30000, -84.20000] deg")


def test_scenario_reads_the_window_of_its_space(tmp_path, origin):
    pytest.importorskip("rasterio")
    from torchiso.uav import Scenario, ScenarioError

    r, c = np.mgrid[0:600, 0:600]
    _tif(tmp_path / "big.tif", (300 + r + c).astype(np.int16), shape=(12_000, 12_000), nodata=-32768)
    d = {
        "origin": {"lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg},
        "terrain": {"source": "geotiff", "path": "big.tif"},
        "space_min": [-1000.0, -1000.0], "space": [3000.0, 2000.0, 1800.0],
        "uavs": [{"start": [-800.0, -500.0, 1300.0], "target": [1800.0, 800.0, 1300.0]}],
    }
    sc = Scenario.from_dict(d, base_dir=tmp_path)
    assert sc.terrain.grid.bounds_m == (-1000.0, -1000.0, 2000.0, 1000.0)
    assert sc.terrain.grid.heights.shape == _window_shape(origin, sc.terrain.grid.bounds_m)  # of 12000^2
    assert sc.terrain.to_dict() == {"source": "geotiff", "path": str(tmp_path / "big.tif")}
    x, y = _cell_xy(origin, 80, 100)
    assert float(sc.terrain.height(torch.tensor(x), torch.tensor(y))) == pytest.approx(480.0, abs=1e-4)
    d["space_min"] = [-1000.0, 1000.0]  # reaches north of the file's edge, 36.65 deg
    with pytest.raises(ScenarioError) as err:
        Scenario.from_dict(d, base_dir=tmp_path)
    msg = _one_line(err, tmp_path / "big.tif")
    assert msg.startswith(f"terrain: {tmp_path / 'big.tif'}: the file covers only part of the planning area")


def test_terrain_window_inside_bounds(tmp_path):
    p = tmp_path / "dem.npy"
    np.save(p, np.full((20, 30), 300.0))
    t = RasterTerrain.load("array", path=p, georef=GEOREF, bounds_m=(0.0, 0.0, 2000.0, 2000.0),
                           window_m=(500.0, 500.0, 1500.0, 1500.0))
    assert t.grid.bounds_m == (500.0, 500.0, 1500.0, 1500.0) and t.area_m == (0.0, 0.0, 2000.0, 2000.0)
    with pytest.raises(RasterError) as err:
        RasterTerrain.load("array", path=p, georef=GEOREF, bounds_m=(0.0, 0.0, 2000.0, 2000.0),
                           window_m=(500.0, 500.0, 2500.0, 1500.0))
    assert "is not inside bounds_m x [0.0, 2000.0] y [0.0, 2000.0] m" in _one_line(err, p)


@pytest.mark.parametrize("dx", [0.3, 0.7, 30.9, 92.6])
def test_a_space_ending_at_the_last_cell_is_covered(tmp_path, dx):
    """The file's east edge is ``west + cols * dx`` in floats; a space given as the same number
    written by hand (``3 * 0.7 = 2.1``) must not be refused by the rounding of that product."""
    cols = 3
    p = tmp_path / "edge.npy"
    np.save(p, np.arange(cols * cols, dtype=np.float64).reshape(cols, cols))
    east = float(f"{cols * dx:.6g}")
    g = load_array(p, {"west_m": 0.0, "south_m": 0.0, "dx_m": dx}, window_m=(0.0, 0.0, east, east))
    assert g.heights.shape == (cols, cols)
    assert g.covers(0.0, 0.0, east, east)
    with pytest.raises(RasterError, match="covers only part"):
        load_array(p, {"west_m": 0.0, "south_m": 0.0, "dx_m": dx}, window_m=(0.0, 0.0, east + dx, east))
