"""Declared threats and no-fly zones: vertical prisms over circles and polygons.

A zone is a horizontal shape (a circle, or a polygon with optional holes) extruded between a
floor and a ceiling, each referenced to mean sea level (``"amsl"``) or to the ground below the
point (``"agl"``); ``kind`` is ``"no_fly"`` (a constraint, exported as a geofence) or ``"threat"``
(a declared threat site, for the cost of eq. 8). :func:`load_zones` reads a GeoJSON
FeatureCollection (RFC 7946; a circle is a ``Point`` with a ``radius`` in metres) and raises
:class:`ZoneError` naming the feature; :func:`ring_problem` refuses polygons that are not simple.
:class:`ZoneSet` evaluates, on a device, for points ``(..., 3)``: :meth:`ZoneSet.inside`
``-> bool (...)`` and :meth:`ZoneSet.penetration` ``-> (...)``, the metres to the nearest boundary
surface (0 outside), vectorised over zones x edges x points with no branch on the data.

Key choice: containment by the even-odd rule on all ring edges at once, so holes need no special
case. The GeoJSON properties, the simplicity test and the geometry: docs/MODEL.md, "Real terrain,
zones and geographic coordinates", "Zone geometry".
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from torch import Tensor

from ..core.blocks import block_rows, row_blocks
from ..core.devices import resolve_device
from ..core.messages import plain, prefixed
from .geo import LAT_RANGE_DEG, LON_RANGE_DEG, GeoOrigin

__all__ = [
    "CircleZone",
    "PolygonZone",
    "Zone",
    "ZoneError",
    "ZoneSet",
    "distance_to_box_m",
    "load_zones",
    "ring_problem",
    "segments_meet",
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
            raise ZoneError(f"{name}: {key} must be a finite number or absent, got {plain(v)}")
    if floor_m is not None and ceiling_m is not None and not floor_m < ceiling_m:
        raise ZoneError(
            f"{name}: floor_m must be below ceiling_m, got {plain(floor_m)} >= {plain(ceiling_m)}")
    if ref not in ("amsl", "agl"):
        raise ZoneError(f"{name}: altitude_ref must be 'amsl' or 'agl', got {plain(ref)}")
    if kind not in ("no_fly", "threat"):
        raise ZoneError(f"{name}: kind must be 'no_fly' or 'threat', got {plain(kind)}")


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
            raise ZoneError(f"{label}: center_m must be 2 finite numbers, got {plain(self.center_m)}")
        if not (math.isfinite(self.radius_m) and self.radius_m > 0):
            raise ZoneError(f"{label}: radius_m must be > 0, got {plain(self.radius_m)}")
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
        problem = ring_problem(self.rings_m)
        if problem is not None:
            raise ZoneError(f"{label}: {problem}")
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


# -- geometry checks ---------------------------------------------------------------------------
#: Vertices "on one line" when the ring's second singular value (its width across the best line)
#: is below this fraction of the first (its length): far below any real zone, far above rounding.
_FLAT = 1e-9
#: Edge pairs per block of the O(E^2) intersection test (a few MB of float64 temporaries).
_PAIRS_PER_BLOCK = 1 << 20


def _orient(ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray, cx: np.ndarray,
            cy: np.ndarray) -> np.ndarray:
    """Sign of the turn a -> b -> c: +1 left, -1 right, 0 on one line."""
    return np.sign((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))


def _between(ax: np.ndarray, bx: np.ndarray, cx: np.ndarray) -> np.ndarray:
    return (np.minimum(ax, bx) <= cx) & (cx <= np.maximum(ax, bx))


def segments_meet(p: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Whether the closed segments ``p-q`` and ``r-s`` share a point (crossing, touching or
    overlapping); end points ``(..., 2)`` broadcast against each other."""
    (px, py), (qx, qy), (rx, ry), (sx, sy) = (np.moveaxis(np.asarray(v, np.float64), -1, 0)
                                              for v in (p, q, r, s))
    d1, d2 = _orient(rx, ry, sx, sy, px, py), _orient(rx, ry, sx, sy, qx, qy)
    d3, d4 = _orient(px, py, qx, qy, rx, ry), _orient(px, py, qx, qy, sx, sy)
    meet = (d1 * d2 < 0) & (d3 * d4 < 0)

    def on(ax, ay, bx, by, cx, cy, d):  # c, on the line of a-b, lies within the segment
        return (d == 0) & _between(ax, bx, cx) & _between(ay, by, cy)

    return (meet | on(rx, ry, sx, sy, px, py, d1) | on(rx, ry, sx, sy, qx, qy, d2)
            | on(px, py, qx, qy, rx, ry, d3) | on(px, py, qx, qy, sx, sy, d4))


