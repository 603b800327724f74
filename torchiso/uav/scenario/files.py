"""Scenario files: TOML or JSON with the layout of ``docs/MODEL.md`` ("Scenario"; the keys beyond
the paper: "Real terrain, zones and geographic coordinates"), read into a
:class:`~.record.Scenario` and written back (:func:`from_dict`, :func:`from_file`, :func:`to_dict`;
the package attaches them to the record as ``Scenario.from_dict`` and so on).

Reading is where the outside world comes in: relative paths are taken from the file's folder,
elevation data and GeoJSON zones are loaded (only the window of the planning space), latitudes and
longitudes become local metres, and a space not given is taken from the data. Every key is checked
as it is read, under the name it has in the file, before the record checks the whole; the record
itself reads no file.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

from ...core.messages import prefixed
from ..geo import GeoError, GeoOrigin, latitude, longitude
from ..ground import (
    PAPER_COEFFICIENTS,
    PAPER_PEAKS,
    Ground,
    GroundError,
    Peak,
    RasterError,
    RasterTerrain,
    Terrain,
    load_terrain,
)
from ..vehicle import Envelope, VehicleError
from ..zones import CircleZone, PolygonZone, Zone, ZoneError, load_zones
from .cases import PAPER_SPACE, default_safe_altitudes
from .checks import ScenarioError, fail, integer, number, table, vector
from .record import UAV, Scenario, reach_problem, zone_margin_m

#: Height of the planning space above the highest ground of a raster terrain when ``space`` is
#: not given (the paper's 500 m space height).
DEM_HEADROOM_M = 500.0

_TOP_KEYS = {
    "name",
    "space",
    "v_min",
    "v_max",
    "weights",
    "n_waypoints",
    "samples_per_segment",
    "cone_slope_deg",
    "d_t_min",
    "clearance_m",
    "terrain",
    "uavs",
    "origin",
    "space_min",
    "zones",
    "threats",
    "no_fly",
    "vehicle",
}
_TERRAIN_KEYS = set(PAPER_COEFFICIENTS) | {"peaks", "source"}
_RASTER_KEYS = {"source", "path", "georef", "bounds_m", "band"}
_PEAK_KEYS = {"height", "center", "slope_km"}
_UAV_KEYS = {"start", "target", "safe_altitude", "start_geo", "target_geo", "vehicle"}
_GEO_POINT_KEYS = {"lat_deg", "lon_deg", "alt_m", "agl_m"}
_ZONE_KEYS = {"center", "center_geo", "radius_m", "polygon", "holes", "floor_m", "ceiling_m",
              "altitude_ref", "name"}


def from_dict(cls: type[Scenario], data: Mapping[str, Any], *,
              base_dir: str | Path | None = None) -> Scenario:
    """Build from a mapping with the file layout of ``docs/MODEL.md`` ("Scenario") (metres,
    or latitude/longitude with an ``origin``). Relative file paths (elevation data, GeoJSON)
    are taken from ``base_dir`` (default: the working directory)."""
    data = table("", data, _TOP_KEYS)
    if "uavs" not in data:
        raise fail("uavs", "missing (need at least 1 UAV)", None)
    kw: dict[str, Any] = {}
    origin = None
    if "origin" in data:
        try:
            origin = GeoOrigin.from_mapping(data["origin"])
        except GeoError as err:
            raise ScenarioError(str(err)) from None
        kw["origin"] = origin
    if "space" in data:
        kw["space"] = vector("space", data["space"], 3)
    if "space_min" in data:
        kw["space_min"] = vector("space_min", data["space_min"], 2)
    for key in ("v_min", "v_max", "cone_slope_deg", "d_t_min", "clearance_m"):
        if key in data:
            kw[key] = number(key, data[key])
    if "weights" in data:
        kw["weights"] = vector("weights", data["weights"], 5)
    for key in ("n_waypoints", "samples_per_segment"):
        if key in data:
            kw[key] = integer(key, data[key], 1)
    if "name" in data:
        if not isinstance(data["name"], str):
            raise fail("name", "must be a string", data["name"])
        kw["name"] = data["name"]
    terrain: Ground = Terrain.paper()
    if "terrain" in data:
        terrain = _terrain_from_dict(data["terrain"], origin, base_dir, _planning_window(kw))
        kw["terrain"] = terrain
    if terrain.area_m is not None:
        _raster_space(terrain, kw)  # type: ignore[arg-type]
    kw["zones"] = _zones_from_dict(data, origin, base_dir, _reach_check(kw))
    raw_uavs = data["uavs"]
    if isinstance(raw_uavs, (str, bytes, Mapping)) or not isinstance(raw_uavs, Sequence):
        raise fail("uavs", "must be a list of UAV tables", raw_uavs)
    if len(raw_uavs) < 1:
        raise fail("uavs", "need at least 1 UAV", list(raw_uavs))
    z_max = kw.get("space", PAPER_SPACE)[2]
    defaults = default_safe_altitudes(len(raw_uavs), z_max)
    fleet_vehicle, fleet_envelope = None, None
    if "vehicle" in data:
        fleet_vehicle = _vehicle_table("vehicle", data["vehicle"])
        fleet_envelope = _envelope("vehicle", fleet_vehicle)
    uavs = []
    for u, raw in enumerate(raw_uavs):
        raw = table(f"uavs[{u}]", raw, _UAV_KEYS)
        ends = []
        for key in ("start", "target"):
            geo_key = f"{key}_geo"
            if (key in raw) == (geo_key in raw):
                raise fail(f"uavs[{u}].{key}", f"give exactly one of {key} (m) and {geo_key}",
                           raw.get(key, raw.get(geo_key)))
            if key in raw:
                ends.append(vector(f"uavs[{u}].{key}", raw[key], 3))
            else:
                ends.append(geo_point(f"uavs[{u}].{geo_key}", raw[geo_key], origin, terrain))
        h = raw.get("safe_altitude", defaults[u])
        vehicle = fleet_envelope
        if "vehicle" in raw:
            # the UAV's keys over the fleet's, key by key
            own = _vehicle_table(f"uavs[{u}].vehicle", raw["vehicle"])
            vehicle = _envelope(f"uavs[{u}].vehicle", {**(fleet_vehicle or {}), **own})
        uavs.append(UAV(ends[0], ends[1], number(f"uavs[{u}].safe_altitude", h), vehicle))  # type: ignore[arg-type]
    return cls(uavs=tuple(uavs), **kw)


def from_file(cls: type[Scenario], path: str | Path) -> Scenario:
    """Read a ``.toml`` or ``.json`` scenario file (see ``docs/MODEL.md`` ("Scenario"));
    relative paths inside it are relative to the file."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".json":
        with path.open("r", encoding="utf-8") as fh:
            try:
                data = json.load(fh)
            except json.JSONDecodeError as exc:
                raise ScenarioError(f"{path}: invalid JSON ({exc})") from None
    elif suffix == ".toml":
        toml = toml_module()
        with path.open("rb") as fh:
            try:
                data = toml.load(fh)
            except toml.TOMLDecodeError as exc:
                raise ScenarioError(f"{path}: invalid TOML ({exc})") from None
    else:
        raise fail("path", "scenario file must end in .toml or .json", str(path))
    return cls.from_dict(data, base_dir=path.parent)


