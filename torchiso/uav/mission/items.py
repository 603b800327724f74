"""The format-neutral mission of a fleet, built and validated once from a plan.

Per UAV: the home (latitude, longitude, ground altitude above sea level), the ordered MAVLink
items ``(command, frame, params[7])`` (take-off, ground speed, waypoints, land), the ground
speed, the flown track and the rally points; for the fleet: the declared zones in latitude and
longitude and the no-fly zones kept as exclusion fences. :func:`build_mission` checks
everything a writer could trip on before any writer runs: the arguments, the geodesy (every
written position comes back through :class:`~torchiso.uav.geo.GeoOrigin` to within
:data:`ROUND_TRIP_TOLERANCE_M`), the ground under take-off, and the footprints a 2-D fence would
forbid. A refusal is one :class:`ExportError` line naming the field and the value.

Items, frames, fences and numbers: docs/MODEL.md, "Mission formats".
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
import torch

from ..geo import GeoOrigin
from ..zones import CircleZone, PolygonZone, Zone, ZoneSet, signed_area_m2

__all__ = ["CMD_CHANGE_SPEED", "CMD_LAND", "CMD_TAKEOFF", "CMD_WAYPOINT", "FIRMWARE", "FRAME_GLOBAL",
           "FRAME_MISSION", "FRAME_RELATIVE", "ROUND_TRIP_TOLERANCE_M", "VEHICLE", "ExportError",
           "GeoZone", "Mission", "MissionItem", "UavMission", "build_mission", "mission_items"]

#: MAV_AUTOPILOT ids for QGC's ``firmwareType``.
FIRMWARE = {"px4": 12, "ardupilot": 3}
#: MAV_TYPE ids for QGC's ``vehicleType``.
VEHICLE = {"fixed_wing": 1, "multirotor": 2}

CMD_WAYPOINT, CMD_LAND, CMD_TAKEOFF, CMD_CHANGE_SPEED = 16, 21, 22, 178
FRAME_GLOBAL, FRAME_MISSION, FRAME_RELATIVE = 0, 2, 3
SPEED_TYPE_GROUND = 1
#: The farthest, metres, a written position may move through latitude/longitude and back.
ROUND_TRIP_TOLERANCE_M = 1.0


class ExportError(ValueError):
    """The plan cannot be exported; the message is one line naming the field and the value."""


class MissionItem(NamedTuple):
    """One MAVLink mission item: ``params[4:7]`` are latitude, longitude (degrees) and altitude
    (metres, in ``frame``); ``None`` is "no value" (keep the current setting)."""

    command: int
    frame: int
    params: tuple[float | None, ...]


@dataclass(frozen=True)
class UavMission:
    """One UAV's mission. ``home``: latitude, longitude (degrees), ground altitude above sea level
    (metres); ``track``: latitude, longitude, altitude above sea level of each path point;
    ``rally``: latitude, longitude, altitude above ``home``."""

    name: str
    home: tuple[float, float, float]
    items: tuple[MissionItem, ...]
    speed_mps: float
    length_m: float
    duration_s: float
    track: tuple[tuple[float, float, float], ...]
    rally: tuple[tuple[float, float, float], ...]


@dataclass(frozen=True)
class GeoZone:
    """A declared zone in latitude/longitude: ``center`` of a circle, or ``rings`` of a polygon
    (``(lat, lon)`` vertices as declared, not closed) with each ring's orientation on the local
    map (``ccw``). Its kind, name, radius and vertical limits are those of ``zone``."""

    zone: Zone
    center: tuple[float, float] | None
    rings: tuple[tuple[tuple[float, float], ...], ...]
    ccw: tuple[bool, ...]


@dataclass(frozen=True)
class Mission:
    """The fleet's mission: one :class:`UavMission` per UAV, every declared zone, and the no-fly
    zones written as exclusion fences (``fence``; empty when fences are not written)."""

    uavs: tuple[UavMission, ...]
    zones: tuple[GeoZone, ...]
    fence: tuple[GeoZone, ...]
    firmware: str
    vehicle: str
    ground_station: str


def _paths_array(paths: Any) -> np.ndarray:
    if isinstance(paths, torch.Tensor):
        paths = paths.detach().to("cpu", torch.float64).numpy()
    a = np.asarray(paths, dtype=np.float64)
    if a.ndim != 3 or a.shape[-1] != 3 or a.shape[1] < 3:
        raise ExportError(f"paths: must have shape (U, P >= 3, 3) (start, waypoints, target), got {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        u, p, k = np.argwhere(bad)[0]
        raise ExportError(f"paths: non-finite value {float(a[u, p, k])!r} at uav {u} point {p} axis {k}")
    return a


def _geodetic(origin: GeoOrigin, x_m: Any, y_m: Any, what: str) -> tuple[np.ndarray, np.ndarray]:
    """``(lat_deg, lon_deg)`` of local points, refused when one would not come back to within
    :data:`ROUND_TRIP_TOLERANCE_M` (``what`` names them in the message, followed by the point's
    index when there are several)."""
    x, y = np.broadcast_arrays(np.asarray(x_m, dtype=np.float64), np.asarray(y_m, dtype=np.float64))
    # no far-point warning: the planning space warns about the flat map, and a point too far to
    # come back is refused below
    lat, lon, _ = origin.to_geodetic(x, y, 0.0, warn_beyond_m=None)
    x2, y2, _ = origin.to_local(lat, lon, warn_beyond_m=None)
    moved = np.hypot(x2 - x, y2 - y)
    bad = ~(moved <= ROUND_TRIP_TOLERANCE_M)
    if bad.any():
        k = tuple(int(v) for v in np.argwhere(bad)[0])
        at = f"[{', '.join(map(str, k))}]" if k else ""
        raise ExportError(
            f"{what}{at}: ({float(x[k]):.1f}, {float(y[k]):.1f}) m would move {float(moved[k]):.1f} m "
            f"through latitude/longitude and back (more than {ROUND_TRIP_TOLERANCE_M:g} m), "
            f"{math.hypot(float(x[k]), float(y[k])) / 1000:.0f} km from the origin; nothing was written")
    return lat, lon


def _ground(terrain: Any, xy: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    if terrain is None:
        return fallback
    h = terrain.height(torch.as_tensor(xy[:, 0]), torch.as_tensor(xy[:, 1]))
    return torch.as_tensor(h).detach().to("cpu", torch.float64).numpy()


def mission_items(
    lat_deg: np.ndarray,
    lon_deg: np.ndarray,
    alt_m: np.ndarray,
    land_alt_m: float,
    speed_mps: float,
    frame: int,
) -> list[MissionItem]:
    """The items of one UAV's mission (docs/MODEL.md, "Mission formats"); ``lat/lon/alt`` of the
    path points ``(P,)`` in the mission's altitude frame."""

    def at(command: int, k: int, alt: float) -> MissionItem:
        return MissionItem(command, frame, (0.0, 0.0, 0.0, None, float(lat_deg[k]), float(lon_deg[k]),
                                            float(alt)))

    # take-off climbs to the higher of the start and the first waypoint (a first waypoint in a
    # valley below the launch site is reached after it, descending)
    items = [at(CMD_TAKEOFF, 0, max(alt_m[0], alt_m[1])),
             MissionItem(CMD_CHANGE_SPEED, FRAME_MISSION,
                         (float(SPEED_TYPE_GROUND), float(speed_mps), -1.0, 0.0, 0.0, 0.0, 0.0))]
    items += [at(CMD_WAYPOINT, k, alt_m[k]) for k in range(1, len(lat_deg))]
    items.append(at(CMD_LAND, len(lat_deg) - 1, land_alt_m))
    return items


