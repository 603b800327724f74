"""matplotlib's sample DEM ``jacksboro_fault_dem.npz`` (3 arc-second WGS 84 lon/lat grid north of
Jacksboro, Tennessee) in the local frame: the ``jacksboro`` source of a scenario file. Its
``ymin`` key is the *northern* edge; the bounds are pixel edges.
"""

from __future__ import annotations

import os
import zipfile

import numpy as np

from ....core.optional import require
from ...geo import GeoOrigin
from ..checks import check_shape, real_heights
from ..grid import ElevationGrid
from ..protocol import RasterError
from .geographic import geographic_grid
from .window import box_sides

__all__ = ["jacksboro_dem_path", "load_jacksboro_dem"]


def _edges(south: float, north: float, west: float, east: float, k: int = 65) -> tuple[np.ndarray, ...]:
    """``(lat, lon)`` samples along the W, S, E, N edges of a lon/lat rectangle."""
    return tuple(np.stack([lat, lon]) for lon, lat in box_sides(west, south, east, north, k))


def jacksboro_dem_path() -> str:
    """Path of matplotlib's ``jacksboro_fault_dem.npz`` (needs matplotlib)."""
    cbook = require("matplotlib.cbook", "the Jacksboro sample DEM (matplotlib's sample data)", "plots")
    return str(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))


def load_jacksboro_dem(
    origin: GeoOrigin | None = None,
    *,
    bounds_m: tuple[float, float, float, float] | None = None,
    path: str | os.PathLike | None = None,
    warn_beyond_m: float | None = None,
    window_m: tuple[float, float, float, float] | None = None,
) -> tuple[ElevationGrid, GeoOrigin]:
    """matplotlib's Jacksboro fault DEM in the local frame; returns ``(grid, origin)``.

    The file holds ``elevation`` (int16, 344 x 403, metres), ``dx = dy`` = 3 arc-seconds and
    the bounds ``xmin``/``xmax`` (west/east longitudes) and ``ymin``/``ymax`` whose names are
    swapped: ``ymin`` is the **northern** latitude, and row 0 is the northern row. The bounds
    are pixel edges (``403 dx = xmax - xmin``). No CRS is stored; the grid is taken as WGS 84
    lon/lat with heights above sea level.

    Args:
        origin: the local frame's origin; default the DEM's centre at 0 m.
        bounds_m: local ``(west, south, east, north)`` to resample; default the largest local
            rectangle inside the DEM.
        path: the ``.npz`` (default: matplotlib's copy).
        warn_beyond_m: distance from the origin beyond which to warn about the flat map plane;
            off by default since the whole DEM reaches 22 km from its centre (about 4 cm
            horizontal error there, see :mod:`torchiso.uav.geo`).
        window_m: the local rectangle the planning uses (inside ``bounds_m``); only its cells
            are kept. Default: ``bounds_m``.
    """
    p = str(path) if path is not None else jacksboro_dem_path()
    try:
        with np.load(p, allow_pickle=False) as d:
            raw = d["elevation"]
            dlon, dlat = float(d["dx"]), float(d["dy"])
            west, east = float(d["xmin"]), float(d["xmax"])
            north, south = float(d["ymin"]), float(d["ymax"])  # swapped names in the file
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise RasterError(f"{p}: not the Jacksboro DEM .npz ({type(err).__name__}: {err})") from None
    z = real_heights(p, raw)
    check_shape(p, z.shape)
    rows, cols = z.shape
    if abs(cols * dlon - (east - west)) > 1e-6 or abs(rows * dlat - (north - south)) > 1e-6:
        raise RasterError(f"{p}: bounds and cell size disagree with the shape {z.shape}")
    if origin is None:
        origin = GeoOrigin(0.5 * (north + south), 0.5 * (west + east), 0.0)

    def to_pixel(lat: np.ndarray, lon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (lon - west) / dlon - 0.5, (north - lat) / dlat - 0.5

    def read(r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
        return z[r0 : r1 + 1, c0 : c1 + 1]

    grid = geographic_grid(
        p, (rows, cols), read, to_pixel, _edges(south, north, west, east), origin, bounds_m, window_m,
        "EPSG:4326", warn_beyond_m,
    )
    return grid, origin