def to_dict(scenario: Scenario) -> dict[str, Any]:
    """Inverse of :meth:`from_dict` (JSON/TOML-ready plain data; points in metres, file
    paths as stored)."""
    try:
        terrain = scenario.terrain.to_dict()
    except GroundError as err:
        raise ScenarioError(str(err)) from None
    out: dict[str, Any] = {
        "name": scenario.name,
        "space": list(scenario.space),
        "v_min": scenario.v_min,
        "v_max": scenario.v_max,
        "weights": list(scenario.weights),
        "n_waypoints": scenario.n_waypoints,
        "samples_per_segment": scenario.samples_per_segment,
        "cone_slope_deg": scenario.cone_slope_deg,
        "d_t_min": scenario.d_t_min,
        "clearance_m": scenario.clearance_m,
        "terrain": terrain,
        "uavs": [
            {"start": list(u.start), "target": list(u.target), "safe_altitude": u.safe_altitude}
            for u in scenario.uavs
        ],
    }
    envelopes = [u.vehicle for u in scenario.uavs]
    if envelopes[0] is not None and all(e == envelopes[0] and e.source == envelopes[0].source
                                        for e in envelopes):
        out["vehicle"] = envelopes[0].to_dict()
    else:
        for table_, env in zip(out["uavs"], envelopes, strict=True):
            if env is not None:
                table_["vehicle"] = env.to_dict()
    if scenario.origin is not None:
        o = scenario.origin
        out["origin"] = {"lat_deg": o.lat_deg, "lon_deg": o.lon_deg, "alt_m": o.alt_m}
    if tuple(scenario.space_min) != (0.0, 0.0):
        out["space_min"] = list(scenario.space_min)
    for key, kind in (("threats", "threat"), ("no_fly", "no_fly")):
        tables = [_zone_to_dict(z) for z in scenario.zones if z.kind == kind]
        if tables:
            out[key] = tables
    return out