def _point(p: np.ndarray) -> str:
    return f"({p[0]:.1f}, {p[1]:.1f})"


def _ring_name(k: int) -> str:
    return "outer ring" if k == 0 else f"hole {k - 1}"


def _first_meeting(a: np.ndarray, b: np.ndarray, skip: np.ndarray) -> tuple[int, int] | None:
    """First pair ``(i, j)``, ``i < j``, of edges ``a[i]-b[i]`` and ``a[j]-b[j]`` that meet,
    ignoring pairs where ``skip(i, j)``; blocks of rows bound the memory.

    Edges that meet have overlapping bounding boxes, so the segment test runs only on the pairs
    whose boxes overlap (four comparisons a pair, where the test takes dozens of operations), in
    the same row-major order. The first pair is the segment test's of every pair, except where
    float rounding made that test see two disjoint, nearly collinear edges cross: their boxes
    apart, such a pair is no longer reported."""
    n = len(a)
    rows = max(1, _PAIRS_PER_BLOCK // max(n, 1))
    lo, hi = np.minimum(a, b), np.maximum(a, b)  # (n, 2) each edge's box
    for start in range(0, n, rows):
        i = np.arange(start, min(n, start + rows))[:, None]
        near = ((lo[i, 0] <= hi[None, :, 0]) & (lo[None, :, 0] <= hi[i, 0])
                & (lo[i, 1] <= hi[None, :, 1]) & (lo[None, :, 1] <= hi[i, 1]))
        near &= np.arange(n) > i
        r, c = np.nonzero(near)  # row-major
        if r.size == 0:
            continue
        ri, c = i[r, 0], c
        hit = segments_meet(a[ri], b[ri], a[c], b[c]) & ~skip(ri, c)
        if hit.any():
            k = int(np.argmax(hit))
            return int(ri[k]), int(c[k])
    return None


def ring_problem(rings: Sequence[Sequence[Sequence[float]]]) -> str | None:
    """What makes a polygon (``rings[0]`` outer, the others holes; local metres, not closed) not
    simple, as a message naming the ring, or None (the rules: docs/MODEL.md, "Simple polygons")."""
    if not rings:
        return "needs an outer ring"
    merged: list[np.ndarray] = []
    given: list[np.ndarray] = []
    for k, ring in enumerate(rings):
        name = _ring_name(k)
        try:
            a = np.asarray(ring, dtype=np.float64)
        except (TypeError, ValueError):
            a = np.empty((0, 0))
        if isinstance(ring, (str, bytes)) or a.ndim != 2 or a.shape[1] != 2 or not np.isfinite(a).all():
            return f"{name} has a non-finite or malformed vertex"
        # a vertex equal to the one before adds a zero-length edge: merge it (keeping the first of
        # each run, whose index in the given ring the messages name)
        kept = np.flatnonzero(np.any(a != np.roll(a, 1, axis=0), axis=1)) if len(a) > 1 else np.arange(len(a))
        a = a[kept]
        if len(a) < 3:
            return f"{name} needs at least 3 distinct vertices, got {len(a)}"
        sv = np.linalg.svd(a - a.mean(0), compute_uv=False)
        if sv[1] <= _FLAT * sv[0]:
            return f"{name} has zero area (its vertices lie on one line)"
        merged.append(a)
        given.append(kept)
    ring_of = np.concatenate([np.full(len(a), k) for k, a in enumerate(merged)])
    index = np.concatenate([np.arange(len(a)) for a in merged])
    vertex = np.concatenate(given)  # each merged vertex's index in its given ring
    size = np.array([len(a) for a in merged])[ring_of]
    a = np.concatenate(merged)
    b = np.concatenate([np.roll(r, -1, axis=0) for r in merged])
    # an edge runs back along the previous one (a spike): they meet beyond their shared vertex
    d_in = a - np.concatenate([np.roll(r, 1, axis=0) for r in merged])
    d_out = b - a
    cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
    spike = np.flatnonzero((cross == 0) & ((d_in * d_out).sum(1) < 0))
    if spike.size:
        e = int(spike[0])
        return (f"{_ring_name(int(ring_of[e]))} folds back on itself at vertex {vertex[e]} "
                f"{_point(a[e])} m: an edge runs back along the one before")

    def adjacent(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        # consecutive edges of a ring share a vertex by construction
        same = ring_of[i] == ring_of[j]
        step = (index[j] - index[i]) % size[i]
        return same & ((step == 1) | (step == size[i] - 1))

    pair = _first_meeting(a, b, adjacent)
    if pair is not None:
        i, j = pair
        ki, kj = int(ring_of[i]), int(ring_of[j])

        def edge(e: int) -> str:
            last = e + 1 == len(vertex) or ring_of[e + 1] != ring_of[e]
            nxt = vertex[e - index[e]] if last else vertex[e + 1]
            return f"{vertex[e]}-{nxt} ({_point(a[e])} to {_point(b[e])} m)"

        if ki == kj:
            return f"{_ring_name(ki)} is not simple: its edges {edge(i)} and {edge(j)} cross or touch"
        return f"{_ring_name(ki)} and {_ring_name(kj)} cross or touch: edges {edge(i)} and {edge(j)}"
    if len(merged) > 1:
        # rings that never meet are nested or apart: one vertex of each hole decides
        probe = torch.tensor(np.stack([r[0] for r in merged[1:]]), dtype=torch.float64)
        outer = ZoneSet([PolygonZone((rings[0],))], dtype=torch.float64).horizontal_depth(probe)[:, 0]
        outside = torch.nonzero(outer < 0).flatten()
        if outside.numel():
            return f"{_ring_name(int(outside[0]) + 1)} lies outside the outer ring"
        holes = ZoneSet([PolygonZone((h,)) for h in rings[1:]], dtype=torch.float64)
        nested = holes.horizontal_depth(probe) > 0
        nested.fill_diagonal_(False)
        if nested.any():
            inner, outer_hole = (int(v) for v in torch.nonzero(nested)[0])
            return f"{_ring_name(inner + 1)} lies inside {_ring_name(outer_hole + 1)}"
    return None


def _point_box_m(x: np.ndarray, y: np.ndarray, box: Sequence[float]) -> np.ndarray:
    """Distance, metres, from points to the rectangle ``box = (west, south, east, north)``."""
    w, s, e, n = box
    return np.hypot(np.maximum(np.maximum(w - x, x - e), 0.0), np.maximum(np.maximum(s - y, y - n), 0.0))


def distance_to_box_m(zone: Zone, box: Sequence[float]) -> float:
    """Horizontal distance, metres, from a zone's footprint to the rectangle ``box = (west,
    south, east, north)``; 0 when they meet. A polygon's holes count (a box inside a hole lies
    away from the zone)."""
    if isinstance(zone, CircleZone):
        c = np.asarray(zone.center_m, dtype=np.float64)
        return float(max(_point_box_m(c[0], c[1], box) - zone.radius_m, 0.0))
    w, s, e, n = box
    corners = np.array([(w, s), (e, s), (e, n), (w, n)], dtype=np.float64)
    a = np.concatenate([np.asarray(r, dtype=np.float64) for r in zone.rings_m])
    b = np.concatenate([np.roll(np.asarray(r, dtype=np.float64), -1, axis=0) for r in zone.rings_m])
    if segments_meet(a[:, None], b[:, None], corners[None], np.roll(corners, -1, axis=0)[None]).any():
        return 0.0
    # apart or nested: the distance is from a corner to an edge or from a vertex to the box
    depth = ZoneSet([zone], dtype=torch.float64).horizontal_depth(torch.from_numpy(corners))[:, 0]
    if bool((depth >= 0).any()):
        return 0.0
    return float(min(float((-depth).min()), float(_point_box_m(a[:, 0], a[:, 1], box).min())))


# -- GeoJSON -----------------------------------------------------------------------------
_PROPS = {"kind", "name", "radius", "floor_m", "ceiling_m", "altitude_ref"}


def _position(where: str, p: Any) -> tuple[float, float]:
    if not isinstance(p, (list, tuple)) or len(p) not in (2, 3):
        raise ZoneError(f"{where}: a position must be [lon, lat] or [lon, lat, alt], got {plain(p)}")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in p):
        raise ZoneError(f"{where}: position must hold finite numbers, got {plain(p)}")
    lon, lat = float(p[0]), float(p[1])
    if not (LON_RANGE_DEG[0] <= lon <= LON_RANGE_DEG[1] and LAT_RANGE_DEG[0] <= lat <= LAT_RANGE_DEG[1]):
        raise ZoneError(
            f"{where}: position out of range (GeoJSON order is [lon, lat]: lon in [-180, 180], lat in "
            f"[-90, 90] degrees), got {plain(p)}")
    return lon, lat


def _ring(where: str, ring: Any, origin: GeoOrigin) -> tuple[tuple[float, float], ...]:
    if not isinstance(ring, list) or len(ring) < 4:
        raise ZoneError(f"{where}: a linear ring needs at least 4 positions, got {plain(ring)}")
    pts = [_position(f"{where}[{i}]", p) for i, p in enumerate(ring)]
    if pts[0] != pts[-1]:
        raise ZoneError(f"{where}: ring is not closed (first {list(pts[0])} != last {list(pts[-1])})")
    lon = np.array([p[0] for p in pts[:-1]])
    lat = np.array([p[1] for p in pts[:-1]])
    x, y, _ = origin.to_local(lat, lon, warn_beyond_m=None)
    return tuple((float(a), float(b)) for a, b in zip(x, y, strict=True))


def zones_from_geojson(data: Mapping[str, Any], origin: GeoOrigin, source: str = "zones",
                       check: Callable[[Zone], str | None] | None = None) -> tuple[Zone, ...]:
    """Zones of a parsed GeoJSON FeatureCollection (docs/MODEL.md, "Zone geometry"); ``check`` may
    refuse a zone (it returns the problem, or None), which is then reported for its feature."""
    if not isinstance(data, Mapping) or data.get("type") != "FeatureCollection":
        raise ZoneError(
            f"{source}: top level must be a FeatureCollection, got type {plain(data.get('type'))}"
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
                f"{where}: unknown property {plain(unknown[0])} (allowed: {', '.join(sorted(_PROPS))})"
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
        first = len(zones)
        try:
            kind = geom.get("type")
            coords = geom["coordinates"]
            if kind == "Point":
                radius = props.get("radius")
                if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not radius > 0:
                    raise ZoneError(
                        f"{where}: a Point zone needs a positive 'radius' property in metres, got "
                        f"{plain(radius)}"
                    )
                lon, lat = _position(f"{where}.coordinates", coords)
                x, y, _ = origin.to_local(lat, lon, warn_beyond_m=None)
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
                    f"{where}: geometry type {plain(kind)} is not a zone (Point with radius, Polygon, "
                    "MultiPolygon)"
                )
            for zone in zones[first:] if check is not None else ():
                problem = check(zone)
                if problem is not None:
                    raise ZoneError(f"{where}: {problem}")
        except ZoneError as err:
            # an unnamed feature is named by its index already: not by its default name too
            msg = str(err) if "name" in props else str(err).removeprefix(f"{common['name']}: ")
            raise ZoneError(prefixed(where, msg)) from None
    return tuple(zones)


def load_zones(path: str | os.PathLike, origin: GeoOrigin,
               check: Callable[[Zone], str | None] | None = None) -> tuple[Zone, ...]:
    """Zones from a GeoJSON file (see :func:`zones_from_geojson`)."""
    name = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise ZoneError(f"{name}: cannot read ({err.strerror})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ZoneError(f"{name}: not JSON (line {err.lineno} column {err.colno}: {err.msg})") from None
    return zones_from_geojson(data, origin, source=name, check=check)


# -- evaluation ------------------------------------------------------------------------------
#: Where a padding edge lies (both coordinates, metres): its squared distance, 1e30, exceeds every
#: real one and still fits float32, with the products of a second derivative.
_FAR_M = 1e15
# what stands for an infinite limit or range in the fused kernel (its arithmetic assumes no
# infinities); squared, still finite in float32
_BIG_M = 1e18


class ZoneSet:
    """Zones packed as tensors on a device for batched containment and penetration depth.

    The zone axis comes first and the points last, ``(Z, N)`` for ``N`` points, so that every
    elementwise operation runs over contiguous points (a trailing axis of 2 or 4, zones or edges,
    defeats vectorisation). Circles: centre and radius columns ``(K, 1)``. Polygons: the edges of
    all rings of a polygon side by side, padded to ``E`` = the most edges of any polygon, each
    edge constant ``(P, E, 1)``; containment parity and nearest edge are then reductions over axis
    1. A padding edge never crosses a ray and is a point farther than any real edge.
    """

    def __init__(
        self,
        zones: Sequence[Zone],
        device: torch.device | str | None = None,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        self.zones = tuple(zones)
        self.device = resolve_device(device)
        self.dtype = dtype
        circles = [z for z in self.zones if isinstance(z, CircleZone)]
        polys = [z for z in self.zones if isinstance(z, PolygonZone)]
        self.circles, self.polygons = tuple(circles), tuple(polys)

        def col(values: Any, shape: tuple[int, ...]) -> Tensor:
            return torch.tensor(np.asarray(values, dtype=np.float64).reshape(shape), device=self.device,
                                dtype=dtype)

        centre = np.asarray([z.center_m for z in circles], dtype=np.float64).reshape(-1, 2)
        self._c_x, self._c_y = col(centre[:, 0], (-1, 1)), col(centre[:, 1], (-1, 1))
        self._c_r = col([z.radius_m for z in circles], (-1, 1))
        self._init_edges(polys)
        ordered = list(circles) + list(polys)
        floor = [-math.inf if z.floor_m is None else z.floor_m for z in ordered]
        ceiling = [math.inf if z.ceiling_m is None else z.ceiling_m for z in ordered]
        self._floor, self._ceiling = col(floor, (-1, 1)), col(ceiling, (-1, 1))
        self._agl = torch.tensor(
            [z.altitude_ref == "agl" for z in ordered], dtype=torch.bool, device=self.device
        ).reshape(-1, 1)
        self.needs_terrain = bool(self._agl.any())
        # min(h, z + inf, inf - z) is h: without a finite limit the vertical test is skipped
        self._limited = any(math.isfinite(v) for v in floor + ceiling)

    def _init_edges(self, polys: Sequence[PolygonZone]) -> None:
        """The per-edge constants ``(P, E, 1)``, computed once in float64: the start ``a``, the
        edge vector ``e = b - a`` and ``f = e / |e|^2`` (0 for a repeated vertex, whose nearest
        point is then ``a``) for the nearest point; the ``y`` range ``[lo, hi)`` and the slope
        ``ex / ey`` for the crossing test."""
        e_max = max((sum(len(r) for r in z.rings_m) for z in polys), default=0)
        a = np.full((len(polys), e_max, 2), _FAR_M)
        b = np.full((len(polys), e_max, 2), _FAR_M)
        pad = np.ones((len(polys), e_max), dtype=bool)
        for q, z in enumerate(polys):
            ring = [np.asarray(r, dtype=np.float64) for r in z.rings_m]
            k = sum(len(r) for r in ring)
            a[q, :k] = np.concatenate(ring)
            b[q, :k] = np.concatenate([np.roll(r, -1, axis=0) for r in ring])
            pad[q, :k] = False
        e = b - a
        len2 = (e * e).sum(-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            f = e * np.where(len2 > 0, 1.0 / len2, 0.0)[..., None]
            slope = np.where(e[..., 1] != 0, e[..., 0] / e[..., 1], 0.0)
        lo = np.where(pad, math.inf, np.minimum(a[..., 1], b[..., 1]))
        hi = np.where(pad, math.inf, np.maximum(a[..., 1], b[..., 1]))

        def t(v: np.ndarray) -> Tensor:
            return torch.tensor(v[..., None], device=self.device, dtype=self.dtype)

        self._ax, self._ay, self._ex, self._ey = t(a[..., 0]), t(a[..., 1]), t(e[..., 0]), t(e[..., 1])
        self._fx, self._fy = t(f[..., 0]), t(f[..., 1])
        self._slope, self._lo, self._hi = t(slope), t(lo), t(hi)

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What the fused CPU kernel (:mod:`torchiso.uav.fused.kernels`) reads of these zones, in
        this set's dtype: circles ``(K, 3)`` (centre, radius), the polygons' edges ``(P, E, 9)``
        (``a``, ``e``, ``f``, slope, ``y`` range, as above), per zone ``(K + P, 3)`` floor, ceiling
        and 1 where they are ``agl``, and ``(2,)`` whether a limit is finite and whether one is
        ``agl``. Infinities become ``1e30`` m, which the kernel's arithmetic assumes absent."""
        if getattr(self, "_kernel", None) is None:
            def host(*tensors: Tensor) -> np.ndarray:
                v = torch.stack([t.reshape(t.shape[:-1]) for t in tensors], -1).cpu().numpy()
                return np.clip(v, -_BIG_M, _BIG_M)

            circles = host(self._c_x, self._c_y, self._c_r)
            edges = host(self._ax, self._ay, self._ex, self._ey, self._fx, self._fy, self._slope,
                         self._lo, self._hi)
            limits = host(self._floor, self._ceiling, self._agl.to(self.dtype))
            flags = np.array([self._limited, self.needs_terrain], dtype=np.int64)
            self._kernel = (circles, np.ascontiguousarray(edges), limits, flags)
        return self._kernel

    def __len__(self) -> int:
        return len(self.zones)

    def select(self, kind: ZoneKind) -> ZoneSet:
        """The zones of one kind, on the same device."""
        return ZoneSet([z for z in self.zones if z.kind == kind], self.device, self.dtype)

    def horizontal_depth(self, xy: Tensor) -> Tensor:
        """Signed horizontal distance ``(..., Z)`` metres from points ``(..., 2)`` to each
        zone's edge: positive inside, negative outside (circles first, then polygons)."""
        lead = xy.shape[:-1]
        x, y = xy[..., 0].reshape(-1), xy[..., 1].reshape(-1)
        parts = self._circle_depth(x, y) + self._polygon_depth(x, y)
        if not parts:
            return xy.new_zeros(lead + (0,))
        h = parts[0] if len(parts) == 1 else torch.cat(parts)
        return h.reshape(h.shape[:1] + lead).movedim(0, -1)

    def _circle_depth(self, x: Tensor, y: Tensor) -> list[Tensor]:
        """``[(K, N)]`` from points ``x, y (N,)``, or ``[]`` without circles."""
        if not self.circles:
            return []
        dx, dy = x - self._c_x, y - self._c_y  # (K, N)
        # the square floored at the smallest normal number (its root, ~1e-19 m, is below the
        # rounding of any radius), so that the centre has a zero gradient, not 0/0
        d = torch.mul(dx, dx).addcmul_(dy, dy).clamp_(min=torch.finfo(dx.dtype).tiny).sqrt_()
        return [self._c_r - d]

    def _polygon_depth(self, x: Tensor, y: Tensor) -> list[Tensor]:
        """``[(P, N)]`` from points ``x, y (N,)``, or ``[]`` without polygons.

        The points go in blocks of :func:`~torchiso.core.blocks.block_rows` for ``(P, E)``
        numbers a point, so that the ``(P, E, N)`` temporaries stay bounded (a real airspace's
        polygon has hundreds of edges, a GPU's chunk millions of points) and, on the CPU, in the
        cache. Each point's depth is its own, the same bits in any block. A graph being compiled
        takes the points at once: its loop would be unrolled, and the compiler fuses the passes."""
        if not self.polygons:
            return []
        if torch.compiler.is_compiling():  # before any block arithmetic, which would guard on N
            return [self._polygon_block(x, y)]
        p, e = self._ax.shape[:2]
        blocks = row_blocks(x.shape[0], block_rows((p,), e, x.device))
        if len(blocks) == 1:
            return [self._polygon_block(x, y)]
        return [torch.cat([self._polygon_block(x[b], y[b]) for b in blocks], dim=1)]

    def _polygon_block(self, x: Tensor, y: Tensor) -> Tensor:
        """``(P, N)`` signed horizontal depth in each polygon of points ``x, y (N,)``."""
        vx, vy = x - self._ax, y - self._ay  # (P, E, N) from each edge's start
        # even-odd: the edge spans the point's horizontal line (half-open, so that a ray through a
        # vertex counts one of its two edges) and crosses it east of the point
        crossing = (y >= self._lo).bitwise_and_(y < self._hi).bitwise_and_(vx < vy * self._slope)
        # a count modulo 256 keeps its parity: one byte per point instead of eight
        inside = crossing.sum(1, dtype=torch.uint8).bitwise_and_(1).bool()  # (P, N)
        # the nearest point of each edge, at t in [0, 1] along it, then the offset to it in place of
        # the offset to the edge's start. Each in-place step overwrites only what no backward
        # formula reads (the products with constants keep the constants), so autograd goes through
        # them; fewer fresh (P, E, N) buffers (fresh pages) is much of the speed on the CPU
        t = torch.mul(vx, self._fx).addcmul_(vy, self._fy).clamp_(0.0, 1.0)
        rx = vx.addcmul_(t, self._ex, value=-1.0)
        ry = vy.addcmul_(t, self._ey, value=-1.0)
        # squared distances, one root per polygon (the root is monotone)
        dist = torch.mul(rx, rx).addcmul_(ry, ry).amin(1).sqrt()  # (P, N)
        return torch.where(inside, dist, -dist)

    def _horizontal(self, x: Tensor, y: Tensor, terrain: Any) -> Tensor | None:
        """Signed horizontal depth ``(Z, N)`` of points ``x, y (N,)``, or None without zones."""
        if self.needs_terrain and terrain is None:
            raise ZoneError("zones: an 'agl' floor or ceiling needs the terrain height (pass terrain=)")
        parts = self._circle_depth(x, y) + self._polygon_depth(x, y)
        if not parts:
            return None
        return parts[0] if len(parts) == 1 else torch.cat(parts)

    def _limits(self, x: Tensor, y: Tensor, terrain: Any) -> tuple[Tensor, Tensor]:
        """Floor and ceiling above sea level, ``(Z, 1)``, or ``(Z, N)`` over the ground at the
        points ``x, y (N,)`` when a limit is ``agl``."""
        floor, ceiling = self._floor, self._ceiling  # (Z, 1)
        if self.needs_terrain:
            ground = terrain.height(x, y)  # (N,)
            floor = torch.where(self._agl, floor + ground, floor)
            ceiling = torch.where(self._agl, ceiling + ground, ceiling)
        return floor, ceiling

    def _signed(self, x: Tensor, y: Tensor, z: Tensor, terrain: Any) -> Tensor | None:
        """Signed depth ``(Z, N)`` of points ``x, y, z (N,)``, or None without zones."""
        h = self._horizontal(x, y, terrain)
        if h is None or not self._limited:
            return h
        floor, ceiling = self._limits(x, y, terrain)
        return torch.minimum(h, torch.minimum(z - floor, ceiling - z))

    def column_hits(self, x: Tensor, y: Tensor, z_low: Tensor, z_high: Tensor, terrain: Any = None) -> Tensor:
        """``(..., Z)`` bool: the vertical segment from ``(x, y, z_low)`` up to ``(x, y, z_high)``
        (equal shapes ``(...)``, metres) passes through each zone's interior: the point lies
        strictly inside the footprint and the segment overlaps the open interval between floor and
        ceiling. With ``z_low == z_high`` it is :meth:`inside`, zone by zone."""
        x, y, z_low, z_high = (torch.as_tensor(c, device=self.device, dtype=self.dtype)
                               for c in (x, y, z_low, z_high))
        shape = x.shape
        x, y, lo, hi = (c.reshape(-1) for c in (x, y, z_low, z_high))
        h = self._horizontal(x, y, terrain)
        if h is None:
            return torch.zeros(shape + (0,), dtype=torch.bool, device=self.device)
        floor, ceiling = self._limits(x, y, terrain)
        hit = (h > 0) & (hi > floor) & (lo < ceiling)
        return hit.reshape((-1,) + shape).movedim(0, -1)

    def depth(self, points: Tensor, terrain: Any = None) -> Tensor:
        """Signed depth ``(..., Z)`` metres of points ``(..., 3)`` in each zone: the distance to
        the zone's boundary surface when inside (positive), a negative number otherwise."""
        points = torch.as_tensor(points, device=self.device, dtype=self.dtype)
        lead = points.shape[:-1]
        x, y, z = (c.reshape(-1) for c in points.unbind(-1))
        d = self._signed(x, y, z, terrain)
        if d is None:
            return points.new_zeros(lead + (0,))
        return d.reshape(d.shape[:1] + lead).movedim(0, -1)

    def deepest(self, x: Tensor, y: Tensor, z: Tensor, terrain: Any = None) -> Tensor:
        """Largest signed depth over zones of the points ``(x, y, z)`` (equal shapes ``(...)``),
        ``(...)`` metres: ``depth(stack([x, y, z], -1)).amax(-1)`` without the stack and the
        ``(..., Z)`` result; ``-inf`` without zones."""
        x, y, z = (torch.as_tensor(c, device=self.device, dtype=self.dtype) for c in (x, y, z))
        shape = x.shape
        d = self._signed(x.reshape(-1), y.reshape(-1), z.reshape(-1), terrain)
        if d is None:
            return torch.full(shape, -math.inf, device=self.device, dtype=self.dtype)
        return (d[0] if d.shape[0] == 1 else d.amax(0)).reshape(shape)

    def penetration(self, points: Tensor, terrain: Any = None) -> Tensor:
        """Largest penetration depth ``(...)`` metres over zones, 0 outside all of them."""
        points = torch.as_tensor(points, device=self.device, dtype=self.dtype)
        return self.deepest(*points.unbind(-1), terrain=terrain).clamp(min=0.0)

    def inside(self, points: Tensor, terrain: Any = None) -> Tensor:
        """``(...)`` bool: the point lies strictly inside at least one zone."""
        points = torch.as_tensor(points, device=self.device, dtype=self.dtype)
        return self.deepest(*points.unbind(-1), terrain=terrain) > 0
