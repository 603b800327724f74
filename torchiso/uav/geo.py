"""Geographic coordinates of the local planning frame.

The planner works in a local frame in metres: ``x`` east, ``y`` north, ``z`` altitude. A
:class:`GeoOrigin` ties it to the Earth as a **map plane plus altitude above mean sea level**:
``(x, y)`` are the east/north coordinates of the WGS 84 local tangent plane (ENU) at the origin,
touching it at the origin's altitude ``alt_m`` (``pymap3d.enu2geodetic(x, y, 0, lat0, lon0,
alt0)``), and ``z`` is the altitude above mean sea level on the elevation model's datum, passed
through unchanged. Beyond :data:`WARN_DISTANCE_M` (20 km) from the origin a :class:`UserWarning`
says that the flat map shortens distances. :func:`GeoOrigin.to_local` inverts
:func:`GeoOrigin.to_geodetic` by a few fixed-point steps. :func:`latitude` and :func:`longitude`
check degrees wherever they are read; a longitude is never wrapped.

Key choice: ``z`` is *not* the ENU "up" coordinate, which leaves the ground a DEM gives as the
distance grows. The error figures, the geoid and the round trip: docs/MODEL.md, "Real terrain,
zones and geographic coordinates", "The local frame". ``pymap3d`` (pure Python, WGS 84) is an
optional dependency: ``pip install 'torchiso[geo]'``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.messages import plain
from ..core.optional import require

__all__ = ["GeoOrigin", "GeoError", "LAT_RANGE_DEG", "LON_RANGE_DEG", "WARN_DISTANCE_M", "latitude",
           "longitude", "require_pymap3d"]

#: The valid latitudes and longitudes, degrees (both ends included).
LAT_RANGE_DEG = (-90.0, 90.0)
LON_RANGE_DEG = (-180.0, 180.0)

#: Distance from the origin beyond which conversions warn about the flat-map approximation.
WARN_DISTANCE_M = 20_000.0


class GeoError(ValueError):
    """Invalid geographic input; the message is one line naming the field and the value."""


def require_pymap3d() -> Any:
    """Import ``pymap3d`` or raise a one-line error saying how to install it."""
    return require("pymap3d", "geographic conversions", "geo")


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise GeoError(f"{name}: must be a number, got {plain(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise GeoError(f"{name}: must be finite, got {plain(value)}")
    return v


def _in_range(name: str, value: Any, bounds: tuple[float, float]) -> float:
    v = _finite(name, value)
    if not bounds[0] <= v <= bounds[1]:
        raise GeoError(f"{name}: must lie in [{bounds[0]:g}, {bounds[1]:g}] degrees, got {plain(value)}")
    return v


def latitude(name: str, value: Any) -> float:
    """``value`` as a latitude in degrees, or a one-line :class:`GeoError` naming ``name``."""
    return _in_range(name, value, LAT_RANGE_DEG)


def longitude(name: str, value: Any) -> float:
    """``value`` as a longitude in degrees (not wrapped), or a one-line :class:`GeoError`."""
    return _in_range(name, value, LON_RANGE_DEG)


def _array(name: str, value: Any, bounds: tuple[float, float] | None = None) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    bad = ~np.isfinite(a)
    if bounds is not None:
        bad |= ~((a >= bounds[0]) & (a <= bounds[1]))
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        v = a.reshape(-1)[k]
        problem = "must be finite"
        if bounds is not None and math.isfinite(v):
            problem = f"must lie in [{bounds[0]:g}, {bounds[1]:g}] degrees"
        where = f" at flat index {k}" if a.ndim else ""
        raise GeoError(f"{name}: {problem}, got {plain(v)}{where}")
    return a


@dataclass(frozen=True)
class GeoOrigin:
    """Origin of the local planning frame: WGS 84 latitude/longitude (degrees) and altitude
    ``alt_m`` (metres above sea level) of the point ``(x, y) = (0, 0)``.

    ``alt_m`` sets the height of the tangent plane (the horizontal scale); it does not offset
    ``z``, which is always altitude above sea level.
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        # the east/north axes are undefined at the poles
        lat = _in_range("origin.lat_deg", self.lat_deg, (-89.0, 89.0))
        lon = longitude("origin.lon_deg", self.lon_deg)
        alt = _finite("origin.alt_m", self.alt_m)
        if not -500.0 <= alt <= 10_000.0:
            raise GeoError(f"origin.alt_m: must lie in [-500, 10000] m, got {plain(self.alt_m)}")
        object.__setattr__(self, "lat_deg", lat)
        object.__setattr__(self, "lon_deg", lon)
        object.__setattr__(self, "alt_m", alt)

    @classmethod
    def from_mapping(cls, value: Any, name: str = "origin") -> GeoOrigin:
        """From ``{"lat_deg": .., "lon_deg": .., "alt_m": ..}`` (``alt_m`` optional)."""
        if not isinstance(value, dict):
            raise GeoError(f"{name}: must be a table with lat_deg, lon_deg[, alt_m], got {plain(value)}")
        unknown = sorted(set(value) - {"lat_deg", "lon_deg", "alt_m"})
        if unknown:
            raise GeoError(f"{name}.{unknown[0]}: unknown key (allowed: alt_m, lat_deg, lon_deg)")
        for key in ("lat_deg", "lon_deg"):
            if key not in value:
                raise GeoError(f"{name}.{key}: missing")
        return cls(value["lat_deg"], value["lon_deg"], value.get("alt_m", 0.0))

    # -- conversions -------------------------------------------------------------------
    def _warn_far(self, x_m: np.ndarray, y_m: np.ndarray, warn_beyond_m: float | None) -> None:
        if warn_beyond_m is None or x_m.size == 0:
            return
        d = float(np.sqrt(np.max(x_m * x_m + y_m * y_m)))
        if d > warn_beyond_m:
            err = d**3 / (6.0 * 6_371_000.0**2)
            warnings.warn(
                f"points up to {d / 1000:.1f} km from the origin ({self.lat_deg:.6f}, {self.lon_deg:.6f}): "
                f"the flat map plane shortens such distances by about {err:.2f} m; "
                "pick an origin nearer the middle of the area",
                UserWarning,
                stacklevel=3,
            )

    def to_geodetic(
        self, x_m: Any, y_m: Any, z_m: Any = 0.0, *, warn_beyond_m: float | None = WARN_DISTANCE_M
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Local ``(x, y, z)`` metres -> ``(lat_deg, lon_deg, alt_m)`` (numpy float64 arrays of
        the broadcast shape; ``alt_m`` is ``z_m``: altitude above sea level)."""
        pm = require_pymap3d()
        x, y, z = np.broadcast_arrays(_array("x_m", x_m), _array("y_m", y_m), _array("z_m", z_m))
        self._warn_far(x, y, warn_beyond_m)
        lat, lon, _ = pm.enu2geodetic(x, y, np.zeros_like(x), self.lat_deg, self.lon_deg, self.alt_m)
        return np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64), z.astype(np.float64)

    def to_local(
        self, lat_deg: Any, lon_deg: Any, alt_m: Any = 0.0, *, warn_beyond_m: float | None = WARN_DISTANCE_M
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(lat_deg, lon_deg, alt_m)`` -> local ``(x, y, z)`` metres, the exact inverse of
        :meth:`to_geodetic` (``z_m`` is ``alt_m``)."""
        pm = require_pymap3d()
        lat, lon, alt = np.broadcast_arrays(
            _array("lat_deg", lat_deg, LAT_RANGE_DEG), _array("lon_deg", lon_deg, LON_RANGE_DEG),
            _array("alt_m", alt_m)
        )
        # the ellipsoidal height at which (lat, lon) lies on the plane: start at the plane's own
        # height and remove the residual "up"; du/dh = cos(angle to the origin) ~ 1, so each step
        # gains about (d / R)^2, three steps reach micrometres at 100 km
        h = np.full(lat.shape, self.alt_m, dtype=np.float64)
        for _ in range(3):
            e, n, u = pm.geodetic2enu(lat, lon, h, self.lat_deg, self.lon_deg, self.alt_m)
            h = h - np.asarray(u)
        e, n, _ = pm.geodetic2enu(lat, lon, h, self.lat_deg, self.lon_deg, self.alt_m)
        x, y = np.asarray(e, dtype=np.float64), np.asarray(n, dtype=np.float64)
        self._warn_far(x, y, warn_beyond_m)
        return x, y, alt.astype(np.float64)