def _vehicle_table(name: str, raw: Any) -> Mapping[str, Any]:
    if not isinstance(raw, Mapping):
        raise fail(name, "must be a table (the keys of docs/MODEL.md, \"Vehicle envelopes\")", raw)
    return raw


def _envelope(name: str, raw: Mapping[str, Any]) -> Envelope:
    """The :class:`~torchiso.uav.vehicle.Envelope` of a ``vehicle`` table, its errors prefixed
    with ``name.`` (``uavs[2].vehicle.stall_speed_mps: ...``)."""
    try:
        return Envelope.from_dict(raw)
    except VehicleError as err:
        raise ScenarioError(f"{name}.{err}") from None


def _terrain_from_dict(raw: Any, origin: GeoOrigin | None, base_dir: str | Path | None,
                       window_m: tuple[float, float, float, float] | None = None) -> Ground:
    if isinstance(raw, Mapping) and raw.get("source", "paper") != "paper":
        return _raster_from_dict(raw, origin, base_dir, window_m)
    raw = table("terrain", raw, _TERRAIN_KEYS)
    coeffs = {c: number(f"terrain.{c}", raw[c]) for c in PAPER_COEFFICIENTS if c in raw}
    peaks: tuple[Peak, ...] = PAPER_PEAKS
    if "peaks" in raw:
        raw_peaks = raw["peaks"]
        if isinstance(raw_peaks, (str, bytes, Mapping)) or not isinstance(raw_peaks, Sequence):
            raise fail("terrain.peaks", "must be a list of peak tables", raw_peaks)
        out = []
        for k, rp in enumerate(raw_peaks):
            rp = table(f"terrain.peaks[{k}]", rp, _PEAK_KEYS)
            for key in _PEAK_KEYS:
                if key not in rp:
                    raise fail(f"terrain.peaks[{k}].{key}", "missing", None)
            out.append(
                Peak(
                    number(f"terrain.peaks[{k}].height", rp["height"]),
                    vector(f"terrain.peaks[{k}].center", rp["center"], 2),  # type: ignore[arg-type]
                    vector(f"terrain.peaks[{k}].slope_km", rp["slope_km"], 2),  # type: ignore[arg-type]
                )
            )
        peaks = tuple(out)
    return Terrain(peaks=peaks, **coeffs)


def _resolve(path: Any, name: str, base_dir: str | Path | None) -> str:
    if not isinstance(path, str) or not path:
        raise fail(name, "must be a file path (string)", path)
    p = Path(path).expanduser()
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    return str(p)


def _planning_window(kw: Mapping[str, Any]) -> tuple[float, float, float, float] | None:
    """The local rectangle of a given ``space`` (the only part of elevation data read), or None
    (no space, or one whose extent validation refuses)."""
    if "space" not in kw:
        return None
    x0, y0 = kw.get("space_min", (0.0, 0.0))
    sx, sy = kw["space"][:2]
    return (x0, y0, x0 + sx, y0 + sy) if sx > 0 and sy > 0 else None


def _raster_from_dict(raw: Mapping[str, Any], origin: GeoOrigin | None, base_dir: str | Path | None,
                      window_m: tuple[float, float, float, float] | None = None) -> RasterTerrain:
    """``[terrain] source = "jacksboro" | "geotiff" | "array"`` with its path, georef, bounds_m;
    only the cells of ``window_m`` are read."""
    raw = table("terrain", raw, _RASTER_KEYS)
    source = raw["source"]
    kw: dict[str, Any] = {"origin": origin, "window_m": window_m}
    if "path" in raw:
        kw["path"] = _resolve(raw["path"], "terrain.path", base_dir)
    if "georef" in raw:
        if not isinstance(raw["georef"], Mapping):
            raise fail("terrain.georef", "must be a table", raw["georef"])
        kw["georef"] = dict(raw["georef"])
    if "bounds_m" in raw:
        b = vector("terrain.bounds_m", raw["bounds_m"], 4)
        if not (b[0] < b[2] and b[1] < b[3]):
            raise fail("terrain.bounds_m", "must be (west, south, east, north) with west < east and "
                       "south < north", list(b))
        kw["bounds_m"] = b
    if "band" in raw:
        kw["band"] = integer("terrain.band", raw["band"], 1)
    try:
        return load_terrain(source, **kw)
    except (RasterError, GeoError) as err:
        raise ScenarioError(f"terrain: {err}") from None
    except ImportError as err:
        raise ScenarioError(f"terrain: {err}") from None