def _fence_breaches(path: np.ndarray, zones: Sequence[Zone], step_m: float = 10.0) -> str | None:
    """Name of the first no-fly zone whose 2-D footprint the path crosses, if any."""
    fenced = [z for z in zones if z.kind == "no_fly"]
    if not fenced:
        return None
    seg = np.diff(path[:, :2], axis=0)
    n = np.maximum(np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step_m), 1).astype(int)
    pts = np.concatenate(
        [path[i, :2] + np.linspace(0.0, 1.0, k, endpoint=False)[:, None] * seg[i] for i, k in enumerate(n)]
        + [path[-1:, :2]]
    )
    # the footprint only: a 2-D fence ignores floor and ceiling
    flat = [
        CircleZone(z.center_m, z.radius_m, name=z.name)
        if isinstance(z, CircleZone)
        else PolygonZone(z.rings_m[:1], name=z.name)
        for z in fenced
    ]
    zs = ZoneSet(flat, dtype=torch.float64)
    depth = zs.horizontal_depth(torch.as_tensor(pts))
    hit = (depth > 0).any(0)
    order = list(zs.circles) + list(zs.polygons)
    for k in range(hit.numel()):
        if hit[k]:
            return order[k].name or f"zone {k}"
    return None


def _points(lat: np.ndarray, lon: np.ndarray) -> tuple[tuple[float, float], ...]:
    return tuple((float(p), float(q)) for p, q in zip(lat, lon, strict=True))


