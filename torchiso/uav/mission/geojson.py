"""The fleet overview in GeoJSON (RFC 7946), one ``fleet.geojson`` per fleet.

Per UAV a ``LineString`` of its track (longitude, latitude, altitude above sea level) with its
length, ground speed and duration, and its start and target as ``Point``\\ s; then every declared
zone: a circle as a ``Point`` with a ``radius`` property, a polygon with its outer ring
counter-clockwise and its holes clockwise, closed, as RFC 7946 asks; kind, name and vertical
limits as properties (what :func:`~torchiso.uav.zones.zones_from_geojson` reads back). A writer:
text from a validated :class:`~torchiso.uav.mission.items.Mission`, no checks. docs/MODEL.md,
"Mission formats".
"""

from __future__ import annotations

from typing import Any

from .items import GeoZone, Mission
from .json_text import dump_json

__all__ = ["write"]


def _ring(points: tuple[tuple[float, float], ...], ccw: bool, want_ccw: bool) -> list[list[float]]:
    """``(lat, lon)`` vertices as RFC 7946 positions ``[lon, lat]``, turned to ``want_ccw`` and
    closed."""
    if ccw != want_ccw:
        points = points[::-1]
    pts = [[lon, lat] for lat, lon in points]
    return pts + [pts[0]]


def _zone_feature(g: GeoZone) -> dict[str, Any]:
    z = g.zone
    props: dict[str, Any] = {"kind": z.kind, "name": z.name, "altitude_ref": z.altitude_ref}
    if z.floor_m is not None:
        props["floor_m"] = z.floor_m
    if z.ceiling_m is not None:
        props["ceiling_m"] = z.ceiling_m
    if g.center is not None:
        props["radius"] = z.radius_m
        geom = {"type": "Point", "coordinates": [g.center[1], g.center[0]]}
    else:
        # RFC 7946: outer ring counter-clockwise, holes clockwise
        rings = [_ring(r, ccw, want_ccw=(k == 0))
                 for k, (r, ccw) in enumerate(zip(g.rings, g.ccw, strict=True))]
        geom = {"type": "Polygon", "coordinates": rings}
    return {"type": "Feature", "geometry": geom, "properties": props}


def write(mission: Mission) -> str:
    """The ``fleet.geojson`` text of ``mission``."""
    features: list[dict[str, Any]] = []
    for uav in mission.uavs:
        coords = [[lon, lat, alt] for lat, lon, alt in uav.track]
        common = {"uav": uav.name}
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": coords},
                "properties": {
                    **common,
                    "role": "path",
                    "altitude": "amsl",
                    "length_m": uav.length_m,
                    "speed_mps": uav.speed_mps,
                    "duration_s": uav.duration_s,
                },
            }
        )
        for role, k in (("start", 0), ("target", -1)):
            features.append(
                {
                    "type": "Feature",
                    "geometry": {"type": "Point", "coordinates": coords[k]},
                    "properties": {**common, "role": role},
                }
            )
    features += [_zone_feature(g) for g in mission.zones]
    return dump_json({"type": "FeatureCollection", "features": features})