def _raster_space(terrain: RasterTerrain, kw: dict[str, Any]) -> None:
    """The planning space of a raster scenario: given (checked in validation) or the area of the
    data, with the ceiling :data:`DEM_HEADROOM_M` above its highest ground (rounded up to 100 m)."""
    w, s, e, n = terrain.area_m
    if "space_min" not in kw and "space" not in kw:
        kw["space_min"] = (w, s)
    if "space" not in kw:
        x0, y0 = kw["space_min"]
        top = math.ceil(terrain.highest_m / 100.0) * 100.0 + DEM_HEADROOM_M
        kw["space"] = (e - x0, n - y0, top)


def geo_point(name: str, raw: Any, origin: GeoOrigin | None,
              terrain: Ground) -> tuple[float, float, float]:
    """``{lat_deg, lon_deg, alt_m | agl_m}`` (WGS 84, metres above sea level or above the
    ground) -> local metres."""
    raw = table(name, raw, _GEO_POINT_KEYS)
    if origin is None:
        raise fail(name, "needs the scenario's [origin] (lat_deg, lon_deg)", dict(raw))
    for key in ("lat_deg", "lon_deg"):
        if key not in raw:
            raise fail(f"{name}.{key}", "missing", None)
    if ("alt_m" in raw) == ("agl_m" in raw):
        raise fail(name, "give exactly one of alt_m (above sea level) and agl_m (above the ground)",
                   dict(raw))
    x, y = _geo_to_local(name, raw, origin)
    if "alt_m" in raw:
        z = number(f"{name}.alt_m", raw["alt_m"])
    else:
        # the ground under the point, as the cost sees it
        ground = terrain.height(torch.tensor(x, dtype=torch.float64), torch.tensor(y, dtype=torch.float64))
        z = float(ground) + number(f"{name}.agl_m", raw["agl_m"])
    return (x, y, z)


def _reach_check(kw: Mapping[str, Any]) -> Callable[[Zone], str | None]:
    """The planning-area rule for the zones of a file, so that each is refused under the name it
    has there; a space that is itself invalid is left to the constructor's message."""
    try:
        space = vector("space", kw.get("space", PAPER_SPACE), 3)
        x0, y0 = vector("space_min", kw.get("space_min", (0.0, 0.0)), 2)
    except ScenarioError:
        return lambda zone: None
    if not (space[0] > 0 and space[1] > 0):
        return lambda zone: None
    low, high, margin = (x0, y0), (x0 + space[0], y0 + space[1]), zone_margin_m(space)
    return lambda zone: reach_problem(zone, low, high, margin)


def _geo_to_local(name: str, raw: Mapping[str, Any], origin: GeoOrigin) -> tuple[float, float]:
    """Local ``(x, y)`` metres of the table ``name`` = ``{lat_deg, lon_deg, ...}``, its latitude
    and longitude checked (finite, in range, not wrapped) under their own names."""
    try:
        lat = latitude(f"{name}.lat_deg", raw["lat_deg"])
        lon = longitude(f"{name}.lon_deg", raw["lon_deg"])
    except GeoError as err:
        raise ScenarioError(str(err)) from None
    x, y, _ = origin.to_local(lat, lon, warn_beyond_m=None)
    return float(x), float(y)


def _zones_from_dict(data: Mapping[str, Any], origin: GeoOrigin | None, base_dir: str | Path | None,
                     check: Callable[[Zone], str | None]) -> tuple[Zone, ...]:
    """``[zones] geojson = ...`` then the ``[[threats]]`` and ``[[no_fly]]`` tables, each zone
    passing ``check`` (a problem, or None)."""
    zones: list[Zone] = []
    if "zones" in data:
        raw = table("zones", data["zones"], {"geojson"})
        if "geojson" in raw:
            path = _resolve(raw["geojson"], "zones.geojson", base_dir)
            if origin is None:
                raise fail("zones.geojson", "GeoJSON is in longitude/latitude: needs the scenario's "
                           "[origin]", raw["geojson"])
            try:
                zones += load_zones(path, origin, check=check)
            except (ZoneError, GeoError) as err:
                raise ScenarioError(prefixed("zones.geojson", err)) from None
    for key, kind in (("threats", "threat"), ("no_fly", "no_fly")):
        if key not in data:
            continue
        tables = data[key]
        if isinstance(tables, (str, bytes, Mapping)) or not isinstance(tables, Sequence):
            raise fail(key, "must be a list of tables", tables)
        for k, t in enumerate(tables):
            zone = zone_from_dict(f"{key}[{k}]", t, kind, origin)
            problem = check(zone)
            if problem is not None:
                raise ScenarioError(f"{key}[{k}]: {problem}")
            zones.append(zone)
    return tuple(zones)


