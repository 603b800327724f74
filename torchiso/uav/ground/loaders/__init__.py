"""The sources of elevation data a scenario file can name (``[terrain] source``), one row each in
:data:`LOADERS`: the name, and a function from a :class:`Request` (what the file's table says and
the planning window) to an :class:`~torchiso.uav.ground.grid.ElevationGrid`. Each loader reads only
the window of the planning area and refuses bad data with a one-line
:class:`~torchiso.uav.ground.protocol.RasterError` naming the file.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ...geo import GeoOrigin
from ..grid import ElevationGrid
from ..protocol import RasterError
from .array import load_array
from .geotiff import load_geotiff
from .jacksboro import jacksboro_dem_path, load_jacksboro_dem
from .window import require_within

__all__ = ["LOADERS", "Box", "Request", "jacksboro_dem_path", "load_array", "load_geotiff",
           "load_jacksboro_dem"]

Box = tuple[float, float, float, float]


@dataclass(frozen=True)
class Request:
    """What to load: the ``[terrain]`` table's ``path``, ``georef``, ``bounds_m`` (local west,
    south, east, north) and ``band``, the scenario's ``origin``, and ``window_m``, the local
    rectangle the planning uses (inside ``bounds_m``; only its cells are read)."""

    source: str
    origin: GeoOrigin | None = None
    path: str | None = None
    georef: Mapping[str, Any] | None = None
    bounds_m: Box | None = None
    band: int = 1
    window_m: Box | None = None

    def geographic_origin(self) -> GeoOrigin:
        if self.origin is None:
            raise RasterError(f"{self.source}: a geographic elevation source needs the scenario's [origin]")
        return self.origin


def _jacksboro(r: Request) -> ElevationGrid:
    grid, _ = load_jacksboro_dem(r.geographic_origin(), bounds_m=r.bounds_m, path=r.path,
                                 window_m=r.window_m)
    return grid


def _geotiff(r: Request) -> ElevationGrid:
    origin = r.geographic_origin()
    if r.path is None:
        raise RasterError("geotiff: needs a path")
    return load_geotiff(r.path, origin, band=r.band, bounds_m=r.bounds_m, window_m=r.window_m)


def _array(r: Request) -> ElevationGrid:
    if r.path is None or r.georef is None:
        raise RasterError("array: needs a path and a georef table (west_m, south_m, dx_m)")
    if r.window_m is not None and r.bounds_m is not None:
        require_within(r.path, r.window_m, r.bounds_m)
    return load_array(r.path, r.georef, window_m=r.window_m if r.window_m is not None else r.bounds_m)


#: source name -> loader; a new source is one row here and its module.
LOADERS: dict[str, Callable[[Request], ElevationGrid]] = {
    "jacksboro": _jacksboro,
    "geotiff": _geotiff,
    "array": _array,
}
