"""Heights from a ``.npy`` (memory-mapped: only the window is read) or a ``.npz`` with an explicit
georeference in local metres (the ``array`` source of a scenario file).
"""

from __future__ import annotations

import os
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ....core.messages import plain
from ..checks import check_dtype, check_georef, check_shape, real_heights, within
from ..grid import ElevationGrid
from ..pixel_map import PixelMap
from ..protocol import RasterError
from .window import box_text, not_covered, windowed_grid

__all__ = ["load_array"]


_ARRAY_KEYS = {"path", "key", "west_m", "south_m", "dx_m", "dy_m", "nodata", "first_row", "crs"}


def _nodata_to_nan(name: str, h: np.ndarray, nodata: Any) -> np.ndarray:
    h = real_heights(name, h)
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
    check_dtype(name, h.dtype)
    check_shape(name, h.shape)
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
    check_georef(name, west, south, dx, dy)
    rows, cols = h.shape
    data = (float(west), float(south), float(west) + cols * float(dx), float(south) + rows * float(dy))
    w, s, e, n = (float(v) for v in window_m)
    if not within((w, s, e, n), data):
        partial = w < data[2] and data[0] < e and s < data[3] and data[1] < n
        raise not_covered(name, partial, box_text((w, s, e, n)), box_text(data))
    pm = PixelMap.affine(data[0], data[3], float(dx), float(dy))

    def read(r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
        return _nodata_to_nan(name, h[r0 : r1 + 1, c0 : c1 + 1], nodata)

    return windowed_grid(name, pm, (rows, cols), (w, s, e, n), read, crs)