def _ring_m(name: str, value: Any) -> tuple[tuple[float, float], ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) < 3:
        raise fail(name, "must be a list of at least 3 [x, y] points (m)", value)
    return tuple(vector(f"{name}[{i}]", p, 2) for i, p in enumerate(value))  # type: ignore[misc]


def zone_from_dict(name: str, raw: Any, kind: str, origin: GeoOrigin | None) -> Zone:
    """A circle (``center`` m or ``center_geo``, ``radius_m``) or a polygon (``polygon`` m,
    optional ``holes``), with ``floor_m``/``ceiling_m``/``altitude_ref``/``name``."""
    raw = table(name, raw, _ZONE_KEYS)
    limits: dict[str, Any] = {}
    for key in ("floor_m", "ceiling_m"):
        if key in raw:
            limits[key] = number(f"{name}.{key}", raw[key])
    ref = raw.get("altitude_ref", "amsl")
    if ref not in ("amsl", "agl"):
        raise fail(f"{name}.altitude_ref", "must be 'amsl' or 'agl'", ref)
    label = raw.get("name", name)
    if not isinstance(label, str):
        raise fail(f"{name}.name", "must be a string", label)
    circle = [k for k in ("center", "center_geo") if k in raw]
    if len(circle) + ("polygon" in raw) != 1:
        raise fail(name, "give exactly one of center (m), center_geo or polygon (m)", dict(raw))
    try:
        if "polygon" in raw:
            if "radius_m" in raw:
                raise fail(f"{name}.radius_m", "a polygon has no radius", raw["radius_m"])
            rings = [_ring_m(f"{name}.polygon", raw["polygon"])]
            holes = raw.get("holes", [])
            if isinstance(holes, (str, bytes)) or not isinstance(holes, Sequence):
                raise fail(f"{name}.holes", "must be a list of rings", holes)
            rings += [_ring_m(f"{name}.holes[{i}]", h) for i, h in enumerate(holes)]
            return PolygonZone(tuple(rings), altitude_ref=ref, kind=kind, name=label, **limits)
        if "holes" in raw:
            raise fail(f"{name}.holes", "only a polygon has holes", raw["holes"])
        if "radius_m" not in raw:
            raise fail(f"{name}.radius_m", "missing", None)
        radius = number(f"{name}.radius_m", raw["radius_m"])
        if "center" in raw:
            centre = vector(f"{name}.center", raw["center"], 2)
        else:
            geo = table(f"{name}.center_geo", raw["center_geo"], {"lat_deg", "lon_deg"})
            if origin is None:
                raise fail(f"{name}.center_geo", "needs the scenario's [origin]", dict(geo))
            for key in ("lat_deg", "lon_deg"):
                if key not in geo:
                    raise fail(f"{name}.center_geo.{key}", "missing", None)
            centre = _geo_to_local(f"{name}.center_geo", geo, origin)
        return CircleZone(centre, radius, altitude_ref=ref, kind=kind, name=label, **limits)  # type: ignore[arg-type]
    except (ZoneError, GeoError) as err:
        raise ScenarioError(prefixed(name, err)) from None


def _zone_to_dict(z: Zone) -> dict[str, Any]:
    out: dict[str, Any]
    if isinstance(z, CircleZone):
        out = {"center": list(z.center_m), "radius_m": z.radius_m}
    else:
        out = {"polygon": [list(p) for p in z.rings_m[0]]}
        if len(z.rings_m) > 1:
            out["holes"] = [[list(p) for p in r] for r in z.rings_m[1:]]
    for key in ("floor_m", "ceiling_m"):
        if getattr(z, key) is not None:
            out[key] = getattr(z, key)
    out["altitude_ref"] = z.altitude_ref
    out["name"] = z.name
    return out


def toml_module() -> Any:
    """The TOML reader: ``tomllib`` (Python >= 3.11), else ``tomli``."""
    try:
        import tomllib  # Python >= 3.11

        return tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        try:
            import tomli  # type: ignore[import-not-found]

            return tomli
        except ModuleNotFoundError:
            raise ScenarioError(
                "reading TOML needs Python >= 3.11 (tomllib) or the 'tomli' package; "
                "install tomli or use a .json scenario file"
            ) from None
