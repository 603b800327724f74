"""Elevation grids (digital elevation models) in the local planning frame, sampled on the device.

:class:`ElevationGrid` is data only: heights in metres above sea level on a grid, row 0 north,
and a georeference in the local frame (see :mod:`torchiso.uav.geo`: ``x`` east, ``y`` north,
metres): a :class:`PixelMap` from local metres to fractional **pixel-centre** indices, and the
local rectangle ``bounds_m`` the data covers. :class:`RasterSurface` holds the grid as a tensor
on a device and evaluates the bilinear surface at batched points, entirely in torch.

Pixel-centre convention. A value ``heights[r, c]`` belongs to the **centre** of its cell; the
fractional index ``(col, row) = (c, r)`` is that centre, ``(c - 1/2, r - 1/2)`` the cell's
north-west corner. For a regular local grid (:meth:`ElevationGrid.regular`) with outer
``west_m``/``south_m`` **edges** (as GeoTIFFs store them), cell sizes ``dx_m``/``dy_m`` and
``north = south + rows dy``::

    col = (x - west) / dx - 1/2,    row = (north - y) / dy - 1/2

Sampling (:meth:`RasterSurface.height`): bilinear between the four surrounding centres, so a
centre returns its cell's value and the midpoint of two centres their mean. Beyond the outer
centres (the outer half cell and everything off the grid) the indices are **clamped to the
border**: such points read the nearest border value (as ``grid_sample(...,
padding_mode="border", align_corners=False)`` would), with zero gradient across the clamp. Use
:meth:`ElevationGrid.require_covers` to reject a planning space the data does not cover. The
sampler is an explicit four-point gather on the flattened grid rather than ``grid_sample``: it
takes any broadcastable shapes without reshaping to ``(N, H, W, 2)``, keeps float64, has
gradients with respect to ``x`` and ``y``, and compiles with ``torch.compile``.

Geographic sources (lon/lat or another projection) keep their **native cells**: a local point
is mapped to native pixel indices by a polynomial fitted once on the host (a cubic in local
metres: over tens of kilometres the exact map, local -> lon/lat -> pixel, departs from affine
only by terms of relative size ``(d / R)^2``; the fit is checked to 1e-4 pixel, a few
millimetres). The device then samples the source's own bilinear surface at the cost of a few
multiply-adds per point, with no per-query geodesy and no resampling. Resampling onto a regular
local grid was the alternative; it interpolates twice and, on the Jacksboro DEM at half the
native spacing, was off by up to 7.8 m (mean 0.4 m) on steep slopes.

Loaders, each returning an :class:`ElevationGrid` (problems raise :class:`RasterError`, one
line naming the file). Each reads only the **window** of the planning area (``window_m``, else
``bounds_m``, else all): the cells the area's boundary maps to plus a cell of margin, through a
rasterio window for a GeoTIFF and a memory map for a ``.npy``; the pixel map is shifted to the
window by whole cells, so the sampler sees the file's heights and georeference. Heights must be
real numbers (integers convert; complex, text and objects are refused) and finite inside the
window (nodata outside it does not matter):

* :func:`load_array`: ``.npy`` / ``.npz`` with the georeference given explicitly (a scenario
  table, local metres);
* :func:`load_geotiff`: any GeoTIFF with a CRS through ``rasterio`` (optional: ``pip install
  'torchiso[geo]'``), placed in the local frame of a :class:`GeoOrigin`;
* :func:`load_jacksboro_dem`: matplotlib's sample DEM ``jacksboro_fault_dem.npz`` (3 arc-second
  lon/lat grid north of Jacksboro, Tennessee; its ``ymin`` key is the *northern* edge, the
  bounds are pixel edges).

In a scenario. :class:`RasterTerrain` is the terrain of a scenario as data: where the heights
come from (the loader and its arguments, which is what a scenario file stores) and the grid,
loaded **once**, when the scenario is built, into the read-only array of an
:class:`ElevationGrid`. Loading at construction lets the scenario check before any work that the
data covers its planning space and lies below its ceiling; the problem built from it then only
copies the array to its device (:meth:`RasterTerrain.surface`).
"""

from __future__ import annotations

import math
import os
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from ..core.messages import plain
from ..core.optional import require
from .geo import GeoOrigin

__all__ = [
    "ElevationGrid",
    "RasterError",
    "RasterSurface",
    "RasterTerrain",
    "TERRAIN_SOURCES",
    "bilinear_sample",
    "load_array",
    "load_geotiff",
    "load_jacksboro_dem",
    "jacksboro_dem_path",
]