def _geo_zone(z: Zone, origin: GeoOrigin, known: GeoZone | None) -> GeoZone:
    """``z`` in latitude/longitude; the parts ``known`` already holds (a fence's centre or outer
    ring, converted first) are taken from it."""
    if isinstance(z, CircleZone):
        if known is not None:
            return known
        lat, lon = _geodetic(origin, z.center_m[0], z.center_m[1], f"zones: {z.kind} {z.name!r} centre")
        return GeoZone(z, (float(lat), float(lon)), (), ())
    rings, ccw = [], []
    for k, ring in enumerate(z.rings_m):
        if k == 0 and known is not None:
            rings.append(known.rings[0])
        else:
            a = np.asarray(ring, dtype=np.float64)
            rings.append(_points(*_geodetic(origin, a[:, 0], a[:, 1],
                                            f"zones: {z.kind} {z.name!r} ring {k} vertices")))
        ccw.append(signed_area_m2(ring) > 0)
    return GeoZone(z, None, tuple(rings), tuple(ccw))


def _fence_zone(z: Zone, origin: GeoOrigin) -> GeoZone:
    """A no-fly zone's fence: the centre of a circle, the outer ring of a polygon (its holes
    cannot be fenced)."""
    if isinstance(z, CircleZone):
        lat, lon = _geodetic(origin, z.center_m[0], z.center_m[1], f"zones: no-fly {z.name!r} centre")
        return GeoZone(z, (float(lat), float(lon)), (), ())
    a = np.asarray(z.outer_m, dtype=np.float64)
    lat, lon = _geodetic(origin, a[:, 0], a[:, 1], f"zones: no-fly {z.name!r} vertices")
    return GeoZone(z, None, (_points(lat, lon),), (signed_area_m2(z.outer_m) > 0,))


_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def _speeds(lengths: np.ndarray, speeds_mps: Sequence[float] | None,
            arrival_time_s: float | None) -> np.ndarray:
    n_uav = lengths.shape[0]
    if (speeds_mps is None) == (arrival_time_s is None):
        raise ExportError("speeds_mps / arrival_time_s: give exactly one")
    if arrival_time_s is not None:
        if not (
            isinstance(arrival_time_s, (int, float)) and math.isfinite(arrival_time_s) and arrival_time_s > 0
        ):
            raise ExportError(f"arrival_time_s: must be > 0, got {arrival_time_s!r}")
        return lengths / float(arrival_time_s)
    speeds = np.asarray(speeds_mps, dtype=np.float64).reshape(-1)
    if speeds.shape != (n_uav,):
        raise ExportError(f"speeds_mps: need one per UAV ({n_uav}), got {speeds.shape[0]}")
    if not np.all(np.isfinite(speeds) & (speeds > 0)):
        raise ExportError(f"speeds_mps: must be finite and > 0, got {speeds.tolist()!r}")
    return speeds


def _names(names: Sequence[str] | None, n_uav: int) -> list[str]:
    names = [f"uav{u}" for u in range(n_uav)] if names is None else list(names)
    if len(names) != n_uav:
        raise ExportError(f"names: need one per UAV ({n_uav}), got {len(names)}")
    for nm in names:
        # "fleet" is the stem of the fleet's own files
        if not isinstance(nm, str) or not _NAME.match(nm) or nm == "fleet":
            raise ExportError(f"names: {nm!r} is not a plain file stem (letters, digits, _ . -; not 'fleet')")
    if len(set(names)) != n_uav:
        raise ExportError(f"names: must be unique, got {names!r}")
    return names


