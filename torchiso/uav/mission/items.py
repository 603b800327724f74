"""The format-neutral mission of a fleet, built and validated once from a plan.

Per UAV: the home (latitude, longitude, ground altitude above sea level), the ordered MAVLink
items ``(command, frame, params[7])`` (take-off, ground speeds, waypoints, landing), the ground
speed of every leg, the flown track and the rally points; for the fleet: the declared zones in latitude and
longitude and the no-fly zones kept as exclusion fences. :func:`build_mission` checks
everything a writer could trip on before any writer runs: the arguments, the geodesy (every
written position comes back through :class:`~torchiso.uav.geo.GeoOrigin` to within
:data:`ROUND_TRIP_TOLERANCE_M`), the ground under take-off, and the footprints a 2-D fence would
forbid. A refusal is one :class:`ExportError` line naming the field and the value.

The items fly as planned (:mod:`.legs`): each leg's horizontal ground speed, an acceptance
radius per turn, a take-off and landing within the vehicle's envelope. Items, frames, fences and
numbers: docs/MODEL.md, "Mission formats" and its "Flying as planned".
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
from ..vehicle import Envelope
from ..zones import CircleZone, PolygonZone, Zone, ZoneSet, signed_area_m2
from .legs import (
    CLIMB_OUT_HEIGHT_M,
    CMD_CHANGE_SPEED,
    CMD_LAND,
    CMD_LAND_START,
    CMD_LOITER_TO_ALT,
    CMD_TAKEOFF,
    CMD_WAYPOINT,
    FRAME_MISSION,
    SPEED_TYPE_AIRSPEED,
    SPEED_TYPE_GROUND,
    acceptance_radii,
    airspeeds,
    approach,
    climb_angle_rad,
    legs,
    loiter_radius_m,
    run_airspeeds,
    speed_runs,
)

__all__ = ["CMD_CHANGE_SPEED", "CMD_LAND", "CMD_LAND_START", "CMD_LOITER_TO_ALT", "CMD_TAKEOFF",
           "CMD_WAYPOINT", "FIRMWARE", "FRAME_GLOBAL", "FRAME_MISSION", "FRAME_RELATIVE",
           "ROUND_TRIP_TOLERANCE_M", "VEHICLE", "ExportError", "GeoZone", "Mission", "MissionItem",
           "UavMission", "build_mission", "mission_items"]

#: MAV_AUTOPILOT ids for QGC's ``firmwareType``.
FIRMWARE = {"px4": 12, "ardupilot": 3}
#: MAV_TYPE ids for QGC's ``vehicleType``.
VEHICLE = {"fixed_wing": 1, "multirotor": 2}

FRAME_GLOBAL, FRAME_RELATIVE = 0, 3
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
    ``rally``: latitude, longitude, altitude above ``home``. ``leg_speeds_mps``: the horizontal
    ground speed commanded on each leg; ``duration_s`` the time they fly the path in (each leg's
    horizontal length over its speed); ``speed_mps`` the mean speed along the track,
    ``length_m / duration_s``."""

    name: str
    home: tuple[float, float, float]
    items: tuple[MissionItem, ...]
    speed_mps: float
    length_m: float
    duration_s: float
    track: tuple[tuple[float, float, float], ...]
    rally: tuple[tuple[float, float, float], ...]
    leg_speeds_mps: tuple[float, ...] = ()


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
    speed_mps: float | Sequence[float],
    frame: int,
    *,
    acceptance_m: Sequence[float] | None = None,
    takeoff: tuple[float, float, float, float] | None = None,
    landing: tuple[float, float, float, float] | None = None,
    climb_loiter: tuple[float, float, float, float] | None = None,
    airspeed_mps: Sequence[float] | None = None,
) -> list[MissionItem]:
    """The items of one UAV's mission (docs/MODEL.md, "Mission formats"); ``lat/lon/alt`` of the
    path points ``(P,)`` in the mission's altitude frame. ``speed_mps``: the ground speed of every
    leg ``(P - 1,)`` (or one for all): a speed item where it differs from the one in force;
    ``acceptance_m``: the radius of the waypoints at points ``1 .. P - 1`` (default 0, the
    autopilot's); ``takeoff``: a fixed-wing's climb-out end on the first leg ``(lat, lon, alt,
    pitch_deg)`` (default a vertical take-off above the start); ``landing``: a fixed-wing's
    loiter ``(lat, lon, alt, radius_m)`` before landing at the target (default a vertical
    landing); ``climb_loiter``: a fixed-wing's loiter ``(lat, lon, alt, radius_m)`` over its
    start, climbing to it after the take-off, when a straight climb-out cannot meet its first leg;
    ``airspeed_mps``: a fixed-wing's airspeed per leg ``(P - 1,)``, commanded by an airspeed item
    after each ground speed item."""
    n_legs = len(lat_deg) - 1
    speeds = np.broadcast_to(np.asarray(speed_mps, dtype=np.float64), (n_legs,))
    radii = np.zeros(n_legs) if acceptance_m is None else np.asarray(acceptance_m, dtype=np.float64)

    def at(command: int, lat: float, lon: float, alt: float, p1: float = 0.0, p2: float = 0.0,
           p4: float | None = None) -> MissionItem:
        return MissionItem(command, frame,
                           (float(p1), float(p2), 0.0, p4, float(lat), float(lon), float(alt)))

    def speed(v: float, kind: int = SPEED_TYPE_GROUND) -> MissionItem:
        return MissionItem(CMD_CHANGE_SPEED, FRAME_MISSION, (float(kind), float(v), -1.0, 0.0, 0.0, 0.0,
                                                             0.0))

    # take-off climbs to the higher of the start and the first waypoint (a first waypoint in a
    # valley below the launch site is reached after it, descending)
    top = max(alt_m[0], alt_m[1])
    if takeoff is None:
        items = [at(CMD_TAKEOFF, lat_deg[0], lon_deg[0], top)]
    else:
        items = [at(CMD_TAKEOFF, takeoff[0], takeoff[1], takeoff[2], p1=takeoff[3])]
    if climb_loiter is not None:
        # heading required (param1), exit on the tangent towards the first waypoint (param4)
        items.append(MissionItem(CMD_LOITER_TO_ALT, frame, (1.0, float(climb_loiter[3]), 0.0, 1.0,
                                                           float(climb_loiter[0]), float(climb_loiter[1]),
                                                           float(climb_loiter[2]))))
    for k in range(n_legs):
        # a DO item runs when the waypoint before it is reached: leg k's speed follows point k
        if k == 0 or speeds[k] != speeds[k - 1]:
            items.append(speed(speeds[k]))
            if airspeed_mps is not None:
                items.append(speed(airspeed_mps[k], SPEED_TYPE_AIRSPEED))
        items.append(at(CMD_WAYPOINT, lat_deg[k + 1], lon_deg[k + 1], alt_m[k + 1], p2=radii[k]))
    if landing is not None:
        items.append(at(CMD_LAND_START, lat_deg[-1], lon_deg[-1], 0.0))
        items.append(MissionItem(CMD_LOITER_TO_ALT, frame, (1.0, float(landing[3]), 0.0, 1.0,
                                                           float(landing[0]), float(landing[1]),
                                                           float(landing[2]))))
    items.append(at(CMD_LAND, lat_deg[-1], lon_deg[-1], land_alt_m))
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


