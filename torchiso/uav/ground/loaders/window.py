"""The window of a source that a planning area needs: the cells its boundary maps to plus one of
margin, read once, with the pixel map shifted to the window by whole cells (so the sampler sees
the file's own heights and georeference), and the messages of an area a file does not cover.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..checks import require_finite
from ..grid import ElevationGrid
from ..pixel_map import PixelMap
from ..protocol import RasterError

__all__ = ["Reader", "boundary", "box_text", "not_covered", "require_within", "box_sides", "windowed_grid"]


#: Reads the source's cells ``[r0, r1] x [c0, c1]`` (inclusive, row 0 north) as float64 heights
#: with NaN at nodata: ``read(r0, r1, c0, c1)``.
Reader = Callable[[int, int, int, int], np.ndarray]


def box_text(box_m: tuple[float, float, float, float]) -> str:
    w, s, e, n = box_m
    return f"x [{w:.1f}, {e:.1f}] y [{s:.1f}, {n:.1f}] m"


def not_covered(name: str, partial: bool, area: str, data: str) -> RasterError:
    how = "covers only part of" if partial else "does not cover"
    return RasterError(f"{name}: the file {how} the planning area {area}; the file spans {data}")


def require_within(
    name: str, window_m: tuple[float, float, float, float], bounds_m: tuple[float, float, float, float]
) -> None:
    """The planning window lies inside the ``bounds_m`` asked for (to a micrometre)."""
    w, s, e, n = window_m
    if w < bounds_m[0] - 1e-6 or s < bounds_m[1] - 1e-6 or e > bounds_m[2] + 1e-6 or n > bounds_m[3] + 1e-6:
        raise RasterError(
            f"{name}: the planning area {box_text(window_m)} is not inside bounds_m {box_text(bounds_m)}"
        )


def box_sides(w: float, s: float, e: float, n: float, k: int = 65) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(x, y)``, ``k`` points each, along the W, S, E and N sides of the box ``w, s, e, n``."""
    t = np.linspace(0.0, 1.0, k)
    x = w + t * (e - w)
    y = s + t * (n - s)
    return [(np.full(k, w), y), (x, np.full(k, s)), (np.full(k, e), y), (x, np.full(k, n))]


def boundary(box_m: tuple[float, float, float, float], k: int = 65) -> tuple[np.ndarray, np.ndarray]:
    """``k`` points along each of the W, S, E and N sides of a local box."""
    sides = box_sides(*box_m, k)
    return np.concatenate([x for x, _ in sides]), np.concatenate([y for _, y in sides])


def windowed_grid(
    name: str,
    pm: PixelMap,
    shape: tuple[int, int],
    box_m: tuple[float, float, float, float],
    read: Reader,
    crs: str | None,
) -> ElevationGrid:
    """The grid of the source cells that the local ``box_m`` needs, read through ``read``.

    The window holds the cells the box's boundary maps to (the extremes of a near-affine map lie
    there) plus one cell of margin on each side, so that bilinear sampling anywhere in the box
    reads the source's own four neighbours; ``pm`` is shifted to the window by whole cells. Only
    the window is checked for nodata: cells the planning never reads may be missing.
    """
    bc, br = pm(*boundary(box_m))
    rows, cols = shape
    c0 = max(int(math.floor(bc.min())) - 1, 0)
    c1 = min(int(math.ceil(bc.max())) + 1, cols - 1)
    r0 = max(int(math.floor(br.min())) - 1, 0)
    r1 = min(int(math.ceil(br.max())) + 1, rows - 1)
    values = read(r0, r1, c0, c1)
    require_finite(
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
