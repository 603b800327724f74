"""The terrain of a scenario from elevation data: :class:`RasterTerrain`, a record of where the
heights come from (what a scenario file stores) and the grid loaded from it, which implements the
:class:`~.protocol.Ground` protocol (coverage of the planning space, the ceiling above the highest
ground, starts and targets above the ground). :func:`load_terrain` reads the grid once, through the
loader of :data:`~.loaders.LOADERS` the source names, and returns the record; the record itself
does no I/O, and the problem built from a scenario only copies its array to a device
(:meth:`RasterTerrain.surface`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor

from ...core.messages import fail, plain
from ..geo import GeoOrigin
from .grid import ElevationGrid, RasterSurface
from .loaders import LOADERS, Box, Request
from .protocol import GroundError, RasterError

__all__ = ["TERRAIN_SOURCES", "RasterTerrain", "load_terrain"]

#: The loaders a scenario can name (``[terrain] source``).
TERRAIN_SOURCES = tuple(LOADERS)


def load_terrain(
    source: str,
    *,
    origin: GeoOrigin | None = None,
    path: str | os.PathLike | None = None,
    georef: Mapping[str, Any] | None = None,
    bounds_m: Box | None = None,
    band: int = 1,
    window_m: Box | None = None,
) -> RasterTerrain:
    """Load the grid of ``source`` (one of :data:`TERRAIN_SOURCES`); problems raise
    :class:`RasterError` (one line). ``jacksboro`` and ``geotiff`` need the local frame's
    ``origin``; ``array`` needs ``path`` and ``georef`` (local metres).

    ``window_m``: the local rectangle the planning uses (a scenario's space), inside
    ``bounds_m`` when both are given; only the cells it needs are read and kept (default:
    ``bounds_m``, else the whole data). It is not stored: a scenario file keeps its space."""
    if source not in LOADERS:
        raise RasterError(f"source: must be one of {', '.join(TERRAIN_SOURCES)}, got {plain(source)}")
    bounds = None if bounds_m is None else tuple(float(v) for v in bounds_m)
    window = None if window_m is None else tuple(float(v) for v in window_m)
    text = None if path is None else str(path)
    request = Request(source, origin, text, georef, bounds, band, window)  # type: ignore[arg-type]
    grid = LOADERS[source](request)
    pairs = tuple(sorted((georef or {}).items()))
    return RasterTerrain(grid, source, text, pairs, bounds, int(band))  # type: ignore[arg-type]


@dataclass(frozen=True)
class RasterTerrain:
    """The terrain of a scenario from elevation data: the source (what a file stores) and the
    grid loaded from it (see the module docstring; :func:`load_terrain` makes one from a
    source).

    Attributes:
        grid: the heights, read-only; not compared (two terrains from the same source are equal).
        source: ``"jacksboro"``, ``"geotiff"``, ``"array"``, or None for a grid made in memory
            (which a scenario file cannot store).
        path: the file (None: matplotlib's copy of the Jacksboro DEM).
        georef: an array's georeference as sorted ``(key, value)`` pairs (see :func:`~.loaders.load_array`).
        bounds_m: the local ``(west, south, east, north)`` asked for, or None for the data's.
        band: the GeoTIFF band.
    """

    grid: ElevationGrid = field(compare=False, repr=False)
    source: str | None = None
    path: str | None = None
    georef: tuple[tuple[str, Any], ...] = ()
    bounds_m: tuple[float, float, float, float] | None = None
    band: int = 1

    @classmethod
    def load(cls, source: str, **request: Any) -> RasterTerrain:
        """:func:`load_terrain` (the same keywords)."""
        return load_terrain(source, **request)

    @property
    def area_m(self) -> tuple[float, float, float, float]:
        """The local ``(west, south, east, north)`` this terrain offers for planning."""
        return self.bounds_m if self.bounds_m is not None else self.grid.bounds_m

    @property
    def highest_m(self) -> float:
        return float(self.grid.heights.max())

    @property
    def cone_peaks(self) -> tuple[()]:
        """None: over elevation data, threats are declared as zones."""
        return ()

    @property
    def ends_above_ground(self) -> bool:
        return True

    def surface(
        self, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32
    ) -> RasterSurface:
        """The grid on ``device``/``dtype``."""
        return RasterSurface(self.grid, device=device, dtype=dtype)

    def height(self, x_m: Tensor, y_m: Tensor) -> Tensor:
        """Heights at ``(x_m, y_m)`` on the inputs' device and dtype (one-off use)."""
        x_m = torch.as_tensor(x_m)
        return self.surface(x_m.device, x_m.dtype).height(x_m, y_m)

    def height_at(self, x_m: float, y_m: float) -> float:
        return float(self.grid.height(x_m, y_m))

    def validate(self, low_m: tuple[float, ...], high_m: tuple[float, ...], *,
                 clearance_m: float = 0.0) -> None:
        """The data covers the planning space ``[low_m, high_m]``, and its ceiling ``high_m[2]``
        lies above the highest ground plus ``clearance_m``."""
        lo, hi = low_m, high_m
        if not self.grid.covers(lo[0], lo[1], hi[0], hi[1]):
            w, s, e, n = self.grid.bounds_m
            # the space as the scenario gives it: space_min, then the extents
            space = [[lo[0], lo[1]], [hi[0] - lo[0], hi[1] - lo[1], hi[2]]]
            raise fail(GroundError, "space",
                       f"the planning space x [{lo[0]:.1f}, {hi[0]:.1f}] y [{lo[1]:.1f}, {hi[1]:.1f}] m "
                       f"is not covered by the elevation data (x [{w:.1f}, {e:.1f}] y [{s:.1f}, {n:.1f}] m)",
                       space)
        top = self.highest_m
        if hi[2] <= top + clearance_m:
            raise fail(GroundError, "space[2]",
                       f"the ceiling must lie above the highest ground ({top:.1f} m) plus clearance_m", hi[2])

    def to_dict(self) -> dict[str, Any]:
        """The scenario file's ``[terrain]`` table."""
        if self.source is None:
            raise RasterError(
                "terrain: a grid made in memory cannot be written to a scenario file; save the "
                "heights as .npy and use source = 'array'"
            )
        out: dict[str, Any] = {"source": self.source}
        if self.path is not None:
            out["path"] = self.path
        if self.georef:
            out["georef"] = dict(self.georef)
        if self.bounds_m is not None:
            out["bounds_m"] = list(self.bounds_m)
        if self.source == "geotiff" and self.band != 1:
            out["band"] = self.band
        return out