def _leg_speeds(p: np.ndarray, leg_speeds_mps: Any, speeds_mps: Sequence[float] | None,
                arrival_time_s: float | None) -> np.ndarray:
    """The planned horizontal ground speed of every leg ``(U, S)``: given, or from one 3-D speed
    per UAV (given, or its path length over ``arrival_time_s``) whose horizontal part it is."""
    n_uav, n_legs = p.shape[0], p.shape[1] - 1
    if sum(x is not None for x in (leg_speeds_mps, speeds_mps, arrival_time_s)) != 1:
        raise ExportError("leg_speeds_mps / speeds_mps / arrival_time_s: give exactly one")
    d = np.diff(p, axis=1)
    length = np.linalg.norm(d, axis=-1)  # (U, S)
    if leg_speeds_mps is not None:
        if isinstance(leg_speeds_mps, torch.Tensor):
            leg_speeds_mps = leg_speeds_mps.detach().to("cpu", torch.float64).numpy()
        g = np.asarray(leg_speeds_mps, dtype=np.float64)
        if g.shape != (n_uav, n_legs):
            raise ExportError(f"leg_speeds_mps: must have shape (U, S) = ({n_uav}, {n_legs}), got {g.shape}")
        bad = ~(np.isfinite(g) & (g > 0))
        if bad.any():
            u, k = np.argwhere(bad)[0]
            raise ExportError(f"leg_speeds_mps: must be finite and > 0, got {float(g[u, k])!r} at uav {u} "
                              f"leg {k}")
        return g
    if arrival_time_s is not None:
        if not (
            isinstance(arrival_time_s, (int, float)) and math.isfinite(arrival_time_s) and arrival_time_s > 0
        ):
            raise ExportError(f"arrival_time_s: must be > 0, got {arrival_time_s!r}")
        speeds = length.sum(-1) / float(arrival_time_s)
    else:
        speeds = np.asarray(speeds_mps, dtype=np.float64).reshape(-1)
        if speeds.shape != (n_uav,):
            raise ExportError(f"speeds_mps: need one per UAV ({n_uav}), got {speeds.shape[0]}")
        if not np.all(np.isfinite(speeds) & (speeds > 0)):
            raise ExportError(f"speeds_mps: must be finite and > 0, got {speeds.tolist()!r}")
    horizontal = np.hypot(d[..., 0], d[..., 1])
    # a vertical leg has no horizontal speed: keep the 3-D one in force there
    part = np.where(length > 0, horizontal / np.where(length > 0, length, 1.0), 1.0)
    return speeds[:, None] * np.where(horizontal > 0, part, 1.0)


