"""Planning scenario: terrain, planning space, UAV fleet and cost parameters (§1, §3.2).

A :class:`Scenario` fixes everything the cost of eq. (4) depends on:

* the terrain of eqs. (1)-(3) (:class:`~torchiso.uav.ground.Terrain`);
* the planning space ``[0, X] x [0, Y] x [0, Z]`` in metres (paper: 100 km x 100 km x 500 m);
* the UAVs: start ``S`` and target ``E`` in metres, and a per-UAV safe altitude
  ``safth_u`` (eq. 7) in metres **above the terrain**;
* the speed range ``[v_min, v_max]`` in m/s (paper: 40-60 m/s) used by eqs. (11)-(12);
* the weights ``w1..w5`` of eq. (4) (paper: 0.4, 0.2, 0.1, 0.2, 0.1);
* the number of waypoints ``n`` (paper: 10) and of threat samples per segment ``m`` (eq. 8);
* the threat cone slope ``theta`` (eq. 10) and the minimum distance ``d_Tmin`` (eq. 9);
* the clearance ``clearance_m`` the cost asks of every waypoint and threat sample above the
  terrain (10 m; not in the paper, see ``docs/MODEL.md``, "Terrain collision");
* beyond the paper: a terrain from elevation data (:class:`~torchiso.uav.ground.RasterTerrain`)
  instead of eqs. (1)-(3), declared threat sites and no-fly zones (:mod:`torchiso.uav.zones`),
  and a geographic ``origin`` (:class:`~torchiso.uav.geo.GeoOrigin`) that ties the local frame to
  WGS 84 so that starts, targets and zones can be given in latitude/longitude.

A scenario is data: frozen, validated on construction, serialisable (:meth:`Scenario.to_dict`,
:meth:`Scenario.from_dict`, files). What evaluates it on a device is
:class:`~torchiso.uav.problem.PlanningProblem`, built from it.

Safe altitudes. The paper deconflicts the fleet spatially by giving each UAV its own flight
altitude ("We set different flight altitudes that must be avoided by each UAV"), but gives
no values. The default (:func:`default_safe_altitudes`) puts UAV ``u`` on the layer
``100 + 50 u`` m above the terrain, compressed evenly into ``[0.2 Z, 0.7 Z]`` when the fleet
would not fit (with ``Z = 500`` m: 100, 150, ..., 350 m for up to six UAVs). Two UAVs
holding different layers above the same ground point are vertically separated, so height
above terrain deconflicts crossing paths as well as absolute altitude would.

Coordinates. The paper's Tables 5, 7 and 9 give ``(x, y)`` in km and ``z`` in m; all
coordinates here are metres: ``(1, 1, 0)`` in a table is ``(1000, 1000, 0)`` m. The planning
space is the box ``[x0, x0 + X] x [y0, y0 + Y] x [0, Z]`` with ``space_min = (x0, y0)``
(``(0, 0)`` in the paper). With an ``origin``, ``x`` is east and ``y`` north on the map plane
of :mod:`torchiso.uav.geo` and ``z`` the altitude above sea level; a planning space reaching
more than 20 km from the origin warns (the flat map plane shortens distances there).

Elevation data. A raster terrain's grid is loaded once, when the scenario is built (the data
stays frozen: :class:`~torchiso.uav.ground.RasterTerrain` keeps the source, which is what the
file stores, and a read-only array); with ``space`` only the cells of the space are read. Without
``space`` the planning area is the grid's area and the ceiling ``Z`` the highest ground rounded
up to 100 m plus 500 m (the paper's space height); a given ``space`` must lie inside the data.
Starts and targets over elevation data must lie at least ``clearance_m`` above the ground: they
are the points the UAVs take off to and descend from, vertically, at their launch and landing
sites.

Geography (``docs/MODEL.md``, "Real terrain, zones and geographic coordinates"). Latitudes and
longitudes are range-checked where they are read, never wrapped. Every zone must reach within
:func:`zone_margin_m` of the planning area (a tenth of its larger side, at least 1 km): a zone
farther out cannot touch the plan and is refused as a mistake. No start or target may lie in a
no-fly zone, nor the vertical climb from its launch site (or descent to its landing site) pass
through one: no plan could then be feasible, so it is refused before any work.

Files. :meth:`Scenario.from_file` reads TOML or JSON with the layout documented in
``docs/MODEL.md`` ("Scenario") (example: ``examples/scenario_example.toml``). Every field is
validated before any work; a problem raises :class:`ScenarioError` (a ``ValueError``) whose
one-line message names the field and the offending value.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from ..core.messages import plain, prefixed
from .geo import WARN_DISTANCE_M, GeoError, GeoOrigin, latitude, longitude
from .ground import PAPER_COEFFICIENTS, PAPER_PEAKS, Peak, RasterError, RasterTerrain, Terrain
from .zones import CircleZone, PolygonZone, Zone, ZoneError, ZoneSet, distance_to_box_m, load_zones

__all__ = [
    "UAV",
    "Scenario",
    "ScenarioError",
    "default_safe_altitudes",
    "PAPER_WEIGHTS",
    "PAPER_SPACE",
    "DEM_HEADROOM_M",
    "ZONE_MARGIN_FRACTION",
    "ZONE_MARGIN_MIN_M",
    "zone_margin_m",
]

#: Height of the planning space above the highest ground of a raster terrain when ``space`` is
#: not given (the paper's 500 m space height).
DEM_HEADROOM_M = 500.0

#: A zone must reach within ``max(ZONE_MARGIN_MIN_M, ZONE_MARGIN_FRACTION * max(X, Y))`` of the
#: planning area (:func:`zone_margin_m`; ``docs/MODEL.md``, "Zones and the planning area").
ZONE_MARGIN_FRACTION = 0.1
ZONE_MARGIN_MIN_M = 1000.0

PAPER_SPACE: tuple[float, float, float] = (100_000.0, 100_000.0, 500.0)
PAPER_WEIGHTS: tuple[float, float, float, float, float] = (0.4, 0.2, 0.1, 0.2, 0.1)

# Tables 5, 7, 9: ((x_km, y_km, z_m) start, (x_km, y_km, z_m) target) per UAV.
_Row = tuple[tuple[float, float, float], tuple[float, float, float]]
_PAPER_CASES: dict[int, tuple[_Row, ...]] = {
    1: (
        ((1, 1, 0), (100, 30, 70)),
        ((1, 30, 0), (100, 40, 70)),
        ((1, 60, 0), (100, 50, 70)),
    ),
    2: (
        ((1, 1, 0), (90, 40, 100)),
        ((1, 30, 0), (95, 40, 100)),
        ((1, 55, 0), (95, 85, 100)),
        ((1, 90, 0), (80, 85, 100)),
    ),
    3: (
        ((1, 1, 0), (99, 10, 70)),
        ((1, 20, 0), (99, 18, 70)),
        ((1, 40, 0), (99, 30, 70)),
        ((1, 60, 0), (99, 40, 70)),
        ((1, 75, 0), (99, 70, 70)),
        ((1, 90, 0), (99, 90, 70)),
    ),
}


class ScenarioError(ValueError):
    """Invalid scenario field; the message is one line naming the field and the value."""


def _fail(name: str, problem: str, value: Any) -> ScenarioError:
    return ScenarioError(f"{name}: {problem}, got {plain(value)}")


def zone_margin_m(space: Sequence[float]) -> float:
    """How far outside the planning area ``space = (X, Y, ...)`` a zone may lie, metres: a tenth
    of the larger horizontal side, at least 1 km."""
    return max(ZONE_MARGIN_MIN_M, ZONE_MARGIN_FRACTION * max(float(space[0]), float(space[1])))


def _reach_problem(zone: Zone, low: Sequence[float], high: Sequence[float], margin_m: float) -> str | None:
    """Why ``zone`` lies too far from the planning area ``[low, high]`` (horizontally), or None."""
    d = distance_to_box_m(zone, (low[0], low[1], high[0], high[1]))
    if d <= margin_m:
        return None
    return (f"lies {d / 1000:.1f} km outside the planning area x [{low[0]:.0f}, {high[0]:.0f}] y "
            f"[{low[1]:.0f}, {high[1]:.0f}] m; a zone must reach within {margin_m / 1000:.1f} km of it "
            "(check its coordinates)")


def default_safe_altitudes(n_uavs: int, z_max: float = PAPER_SPACE[2]) -> tuple[float, ...]:
    """Evenly spaced altitude layers above terrain, one per UAV (metres).

    ``100 + 50 u`` m for UAV ``u``, compressed to ``linspace(0.2 Z, 0.7 Z, U)`` when the top
    layer would exceed ``0.7 Z`` (or when ``Z < 500`` m).
    """
    lo, hi = min(100.0, 0.2 * z_max), 0.7 * z_max
    layers = [lo + 50.0 * u for u in range(n_uavs)]
    if n_uavs > 1 and layers[-1] > hi:
        step = (hi - lo) / (n_uavs - 1)
        layers = [lo + step * u for u in range(n_uavs)]
    return tuple(layers)


# -- field checks ---------------------------------------------------------------------------
def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(name, "must be a number", value)
    v = float(value)
    if not math.isfinite(v):
        raise _fail(name, "must be finite", value)
    return v


def _integer(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _fail(name, "must be an integer", value)
    if value < minimum:
        raise _fail(name, f"must be >= {minimum}", value)
    return int(value)


def _vector(name: str, value: Any, length: int) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise _fail(name, f"must be a list of {length} numbers", value)
    if len(value) != length:
        raise _fail(name, f"must have {length} entries", value)
    return tuple(_number(f"{name}[{i}]", v) for i, v in enumerate(value))


def _mapping(name: str, value: Any, allowed: set[str]) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise _fail(name, "must be a table/object", value)
    unknown = sorted(set(value) - allowed)
    if unknown:
        prefix = f"{name}." if name else ""
        raise _fail(
            f"{prefix}{unknown[0]}",
            f"unknown key (allowed: {', '.join(sorted(allowed))})",
            value[unknown[0]],
        )
    return value


@dataclass(frozen=True)
class UAV:
    """One UAV: start ``S`` and target ``E`` (metres) and its safe altitude (metres above
    terrain, ``safth`` of eq. 7)."""

    start: tuple[float, float, float]
    target: tuple[float, float, float]
    safe_altitude: float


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
}
_TERRAIN_KEYS = set(PAPER_COEFFICIENTS) | {"peaks", "source"}
_RASTER_KEYS = {"source", "path", "georef", "bounds_m", "band"}
_PEAK_KEYS = {"height", "center", "slope_km"}
_UAV_KEYS = {"start", "target", "safe_altitude", "start_geo", "target_geo"}
_GEO_POINT_KEYS = {"lat_deg", "lon_deg", "alt_m", "agl_m"}
_ZONE_KEYS = {"center", "center_geo", "radius_m", "polygon", "holes", "floor_m", "ceiling_m",
              "altitude_ref", "name"}


@dataclass(frozen=True)
class Scenario:
    """A cooperative planning problem (see module docstring for units and defaults).

    Attributes:
        uavs: the fleet, ``U >= 1``.
        terrain: eqs. (1)-(3), or elevation data (:class:`~torchiso.uav.ground.RasterTerrain`).
        space: ``(X, Y, Z)`` metres; the planning space is ``[x0, x0 + X] x [y0, y0 + Y] x
            [0, Z]`` with ``(x0, y0) = space_min``.
        v_min, v_max: speed range, m/s.
        weights: ``(w1, .., w5)`` of eq. (4): fuel, angle, height, threat, coop.
        n_waypoints: ``n``, free waypoints per path (paths have ``n + 2`` points).
        samples_per_segment: ``m`` of eq. (8), threat samples per path segment.
        cone_slope_deg: ``theta`` of eq. (10), degrees.
        d_t_min: ``d_Tmin`` of eq. (9), metres.
        clearance_m: height above the terrain below which the cost counts a collision, metres.
        origin: the geographic origin of the local frame, or None (a plain metric frame).
        space_min: ``(x0, y0)``, the south-west corner of the planning space, metres.
        zones: declared threat sites (``kind="threat"``) and no-fly zones (``kind="no_fly"``),
            local metres (:mod:`torchiso.uav.zones`).
    """

    uavs: tuple[UAV, ...]
    terrain: Terrain | RasterTerrain = field(default_factory=Terrain.paper)
    space: tuple[float, float, float] = PAPER_SPACE
    v_min: float = 40.0
    v_max: float = 60.0
    weights: tuple[float, float, float, float, float] = PAPER_WEIGHTS
    n_waypoints: int = 10
    samples_per_segment: int = 10
    cone_slope_deg: float = 0.5
    d_t_min: float = 1000.0
    name: str = ""
    clearance_m: float = 10.0
    origin: GeoOrigin | None = None
    space_min: tuple[float, float] = (0.0, 0.0)
    zones: tuple[Zone, ...] = ()

    def __post_init__(self) -> None:
        self._validate()

    # -- validation --------------------------------------------------------------------
    def _validate(self) -> None:
        space = _vector("space", self.space, 3)
        for i, (axis, v) in enumerate(zip("xyz", space, strict=True)):
            if v <= 0:
                raise _fail(f"space[{i}]", f"{axis} extent must be > 0", v)
        v_min = _number("v_min", self.v_min)
        v_max = _number("v_max", self.v_max)
        if v_min <= 0:
            raise _fail("v_min", "must be > 0", self.v_min)
        if v_min >= v_max:
            raise _fail("v_max", f"must be > v_min={plain(v_min)}", self.v_max)
        weights = _vector("weights", self.weights, 5)
        for i, w in enumerate(weights):
            if w < 0:
                raise _fail(f"weights[{i}]", "must be >= 0", w)
        if abs(sum(weights) - 1.0) > 1e-6:
            raise _fail("weights", f"must sum to 1 (sum={plain(sum(weights))})", list(self.weights))
        _integer("n_waypoints", self.n_waypoints, 1)
        _integer("samples_per_segment", self.samples_per_segment, 1)
        theta = _number("cone_slope_deg", self.cone_slope_deg)
        if not 0.0 < theta < 90.0:
            raise _fail("cone_slope_deg", "must be in (0, 90) degrees", self.cone_slope_deg)
        if _number("d_t_min", self.d_t_min) < 0:
            raise _fail("d_t_min", "must be >= 0", self.d_t_min)
        if not 0.0 <= _number("clearance_m", self.clearance_m) < space[2]:
            raise _fail("clearance_m", f"must be in [0, {plain(space[2])}) m", self.clearance_m)
        if not isinstance(self.name, str):
            raise _fail("name", "must be a string", self.name)
        lo_xy = _vector("space_min", self.space_min, 2)
        low = (lo_xy[0], lo_xy[1], 0.0)
        high = (lo_xy[0] + space[0], lo_xy[1] + space[1], space[2])
        if self.origin is not None and not isinstance(self.origin, GeoOrigin):
            raise _fail("origin", "must be a GeoOrigin or None", self.origin)
        if isinstance(self.terrain, RasterTerrain):
            self._validate_raster(low, high)
        elif not isinstance(self.terrain, Terrain):
            raise _fail("terrain", "must be a Terrain or a RasterTerrain", self.terrain)
        else:
            for c in PAPER_COEFFICIENTS:
                _number(f"terrain.{c}", getattr(self.terrain, c))
            for k, p in enumerate(self.terrain.peaks):
                if _number(f"terrain.peaks[{k}].height", p.height) <= 0:
                    raise _fail(f"terrain.peaks[{k}].height", "must be > 0", p.height)
                _vector(f"terrain.peaks[{k}].center", p.center, 2)
                for j, s in enumerate(_vector(f"terrain.peaks[{k}].slope_km", p.slope_km, 2)):
                    if s <= 0:
                        raise _fail(f"terrain.peaks[{k}].slope_km[{j}]", "must be > 0", s)
        if isinstance(self.zones, (str, bytes)) or not isinstance(self.zones, Sequence):
            raise _fail("zones", "must be a list of zones", self.zones)
        for k, z in enumerate(self.zones):
            if not isinstance(z, (CircleZone, PolygonZone)):
                raise _fail(f"zones[{k}]", "must be a CircleZone or a PolygonZone", z)
        # threat sites first, then no-fly zones, each in the order given: the order a file
        # written by to_dict reads back in
        object.__setattr__(self, "zones", tuple(sorted(self.zones, key=lambda z: z.kind == "no_fly")))
        if isinstance(self.uavs, (str, bytes)) or not isinstance(self.uavs, Sequence):
            raise _fail("uavs", "must be a list of UAVs", self.uavs)
        if len(self.uavs) < 1:
            raise _fail("uavs", "need at least 1 UAV", list(self.uavs))
        for u, uav in enumerate(self.uavs):
            if not isinstance(uav, UAV):
                raise _fail(f"uavs[{u}]", "must be a UAV", uav)
            for which in ("start", "target"):
                pt = _vector(f"uavs[{u}].{which}", getattr(uav, which), 3)
                for i, (axis, v, lo, hi) in enumerate(zip("xyz", pt, low, high, strict=True)):
                    if not lo <= v <= hi:
                        raise _fail(
                            f"uavs[{u}].{which}[{i}]",
                            f"{axis} outside the planning space [{plain(lo)}, {plain(hi)}] m",
                            v,
                        )
                if isinstance(self.terrain, RasterTerrain):
                    ground = float(self.terrain.grid.height(pt[0], pt[1]))
                    if pt[2] < ground + self.clearance_m:
                        raise _fail(
                            f"uavs[{u}].{which}[2]",
                            f"must be >= clearance_m = {plain(self.clearance_m)} m above the ground "
                            f"({ground:.1f} m there; take-off and landing are vertical below it)",
                            pt[2],
                        )
            s, e = uav.start, uav.target
            if math.hypot(e[0] - s[0], e[1] - s[1]) < 1.0:
                raise _fail(f"uavs[{u}].target", "must be >= 1 m horizontally from start", list(e))
            h = _number(f"uavs[{u}].safe_altitude", uav.safe_altitude)
            if not 0.0 <= h <= space[2]:
                raise _fail(
                    f"uavs[{u}].safe_altitude", f"must be in [0, {plain(space[2])}] m", uav.safe_altitude
                )
        margin = zone_margin_m(space)
        for k, z in enumerate(self.zones):
            problem = _reach_problem(z, low, high, margin)
            if problem is not None:
                raise ScenarioError(f"zones[{k}] ({z.kind} {plain(z.name)}): {problem}")
        self._validate_endpoints_clear()
        self._validate_ends_not_walled_apart(high[2])
        if self.origin is not None:
            corners = [(x, y) for x in (low[0], high[0]) for y in (low[1], high[1])]
            far = max(math.hypot(x, y) for x, y in corners)
            if far > WARN_DISTANCE_M:
                warnings.warn(
                    f"space: the planning space reaches {far / 1000:.1f} km from the origin "
                    f"(more than {WARN_DISTANCE_M / 1000:.0f} km): the flat map plane shortens "
                    f"distances there by about {far**3 / (6 * 6_371_000.0**2):.2f} m; put the "
                    "origin nearer the middle of the area",
                    UserWarning,
                    stacklevel=4,
                )

    def _validate_endpoints_clear(self) -> None:
        """No start or target, and no vertical climb from a launch site to its start (or descent
        from a target to its landing site), lies in a no-fly zone: no plan could then be
        feasible, and it is known before any work."""
        fenced = ZoneSet(self.no_fly_zones, "cpu", torch.float64)
        if not len(fenced):
            return
        ends = torch.tensor([[u.start, u.target] for u in self.uavs], dtype=torch.float64)  # (U, 2, 3)
        x, y, z = ends.unbind(-1)
        surface = self.terrain.surface("cpu", torch.float64)
        ground = surface.height(x, y)
        point = fenced.column_hits(x, y, z, z, surface)  # (U, 2, Z)
        column = fenced.column_hits(x, y, torch.minimum(z, ground), torch.maximum(z, ground), surface)
        order = fenced.circles + fenced.polygons
        for (u, e, k) in torch.nonzero(point | column).tolist():
            which, site = ("start", "launch site") if e == 0 else ("target", "landing site")
            zone = f"no-fly zone {plain(order[k].name)}"
            if point[u, e, k]:
                problem = f"lies inside {zone}"
            else:
                move = "climb from" if e == 0 else "descent to"
                problem = (f"the vertical {move} its {site} (ground {float(ground[u, e]):.1f} m) passes "
                           f"through {zone}")
            raise _fail(f"uavs[{u}].{which}", f"{problem}; no plan can avoid it",
                        list(getattr(self.uavs[u], which)))

    def _validate_ends_not_walled_apart(self, top_m: float) -> None:
        """No start or target lies in a hole of a no-fly polygon that walls off every altitude
        (from the ground, or no floor, up to at least the space's ceiling ``top_m``) while the
        other end lies outside that hole: every path between them would cross the zone."""
        walls = [z for z in self.no_fly_zones if isinstance(z, PolygonZone) and len(z.rings_m) > 1
                 and (z.floor_m is None or (z.altitude_ref == "agl" and z.floor_m <= 0.0))
                 and (z.ceiling_m is None or (z.altitude_ref == "amsl" and z.ceiling_m >= top_m))]
        if not walls:
            return
        ends = torch.tensor([[u.start[:2], u.target[:2]] for u in self.uavs], dtype=torch.float64)
        for zone in walls:
            holes = ZoneSet([PolygonZone((h,)) for h in zone.rings_m[1:]], "cpu", torch.float64)
            inside = (holes.horizontal_depth(ends.reshape(-1, 2)) > 0).reshape(len(self.uavs), 2, -1)
            for u, h in torch.nonzero(inside[:, 0] != inside[:, 1]).tolist():
                which, other = ("target", "start") if inside[u, 1, h] else ("start", "target")
                raise _fail(f"uavs[{u}].{which}",
                            f"lies in hole {h} of no-fly zone {plain(zone.name)}, which walls off every "
                            f"altitude up to the space's ceiling, and its {other} lies outside that hole; "
                            "no plan can link them", list(getattr(self.uavs[u], which)))

    def _validate_raster(self, low: tuple[float, ...], high: tuple[float, ...]) -> None:
        """The elevation data covers the planning space and lies below its ceiling."""
        grid = self.terrain.grid  # type: ignore[union-attr]
        if not grid.covers(low[0], low[1], high[0], high[1]):
            w, s, e, n = grid.bounds_m
            raise _fail(
                "space",
                f"the planning space x [{low[0]:.1f}, {high[0]:.1f}] y [{low[1]:.1f}, {high[1]:.1f}] m "
                f"is not covered by the elevation data (x [{w:.1f}, {e:.1f}] y [{s:.1f}, {n:.1f}] m)",
                [list(self.space_min), list(self.space)],
            )
        top = float(grid.heights.max())
        if high[2] <= top + self.clearance_m:
            raise _fail("space[2]", f"the ceiling must lie above the highest ground ({top:.1f} m) "
                        "plus clearance_m", high[2])

    # -- constructors ------------------------------------------------------------------
    @classmethod
    def make(
        cls,
        starts: Sequence[Sequence[float]],
        targets: Sequence[Sequence[float]],
        safe_altitudes: Sequence[float] | None = None,
        **kwargs: Any,
    ) -> Scenario:
        """Build from start/target lists (metres); default safe altitudes if not given."""
        if len(starts) != len(targets):
            raise _fail("targets", f"need one target per start ({len(starts)})", len(targets))
        z_max = kwargs.get("space", PAPER_SPACE)[2]
        if safe_altitudes is None:
            safe_altitudes = default_safe_altitudes(len(starts), z_max)
        if len(safe_altitudes) != len(starts):
            raise _fail("safe_altitudes", f"need one per UAV ({len(starts)})", safe_altitudes)
        uavs = tuple(
            UAV(tuple(s), tuple(t), h)  # type: ignore[arg-type]
            for s, t, h in zip(starts, targets, safe_altitudes, strict=True)
        )
        return cls(uavs=uavs, **kwargs)

    @classmethod
    def paper_case(cls, case: int, **kwargs: Any) -> Scenario:
        """Case 1, 2 or 3 of §3.2 (Tables 5, 7, 9) with the paper's terrain and parameters."""
        if case not in _PAPER_CASES:
            raise _fail("case", "must be 1, 2 or 3", case)
        rows = _PAPER_CASES[case]
        starts = [(1000.0 * s[0], 1000.0 * s[1], float(s[2])) for s, _ in rows]
        targets = [(1000.0 * t[0], 1000.0 * t[1], float(t[2])) for _, t in rows]
        kwargs.setdefault("name", f"paper case {case}")
        return cls.make(starts, targets, **kwargs)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, base_dir: str | Path | None = None) -> Scenario:
        """Build from a mapping with the file layout of ``docs/MODEL.md`` ("Scenario") (metres,
        or latitude/longitude with an ``origin``). Relative file paths (elevation data, GeoJSON)
        are taken from ``base_dir`` (default: the working directory)."""
        data = _mapping("", data, _TOP_KEYS)
        if "uavs" not in data:
            raise _fail("uavs", "missing (need at least 1 UAV)", None)
        kw: dict[str, Any] = {}
        origin = None
        if "origin" in data:
            try:
                origin = GeoOrigin.from_mapping(data["origin"])
            except GeoError as err:
                raise ScenarioError(str(err)) from None
            kw["origin"] = origin
        if "space" in data:
            kw["space"] = _vector("space", data["space"], 3)
        if "space_min" in data:
            kw["space_min"] = _vector("space_min", data["space_min"], 2)
        for key in ("v_min", "v_max", "cone_slope_deg", "d_t_min", "clearance_m"):
            if key in data:
                kw[key] = _number(key, data[key])
        if "weights" in data:
            kw["weights"] = _vector("weights", data["weights"], 5)
        for key in ("n_waypoints", "samples_per_segment"):
            if key in data:
                kw[key] = _integer(key, data[key], 1)
        if "name" in data:
            if not isinstance(data["name"], str):
                raise _fail("name", "must be a string", data["name"])
            kw["name"] = data["name"]
        terrain: Terrain | RasterTerrain = Terrain.paper()
        if "terrain" in data:
            terrain = _terrain_from_dict(data["terrain"], origin, base_dir, _planning_window(kw))
            kw["terrain"] = terrain
        if isinstance(terrain, RasterTerrain):
            _raster_space(terrain, kw)
        kw["zones"] = _zones_from_dict(data, origin, base_dir, _reach_check(kw))
        raw_uavs = data["uavs"]
        if isinstance(raw_uavs, (str, bytes, Mapping)) or not isinstance(raw_uavs, Sequence):
            raise _fail("uavs", "must be a list of UAV tables", raw_uavs)
        if len(raw_uavs) < 1:
            raise _fail("uavs", "need at least 1 UAV", list(raw_uavs))
        z_max = kw.get("space", PAPER_SPACE)[2]
        defaults = default_safe_altitudes(len(raw_uavs), z_max)
        uavs = []
        for u, raw in enumerate(raw_uavs):
            raw = _mapping(f"uavs[{u}]", raw, _UAV_KEYS)
            ends = []
            for key in ("start", "target"):
                geo_key = f"{key}_geo"
                if (key in raw) == (geo_key in raw):
                    raise _fail(f"uavs[{u}].{key}", f"give exactly one of {key} (m) and {geo_key}",
                                raw.get(key, raw.get(geo_key)))
                if key in raw:
                    ends.append(_vector(f"uavs[{u}].{key}", raw[key], 3))
                else:
                    ends.append(_geo_point(f"uavs[{u}].{geo_key}", raw[geo_key], origin, terrain))
            h = raw.get("safe_altitude", defaults[u])
            uavs.append(UAV(ends[0], ends[1], _number(f"uavs[{u}].safe_altitude", h)))  # type: ignore[arg-type]
        return cls(uavs=tuple(uavs), **kw)

    @classmethod
    def from_file(cls, path: str | Path) -> Scenario:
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
            toml = _toml_module()
            with path.open("rb") as fh:
                try:
                    data = toml.load(fh)
                except toml.TOMLDecodeError as exc:
                    raise ScenarioError(f"{path}: invalid TOML ({exc})") from None
        else:
            raise _fail("path", "scenario file must end in .toml or .json", str(path))
        return cls.from_dict(data, base_dir=path.parent)

    def to_dict(self) -> dict[str, Any]:
        """Inverse of :meth:`from_dict` (JSON/TOML-ready plain data; points in metres, file
        paths as stored)."""
        t = self.terrain
        if isinstance(t, RasterTerrain):
            try:
                terrain = t.to_dict()
            except RasterError as err:
                raise ScenarioError(str(err)) from None
        else:
            terrain = {
                **{c: getattr(t, c) for c in PAPER_COEFFICIENTS},
                "peaks": [
                    {"height": p.height, "center": list(p.center), "slope_km": list(p.slope_km)}
                    for p in t.peaks
                ],
            }
        out: dict[str, Any] = {
            "name": self.name,
            "space": list(self.space),
            "v_min": self.v_min,
            "v_max": self.v_max,
            "weights": list(self.weights),
            "n_waypoints": self.n_waypoints,
            "samples_per_segment": self.samples_per_segment,
            "cone_slope_deg": self.cone_slope_deg,
            "d_t_min": self.d_t_min,
            "clearance_m": self.clearance_m,
            "terrain": terrain,
            "uavs": [
                {"start": list(u.start), "target": list(u.target), "safe_altitude": u.safe_altitude}
                for u in self.uavs
            ],
        }
        if self.origin is not None:
            o = self.origin
            out["origin"] = {"lat_deg": o.lat_deg, "lon_deg": o.lon_deg, "alt_m": o.alt_m}
        if tuple(self.space_min) != (0.0, 0.0):
            out["space_min"] = list(self.space_min)
        for key, kind in (("threats", "threat"), ("no_fly", "no_fly")):
            tables = [_zone_to_dict(z) for z in self.zones if z.kind == kind]
            if tables:
                out[key] = tables
        return out

    # -- convenience -------------------------------------------------------------------
    @property
    def n_uavs(self) -> int:
        return len(self.uavs)

    @property
    def n_points(self) -> int:
        """Points per path, ``n + 2`` (S, P1..Pn, E)."""
        return self.n_waypoints + 2

    @property
    def tan_theta(self) -> float:
        return math.tan(math.radians(self.cone_slope_deg))

    @property
    def raster(self) -> bool:
        """The terrain comes from elevation data."""
        return isinstance(self.terrain, RasterTerrain)

    @property
    def cone_peaks(self) -> tuple[Peak, ...]:
        """The peaks the threat cones of eqs. (9)-(10) stand on: the analytic terrain's (Table 4
        by default); none over elevation data, where threats are declared as zones."""
        return () if isinstance(self.terrain, RasterTerrain) else self.terrain.peaks

    @property
    def threat_zones(self) -> tuple[Zone, ...]:
        return tuple(z for z in self.zones if z.kind == "threat")

    @property
    def no_fly_zones(self) -> tuple[Zone, ...]:
        return tuple(z for z in self.zones if z.kind == "no_fly")

    @property
    def space_box(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """``(low, high)`` corners of the planning space, metres."""
        x0, y0 = self.space_min
        return (x0, y0, 0.0), (x0 + self.space[0], y0 + self.space[1], self.space[2])

    def __getattr__(self, name: str) -> Any:
        # evaluation moved to the problem built from the scenario; say where, in one line
        if name in _MOVED:
            raise AttributeError(
                f"Scenario.{name} moved: build a PlanningProblem(scenario) "
                f"(torchiso.uav.problem) and call its {_MOVED[name]}")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


#: methods of the 0.1 Scenario now on :class:`~torchiso.uav.problem.PlanningProblem`.
_MOVED = {"encoding": "encoding attribute", "evaluate": "evaluate(paths)",
          "path_terms": "path_terms(paths)", "fleet_fitness": "fleet_fitness(x, representatives)",
          "objective": "objective(x)"}


def _terrain_from_dict(raw: Any, origin: GeoOrigin | None, base_dir: str | Path | None,
                       window_m: tuple[float, float, float, float] | None = None) -> Terrain | RasterTerrain:
    if isinstance(raw, Mapping) and raw.get("source", "paper") != "paper":
        return _raster_from_dict(raw, origin, base_dir, window_m)
    raw = _mapping("terrain", raw, _TERRAIN_KEYS)
    coeffs = {c: _number(f"terrain.{c}", raw[c]) for c in PAPER_COEFFICIENTS if c in raw}
    peaks: tuple[Peak, ...] = PAPER_PEAKS
    if "peaks" in raw:
        raw_peaks = raw["peaks"]
        if isinstance(raw_peaks, (str, bytes, Mapping)) or not isinstance(raw_peaks, Sequence):
            raise _fail("terrain.peaks", "must be a list of peak tables", raw_peaks)
        out = []
        for k, rp in enumerate(raw_peaks):
            rp = _mapping(f"terrain.peaks[{k}]", rp, _PEAK_KEYS)
            for key in _PEAK_KEYS:
                if key not in rp:
                    raise _fail(f"terrain.peaks[{k}].{key}", "missing", None)
            out.append(
                Peak(
                    _number(f"terrain.peaks[{k}].height", rp["height"]),
                    _vector(f"terrain.peaks[{k}].center", rp["center"], 2),  # type: ignore[arg-type]
                    _vector(f"terrain.peaks[{k}].slope_km", rp["slope_km"], 2),  # type: ignore[arg-type]
                )
            )
        peaks = tuple(out)
    return Terrain(peaks=peaks, **coeffs)


def _resolve(path: Any, name: str, base_dir: str | Path | None) -> str:
    if not isinstance(path, str) or not path:
        raise _fail(name, "must be a file path (string)", path)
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
    raw = _mapping("terrain", raw, _RASTER_KEYS)
    source = raw["source"]
    kw: dict[str, Any] = {"origin": origin, "window_m": window_m}
    if "path" in raw:
        kw["path"] = _resolve(raw["path"], "terrain.path", base_dir)
    if "georef" in raw:
        if not isinstance(raw["georef"], Mapping):
            raise _fail("terrain.georef", "must be a table", raw["georef"])
        kw["georef"] = dict(raw["georef"])
    if "bounds_m" in raw:
        b = _vector("terrain.bounds_m", raw["bounds_m"], 4)
        if not (b[0] < b[2] and b[1] < b[3]):
            raise _fail("terrain.bounds_m", "must be (west, south, east, north) with west < east and "
                        "south < north", list(b))
        kw["bounds_m"] = b
    if "band" in raw:
        kw["band"] = _integer("terrain.band", raw["band"], 1)
    try:
        return RasterTerrain.load(source, **kw)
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
        top = math.ceil(float(terrain.grid.heights.max()) / 100.0) * 100.0 + DEM_HEADROOM_M
        kw["space"] = (e - x0, n - y0, top)


def _geo_point(name: str, raw: Any, origin: GeoOrigin | None,
               terrain: Terrain | RasterTerrain) -> tuple[float, float, float]:
    """``{lat_deg, lon_deg, alt_m | agl_m}`` (WGS 84, metres above sea level or above the
    ground) -> local metres."""
    raw = _mapping(name, raw, _GEO_POINT_KEYS)
    if origin is None:
        raise _fail(name, "needs the scenario's [origin] (lat_deg, lon_deg)", dict(raw))
    for key in ("lat_deg", "lon_deg"):
        if key not in raw:
            raise _fail(f"{name}.{key}", "missing", None)
    if ("alt_m" in raw) == ("agl_m" in raw):
        raise _fail(name, "give exactly one of alt_m (above sea level) and agl_m (above the ground)",
                    dict(raw))
    x, y = _geo_to_local(name, raw, origin)
    if "alt_m" in raw:
        z = _number(f"{name}.alt_m", raw["alt_m"])
    else:
        # the ground under the point, as the cost sees it
        ground = terrain.height(torch.tensor(x, dtype=torch.float64), torch.tensor(y, dtype=torch.float64))
        z = float(ground) + _number(f"{name}.agl_m", raw["agl_m"])
    return (x, y, z)


def _reach_check(kw: Mapping[str, Any]) -> Callable[[Zone], str | None]:
    """The planning-area rule for the zones of a file, so that each is refused under the name it
    has there; a space that is itself invalid is left to the constructor's message."""
    try:
        space = _vector("space", kw.get("space", PAPER_SPACE), 3)
        x0, y0 = _vector("space_min", kw.get("space_min", (0.0, 0.0)), 2)
    except ScenarioError:
        return lambda zone: None
    if not (space[0] > 0 and space[1] > 0):
        return lambda zone: None
    low, high, margin = (x0, y0), (x0 + space[0], y0 + space[1]), zone_margin_m(space)
    return lambda zone: _reach_problem(zone, low, high, margin)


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
        raw = _mapping("zones", data["zones"], {"geojson"})
        if "geojson" in raw:
            path = _resolve(raw["geojson"], "zones.geojson", base_dir)
            if origin is None:
                raise _fail("zones.geojson", "GeoJSON is in longitude/latitude: needs the scenario's "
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
            raise _fail(key, "must be a list of tables", tables)
        for k, t in enumerate(tables):
            zone = _zone_from_dict(f"{key}[{k}]", t, kind, origin)
            problem = check(zone)
            if problem is not None:
                raise ScenarioError(f"{key}[{k}]: {problem}")
            zones.append(zone)
    return tuple(zones)


def _ring_m(name: str, value: Any) -> tuple[tuple[float, float], ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) < 3:
        raise _fail(name, "must be a list of at least 3 [x, y] points (m)", value)
    return tuple(_vector(f"{name}[{i}]", p, 2) for i, p in enumerate(value))  # type: ignore[misc]


def _zone_from_dict(name: str, raw: Any, kind: str, origin: GeoOrigin | None) -> Zone:
    """A circle (``center`` m or ``center_geo``, ``radius_m``) or a polygon (``polygon`` m,
    optional ``holes``), with ``floor_m``/``ceiling_m``/``altitude_ref``/``name``."""
    raw = _mapping(name, raw, _ZONE_KEYS)
    limits: dict[str, Any] = {}
    for key in ("floor_m", "ceiling_m"):
        if key in raw:
            limits[key] = _number(f"{name}.{key}", raw[key])
    ref = raw.get("altitude_ref", "amsl")
    if ref not in ("amsl", "agl"):
        raise _fail(f"{name}.altitude_ref", "must be 'amsl' or 'agl'", ref)
    label = raw.get("name", name)
    if not isinstance(label, str):
        raise _fail(f"{name}.name", "must be a string", label)
    circle = [k for k in ("center", "center_geo") if k in raw]
    if len(circle) + ("polygon" in raw) != 1:
        raise _fail(name, "give exactly one of center (m), center_geo or polygon (m)", dict(raw))
    try:
        if "polygon" in raw:
            if "radius_m" in raw:
                raise _fail(f"{name}.radius_m", "a polygon has no radius", raw["radius_m"])
            rings = [_ring_m(f"{name}.polygon", raw["polygon"])]
            holes = raw.get("holes", [])
            if isinstance(holes, (str, bytes)) or not isinstance(holes, Sequence):
                raise _fail(f"{name}.holes", "must be a list of rings", holes)
            rings += [_ring_m(f"{name}.holes[{i}]", h) for i, h in enumerate(holes)]
            return PolygonZone(tuple(rings), altitude_ref=ref, kind=kind, name=label, **limits)
        if "holes" in raw:
            raise _fail(f"{name}.holes", "only a polygon has holes", raw["holes"])
        if "radius_m" not in raw:
            raise _fail(f"{name}.radius_m", "missing", None)
        radius = _number(f"{name}.radius_m", raw["radius_m"])
        if "center" in raw:
            centre = _vector(f"{name}.center", raw["center"], 2)
        else:
            geo = _mapping(f"{name}.center_geo", raw["center_geo"], {"lat_deg", "lon_deg"})
            if origin is None:
                raise _fail(f"{name}.center_geo", "needs the scenario's [origin]", dict(geo))
            for key in ("lat_deg", "lon_deg"):
                if key not in geo:
                    raise _fail(f"{name}.center_geo.{key}", "missing", None)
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


def _toml_module() -> Any:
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