def build_mission(
    paths: Any,
    *,
    origin: GeoOrigin | None,
    speeds_mps: Sequence[float] | None = None,
    arrival_time_s: float | None = None,
    zones: Sequence[Zone] | None = None,
    frame: Literal["amsl", "relative"] = "amsl",
    names: Sequence[str] | None = None,
    firmware: Literal["px4", "ardupilot"] = "px4",
    vehicle: Literal["multirotor", "fixed_wing"] = "multirotor",
    terrain: Any = None,
    rally_m: Any = None,
    fence: bool = True,
    ground_station: str = "torchiso",
) -> Mission:
    """The validated :class:`Mission` of ``paths`` (arguments as
    :func:`~torchiso.uav.mission.export.export_mission`); raises :class:`ExportError`. Warns when
    the given speeds do not bring the fleet to its targets together."""
    if origin is None:
        raise ExportError(
            "origin: required, the paths are in a local frame; give a GeoOrigin (lat_deg, lon_deg)"
        )
    if not isinstance(origin, GeoOrigin):
        raise ExportError(f"origin: must be a GeoOrigin, got {type(origin).__name__}")
    p = _paths_array(paths)
    n_uav = p.shape[0]
    if frame not in ("amsl", "relative"):
        raise ExportError(f"frame: must be 'amsl' or 'relative', got {frame!r}")
    if firmware not in FIRMWARE:
        raise ExportError(f"firmware: must be one of {', '.join(FIRMWARE)}, got {firmware!r}")
    if vehicle not in VEHICLE:
        raise ExportError(f"vehicle: must be one of {', '.join(VEHICLE)}, got {vehicle!r}")
    lengths = np.linalg.norm(np.diff(p, axis=1), axis=-1).sum(-1)  # (U,)
    speeds = _speeds(lengths, speeds_mps, arrival_time_s)
    names = _names(names, n_uav)
    zones = tuple(zones or ())
    rally = None
    if rally_m is not None:
        rally = np.asarray(rally_m, dtype=np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(rally)):
            raise ExportError("rally_m: must be finite")

    home_ground = _ground(terrain, p[:, 0, :2], p[:, 0, 2])
    land_ground = _ground(terrain, p[:, -1, :2], p[:, -1, 2])
    lat, lon = _geodetic(origin, p[..., 0], p[..., 1], "paths")
    fenced = [_fence_zone(z, origin) if fence and z.kind == "no_fly" else None for z in zones]

    uavs = []
    for u in range(n_uav):
        if fence:
            breach = _fence_breaches(p[u], zones)
            if breach is not None:
                raise ExportError(
                    f"zones: UAV {names[u]} crosses the footprint of no-fly {breach!r}, which a 2-D fence"
                    " forbids at every altitude; drop the zone from the fence or pass fence=False"
                )
        if max(p[u, 0, 2], p[u, 1, 2]) <= home_ground[u]:
            raise ExportError(
                f"paths: UAV {names[u]} take-off altitude z={max(p[u, 0, 2], p[u, 1, 2]):.2f} m is not "
                f"above its start ground {home_ground[u]:.2f} m"
            )
        ref = home_ground[u] if frame == "relative" else 0.0
        mav_frame = FRAME_RELATIVE if frame == "relative" else FRAME_GLOBAL
        alt = p[u, :, 2] - ref
        items = mission_items(lat[u], lon[u], alt, float(land_ground[u] - ref), float(speeds[u]), mav_frame)
        points: tuple[tuple[float, float, float], ...] = ()
        if rally is not None:
            rlat, rlon = _geodetic(origin, rally[:, 0], rally[:, 1], "rally_m")
            # MAVLink rally altitudes are relative to home
            points = tuple((float(a), float(b), float(c - home_ground[u]))
                           for a, b, c in zip(rlat, rlon, rally[:, 2], strict=True))
        uavs.append(UavMission(
            name=names[u],
            home=(float(lat[u, 0]), float(lon[u, 0]), float(home_ground[u])),
            items=tuple(items),
            speed_mps=float(speeds[u]),
            length_m=float(lengths[u]),
            duration_s=float(lengths[u] / speeds[u]),
            track=tuple((float(lat[u, k]), float(lon[u, k]), float(p[u, k, 2])) for k in range(p.shape[1])),
            rally=points,
        ))
    geo_zones = tuple(_geo_zone(z, origin, known) for z, known in zip(zones, fenced, strict=True))

    durations = lengths / speeds
    if n_uav > 1 and float(durations.max() - durations.min()) > 1e-3 * float(durations.max()):
        warnings.warn(
            f"speeds_mps: arrival times differ ({durations.min():.1f} s to {durations.max():.1f} s); "
            "the fleet does not arrive together",
            UserWarning,
            stacklevel=3,
        )
    return Mission(uavs=tuple(uavs), zones=geo_zones, fence=tuple(f for f in fenced if f is not None),
                   firmware=firmware,
                   vehicle=vehicle, ground_station=ground_station)