def _vehicles(vehicles: Sequence[Envelope | None] | None, n_uav: int,
              vehicle: str) -> list[Envelope | None]:
    envs = [None] * n_uav if vehicles is None else list(vehicles)
    if len(envs) != n_uav:
        raise ExportError(f"vehicles: need one per UAV ({n_uav}), got {len(envs)}")
    for u, env in enumerate(envs):
        if env is not None and not isinstance(env, Envelope):
            raise ExportError(f"vehicles[{u}]: must be an Envelope or None, got {type(env).__name__}")
        if env is not None and env.kind != vehicle:
            raise ExportError(f"vehicles[{u}]: a {env.kind} envelope in a {vehicle} mission")
    return envs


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
    leg_speeds_mps: Any = None,
    speeds_mps: Sequence[float] | None = None,
    arrival_time_s: float | None = None,
    zones: Sequence[Zone] | None = None,
    frame: Literal["amsl", "relative"] = "amsl",
    names: Sequence[str] | None = None,
    firmware: Literal["px4", "ardupilot"] = "px4",
    vehicle: Literal["multirotor", "fixed_wing"] = "multirotor",
    vehicles: Sequence[Envelope | None] | None = None,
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
    planned = _leg_speeds(p, leg_speeds_mps, speeds_mps, arrival_time_s)  # (U, S)
    envs = _vehicles(vehicles, n_uav, vehicle)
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
    durations = np.empty(n_uav)
    for u in range(n_uav):
        if fence:
            breach = _fence_breaches(p[u], zones)
            if breach is not None:
                raise ExportError(
                    f"zones: UAV {names[u]} crosses the footprint of no-fly {breach!r}, which a 2-D fence"
                    " forbids at every altitude; drop the zone from the fence or pass fence=False"
                )
        top = max(p[u, 0, 2], p[u, 1, 2])
        if top <= home_ground[u]:
            raise ExportError(
                f"paths: UAV {names[u]} take-off altitude z={top:.2f} m is not "
                f"above its start ground {home_ground[u]:.2f} m"
            )
        ref = home_ground[u] if frame == "relative" else 0.0
        mav_frame = FRAME_RELATIVE if frame == "relative" else FRAME_GLOBAL
        h, slope, direction = legs(p[u])
        commanded = speed_runs(h, planned[u])
        env = envs[u]
        air = airspeeds(h, slope, direction, commanded, env.wind_mps if env is not None else (0.0, 0.0))
        radii = acceptance_radii(h, direction, air, vehicle, env)
        takeoff = landing = climb_loiter = None
        if vehicle == "fixed_wing":
            takeoff, landing, climb_loiter = _fixed_wing_ends(
                origin, p[u], h, direction, air, env, float(home_ground[u]), float(land_ground[u]), ref,
                names[u])
        alt = p[u, :, 2] - ref
        items = mission_items(lat[u], lon[u], alt, float(land_ground[u] - ref), commanded, mav_frame,
                              acceptance_m=radii, takeoff=takeoff, landing=landing,
                              climb_loiter=climb_loiter,
                              airspeed_mps=run_airspeeds(h, commanded, air) if vehicle == "fixed_wing"
                              else None)
        points: tuple[tuple[float, float, float], ...] = ()
        if rally is not None:
            rlat, rlon = _geodetic(origin, rally[:, 0], rally[:, 1], "rally_m")
            # MAVLink rally altitudes are relative to home
            points = tuple((float(a), float(b), float(c - home_ground[u]))
                           for a, b, c in zip(rlat, rlon, rally[:, 2], strict=True))
        durations[u] = float((h / commanded).sum())
        uavs.append(UavMission(
            name=names[u],
            home=(float(lat[u, 0]), float(lon[u, 0]), float(home_ground[u])),
            items=tuple(items),
            speed_mps=float(lengths[u] / durations[u]),
            length_m=float(lengths[u]),
            duration_s=float(durations[u]),
            track=tuple((float(lat[u, k]), float(lon[u, k]), float(p[u, k, 2])) for k in range(p.shape[1])),
            rally=points,
            leg_speeds_mps=tuple(float(v) for v in commanded),
        ))
    geo_zones = tuple(_geo_zone(z, origin, known) for z, known in zip(zones, fenced, strict=True))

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


