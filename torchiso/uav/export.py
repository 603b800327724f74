"""Mission export: per-UAV QGroundControl ``.plan`` and ``QGC WPL 110`` files, a fleet GeoJSON.

Implements the file formats as QGroundControl, MAVSDK and pymavlink read them (QGC's plan
format: ``fileType`` ``"Plan"``, ``version`` 1, mission ``version`` 2 with ``SimpleItem``\\ s of
exactly seven params, geofence ``version`` 2, rally points ``version`` 2; Mission Planner's
``QGC WPL 110``: one line per item, twelve TAB-separated fields, line 0 the home position) and
GeoJSON (RFC 7946) for the fleet overview.

Mission of UAV ``u`` flying ``paths[u] = (S, W_1, ..., W_n, E)`` (local metres, ``z`` above sea
level, see :mod:`torchiso.uav.geo`):

1. ``NAV_TAKEOFF`` (22) at ``S``'s latitude/longitude, climbing to the higher of ``S``'s and
   ``W_1``'s altitudes: the vehicle climbs vertically and then flies straight to ``W_1``, at or
   above the planned first segment (``S`` may be on the ground, as in the paper, or the point
   above the launch site a scenario over elevation data starts from);
2. ``DO_CHANGE_SPEED`` (178): params ``[1, v_u, -1, 0, 0, 0, 0]``: **ground speed** (speed type
   1) ``v_u`` m/s, throttle unchanged. Ground speed because the fleet's common arrival time is
   a timing over the ground track; an airspeed would let wind break it (fixed-wing autopilots
   that only honour airspeed keep their own setting);
3. ``NAV_WAYPOINT`` (16) at ``W_1 ... W_n`` and ``E`` (hold 0, acceptance radius 0 = the
   autopilot's default, yaw unchanged);
4. ``NAV_LAND`` (21) at ``E``'s latitude/longitude, altitude the ground there.

Altitudes. ``frame="amsl"`` (default): ``MAV_FRAME_GLOBAL`` (0), altitudes above sea level,
the DEM's datum; independent of where the vehicle arms. ``frame="relative"``:
``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (3), each UAV's altitudes minus its own home altitude (the
ground at its start), so each UAV needs its own file (it gets one anyway); ``LAND`` is then the
target's ground minus the start's ground, not 0. Ground heights come from ``terrain`` (anything
with ``height(x_m, y_m)``, e.g. a :class:`~torchiso.uav.ground.RasterSurface`); without it the
path's end points are taken to be on the ground. ``plannedHomePosition`` and the WPL home line
are always above sea level (QGC and Mission Planner store home that way).

Geofence. No-fly zones become exclusion fences (circles: centre and radius; polygons: the
outer ring, clockwise, not closed; holes cannot be expressed and are dropped, which is
conservative). Fences are 2-D: a zone's floor and ceiling are lost, so a path that legally
passes over or under a zone would breach its fence; :func:`export_mission` refuses that with a
one-line error (drop the zone or pass ``fence=False``). Rally points (``rally_m``, local
metres, ``z`` above sea level) are written relative to each UAV's home, as MAVLink rally points
are.

Numbers. JSON is written with ``allow_nan=False``; a "no value" param is ``null`` (QGC reads it
as NaN, "keep current", e.g. yaw). The WPL format has no null: 0 is written there (ArduPilot,
which reads WPL, ignores yaw on waypoints). Latitudes/longitudes keep full float precision in
JSON and 9 decimals in WPL (1e-9 degree, 0.1 mm). Every position written (path points, fence
circles and vertices, rally points, the zones of the GeoJSON) is converted back to the local
frame first, and an export where one would move by more than :data:`ROUND_TRIP_TOLERANCE_M`
(1 m) is refused with a one-line error naming the point: the flat map plane of
:mod:`torchiso.uav.geo` no longer inverts that far (about 1600 km) from the origin. Files are
written atomically: everything goes to a temporary directory first; a new target directory is
renamed into place as a whole, an existing one receives each finished file by an atomic rename,
and a refused export writes nothing.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from .feasibility import check_plan
from .geo import GeoOrigin
from .zones import CircleZone, PolygonZone, Zone, ZoneSet, signed_area_m2

__all__ = ["ExportError", "check_export_dir", "export_mission", "export_plan", "mission_items", "FIRMWARE",
           "ROUND_TRIP_TOLERANCE_M", "VEHICLE"]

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


def _item(command: int, frame: int, params: Sequence[float | None], seq: int) -> dict[str, Any]:
    return {
        "type": "SimpleItem",
        "autoContinue": True,
        "command": command,
        "doJumpId": seq,
        "frame": frame,
        "params": [
            None if p is None or (isinstance(p, float) and math.isnan(p)) else float(p) for p in params
        ],
    }


def mission_items(
    lat_deg: np.ndarray,
    lon_deg: np.ndarray,
    alt_m: np.ndarray,
    land_alt_m: float,
    speed_mps: float,
    frame: int,
) -> list[tuple[int, int, list[float | None]]]:
    """``(command, frame, params[7])`` of one UAV's mission (see the module docstring);
    ``lat/lon/alt`` of the path points ``(P,)`` in the mission's altitude frame."""
    items: list[tuple[int, int, list[float | None]]] = [
        (CMD_TAKEOFF, frame, [0.0, 0.0, 0.0, None, lat_deg[0], lon_deg[0], max(alt_m[0], alt_m[1])]),
        (CMD_CHANGE_SPEED, FRAME_MISSION, [SPEED_TYPE_GROUND, speed_mps, -1.0, 0.0, 0.0, 0.0, 0.0]),
    ]
    for k in range(1, len(lat_deg)):
        items.append((CMD_WAYPOINT, frame, [0.0, 0.0, 0.0, None, lat_deg[k], lon_deg[k], alt_m[k]]))
    items.append((CMD_LAND, frame, [0.0, 0.0, 0.0, None, lat_deg[-1], lon_deg[-1], land_alt_m]))
    return items


