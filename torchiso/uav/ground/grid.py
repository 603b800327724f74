"""Elevation grids in the local planning frame and their bilinear surface on a device.

:class:`ElevationGrid` is data only: heights in metres above sea level, row 0 north, with a
:class:`~.pixel_map.PixelMap` from local metres (``x`` east, ``y`` north) to fractional
**pixel-centre** indices and the local rectangle ``bounds_m`` the data covers.
:class:`RasterSurface` holds the heights as a tensor on a device and implements the
:class:`~.protocol.Surface` protocol: :func:`bilinear_sample` between the four surrounding centres,
clamped to the border beyond the outer centres, as an explicit four-point gather (any shapes,
float64, gradients in ``x`` and ``y``, ``torch.compile``). Conventions and the choice of a gather
over ``grid_sample``: ``docs/MODEL.md``, "The ground (``torchiso/uav/ground/``)". Loading a grid
from a file is :mod:`.loaders`'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor

from ...core.devices import resolve_device
from ...core.messages import plain
from .. import fused
from .checks import check_georef, check_shape, label, real_heights, require_finite, within
from .pixel_map import PixelMap
from .protocol import RasterError

__all__ = ["ElevationGrid", "RasterSurface", "bilinear_sample"]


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
        name = label(self.source)
        h = real_heights(name, self.heights)
        check_shape(name, h.shape)
        require_finite(name, h)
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
        ``dx_m``/``dy_m`` (metres), row 0 north (``docs/MODEL.md``, "Elevation grids")."""
        check_georef(label(source), west_m, south_m, dx_m, dy_m)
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
        return within((x_min_m, y_min_m, x_max_m, y_max_m), self.bounds_m)

    def require_covers(self, x_min_m: float, y_min_m: float, x_max_m: float, y_max_m: float) -> None:
        """Raise :class:`RasterError` unless the rectangle (e.g. the planning space
        ``[0, X] x [0, Y]``) lies within :attr:`bounds_m`."""
        if not self.covers(x_min_m, y_min_m, x_max_m, y_max_m):
            w, s, e, n = self.bounds_m
            raise RasterError(
                f"{label(self.source)}: grid covers x [{w:.1f}, {e:.1f}] y [{s:.1f}, {n:.1f}] m, "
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
    docstring for the pixel-centre convention and the border clamp). A
    :class:`~.protocol.Surface` with no cone peaks: it ignores the cones' offsets.
    """

    def __init__(
        self,
        grid: ElevationGrid,
        device: torch.device | str | None = None,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        if not dtype.is_floating_point:
            raise RasterError(f"{label(grid.source)}: dtype must be floating point, got {dtype}")
        self.grid = grid
        self.device = resolve_device(device)
        self.dtype = dtype
        self.flat = torch.as_tensor(grid.heights.reshape(-1).copy(), device=self.device).to(dtype)
        self.rows, self.cols = grid.rows, grid.cols
        self.pixel_map = grid.pixel_map
        self.min_height_m = float(grid.heights.min())
        self.max_height_m = float(grid.heights.max())
        self.lowest_m = self.min_height_m
        self._no_peaks = (torch.zeros(0, dtype=dtype, device=self.device),
                          torch.zeros(0, 2, dtype=dtype, device=self.device))

    def kernel_ground(self) -> tuple | None:
        """What the fused CPU kernel (:mod:`torchiso.uav.fused.kernels`) reads of this ground:
        ``("grid", heights (rows, cols), geo (14,), highest)`` in this dtype, or None for a
        non-affine pixel map (a geographic grid), which stays in torch."""
        pm = self.pixel_map
        if pm.degree != 1:
            return None
        if getattr(self, "_kernel", None) is None:
            np_dtype = torch.empty(0, dtype=self.dtype).numpy().dtype
            geo = np.array([pm.centre_m[0], pm.centre_m[1], 1.0 / pm.scale_m, *pm.col_coeffs,
                            *pm.row_coeffs, 0.0, self.cols - 1.0, self.rows - 1.0, self.cols - 2.0,
                            self.rows - 2.0], dtype=np_dtype)
            heights = self.flat.cpu().numpy().reshape(self.rows, self.cols)
            self._kernel = ("grid", heights, geo, float(self.max_height_m))
        return self._kernel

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
        fast = self._fused_height(x_m, y_m)
        if fast is not None:
            return fast
        col, row = self.pixel_map(x_m, y_m)
        return bilinear_sample(self.flat, self.rows, self.cols, col, row)

    def _fused_height(self, x_m: Tensor, y_m: Tensor) -> Tensor | None:
        """The bilinear heights by the fused CPU kernel where it can stand in for torch
        (:mod:`torchiso.uav.fused`: large CPU batches, no gradient, an affine pixel map), else
        None."""
        grad = torch.is_grad_enabled() and (x_m.requires_grad or y_m.requires_grad)
        if (x_m.device.type != "cpu" or grad or not fused.eligible_tensor(x_m, y_m)
                or not fused.wanted(x_m.numel() // fused.POINTS_PER_PATH)):
            return None
        spec = self.kernel_ground()
        if spec is None:
            return None
        _, heights, geo, _ = spec
        out = torch.empty(x_m.shape, dtype=self.dtype)
        xs, ys = x_m.reshape(-1).contiguous(), y_m.reshape(-1).contiguous()
        fused.timed_first("grid_height", fused.load().grid_height, xs.numpy(), ys.numpy(), heights, geo,
                          out.view(-1).numpy())
        return out

    __call__ = height

    @property
    def cone_peaks(self) -> tuple[Tensor, Tensor]:
        """None: over elevation data, threats are declared as zones."""
        return self._no_peaks

    def share_cone_offsets(self, dx_m: Tensor, dy_m: Tensor) -> tuple[None, None]:
        return None, None

    def sample_height(self, x_m: Tensor, y_m: Tensor, peaks_m: Tensor | None) -> Tensor:
        return self.height(x_m, y_m)

    def depth_below(self, x_m: Tensor, y_m: Tensor, z_m: Tensor, margin_m: float,
                    peaks_m: Tensor | None) -> Tensor:
        return self.height(x_m, y_m).add_(margin_m).sub_(z_m).relu_()

    def __repr__(self) -> str:
        w, s, e, n = self.grid.bounds_m
        return (
            f"RasterSurface({self.rows}x{self.cols}, x [{w:.0f}, {e:.0f}] y [{s:.0f}, {n:.0f}] m, "
            f"{self.device}, {self.dtype})"
        )