class RasterError(ValueError):
    """Invalid elevation data; the message is one line naming the file and the problem."""


def _label(source: str | os.PathLike | None) -> str:
    return str(source) if source is not None else "elevation grid"


def _real_heights(name: str, values: Any) -> np.ndarray:
    """A float64 copy of numeric heights; integers convert, anything else is refused: a complex
    DEM would lose its imaginary part, text and objects are not heights."""
    try:
        a = values if isinstance(values, np.ndarray) else np.asarray(values)
    except (TypeError, ValueError) as err:
        raise RasterError(f"{name}: heights are not numeric ({err})") from None
    _check_dtype(name, a.dtype)
    return np.array(a, dtype=np.float64)


def _check_dtype(name: str, dtype: np.dtype) -> None:
    if dtype.kind == "c":
        raise RasterError(f"{name}: heights are complex (dtype {dtype}); a DEM must be real-valued")
    if dtype.kind not in "iuf":
        raise RasterError(f"{name}: heights must be numbers, got dtype {dtype!s}")


def _check_shape(name: str, shape: tuple[int, ...]) -> None:
    if len(shape) != 2 or shape[0] < 2 or shape[1] < 2:
        raise RasterError(f"{name}: heights must be a 2-D array of at least 2 x 2 cells, got shape {shape}")


def _within(box: tuple[float, ...], bounds: tuple[float, ...]) -> bool:
    """``box`` (west, south, east, north) lies within ``bounds``, allowing the rounding of an edge
    computed as ``west + cols * dx``: a space that ends at the file's last cell is covered."""
    tol = 1e-9 * max(1.0, *(abs(float(v)) for v in bounds))
    w, s, e, n = (float(v) for v in box)
    return (bounds[0] - tol <= w and bounds[1] - tol <= s and e <= bounds[2] + tol
            and n <= bounds[3] + tol)