def _fixed_wing_ends(origin: GeoOrigin, path: np.ndarray, h_m: np.ndarray, direction: np.ndarray,
                     airspeed_mps: np.ndarray, env: Envelope | None, home_ground_m: float,
                     land_ground_m: float, ref_m: float, name: str
                     ) -> tuple[tuple[float, float, float, float], tuple[float, float, float, float] | None,
                                tuple[float, float, float, float] | None]:
    """A fixed-wing's take-off ``(lat, lon, alt, pitch_deg)``: the climb-out's end on the first
    leg, or, where a straight climb-out cannot meet that leg (it climbs nearly as steeply), a
    climb-out of :data:`~.legs.CLIMB_OUT_HEIGHT_M` along it and a climbing loiter over the start
    ``(lat, lon, alt, radius_m)``; and its landing loiter ``(lat, lon, alt, radius_m)`` beyond the
    target (None for a target on the ground: the last leg is then the approach)."""
    # the climb-out joins the first leg where the leg's altitude is reached at the climb-out angle
    angle = climb_angle_rad(env, airspeed_mps)
    start_m = float(path[0, 2] - home_ground_m)  # the start's height above its launch site
    slope = (path[1, 2] - path[0, 2]) / max(float(h_m[0]), 1e-9)
    gain = math.tan(angle) - slope
    run = start_m / gain if gain > 0 else math.inf
    climb_loiter = None
    if run <= h_m[0]:
        end = path[0, :2] + direction[0] * run
        lat, lon = _geodetic(origin, end[0], end[1], f"paths: UAV {name} climb-out end")
        takeoff = (float(lat), float(lon), float(path[0, 2] + slope * run - ref_m), math.degrees(angle))
    else:
        height = min(CLIMB_OUT_HEIGHT_M, start_m)
        end = path[0, :2] + direction[0] * (height / math.tan(angle))
        lat, lon = _geodetic(origin, end[0], end[1], f"paths: UAV {name} climb-out end")
        takeoff = (float(lat), float(lon), home_ground_m + height - ref_m, math.degrees(angle))
        radius = loiter_radius_m(env, airspeed_mps)
        slat, slon = _geodetic(origin, path[0, 0], path[0, 1], f"paths: UAV {name} climb loiter")
        climb_loiter = (float(slat), float(slon), float(path[0, 2] - ref_m), radius)
    ap = approach(env, airspeed_mps, float(path[-1, 2] - land_ground_m))
    if ap.height_m <= 0:
        return takeoff, None, climb_loiter
    centre = path[-1, :2] + direction[-1] * ap.beyond_m
    clat, clon = _geodetic(origin, centre[0], centre[1], f"paths: UAV {name} landing loiter")
    return takeoff, (float(clat), float(clon), land_ground_m + ap.height_m - ref_m, ap.radius_m), climb_loiter
