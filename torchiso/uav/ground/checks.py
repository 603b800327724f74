"""The checks of elevation data, each refusing with a one-line :class:`RasterError` naming the
source: heights real and finite, a 2-D grid of at least 2 x 2 cells, a regular georeference of
finite numbers, and whether a local box lies within a grid's bounds.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from ...core.messages import plain
from .protocol import RasterError

__all__ = ["check_dtype", "check_georef", "check_shape", "label", "real_heights", "require_finite", "within"]


def label(source: str | os.PathLike | None) -> str:
    return str(source) if source is not None else "elevation grid"


def real_heights(name: str, values: Any) -> np.ndarray:
    """A float64 copy of numeric heights; integers convert, anything else is refused: a complex
    DEM would lose its imaginary part, text and objects are not heights."""
    try:
        a = values if isinstance(values, np.ndarray) else np.asarray(values)
    except (TypeError, ValueError) as err:
        raise RasterError(f"{name}: heights are not numeric ({err})") from None
    check_dtype(name, a.dtype)
    return np.array(a, dtype=np.float64)


def check_dtype(name: str, dtype: np.dtype) -> None:
    if dtype.kind == "c":
        raise RasterError(f"{name}: heights are complex (dtype {dtype}); a DEM must be real-valued")
    if dtype.kind not in "iuf":
        raise RasterError(f"{name}: heights must be numbers, got dtype {dtype!s}")


def check_shape(name: str, shape: tuple[int, ...]) -> None:
    if len(shape) != 2 or shape[0] < 2 or shape[1] < 2:
        raise RasterError(f"{name}: heights must be a 2-D array of at least 2 x 2 cells, got shape {shape}")


def within(box: tuple[float, ...], bounds: tuple[float, ...]) -> bool:
    """``box`` (west, south, east, north) lies within ``bounds``, allowing the rounding of an edge
    computed as ``west + cols * dx``: a space that ends at the file's last cell is covered."""
    tol = 1e-9 * max(1.0, *(abs(float(v)) for v in bounds))
    w, s, e, n = (float(v) for v in box)
    return (bounds[0] - tol <= w and bounds[1] - tol <= s and e <= bounds[2] + tol
            and n <= bounds[3] + tol)


def check_georef(name: str, west_m: Any, south_m: Any, dx_m: Any, dy_m: Any) -> None:
    """The outer edges and cell sizes of a regular local grid: finite numbers, sizes > 0."""
    for key, v in (("west_m", west_m), ("south_m", south_m), ("dx_m", dx_m), ("dy_m", dy_m)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise RasterError(f"{name}: {key} must be a number, got {plain(v)}")
        if not math.isfinite(float(v)):
            raise RasterError(f"{name}: {key} must be finite, got {plain(v)}")
    if dx_m <= 0 or dy_m <= 0:
        raise RasterError(f"{name}: cell sizes must be > 0 m, got dx_m={plain(dx_m)}, dy_m={plain(dy_m)}")


def require_finite(name: str, values: np.ndarray, r0: int = 0, c0: int = 0, where: str = "") -> None:
    """Refuse NaN/inf (nodata) cells; ``r0``/``c0``: offset of ``values`` in the source, so that
    the message gives the source's row and column."""
    bad = ~np.isfinite(values)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise RasterError(
            f"{name}: {int(bad.sum())} nodata/non-finite cells{where} (first at row {r + r0}, "
            f"col {c + c0}); fill or crop them before planning"
        )