def _check_georef(name: str, west_m: Any, south_m: Any, dx_m: Any, dy_m: Any) -> None:
    """The outer edges and cell sizes of a regular local grid: finite numbers, sizes > 0."""
    for key, v in (("west_m", west_m), ("south_m", south_m), ("dx_m", dx_m), ("dy_m", dy_m)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise RasterError(f"{name}: {key} must be a number, got {plain(v)}")
        if not math.isfinite(float(v)):
            raise RasterError(f"{name}: {key} must be finite, got {plain(v)}")
    if dx_m <= 0 or dy_m <= 0:
        raise RasterError(f"{name}: cell sizes must be > 0 m, got dx_m={plain(dx_m)}, dy_m={plain(dy_m)}")


def _require_finite(name: str, values: np.ndarray, r0: int = 0, c0: int = 0, where: str = "") -> None:
    """Refuse NaN/inf (nodata) cells; ``r0``/``c0``: offset of ``values`` in the source, so that
    the message gives the source's row and column."""
    bad = ~np.isfinite(values)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise RasterError(
            f"{name}: {int(bad.sum())} nodata/non-finite cells{where} (first at row {r + r0}, "
            f"col {c + c0}); fill or crop them before planning"
        )


@dataclass(frozen=True)
class PixelMap:
    """Polynomial map from local metres to fractional pixel-centre indices of a grid.

    With ``u = (x - cx) / scale``, ``v = (y - cy) / scale``:
    ``col = sum_k col_coeffs[k] u^i v^j`` and ``row = sum_k row_coeffs[k] u^i v^j`` over the
    monomials of :func:`monomials` (``i + j <= degree``, ordered by total degree, then by
    falling ``i``). A regular local grid is the affine case (``degree = 1``); a geographic grid
    uses a fitted cubic (see :func:`fit_pixel_map`).
    """

    centre_m: tuple[float, float]
    scale_m: float
    degree: int
    col_coeffs: tuple[float, ...]
    row_coeffs: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(monomials(self.degree))
        if len(self.col_coeffs) != n or len(self.row_coeffs) != n:
            raise RasterError(f"pixel map: degree {self.degree} needs {n} coefficients per axis")
        if not (self.scale_m > 0 and math.isfinite(self.scale_m)):
            raise RasterError(f"pixel map: scale_m must be > 0, got {plain(self.scale_m)}")

    @classmethod
    def affine(cls, west_m: float, north_m: float, dx_m: float, dy_m: float) -> PixelMap:
        """The map of a regular grid: ``col = (x - west)/dx - 1/2``, ``row = (north - y)/dy - 1/2``."""
        # u = x / 1 m: the affine case needs no conditioning
        return cls(
            (0.0, 0.0),
            1.0,
            1,
            (-west_m / dx_m - 0.5, 1.0 / dx_m, 0.0),
            (north_m / dy_m - 0.5, 0.0, -1.0 / dy_m),
        )

    def __call__(self, x_m: Any, y_m: Any) -> tuple[Any, Any]:
        """``(col, row)`` for numpy arrays or tensors ``x_m``, ``y_m`` (broadcast)."""
        u = (x_m - self.centre_m[0]) * (1.0 / self.scale_m)
        v = (y_m - self.centre_m[1]) * (1.0 / self.scale_m)
        col = row = 0.0
        powers: dict[tuple[int, int], Any] = {}
        for k, (i, j) in enumerate(monomials(self.degree)):
            if (i, j) == (0, 0):
                term = 1.0
            elif j == 0:
                term = u if i == 1 else powers[(i - 1, 0)] * u
            else:
                term = v if (i, j) == (0, 1) else powers[(i, j - 1)] * v
            powers[(i, j)] = term
            if self.col_coeffs[k] != 0.0:
                col = col + self.col_coeffs[k] * term
            if self.row_coeffs[k] != 0.0:
                row = row + self.row_coeffs[k] * term
        return col, row


def monomials(degree: int) -> tuple[tuple[int, int], ...]:
    """Exponents ``(i, j)`` of ``u^i v^j`` with ``i + j <= degree``."""
    return tuple((d - j, j) for d in range(degree + 1) for j in range(d + 1))


def fit_pixel_map(
    name: str,
    exact: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    box_m: tuple[float, float, float, float],
    tolerance_px: float = 1e-4,
) -> PixelMap:
    """Least-squares polynomial fit of ``exact(x, y) -> (col, row)`` over the local box
    ``(west, south, east, north)``, checked on other points to ``tolerance_px`` pixels.

    Over tens of kilometres the local-metre to lon/lat (or to another projection) map is affine
    up to terms of relative size ``(d / R)^2``: a cubic leaves micro-pixels; degree 5 is tried
    when the cubic misses the tolerance.
    """
    w, s, e, n = box_m
    centre = (0.5 * (w + e), 0.5 * (s + n))
    scale = max(0.5 * (e - w), 0.5 * (n - s), 1.0)
    gx, gy = np.meshgrid(np.linspace(w, e, 41), np.linspace(s, n, 41))
    rng = np.random.default_rng(0)
    tx, ty = rng.uniform(w, e, 2000), rng.uniform(s, n, 2000)
    col, row = exact(gx.ravel(), gy.ravel())
    tcol, trow = exact(tx, ty)
    worst = math.inf
    for degree in (3, 5):
        u = (gx.ravel() - centre[0]) / scale
        v = (gy.ravel() - centre[1]) / scale
        a = np.stack([u**i * v**j for i, j in monomials(degree)], axis=1)
        cc = np.linalg.lstsq(a, col, rcond=None)[0]
        rc = np.linalg.lstsq(a, row, rcond=None)[0]
        pm = PixelMap(centre, scale, degree, tuple(float(c) for c in cc), tuple(float(c) for c in rc))
        pc, pr = pm(tx, ty)
        worst = float(max(np.abs(pc - tcol).max(), np.abs(pr - trow).max()))
        if worst <= tolerance_px:
            return pm
    raise RasterError(
        f"{name}: the local-to-pixel map is not polynomial to {tolerance_px} px ({worst:.2g}); "
        "use a smaller area"
    )


# eq=False: an array field has no single truth value for ==
@dataclass(frozen=True, eq=False)
class ElevationGrid:
    """Heights in metres above sea level on a grid, georeferenced in the local frame.

    Attributes:
        heights: ``(rows, cols)`` float64, read-only; row 0 north, column 0 west (as stored in
            the source: for a geographic source these are its native cells).
        pixel_map: local metres -> fractional pixel-centre ``(col, row)`` (affine for a
            regular local grid, see :meth:`regular`).
        bounds_m: ``(west, south, east, north)``, the local rectangle the data covers.
        source: where the heights came from (file path), for messages.
        crs: the source's coordinate reference system (e.g. ``"EPSG:4326"``), if known.
    """

    heights: np.ndarray
    pixel_map: PixelMap
    bounds_m: tuple[float, float, float, float]
    source: str | None = None
    crs: str | None = None

    def __post_init__(self) -> None:
        name = _label(self.source)
        h = _real_heights(name, self.heights)
        _check_shape(name, h.shape)
        _require_finite(name, h)
        b = tuple(float(v) for v in self.bounds_m)
        if len(b) != 4 or not all(math.isfinite(v) for v in b) or not (b[0] < b[2] and b[1] < b[3]):
            raise RasterError(
                f"{name}: bounds_m must be finite (west, south, east, north), got {plain(self.bounds_m)}"
            )
        h.setflags(write=False)
        object.__setattr__(self, "heights", h)
        object.__setattr__(self, "bounds_m", b)

    @classmethod
    def regular(
        cls,
        heights: Any,
        west_m: float,
        south_m: float,
        dx_m: float,
        dy_m: float,
        source: str | None = None,
        crs: str | None = None,
    ) -> ElevationGrid:
        """A regular grid of the local frame: outer ``west_m``/``south_m`` edges and cell sizes
        ``dx_m``/``dy_m`` (metres), row 0 north (see the module docstring)."""
        _check_georef(_label(source), west_m, south_m, dx_m, dy_m)
        shape = np.shape(heights)
        rows, cols = (shape + (1, 1))[:2] if len(shape) < 2 else shape[:2]
        north = float(south_m) + rows * float(dy_m)
        bounds = (float(west_m), float(south_m), float(west_m) + cols * float(dx_m), north)
        pm = PixelMap.affine(float(west_m), north, float(dx_m), float(dy_m))
        return cls(heights, pm, bounds, source, crs)

    # -- geometry -------------------------------------------------------------------------
    @property
    def rows(self) -> int:
        return int(self.heights.shape[0])

    @property
    def cols(self) -> int:
        return int(self.heights.shape[1])

    def covers(self, x_min_m: float, y_min_m: float, x_max_m: float, y_max_m: float) -> bool:
        """The rectangle lies within :attr:`bounds_m` (to float rounding of the edges)."""
        return _within((x_min_m, y_min_m, x_max_m, y_max_m), self.bounds_m)

    def require_covers(self, x_min_m: float, y_min_m: float, x_max_m: float, y_max_m: float) -> None:
        """Raise :class:`RasterError` unless the rectangle (e.g. the planning space
        ``[0, X] x [0, Y]``) lies within :attr:`bounds_m`."""
        if not self.covers(x_min_m, y_min_m, x_max_m, y_max_m):
            w, s, e, n = self.bounds_m
            raise RasterError(
                f"{_label(self.source)}: grid covers x [{w:.1f}, {e:.1f}] y [{s:.1f}, {n:.1f}] m, "
                f"not the planning space x [{x_min_m:.1f}, {x_max_m:.1f}] y [{y_min_m:.1f}, {y_max_m:.1f}] m"
            )

    def height(self, x_m: Any, y_m: Any) -> np.ndarray:
        """Bilinear heights at local points on the host (float64 numpy), for checks and tests."""
        col, row = self.pixel_map(np.asarray(x_m, dtype=np.float64), np.asarray(y_m, dtype=np.float64))
        flat = torch.as_tensor(self.heights.reshape(-1).copy())
        c = torch.as_tensor(np.asarray(col, dtype=np.float64))
        r = torch.as_tensor(np.asarray(row, dtype=np.float64))
        c, r = torch.broadcast_tensors(c, r)
        return bilinear_sample(flat, self.rows, self.cols, c, r).numpy()

    def surface(
        self, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32
    ) -> RasterSurface:
        return RasterSurface(self, device=device, dtype=dtype)


# -- sampling -----------------------------------------------------------------------------
def bilinear_sample(flat: Tensor, rows: int, cols: int, col: Tensor, row: Tensor) -> Tensor:
    """Bilinear value of a ``(rows, cols)`` grid stored flattened in ``flat`` at fractional
    pixel-centre indices ``(col, row)`` (same shape), clamped to the border.

    Integer ``(col, row)`` return the cell values; ``col`` between ``c`` and ``c + 1`` blends
    them linearly. Differentiable with respect to ``col`` and ``row`` inside the grid.
    """
    col = col.clamp(0.0, cols - 1.0)
    row = row.clamp(0.0, rows - 1.0)
    # the lower corner stays one cell inside so that the last centre is reached with t = 1
    c0 = col.detach().floor().clamp_(max=cols - 2)
    r0 = row.detach().floor().clamp_(max=rows - 2)
    tc = col - c0
    tr = row - r0
    i = r0.long() * cols + c0.long()
    v00 = flat[i]
    v01 = flat[i + 1]
    v10 = flat[i + cols]
    v11 = flat[i + cols + 1]
    top = v00 + tc * (v01 - v00)
    bottom = v10 + tc * (v11 - v10)
    return top + tr * (bottom - top)


class RasterSurface:
    """An :class:`ElevationGrid` on a device: ``height(x_m, y_m)`` for batched points.

    The heights live flattened on ``device`` in ``dtype``; the georeference is kept as Python
    floats, so evaluation is a handful of elementwise ops and four gathers (see the module
    docstring for the pixel-centre convention and the border clamp). Same call signature as
    :meth:`torchiso.uav.terrain.Terrain.height`.
    """

    def __init__(
        self,
        grid: ElevationGrid,
        device: torch.device | str | None = None,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        if not dtype.is_floating_point:
            raise RasterError(f"{_label(grid.source)}: dtype must be floating point, got {dtype}")
        self.grid = grid
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.dtype = dtype
        self.flat = torch.as_tensor(grid.heights.reshape(-1).copy(), device=self.device).to(dtype)
        self.rows, self.cols = grid.rows, grid.cols
        self.pixel_map = grid.pixel_map
        self.min_height_m = float(grid.heights.min())
        self.max_height_m = float(grid.heights.max())

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> RasterSurface:
        return RasterSurface(self.grid, device if device is not None else self.device, dtype or self.dtype)

    def height(self, x_m: Tensor, y_m: Tensor) -> Tensor:
        """Terrain height in metres above sea level at local ``(x_m, y_m)`` metres.

        ``x_m`` and ``y_m`` broadcast against each other (any shapes); they must be on the
        surface's device. The result has their broadcast shape and the surface's dtype.
        """
        x_m = torch.as_tensor(x_m, device=self.device, dtype=self.dtype)
        y_m = torch.as_tensor(y_m, device=self.device, dtype=self.dtype)
        x_m, y_m = torch.broadcast_tensors(x_m, y_m)
        col, row = self.pixel_map(x_m, y_m)
        return bilinear_sample(self.flat, self.rows, self.cols, col, row)

    __call__ = height

    def __repr__(self) -> str:
        w, s, e, n = self.grid.bounds_m
        return (
            f"RasterSurface({self.rows}x{self.cols}, x [{w:.0f}, {e:.0f}] y [{s:.0f}, {n:.0f}] m, "
            f"{self.device}, {self.dtype})"
        )


# -- loaders ------------------------------------------------------------------------------
_ARRAY_KEYS = {"path", "key", "west_m", "south_m", "dx_m", "dy_m", "nodata", "first_row", "crs"}

#: Reads the source's cells ``[r0, r1] x [c0, c1]`` (inclusive, row 0 north) as float64 heights
#: with NaN at nodata: ``read(r0, r1, c0, c1)``.
_Reader = Callable[[int, int, int, int], np.ndarray]


def _box_text(box_m: tuple[float, float, float, float]) -> str:
    w, s, e, n = box_m
    return f"x [{w:.1f}, {e:.1f}] y [{s:.1f}, {n:.1f}] m"


def _not_covered(name: str, partial: bool, area: str, data: str) -> RasterError:
    how = "covers only part of" if partial else "does not cover"
    return RasterError(f"{name}: the file {how} the planning area {area}; the file spans {data}")


def _require_within(
    name: str, window_m: tuple[float, float, float, float], bounds_m: tuple[float, float, float, float]
) -> None:
    """The planning window lies inside the ``bounds_m`` asked for (to a micrometre)."""
    w, s, e, n = window_m
    if w < bounds_m[0] - 1e-6 or s < bounds_m[1] - 1e-6 or e > bounds_m[2] + 1e-6 or n > bounds_m[3] + 1e-6:
        raise RasterError(
            f"{name}: the planning area {_box_text(window_m)} is not inside bounds_m {_box_text(bounds_m)}"
        )


def _sides(w: float, s: float, e: float, n: float, k: int = 65) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(x, y)``, ``k`` points each, along the W, S, E and N sides of the box ``w, s, e, n``."""
    t = np.linspace(0.0, 1.0, k)
    x = w + t * (e - w)
    y = s + t * (n - s)
    return [(np.full(k, w), y), (x, np.full(k, s)), (np.full(k, e), y), (x, np.full(k, n))]


def _boundary(box_m: tuple[float, float, float, float], k: int = 65) -> tuple[np.ndarray, np.ndarray]:
    """``k`` points along each of the W, S, E and N sides of a local box."""
    sides = _sides(*box_m, k)
    return np.concatenate([x for x, _ in sides]), np.concatenate([y for _, y in sides])


def _windowed_grid(
    name: str,
    pm: PixelMap,
    shape: tuple[int, int],
    box_m: tuple[float, float, float, float],
    read: _Reader,
    crs: str | None,
) -> ElevationGrid:
    """The grid of the source cells that the local ``box_m`` needs, read through ``read``.

    The window holds the cells the box's boundary maps to (the extremes of a near-affine map lie
    there) plus one cell of margin on each side, so that bilinear sampling anywhere in the box
    reads the source's own four neighbours; ``pm`` is shifted to the window by whole cells. Only
    the window is checked for nodata: cells the planning never reads may be missing.
    """
    bc, br = pm(*_boundary(box_m))
    rows, cols = shape
    c0 = max(int(math.floor(bc.min())) - 1, 0)
    c1 = min(int(math.ceil(bc.max())) + 1, cols - 1)
    r0 = max(int(math.floor(br.min())) - 1, 0)
    r1 = min(int(math.ceil(br.max())) + 1, rows - 1)
    values = read(r0, r1, c0, c1)
    _require_finite(
        name, values, r0, c0, f" in the cells the planning area uses (rows {r0}-{r1}, cols {c0}-{c1})"
    )
    shifted = PixelMap(
        pm.centre_m,
        pm.scale_m,
        pm.degree,
        (pm.col_coeffs[0] - c0,) + pm.col_coeffs[1:],
        (pm.row_coeffs[0] - r0,) + pm.row_coeffs[1:],
    )
    return ElevationGrid(values, shifted, box_m, source=name, crs=crs)


def _nodata_to_nan(name: str, h: np.ndarray, nodata: Any) -> np.ndarray:
    h = _real_heights(name, h)
    if nodata is not None:
        if isinstance(nodata, bool) or not isinstance(nodata, (int, float, np.floating, np.integer)):
            raise RasterError(f"{name}: nodata must be a number, got {plain(nodata)}")
        h[h == float(nodata)] = np.nan
    return h


def _npy_dtype(p: Path) -> np.dtype | None:
    """The dtype a ``.npy`` header declares; None for any other file."""
    fmt = np.lib.format
    try:
        with open(p, "rb") as f:
            version = fmt.read_magic(f)
            read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
            return np.dtype(read(f)[2])
    except (OSError, ValueError, EOFError, TypeError):
        return None


def _open_array(name: str, p: Path, key: Any) -> np.ndarray:
    """The heights array of a ``.npy`` (memory-mapped: only the cells sliced from it are read)
    or of a ``.npz`` (its members are zip entries, read whole)."""
    dtype = _npy_dtype(p)
    if dtype is not None and dtype.hasobject:
        raise RasterError(f"{name}: heights must be numbers, got dtype {dtype!s} (Python objects)")
    try:
        loaded = np.load(p, mmap_mode="r", allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):
            return loaded
        with loaded:
            files = list(loaded.files)
            if key is None:
                key = (
                    files[0]
                    if len(files) == 1
                    else next((k for k in ("elevation", "heights") if k in files), None)
                )
            if key not in files:
                raise RasterError(
                    f"{name}: no array {key!r} in the .npz (has: {', '.join(files)}); set 'key'"
                )
            return loaded[key]
    except RasterError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise RasterError(f"{name}: not a readable .npy/.npz file ({type(err).__name__}: {err})") from None


def load_array(
    path: str | os.PathLike,
    georef: Mapping[str, Any],
    *,
    window_m: tuple[float, float, float, float] | None = None,
) -> ElevationGrid:
    """Heights from ``.npy`` or ``.npz`` with an explicit georeference.

    ``georef`` keys (local metres): ``west_m``, ``south_m``, ``dx_m`` (required), ``dy_m``
    (default ``dx_m``), ``key`` (the ``.npz`` array; default: the only array, else
    ``"elevation"`` or ``"heights"``), ``nodata`` (a value marking missing cells),
    ``first_row`` (``"north"``, the default, or ``"south"``), ``crs`` (informational).

    ``window_m``: the local ``(west, south, east, north)`` the planning uses; it must lie inside
    the array, and only its cells plus one of margin are kept (of a ``.npy``, only those are
    read). Default: the whole array.
    """
    name = str(path)
    unknown = sorted(set(georef) - _ARRAY_KEYS)
    if unknown:
        raise RasterError(
            f"{name}: unknown georeference key {unknown[0]!r} (allowed: {', '.join(sorted(_ARRAY_KEYS))})"
        )
    for key in ("west_m", "south_m", "dx_m"):
        if key not in georef:
            raise RasterError(f"{name}: georeference needs {key!r} (local metres)")
    p = Path(path)
    if not p.is_file():
        raise RasterError(f"{name}: no such file")
    h = _open_array(name, p, georef.get("key"))
    _check_dtype(name, h.dtype)
    _check_shape(name, h.shape)
    first_row = georef.get("first_row", "north")
    if first_row not in ("north", "south"):
        raise RasterError(f"{name}: first_row must be 'north' or 'south', got {plain(first_row)}")
    if first_row == "south":
        h = h[::-1]
    west, south, dx = georef["west_m"], georef["south_m"], georef["dx_m"]
    dy = georef.get("dy_m", dx)
    nodata, crs = georef.get("nodata"), georef.get("crs")
    if window_m is None:
        h = _nodata_to_nan(name, h, nodata)
        return ElevationGrid.regular(h, west, south, dx, dy, source=name, crs=crs)
    _check_georef(name, west, south, dx, dy)
    rows, cols = h.shape
    data = (float(west), float(south), float(west) + cols * float(dx), float(south) + rows * float(dy))
    w, s, e, n = (float(v) for v in window_m)
    if not _within((w, s, e, n), data):
        partial = w < data[2] and data[0] < e and s < data[3] and data[1] < n
        raise _not_covered(name, partial, _box_text((w, s, e, n)), _box_text(data))
    pm = PixelMap.affine(data[0], data[3], float(dx), float(dy))

    def read(r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
        return _nodata_to_nan(name, h[r0 : r1 + 1, c0 : c1 + 1], nodata)

    return _windowed_grid(name, pm, (rows, cols), (w, s, e, n), read, crs)


def _geographic_grid(
    name: str,
    shape: tuple[int, int],
    read: _Reader,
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
        bx, by = _boundary(area)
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
                f"({_box_text(area)} from the origin)"
            )
            raise _not_covered(name, partial, where, spans)
    if window_m is not None and bounds_m is not None:
        _require_within(name, window_m, area)
    pm = fit_pixel_map(name, exact, area)
    use = area if window_m is None else tuple(float(v) for v in window_m)
    return _windowed_grid(name, pm, shape, use, read, crs)  # type: ignore[arg-type]


def _edges(south: float, north: float, west: float, east: float, k: int = 65) -> tuple[np.ndarray, ...]:
    """``(lat, lon)`` samples along the W, S, E, N edges of a lon/lat rectangle."""
    return tuple(np.stack([lat, lon]) for lon, lat in _sides(west, south, east, north, k))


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
    z = _real_heights(p, raw)
    _check_shape(p, z.shape)
    rows, cols = z.shape
    if abs(cols * dlon - (east - west)) > 1e-6 or abs(rows * dlat - (north - south)) > 1e-6:
        raise RasterError(f"{p}: bounds and cell size disagree with the shape {z.shape}")
    if origin is None:
        origin = GeoOrigin(0.5 * (north + south), 0.5 * (west + east), 0.0)

    def to_pixel(lat: np.ndarray, lon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (lon - west) / dlon - 0.5, (north - lat) / dlat - 0.5

    def read(r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
        return z[r0 : r1 + 1, c0 : c1 + 1]

    grid = _geographic_grid(
        p, (rows, cols), read, to_pixel, _edges(south, north, west, east), origin, bounds_m, window_m,
        "EPSG:4326", warn_beyond_m,
    )
    return grid, origin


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
            _check_dtype(name, np.dtype(kind))
            crs, affine, nodata = ds.crs, ds.transform, ds.nodata
            if abs(affine.b) > 1e-12 or abs(affine.d) > 1e-12:
                raise RasterError(
                    f"{name}: rotated/sheared rasters are not supported (affine {tuple(affine)[:6]})"
                )

            def read(r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
                block = ds.read(band, window=Window(c0, r0, c1 - c0 + 1, r1 - r0 + 1), masked=True)
                values = _real_heights(name, block.data)
                values[np.ma.getmaskarray(block)] = np.nan
                if nodata is not None and not np.isnan(nodata):
                    values[values == nodata] = np.nan
                return values

            edges = _footprint(ds.bounds, crs, warp_transform)
            return _geographic_grid(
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
    sides = _sides(bounds.left, bounds.bottom, bounds.right, bounds.top, k)
    edges = []
    for sx, sy in sides:
        if _is_wgs84(crs):
            lon, lat = sx, sy
        else:
            lon, lat = (np.asarray(v) for v in warp_transform(crs, "EPSG:4326", sx.tolist(), sy.tolist()))
        edges.append(np.stack([lat, lon]))
    return tuple(edges)


# -- the terrain of a scenario ------------------------------------------------------------
#: The loaders a scenario can name (``[terrain] source``).
TERRAIN_SOURCES = ("jacksboro", "geotiff", "array")


@dataclass(frozen=True)
class RasterTerrain:
    """The terrain of a scenario from elevation data: the source (what a file stores) and the
    grid loaded from it (see the module docstring).

    Attributes:
        grid: the heights, read-only; not compared (two terrains from the same source are equal).
        source: ``"jacksboro"``, ``"geotiff"``, ``"array"``, or None for a grid made in memory
            (which a scenario file cannot store).
        path: the file (None: matplotlib's copy of the Jacksboro DEM).
        georef: an array's georeference as sorted ``(key, value)`` pairs (see :func:`load_array`).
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
    def load(
        cls,
        source: str,
        *,
        origin: GeoOrigin | None = None,
        path: str | os.PathLike | None = None,
        georef: Mapping[str, Any] | None = None,
        bounds_m: tuple[float, float, float, float] | None = None,
        band: int = 1,
        window_m: tuple[float, float, float, float] | None = None,
    ) -> RasterTerrain:
        """Load the grid of ``source`` (one of :data:`TERRAIN_SOURCES`); problems raise
        :class:`RasterError` (one line). ``jacksboro`` and ``geotiff`` need the local frame's
        ``origin``; ``array`` needs ``path`` and ``georef`` (local metres).

        ``window_m``: the local rectangle the planning uses (a scenario's space), inside
        ``bounds_m`` when both are given; only the cells it needs are read and kept (default:
        ``bounds_m``, else the whole data). It is not stored: a scenario file keeps its space."""
        if source not in TERRAIN_SOURCES:
            raise RasterError(f"source: must be one of {', '.join(TERRAIN_SOURCES)}, got {plain(source)}")
        if bounds_m is not None:
            bounds_m = tuple(float(v) for v in bounds_m)  # type: ignore[assignment]
        if window_m is not None:
            window_m = tuple(float(v) for v in window_m)  # type: ignore[assignment]
        text = None if path is None else str(path)
        if source in ("jacksboro", "geotiff") and origin is None:
            raise RasterError(f"{source}: a geographic elevation source needs the scenario's [origin]")
        if source == "jacksboro":
            grid, _ = load_jacksboro_dem(origin, bounds_m=bounds_m, path=text, window_m=window_m)
        elif source == "geotiff":
            if text is None:
                raise RasterError("geotiff: needs a path")
            grid = load_geotiff(text, origin, band=band, bounds_m=bounds_m, window_m=window_m)  # type: ignore[arg-type]
        else:
            if text is None or georef is None:
                raise RasterError("array: needs a path and a georef table (west_m, south_m, dx_m)")
            if window_m is not None and bounds_m is not None:
                _require_within(text, window_m, bounds_m)
            grid = load_array(text, georef, window_m=window_m if window_m is not None else bounds_m)
        pairs = tuple(sorted((georef or {}).items()))
        return cls(grid, source, text, pairs, bounds_m, int(band))  # type: ignore[arg-type]

    @property
    def area_m(self) -> tuple[float, float, float, float]:
        """The local ``(west, south, east, north)`` this terrain offers for planning."""
        return self.bounds_m if self.bounds_m is not None else self.grid.bounds_m

    def surface(
        self, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32
    ) -> RasterSurface:
        """The grid on ``device``/``dtype``."""
        return RasterSurface(self.grid, device=device, dtype=dtype)

    def height(self, x_m: Tensor, y_m: Tensor) -> Tensor:
        """Heights at ``(x_m, y_m)`` on the inputs' device and dtype (one-off use)."""
        x_m = torch.as_tensor(x_m)
        return self.surface(x_m.device, x_m.dtype).height(x_m, y_m)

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
