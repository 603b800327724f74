"""A geographic (lon/lat or projected) source in the local frame of a :class:`GeoOrigin`: the local
planning area inside the source's footprint, a polynomial pixel map fitted over it, and the native
cells of its window (the geotiff and Jacksboro loaders share it).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ....core.messages import plain
from ...geo import GeoOrigin
from ..grid import ElevationGrid
from ..pixel_map import fit_pixel_map
from ..protocol import RasterError
from .window import Reader, boundary, box_text, not_covered, require_within, windowed_grid

__all__ = ["geographic_grid"]


def geographic_grid(
    name: str,
    shape: tuple[int, int],
    read: Reader,
    to_pixel: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    edge_latlon: tuple[np.ndarray, ...],
    origin: GeoOrigin,
    bounds_m: tuple[float, float, float, float] | None,
    window_m: tuple[float, float, float, float] | None,
    crs: str | None,
    warn_beyond_m: float | None,
) -> ElevationGrid:
    """An :class:`ElevationGrid` on a geographic (or projected) source grid.

    ``shape`` ``(R, C)`` and ``read``: the source's native heights (row 0 north);
    ``to_pixel(lat, lon)``: exact fractional pixel-centre ``(col, row)``; ``edge_latlon``:
    ``(lat, lon)`` samples, each ``(2, K)``, along the western, southern, eastern and northern
    edges of the footprint. The local area is ``bounds_m``, else ``window_m``, else the largest
    axis-aligned rectangle inside the footprint (meridians converge, so the footprint is not a
    local rectangle); a given area must lie inside the footprint. A polynomial
    :class:`PixelMap` fitted over the area replaces the per-point geodesy, and only the native
    cells that ``window_m`` (default: the area) needs are read.
    """
    rows, cols = shape
    lat_e = np.concatenate([e[0] for e in edge_latlon])
    lon_e = np.concatenate([e[1] for e in edge_latlon])
    spans = f"lat [{lat_e.min():.5f}, {lat_e.max():.5f}] lon [{lon_e.min():.5f}, {lon_e.max():.5f}] deg"
    local = [origin.to_local(e[0], e[1], warn_beyond_m=warn_beyond_m)[:2] for e in edge_latlon]

    def exact(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lat, lon, _ = origin.to_geodetic(x, y, 0.0, warn_beyond_m=None)
        return to_pixel(lat, lon)

    given = bounds_m if bounds_m is not None else window_m
    if given is None:
        inner = (
            float(local[0][0].max()),
            float(local[1][1].max()),
            float(local[2][0].min()),
            float(local[3][1].min()),
        )
        if not (inner[0] < inner[2] and inner[1] < inner[3]):
            raise RasterError(
                f"{name}: the file does not cover the planning area: it spans {spans}, too far from "
                f"the origin (lat {origin.lat_deg}, lon {origin.lon_deg}) for a local rectangle; "
                "move the origin into the file or give bounds_m"
            )
        area = inner
    else:
        area = tuple(float(v) for v in given)  # type: ignore[assignment]
        w, s, e, n = area
        if not (w < e and s < n):
            raise RasterError(
                f"{name}: the planning area needs west < east and south < north, got {plain(area)}")
        bx, by = boundary(area)
        col, row = exact(bx, by)
        tol = 1e-3  # pixels: the footprint's edge is the outer cells' outer edge, at -1/2 and R - 1/2
        inside = (col >= -0.5 - tol) & (col <= cols - 0.5 + tol)
        inside &= (row >= -0.5 - tol) & (row <= rows - 0.5 + tol)
        if not inside.all():
            fx, fy = (np.concatenate([p[i] for p in local]) for i in (0, 1))
            partial = bool(inside.any() or np.any((fx >= w) & (fx <= e) & (fy >= s) & (fy <= n)))
            lat, lon, _ = origin.to_geodetic(bx, by, 0.0, warn_beyond_m=None)
            where = (
                f"lat [{lat.min():.5f}, {lat.max():.5f}] lon [{lon.min():.5f}, {lon.max():.5f}] deg "
                f"({box_text(area)} from the origin)"
            )
            raise not_covered(name, partial, where, spans)
    if window_m is not None and bounds_m is not None:
        require_within(name, window_m, area)
    pm = fit_pixel_map(name, exact, area)
    use = area if window_m is None else tuple(float(v) for v in window_m)
    return windowed_grid(name, pm, shape, use, read, crs)  # type: ignore[arg-type]
