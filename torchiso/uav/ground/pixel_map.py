"""The map from local metres to a grid's fractional pixel-centre indices: a polynomial in local
metres, affine for a regular local grid, a fitted cubic (checked to 1e-4 pixel) for a geographic
one (``docs/MODEL.md``, "The ground (``torchiso/uav/ground/``)": why a fit, and not resampling).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...core.messages import plain
from .protocol import RasterError

__all__ = ["PixelMap", "fit_pixel_map", "monomials"]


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
