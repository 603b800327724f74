"""Any GeoTIFF with a CRS, through ``rasterio`` (optional: ``pip install 'torchiso[geo]'``), in the
local frame of a :class:`GeoOrigin`: the ``geotiff`` source of a scenario file. Only the rasterio
window of the planning area is read; nodata in it is refused, complex bands are.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ....core.optional import require
from ...geo import GeoOrigin
from ..checks import check_dtype, real_heights
from ..grid import ElevationGrid
from ..protocol import RasterError
from .geographic import geographic_grid
from .window import box_sides

__all__ = ["load_geotiff"]


def _require_rasterio() -> Any:
    return require("rasterio", "reading GeoTIFFs", "geo")


def load_geotiff(
    path: str | os.PathLike,
    origin: GeoOrigin,
    *,
    band: int = 1,
    bounds_m: tuple[float, float, float, float] | None = None,
    warn_beyond_m: float | None = None,
    window_m: tuple[float, float, float, float] | None = None,
) -> ElevationGrid:
    """A GeoTIFF (any CRS rasterio knows) in the local frame of ``origin``.

    Local points map to WGS 84 lon/lat (:meth:`GeoOrigin.to_geodetic`), then to the file's CRS
    (PROJ, through ``rasterio.warp.transform``), then to pixel indices with the file's affine
    transform; that chain is fitted once by a polynomial :class:`PixelMap`. Only the block of
    cells the planning area needs is read (a rasterio window), so a file far larger than the area
    costs the memory of the area. Cells equal to the file's nodata value (or NaN) raise
    :class:`RasterError` if that block holds them; complex bands are refused.

    Args:
        origin: the local frame's origin (a geographic conversion is always needed).
        band: 1-based band index.
        bounds_m: local ``(west, south, east, north)``; default ``window_m``, else the largest
            local rectangle inside the file's footprint.
        window_m: the local rectangle the planning uses (inside ``bounds_m``); only its cells
            are read. Default: ``bounds_m``.
    """
    rasterio = _require_rasterio()
    from rasterio.errors import RasterioIOError
    from rasterio.warp import transform as warp_transform
    from rasterio.windows import Window

    name = str(path)
    if not Path(path).is_file():
        raise RasterError(f"{name}: no such file")
    try:
        with rasterio.open(path) as ds:
            if ds.crs is None:
                raise RasterError(f"{name}: no CRS in the file; a geographic conversion needs one")
            if not 1 <= band <= ds.count:
                raise RasterError(f"{name}: band {band} out of range 1..{ds.count}")
            kind = str(ds.dtypes[band - 1])
            if "complex" in kind:
                raise RasterError(f"{name}: band {band} is complex ({kind}); a DEM must be real-valued")
            check_dtype(name, np.dtype(kind))
            crs, affine, nodata = ds.crs, ds.transform, ds.nodata
            if abs(affine.b) > 1e-12 or abs(affine.d) > 1e-12:
                raise RasterError(
                    f"{name}: rotated/sheared rasters are not supported (affine {tuple(affine)[:6]})"
                )

            def read(r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
                block = ds.read(band, window=Window(c0, r0, c1 - c0 + 1, r1 - r0 + 1), masked=True)
                values = real_heights(name, block.data)
                values[np.ma.getmaskarray(block)] = np.nan
                if nodata is not None and not np.isnan(nodata):
                    values[values == nodata] = np.nan
                return values

            edges = _footprint(ds.bounds, crs, warp_transform)
            return geographic_grid(
                name, (ds.height, ds.width), read, _crs_to_pixel(crs, ~affine, warp_transform), edges,
                origin, bounds_m, window_m, crs.to_string(), warn_beyond_m,
            )
    except RasterioIOError as err:
        raise RasterError(f"{name}: cannot read as a GeoTIFF ({err})") from None


def _is_wgs84(crs: Any) -> bool:
    return bool(crs.is_geographic and crs.to_epsg() == 4326)


def _crs_to_pixel(
    crs: Any, inverse: Any, warp_transform: Callable[..., Any]
) -> Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``(lat, lon)`` -> fractional pixel-centre ``(col, row)`` of a raster in ``crs`` whose
    inverse affine transform is ``inverse``."""

    def to_pixel(lat: np.ndarray, lon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if _is_wgs84(crs):
            X, Y = lon, lat
        else:
            xs, ys = warp_transform("EPSG:4326", crs, lon.reshape(-1).tolist(), lat.reshape(-1).tolist())
            X, Y = np.asarray(xs).reshape(lat.shape), np.asarray(ys).reshape(lat.shape)
        # the affine maps pixel corners; subtracting 1/2 gives pixel-centre indices
        col_edge = inverse.a * X + inverse.b * Y + inverse.c
        row_edge = inverse.d * X + inverse.e * Y + inverse.f
        return col_edge - 0.5, row_edge - 0.5

    return to_pixel


def _footprint(
    bounds: Any, crs: Any, warp_transform: Callable[..., Any], k: int = 65
) -> tuple[np.ndarray, ...]:
    """``(lat, lon)`` samples along the W, S, E, N edges of a raster's ``bounds`` in ``crs``."""
    sides = box_sides(bounds.left, bounds.bottom, bounds.right, bounds.top, k)
    edges = []
    for sx, sy in sides:
        if _is_wgs84(crs):
            lon, lat = sx, sy
        else:
            lon, lat = (np.asarray(v) for v in warp_transform(crs, "EPSG:4326", sx.tolist(), sy.tolist()))
        edges.append(np.stack([lat, lon]))
    return tuple(edges)