def _fence(zones: Sequence[Zone], origin: GeoOrigin) -> dict[str, Any]:
    circles, polygons = [], []
    for z in zones:
        if z.kind != "no_fly":
            continue
        if isinstance(z, CircleZone):
            lat, lon = _geodetic(origin, z.center_m[0], z.center_m[1], f"zones: no-fly {z.name!r} centre")
            circles.append(
                {
                    "circle": {"center": [float(lat), float(lon)], "radius": float(z.radius_m)},
                    "inclusion": False,
                    "version": 1,
                }
            )
        elif isinstance(z, PolygonZone):
            a = np.asarray(z.outer_m, dtype=np.float64)
            lat, lon = _geodetic(origin, a[:, 0], a[:, 1], f"zones: no-fly {z.name!r} vertices")
            if signed_area_m2(z.outer_m) > 0:  # QGC's fences are clockwise
                lat, lon = lat[::-1], lon[::-1]
            polygons.append(
                {
                    "inclusion": False,
                    "polygon": [[float(p), float(q)] for p, q in zip(lat, lon, strict=True)],
                    "version": 1,
                }
            )
    return {"version": 2, "circles": circles, "polygons": polygons}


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


def _wpl(home: tuple[float, float, float], items: list[tuple[int, int, list[float | None]]]) -> str:
    def num(v: float | None, digits: int) -> str:
        # WPL has no null: "no value" params become 0
        return f"{0.0 if v is None else v:.{digits}f}"

    lines = ["QGC WPL 110"]
    rows = [(CMD_WAYPOINT, FRAME_GLOBAL, [0.0, 0.0, 0.0, 0.0, home[0], home[1], home[2]])] + items
    for seq, (cmd, frame, p) in enumerate(rows):
        fields = [str(seq), "1" if seq == 0 else "0", str(frame), str(cmd)]
        fields += [num(v, 6) for v in p[:4]] + [num(p[4], 9), num(p[5], 9), num(p[6], 6), "1"]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def _geojson_ring(origin: GeoOrigin, ring_m: Sequence[Sequence[float]], ccw: bool,
                  what: str) -> list[list[float]]:
    a = np.asarray(ring_m, dtype=np.float64)
    lat, lon = _geodetic(origin, a[:, 0], a[:, 1], what)
    if (signed_area_m2(ring_m) > 0) != ccw:
        lat, lon = lat[::-1], lon[::-1]
    pts = [[float(q), float(p)] for p, q in zip(lat, lon, strict=True)]
    return pts + [pts[0]]


def _zone_feature(z: Zone, origin: GeoOrigin) -> dict[str, Any]:
    props: dict[str, Any] = {"kind": z.kind, "name": z.name, "altitude_ref": z.altitude_ref}
    if z.floor_m is not None:
        props["floor_m"] = z.floor_m
    if z.ceiling_m is not None:
        props["ceiling_m"] = z.ceiling_m
    if isinstance(z, CircleZone):
        lat, lon = _geodetic(origin, z.center_m[0], z.center_m[1], f"zones: {z.kind} {z.name!r} centre")
        props["radius"] = z.radius_m
        geom = {"type": "Point", "coordinates": [float(lon), float(lat)]}
    else:
        # RFC 7946: outer ring counter-clockwise, holes clockwise
        rings = [_geojson_ring(origin, r, ccw=(k == 0), what=f"zones: {z.kind} {z.name!r} ring {k} vertices")
                 for k, r in enumerate(z.rings_m)]
        geom = {"type": "Polygon", "coordinates": rings}
    return {"type": "Feature", "geometry": geom, "properties": props}


