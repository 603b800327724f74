"""Declared threats and no-fly zones: vertical prisms over circles and polygons.

A zone is a horizontal shape (a circle, or a polygon with optional holes) extruded between a
floor and a ceiling. Each limit is referenced either to mean sea level (``"amsl"``) or to the
ground below the point (``"agl"``, needs a terrain ``height(x, y)``); a missing floor means the
ground and below, a missing ceiling unlimited. ``kind`` is ``"no_fly"`` (a constraint, exported
as a geofence) or ``"threat"`` (a declared threat site, for a cost).

Reading (:func:`load_zones`): a GeoJSON FeatureCollection (RFC 7946: positions are
``[lon, lat]`` or ``[lon, lat, alt]``; polygon rings are closed). GeoJSON has no circle, so a
circle is a ``Point`` with a ``radius`` property in metres (the common convention). Properties:
``kind`` (default ``"no_fly"``), ``name``, ``radius``, ``floor_m``, ``ceiling_m``,
``altitude_ref`` (``"amsl"`` default, or ``"agl"``). Ring orientation is not enforced (RFC 7946
asks writers for counter-clockwise outer rings and readers not to reject the other); a
``MultiPolygon`` gives one zone per part. Positions are converted to local metres with a
:class:`~torchiso.uav.geo.GeoOrigin`. Malformed input raises :class:`ZoneError` naming the
feature index and the problem.

Evaluation (:class:`ZoneSet`, on a device): for points ``(..., 3)``

* :meth:`ZoneSet.inside` ``-> bool (...)``: inside any zone (boundary counts as outside);
* :meth:`ZoneSet.penetration` ``-> (...)`` metres: the largest, over zones, distance from the
  point to the zone's boundary surface when inside (``min`` of the horizontal distance to the
  shape's edge and the vertical distances to floor and ceiling), 0 outside. Continuous, and
  differentiable almost everywhere, for a cost.

Polygon containment is the even-odd rule on all ring edges at once (holes come out right with
no special case): for each point and edge, whether a ray to ``+x`` crosses the edge;
vectorised over points x edges, no Python loop over points.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from torch import Tensor

from .geo import GeoOrigin

__all__ = [
    "CircleZone",
    "PolygonZone",
    "Zone",
    "ZoneError",
    "ZoneSet",
    "load_zones",
    "signed_area_m2",
    "zones_from_geojson",
]

AltitudeRef = Literal["amsl", "agl"]
ZoneKind = Literal["no_fly", "threat"]


class ZoneError(ValueError):
    """Invalid zone; the message is one line naming the feature/field and the problem."""


def _check_limits(name: str, floor_m: float | None, ceiling_m: float | None, ref: str, kind: str) -> None:
    for key, v in (("floor_m", floor_m), ("ceiling_m", ceiling_m)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
            raise ZoneError(f"{name}: {key} must be a finite number or absent, got {v!r}")
    if floor_m is not None and ceiling_m is not None and not floor_m < ceiling_m:
        raise ZoneError(f"{name}: floor_m must be below ceiling_m, got {floor_m!r} >= {ceiling_m!r}")
    if ref not in ("amsl", "agl"):
        raise ZoneError(f"{name}: altitude_ref must be 'amsl' or 'agl', got {ref!r}")
    if kind not in ("no_fly", "threat"):
        raise ZoneError(f"{name}: kind must be 'no_fly' or 'threat', got {kind!r}")


@dataclass(frozen=True, kw_only=True)
class _Extent:
    """What every zone has beside its footprint: the vertical limits (``None``: unbounded), what
    they are measured from, its kind and a name."""

    floor_m: float | None = None
    ceiling_m: float | None = None
    altitude_ref: AltitudeRef = "amsl"
    kind: ZoneKind = "no_fly"
    name: str = ""


@dataclass(frozen=True)
class CircleZone(_Extent):
    """A vertical cylinder: centre ``(x, y)`` and radius in local metres."""

    center_m: tuple[float, float]
    radius_m: float

    def __post_init__(self) -> None:
        label = self.name or "circle zone"
        if not (len(self.center_m) == 2 and all(math.isfinite(float(v)) for v in self.center_m)):
            raise ZoneError(f"{label}: center_m must be 2 finite numbers, got {self.center_m!r}")
        if not (math.isfinite(self.radius_m) and self.radius_m > 0):
            raise ZoneError(f"{label}: radius_m must be > 0, got {self.radius_m!r}")
        _check_limits(label, self.floor_m, self.ceiling_m, self.altitude_ref, self.kind)


@dataclass(frozen=True)
class PolygonZone(_Extent):
    """A vertical prism over a polygon: ``rings_m[0]`` the outer ring, the others holes; each a
    tuple of ``(x, y)`` local metres, **not** closed (the last vertex differs from the first)."""

    rings_m: tuple[tuple[tuple[float, float], ...], ...]

    def __post_init__(self) -> None:
        label = self.name or "polygon zone"
        if not self.rings_m:
            raise ZoneError(f"{label}: needs an outer ring")
        for k, ring in enumerate(self.rings_m):
            if len(ring) < 3:
                raise ZoneError(f"{label}: ring {k} needs at least 3 distinct vertices, got {len(ring)}")
            if not all(len(p) == 2 and math.isfinite(p[0]) and math.isfinite(p[1]) for p in ring):
                raise ZoneError(f"{label}: ring {k} has a non-finite or malformed vertex")
            if abs(signed_area_m2(ring)) <= 0.0:
                raise ZoneError(f"{label}: ring {k} has zero area")
        _check_limits(label, self.floor_m, self.ceiling_m, self.altitude_ref, self.kind)

    @property
    def outer_m(self) -> tuple[tuple[float, float], ...]:
        return self.rings_m[0]


Zone = CircleZone | PolygonZone


def signed_area_m2(ring: Sequence[Sequence[float]]) -> float:
    """Shoelace area, positive for counter-clockwise (x east, y north)."""
    a = np.asarray(ring, dtype=np.float64)
    x, y = a[:, 0], a[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


# -- GeoJSON -----------------------------------------------------------------------------
_PROPS = {"kind", "name", "radius", "floor_m", "ceiling_m", "altitude_ref"}


def _position(where: str, p: Any) -> tuple[float, float]:
    if not isinstance(p, (list, tuple)) or len(p) not in (2, 3):
        raise ZoneError(f"{where}: a position must be [lon, lat] or [lon, lat, alt], got {p!r}")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in p):
        raise ZoneError(f"{where}: position must hold finite numbers, got {p!r}")
    lon, lat = float(p[0]), float(p[1])
    if not (-180.0 <= lon <= 180.0 and -90.0 <= lat <= 90.0):
        raise ZoneError(f"{where}: position out of range (GeoJSON order is [lon, lat]), got {p!r}")
    return lon, lat


def _ring(where: str, ring: Any, origin: GeoOrigin) -> tuple[tuple[float, float], ...]:
    if not isinstance(ring, list) or len(ring) < 4:
        raise ZoneError(f"{where}: a linear ring needs at least 4 positions, got {ring!r:.80}")
    pts = [_position(f"{where}[{i}]", p) for i, p in enumerate(ring)]
    if pts[0] != pts[-1]:
        raise ZoneError(f"{where}: ring is not closed (first {list(pts[0])} != last {list(pts[-1])})")
    lon = np.array([p[0] for p in pts[:-1]])
    lat = np.array([p[1] for p in pts[:-1]])
    x, y, _ = origin.to_local(lat, lon)
    return tuple((float(a), float(b)) for a, b in zip(x, y, strict=True))


def zones_from_geojson(data: Mapping[str, Any], origin: GeoOrigin, source: str = "zones") -> tuple[Zone, ...]:
    """Zones of a parsed GeoJSON FeatureCollection (see the module docstring)."""
    if not isinstance(data, Mapping) or data.get("type") != "FeatureCollection":
        raise ZoneError(
            f"{source}: top level must be a FeatureCollection, got type {data.get('type')!r}"
            if isinstance(data, Mapping)
            else f"{source}: top level must be a JSON object"
        )
    features = data.get("features")
    if not isinstance(features, list):
        raise ZoneError(f"{source}: 'features' must be a list")
    zones: list[Zone] = []
    for i, f in enumerate(features):
        where = f"{source}: features[{i}]"
        if not isinstance(f, Mapping) or f.get("type") != "Feature":
            raise ZoneError(f"{where}: not a Feature")
        props = f.get("properties") or {}
        if not isinstance(props, Mapping):
            raise ZoneError(f"{where}: properties must be an object or null")
        unknown = sorted(set(props) - _PROPS)
        if unknown:
            raise ZoneError(
                f"{where}: unknown property {unknown[0]!r} (allowed: {', '.join(sorted(_PROPS))})"
            )
        geom = f.get("geometry")
        if not isinstance(geom, Mapping) or "coordinates" not in geom:
            raise ZoneError(f"{where}: missing geometry or coordinates")
        common = dict(
            floor_m=props.get("floor_m"),
            ceiling_m=props.get("ceiling_m"),
            altitude_ref=props.get("altitude_ref", "amsl"),
            kind=props.get("kind", "no_fly"),
            name=str(props.get("name", f"zone {i}")),
        )
        try:
            kind = geom.get("type")
            coords = geom["coordinates"]
            if kind == "Point":
                radius = props.get("radius")
                if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not radius > 0:
                    raise ZoneError(
                        f"{where}: a Point zone needs a positive 'radius' property in metres, got {radius!r}"
                    )
                lon, lat = _position(f"{where}.coordinates", coords)
                x, y, _ = origin.to_local(lat, lon)
                zones.append(CircleZone((float(x), float(y)), float(radius), **common))
            elif kind == "Polygon":
                if not isinstance(coords, list) or not coords:
                    raise ZoneError(f"{where}: Polygon coordinates must be a non-empty list of rings")
                rings = tuple(_ring(f"{where}.coordinates[{k}]", r, origin) for k, r in enumerate(coords))
                zones.append(PolygonZone(rings, **common))
            elif kind == "MultiPolygon":
                if not isinstance(coords, list) or not coords:
                    raise ZoneError(f"{where}: MultiPolygon coordinates must be a non-empty list of polygons")
                for j, poly in enumerate(coords):
                    if not isinstance(poly, list) or not poly:
                        raise ZoneError(f"{where}.coordinates[{j}]: must be a non-empty list of rings")
                    rings = tuple(
                        _ring(f"{where}.coordinates[{j}][{k}]", r, origin) for k, r in enumerate(poly)
                    )
                    zones.append(PolygonZone(rings, **{**common, "name": f"{common['name']} part {j}"}))
            else:
                raise ZoneError(
                    f"{where}: geometry type {kind!r} is not a zone (Point with radius, Polygon, "
                    "MultiPolygon)"
                )
        except ZoneError as err:
            msg = str(err)
            raise ZoneError(msg if msg.startswith(where) else f"{where}: {msg}") from None
    return tuple(zones)


def load_zones(path: str | os.PathLike, origin: GeoOrigin) -> tuple[Zone, ...]:
    """Zones from a GeoJSON file (see the module docstring)."""
    name = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise ZoneError(f"{name}: cannot read ({err.strerror})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ZoneError(f"{name}: not JSON (line {err.lineno} column {err.colno}: {err.msg})") from None
    return zones_from_geojson(data, origin, source=name)


# -- evaluation ------------------------------------------------------------------------------
class ZoneSet:
    """Zones packed as tensors on a device for batched containment and penetration depth.

    Circles: centres ``(K, 2)``, radii ``(K,)``. Polygons: every ring edge of every polygon
    ``(E, 4)`` as ``(ax, ay, bx, by)`` with the index of its polygon, so containment is one
    ``(..., E)`` crossing test and a segment-sum of crossings per polygon (the parity).
    """

    def __init__(
        self,
        zones: Sequence[Zone],
        device: torch.device | str | None = None,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        self.zones = tuple(zones)
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.dtype = dtype
        circles = [z for z in self.zones if isinstance(z, CircleZone)]
        polys = [z for z in self.zones if isinstance(z, PolygonZone)]
        self.circles, self.polygons = tuple(circles), tuple(polys)
        kw = dict(device=self.device, dtype=dtype)
        self._c_centre = torch.tensor([z.center_m for z in circles], **kw).reshape(-1, 2)
        self._c_radius = torch.tensor([z.radius_m for z in circles], **kw)
        edges, owner = [], []
        for q, z in enumerate(polys):
            for ring in z.rings_m:
                a = np.asarray(ring, dtype=np.float64)
                b = np.roll(a, -1, axis=0)
                edges.append(np.concatenate([a, b], axis=1))
                owner.extend([q] * len(a))
        self._edges = torch.tensor(np.concatenate(edges) if edges else np.zeros((0, 4)), **kw)
        self._owner = torch.tensor(owner, dtype=torch.long, device=self.device)
        ordered = list(circles) + list(polys)
        self._floor = torch.tensor([-math.inf if z.floor_m is None else z.floor_m for z in ordered], **kw)
        self._ceiling = torch.tensor(
            [math.inf if z.ceiling_m is None else z.ceiling_m for z in ordered], **kw
        )
        self._agl = torch.tensor(
            [z.altitude_ref == "agl" for z in ordered], dtype=torch.bool, device=self.device
        )
        self.needs_terrain = bool(self._agl.any())

    def __len__(self) -> int:
        return len(self.zones)

    def select(self, kind: ZoneKind) -> ZoneSet:
        """The zones of one kind, on the same device."""
        return ZoneSet([z for z in self.zones if z.kind == kind], self.device, self.dtype)

    def horizontal_depth(self, xy: Tensor) -> Tensor:
        """Signed horizontal distance ``(..., Z)`` metres from points ``(..., 2)`` to each
        zone's edge: positive inside, negative outside (circles first, then polygons)."""
        parts = []
        if self.circles:
            d = torch.linalg.vector_norm(xy.unsqueeze(-2) - self._c_centre, dim=-1)
            parts.append(self._c_radius - d)
        if self.polygons:
            parts.append(self._polygon_depth(xy))
        if not parts:
            return xy.new_zeros(xy.shape[:-1] + (0,))
        return torch.cat(parts, dim=-1)

    def _polygon_depth(self, xy: Tensor) -> Tensor:
        px, py = xy[..., 0:1], xy[..., 1:2]  # (..., 1) against (E,)
        ax, ay, bx, by = self._edges.unbind(-1)
        # even-odd: the edge straddles the point's horizontal line and crosses it east of the point
        straddle = (ay > py) != (by > py)
        dy = by - ay
        safe = torch.where(dy == 0, torch.ones_like(dy), dy)
        x_cross = ax + (py - ay) * (bx - ax) / safe
        crossing = (straddle & (px < x_cross)).to(torch.int32)  # (..., E)
        n_poly = len(self.polygons)
        flat = crossing.reshape(-1, crossing.shape[-1])
        counts = flat.new_zeros(flat.shape[0], n_poly).index_add_(1, self._owner, flat)
        inside = (counts.remainder(2) == 1).reshape(crossing.shape[:-1] + (n_poly,))
        # distance to each edge segment, then the nearest edge of each polygon
        ex, ey = bx - ax, by - ay
        len2 = (ex * ex + ey * ey).clamp(min=1e-30)
        t = (((px - ax) * ex + (py - ay) * ey) / len2).clamp(0.0, 1.0)
        d = torch.hypot(px - (ax + t * ex), py - (ay + t * ey))  # (..., E)
        dmin = torch.full(d.shape[:-1] + (n_poly,), math.inf, dtype=d.dtype, device=d.device)
        dmin = dmin.scatter_reduce(-1, self._owner.expand(d.shape), d, reduce="amin", include_self=True)
        return torch.where(inside, dmin, -dmin)

    def _limits(self, points: Tensor, terrain: Any) -> tuple[Tensor, Tensor]:
        floor, ceiling = self._floor, self._ceiling
        if self.needs_terrain:
            if terrain is None:
                raise ZoneError("zones: an 'agl' floor or ceiling needs the terrain height (pass terrain=)")
            ground = terrain.height(points[..., 0], points[..., 1]).unsqueeze(-1)
            floor = torch.where(self._agl, floor + ground, floor)
            ceiling = torch.where(self._agl, ceiling + ground, ceiling)
        return floor, ceiling

    def depth(self, points: Tensor, terrain: Any = None) -> Tensor:
        """Signed depth ``(..., Z)`` metres of points ``(..., 3)`` in each zone: the distance to
        the zone's boundary surface when inside (positive), a negative number otherwise."""
        points = torch.as_tensor(points, device=self.device, dtype=self.dtype)
        h = self.horizontal_depth(points[..., :2])
        floor, ceiling = self._limits(points, terrain)
        z = points[..., 2:3]
        return torch.minimum(h, torch.minimum(z - floor, ceiling - z))

    def penetration(self, points: Tensor, terrain: Any = None) -> Tensor:
        """Largest penetration depth ``(...)`` metres over zones, 0 outside all of them."""
        d = self.depth(points, terrain)
        if d.shape[-1] == 0:
            return d.new_zeros(d.shape[:-1])
        return d.amax(-1).clamp(min=0.0)

    def inside(self, points: Tensor, terrain: Any = None) -> Tensor:
        """``(...)`` bool: the point lies strictly inside at least one zone."""
        d = self.depth(points, terrain)
        return (d > 0).any(-1)