def _dump_json(obj: Any) -> str:
    return json.dumps(obj, indent=2, allow_nan=False) + "\n"


def _write_all(directory: Path, files: dict[str, str]) -> list[Path]:
    """Write ``{name: text}`` into ``directory`` atomically (see the module docstring)."""
    directory = Path(directory)
    parent = directory.parent if not directory.exists() else directory
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".torchiso-export-", dir=parent))
    try:
        for name, text in files.items():
            with open(tmp / name, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
        if not directory.exists():
            os.rename(tmp, directory)  # the whole set appears at once
            tmp = None
        else:
            for name in files:
                os.replace(tmp / name, directory / name)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return [directory / name for name in files]


_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def export_mission(
    paths: Any,
    directory: str | os.PathLike,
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
) -> list[Path]:
    """Write ``<name>.plan`` and ``<name>.waypoints`` per UAV and ``fleet.geojson``.

    Args:
        paths: ``(U, P, 3)`` local metres (``P >= 3``: start, waypoints, target; ``z`` above sea
            level), a tensor or array.
        directory: target directory (created if missing).
        origin: the local frame's geographic origin; required.
        speeds_mps: per-UAV ground speed, m/s; or give ``arrival_time_s`` instead, and each UAV
            flies its path length over that time (the common arrival of the fleet).
        zones: no-fly zones (fences, and in the GeoJSON) and threats (GeoJSON only).
        frame: ``"amsl"`` (MAV_FRAME_GLOBAL) or ``"relative"`` (to each UAV's home).
        names: file stems per UAV (default ``uav0``, ``uav1``, ...).
        firmware, vehicle: QGC's ``firmwareType`` / ``vehicleType``.
        terrain: ``height(x_m, y_m)`` for the ground at starts and targets.
        rally_m: ``(R, 3)`` rally points, local metres, ``z`` above sea level.
        fence: write the no-fly zones as exclusion fences.

    Returns:
        The written paths, per UAV ``.plan`` then ``.waypoints``, then the GeoJSON.
    """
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
    if (speeds_mps is None) == (arrival_time_s is None):
        raise ExportError("speeds_mps / arrival_time_s: give exactly one")
    if arrival_time_s is not None:
        if not (
            isinstance(arrival_time_s, (int, float)) and math.isfinite(arrival_time_s) and arrival_time_s > 0
        ):
            raise ExportError(f"arrival_time_s: must be > 0, got {arrival_time_s!r}")
        speeds = lengths / float(arrival_time_s)
    else:
        speeds = np.asarray(speeds_mps, dtype=np.float64).reshape(-1)
        if speeds.shape != (n_uav,):
            raise ExportError(f"speeds_mps: need one per UAV ({n_uav}), got {speeds.shape[0]}")
        if not np.all(np.isfinite(speeds) & (speeds > 0)):
            raise ExportError(f"speeds_mps: must be finite and > 0, got {speeds.tolist()!r}")
    names = [f"uav{u}" for u in range(n_uav)] if names is None else list(names)
    if len(names) != n_uav:
        raise ExportError(f"names: need one per UAV ({n_uav}), got {len(names)}")
    for nm in names:
        if not isinstance(nm, str) or not _NAME.match(nm) or nm == "fleet":
            raise ExportError(f"names: {nm!r} is not a plain file stem (letters, digits, _ . -; not 'fleet')")
    if len(set(names)) != n_uav:
        raise ExportError(f"names: must be unique, got {names!r}")
    zones = tuple(zones or ())
    rally = None
    if rally_m is not None:
        rally = np.asarray(rally_m, dtype=np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(rally)):
            raise ExportError("rally_m: must be finite")

    home_ground = _ground(terrain, p[:, 0, :2], p[:, 0, 2])
    land_ground = _ground(terrain, p[:, -1, :2], p[:, -1, 2])
    lat, lon = _geodetic(origin, p[..., 0], p[..., 1], "paths")
    fence_json = _fence(zones, origin) if fence else {"version": 2, "circles": [], "polygons": []}

    files: dict[str, str] = {}
    for u in range(n_uav):
        if fence:
            breach = _fence_breaches(p[u], zones)
            if breach is not None:
                raise ExportError(
                    f"zones: UAV {names[u]} crosses the footprint of no-fly {breach!r}, which a 2-D fence"
                    " forbids at every altitude; drop the zone from the fence or pass fence=False"
                )
        # take-off climbs to the higher of the start and the first waypoint (a first waypoint in a
        # valley below the launch site is reached after it, descending)
        if max(p[u, 0, 2], p[u, 1, 2]) <= home_ground[u]:
            raise ExportError(
                f"paths: UAV {names[u]} take-off altitude z={max(p[u, 0, 2], p[u, 1, 2]):.2f} m is not "
                f"above its start ground {home_ground[u]:.2f} m"
            )
        ref = home_ground[u] if frame == "relative" else 0.0
        mav_frame = FRAME_RELATIVE if frame == "relative" else FRAME_GLOBAL
        alt = p[u, :, 2] - ref
        items = mission_items(lat[u], lon[u], alt, float(land_ground[u] - ref), float(speeds[u]), mav_frame)
        home = (float(lat[u, 0]), float(lon[u, 0]), float(home_ground[u]))
        points = []
        if rally is not None:
            rlat, rlon = _geodetic(origin, rally[:, 0], rally[:, 1], "rally_m")
            # MAVLink rally altitudes are relative to home
            points = [
                [float(a), float(b), float(c - home_ground[u])]
                for a, b, c in zip(rlat, rlon, rally[:, 2], strict=True)
            ]
        plan = {
            "fileType": "Plan",
            "version": 1,
            "groundStation": ground_station,
            "mission": {
                "version": 2,
                "firmwareType": FIRMWARE[firmware],
                "vehicleType": VEHICLE[vehicle],
                "cruiseSpeed": float(speeds[u]),
                "hoverSpeed": float(speeds[u]),
                "plannedHomePosition": [home[0], home[1], home[2]],
                "items": [_item(c, f, prm, k + 1) for k, (c, f, prm) in enumerate(items)],
            },
            "geoFence": fence_json,
            "rallyPoints": {"version": 2, "points": points},
        }
        files[f"{names[u]}.plan"] = _dump_json(plan)
        files[f"{names[u]}.waypoints"] = _wpl(home, items)

    features: list[dict[str, Any]] = []
    for u in range(n_uav):
        coords = [[float(lon[u, k]), float(lat[u, k]), float(p[u, k, 2])] for k in range(p.shape[1])]
        common = {"uav": names[u]}
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": coords},
                "properties": {
                    **common,
                    "role": "path",
                    "altitude": "amsl",
                    "length_m": float(lengths[u]),
                    "speed_mps": float(speeds[u]),
                    "duration_s": float(lengths[u] / speeds[u]),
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
    features += [_zone_feature(z, origin) for z in zones]
    files["fleet.geojson"] = _dump_json({"type": "FeatureCollection", "features": features})
    durations = lengths / speeds
    if n_uav > 1 and float(durations.max() - durations.min()) > 1e-3 * float(durations.max()):
        warnings.warn(
            f"speeds_mps: arrival times differ ({durations.min():.1f} s to {durations.max():.1f} s); "
            "the fleet does not arrive together",
            UserWarning,
            stacklevel=2,
        )
    return _write_all(Path(directory), files)


def check_export_dir(directory: str | os.PathLike) -> Path:
    """Fail before any work if ``directory`` cannot receive the mission files: one line naming it
    (``ValueError`` or ``PermissionError``)."""
    d = Path(directory)
    if d.exists() and not d.is_dir():
        raise ValueError(f"export directory {str(d)!r}: exists and is not a directory")
    probe = d
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"export directory {str(d)!r}: {str(probe)!r} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise PermissionError(f"export directory {str(d)!r}: {str(probe)!r} is not writable")
    return d


def export_plan(
    scenario: Any,
    paths: Any,
    directory: str | os.PathLike,
    *,
    arrival_time_s: float | None = None,
    frame: Literal["amsl", "relative"] = "amsl",
    firmware: Literal["px4", "ardupilot"] = "px4",
    vehicle: Literal["multirotor", "fixed_wing"] = "multirotor",
) -> list[Path]:
    """:func:`export_mission` of a plan ``paths (U, n+2, 3)`` for ``scenario`` (a
    :class:`~torchiso.uav.scenario.Scenario` with an ``origin``): its declared zones, its terrain
    for the ground at launch and landing, files ``uav1``, ``uav2``, ... and, by default, the
    common arrival time :func:`~torchiso.uav.feasibility.check_plan` uses (the middle of the
    intersection of the time windows), so that each UAV's ``DO_CHANGE_SPEED`` brings the fleet
    to its targets together."""
    if scenario.origin is None:
        raise ExportError(
            "origin: the scenario has no [origin] (lat_deg, lon_deg); its plan is in a local frame "
            "and cannot be exported"
        )
    if arrival_time_s is None:
        arrival_time_s = check_plan(scenario, torch.as_tensor(paths))["arrival_time_s"]
    surface = scenario.terrain.surface("cpu", torch.float64)
    return export_mission(
        paths, directory, origin=scenario.origin, arrival_time_s=float(arrival_time_s),
        zones=scenario.zones, frame=frame, firmware=firmware, vehicle=vehicle, terrain=surface,
        names=[f"uav{u + 1}" for u in range(scenario.n_uavs)],
    )
