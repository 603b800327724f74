"""The scenario record (§1, §3.2): terrain, planning space, UAV fleet and cost parameters, frozen
and validated on construction.

A :class:`Scenario` fixes everything the cost of eq. (4) depends on; what evaluates it on a device
is :class:`~torchiso.uav.problem.PlanningProblem`, built from it. Construction checks every field
and refuses a bad one with a one-line :class:`~.checks.ScenarioError`, and reads no file: a
scenario file is read by :mod:`.files`, and an elevation grid is loaded there, before the record
is built. Units, frames and defaults: ``docs/MODEL.md``, "Scenario"; the rules on elevation data,
zones and latitude/longitude: "Real terrain, zones and geographic coordinates"; this module's
layout: "Scenario record, files and cases".
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import torch

from ...core.messages import plain
from ..geo import WARN_DISTANCE_M, GeoOrigin
from ..ground import Ground, GroundError, Peak, Terrain
from ..vehicle import Envelope, VehicleError
from ..vehicle.segments import AIRSPEED_GRID
from ..zones import CircleZone, PolygonZone, Zone, ZoneSet, distance_to_box_m
from .cases import PAPER_SPACE, PAPER_WEIGHTS, default_safe_altitudes, paper_ends
from .checks import ScenarioError, fail, integer, number, vector
from .migration import missing_attribute

#: A zone must reach within ``max(ZONE_MARGIN_MIN_M, ZONE_MARGIN_FRACTION * max(X, Y))`` of the
#: planning area (:func:`zone_margin_m`; ``docs/MODEL.md``, "Zones and the planning area").
ZONE_MARGIN_FRACTION = 0.1
ZONE_MARGIN_MIN_M = 1000.0


def zone_margin_m(space: Sequence[float]) -> float:
    """How far outside the planning area ``space = (X, Y, ...)`` a zone may lie, metres: a tenth
    of the larger horizontal side, at least 1 km."""
    return max(ZONE_MARGIN_MIN_M, ZONE_MARGIN_FRACTION * max(float(space[0]), float(space[1])))


def reach_problem(zone: Zone, low: Sequence[float], high: Sequence[float], margin_m: float) -> str | None:
    """Why ``zone`` lies too far from the planning area ``[low, high]`` (horizontally), or None."""
    d = distance_to_box_m(zone, (low[0], low[1], high[0], high[1]))
    if d <= margin_m:
        return None
    return (f"lies {d / 1000:.1f} km outside the planning area x [{low[0]:.0f}, {high[0]:.0f}] y "
            f"[{low[1]:.0f}, {high[1]:.0f}] m; a zone must reach within {margin_m / 1000:.1f} km of it "
            "(check its coordinates)")


def climb_reach_m(env: Envelope, v_min: float, v_max: float, horizontal_m: float) -> tuple[float, float]:
    """The most height ``(up, down)`` metres a path of ``horizontal_m`` horizontal metres can
    gain or lose within ``env`` at the airspeeds ``[v_min, v_max]``: the steepest slope over the
    ground any airspeed of the model's grid holds, facing the whole wind (``docs/MODEL.md``,
    "Vehicle envelopes", Validation). ``inf`` where a limit is not given or the wind allows any."""
    a = np.linspace(v_min, v_max, AIRSPEED_GRID)
    w = env.wind_speed_mps
    out = []
    for limit in (env.climb, env.descent):
        if limit is None:
            out.append(math.inf)
            continue
        gamma = limit.angle_rad(a)
        # the slope over the ground is a sin(gamma) / g, g at least a cos(gamma) - w against the wind
        over = a * np.cos(gamma) - w
        slope = np.where(over > 0, a * np.sin(gamma) / np.maximum(over, 1e-300), math.inf)
        out.append(float(slope.max()) * horizontal_m)
    return out[0], out[1]


def _validate_envelope(name: str, uav: UAV, v_min: float, v_max: float, n_waypoints: int,
                       space: Sequence[float]) -> None:
    """Refuse an envelope no plan of this scenario can satisfy, naming it ``name``."""
    env = uav.vehicle
    if not isinstance(env, Envelope):
        raise fail(name, "must be an Envelope or None", env)
    try:
        lo, hi = env.airspeed_range(v_min, v_max)
    except VehicleError as err:
        raise ScenarioError(f"{name}: {err}") from None
    if env.wind_speed_mps >= lo:
        raise fail(f"{name}.wind_speed_mps", f"must be below the lowest airspeed commanded, "
                   f"{plain(lo)} m/s (it could not hold every heading against the wind)",
                   env.wind_speed_mps)
    # the longest horizontal distance n + 1 legs can fly inside the space: each at most its diagonal
    reach = (n_waypoints + 1) * math.hypot(space[0], space[1])
    up, down = climb_reach_m(env, lo, hi, reach)
    dz = uav.target[2] - uav.start[2]
    for key, need, most in (("climb", dz, up), ("descent", -dz, down)):
        if need > most:
            raise fail(f"{name}.{key}", f"the target lies {abs(dz):.1f} m {'above' if dz > 0 else 'below'}"
                       f" its start, more than the {most:.1f} m the limit allows over the longest "
                       f"path {n_waypoints + 1} legs can fly in the space ({reach / 1000:.1f} km)",
                       getattr(env, key).to_dict())


@dataclass(frozen=True)
class UAV:
    """One UAV: start ``S`` and target ``E`` (metres), its safe altitude (metres above
    terrain, ``safth`` of eq. 7) and its flight envelope (None: the paper's vehicle, any speed of
    ``[v_min, v_max]`` on any segment, in calm air)."""

    start: tuple[float, float, float]
    target: tuple[float, float, float]
    safe_altitude: float
    vehicle: Envelope | None = None


@dataclass(frozen=True)
class Scenario:
    """A cooperative planning problem (units and defaults: ``docs/MODEL.md``, "Scenario").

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
    terrain: Ground = field(default_factory=Terrain.paper)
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
        space = vector("space", self.space, 3)
        for i, (axis, v) in enumerate(zip("xyz", space, strict=True)):
            if v <= 0:
                raise fail(f"space[{i}]", f"{axis} extent must be > 0", v)
        v_min = number("v_min", self.v_min)
        v_max = number("v_max", self.v_max)
        if v_min <= 0:
            raise fail("v_min", "must be > 0", self.v_min)
        if v_min >= v_max:
            raise fail("v_max", f"must be > v_min={plain(v_min)}", self.v_max)
        weights = vector("weights", self.weights, 5)
        for i, w in enumerate(weights):
            if w < 0:
                raise fail(f"weights[{i}]", "must be >= 0", w)
        if abs(sum(weights) - 1.0) > 1e-6:
            raise fail("weights", f"must sum to 1 (sum={plain(sum(weights))})", list(self.weights))
        integer("n_waypoints", self.n_waypoints, 1)
        integer("samples_per_segment", self.samples_per_segment, 1)
        theta = number("cone_slope_deg", self.cone_slope_deg)
        if not 0.0 < theta < 90.0:
            raise fail("cone_slope_deg", "must be in (0, 90) degrees", self.cone_slope_deg)
        if number("d_t_min", self.d_t_min) < 0:
            raise fail("d_t_min", "must be >= 0", self.d_t_min)
        if not 0.0 <= number("clearance_m", self.clearance_m) < space[2]:
            raise fail("clearance_m", f"must be in [0, {plain(space[2])}) m", self.clearance_m)
        if not isinstance(self.name, str):
            raise fail("name", "must be a string", self.name)
        lo_xy = vector("space_min", self.space_min, 2)
        low = (lo_xy[0], lo_xy[1], 0.0)
        high = (lo_xy[0] + space[0], lo_xy[1] + space[1], space[2])
        if self.origin is not None and not isinstance(self.origin, GeoOrigin):
            raise fail("origin", "must be a GeoOrigin or None", self.origin)
        if not isinstance(self.terrain, Ground):
            raise fail("terrain", "must be a Terrain or a RasterTerrain", self.terrain)
        try:
            self.terrain.validate(low, high, clearance_m=self.clearance_m)
        except GroundError as err:
            raise ScenarioError(str(err)) from None
        if isinstance(self.zones, (str, bytes)) or not isinstance(self.zones, Sequence):
            raise fail("zones", "must be a list of zones", self.zones)
        for k, z in enumerate(self.zones):
            if not isinstance(z, (CircleZone, PolygonZone)):
                raise fail(f"zones[{k}]", "must be a CircleZone or a PolygonZone", z)
        # threat sites first, then no-fly zones, each in the order given: the order a file
        # written by to_dict reads back in
        object.__setattr__(self, "zones", tuple(sorted(self.zones, key=lambda z: z.kind == "no_fly")))
        if isinstance(self.uavs, (str, bytes)) or not isinstance(self.uavs, Sequence):
            raise fail("uavs", "must be a list of UAVs", self.uavs)
        if len(self.uavs) < 1:
            raise fail("uavs", "need at least 1 UAV", list(self.uavs))
        for u, uav in enumerate(self.uavs):
            if not isinstance(uav, UAV):
                raise fail(f"uavs[{u}]", "must be a UAV", uav)
            for which in ("start", "target"):
                pt = vector(f"uavs[{u}].{which}", getattr(uav, which), 3)
                for i, (axis, v, lo, hi) in enumerate(zip("xyz", pt, low, high, strict=True)):
                    if not lo <= v <= hi:
                        raise fail(
                            f"uavs[{u}].{which}[{i}]",
                            f"{axis} outside the planning space [{plain(lo)}, {plain(hi)}] m",
                            v,
                        )
                # take-off and landing sites on real ground are checked; the paper's cases start on
                # the analytic terrain at z = 0
                ground = self.terrain.height_at(pt[0], pt[1]) if self.terrain.ends_above_ground else None
                if ground is not None and pt[2] < ground + self.clearance_m:
                    raise fail(
                        f"uavs[{u}].{which}[2]",
                        f"must be >= clearance_m = {plain(self.clearance_m)} m above the ground "
                        f"({ground:.1f} m there; take-off and landing are vertical below it)",
                        pt[2],
                    )
            s, e = uav.start, uav.target
            if math.hypot(e[0] - s[0], e[1] - s[1]) < 1.0:
                raise fail(f"uavs[{u}].target", "must be >= 1 m horizontally from start", list(e))
            h = number(f"uavs[{u}].safe_altitude", uav.safe_altitude)
            if not 0.0 <= h <= space[2]:
                raise fail(
                    f"uavs[{u}].safe_altitude", f"must be in [0, {plain(space[2])}] m", uav.safe_altitude
                )
            if uav.vehicle is not None:
                _validate_envelope(f"uavs[{u}].vehicle", uav, v_min, v_max, self.n_waypoints, space)
        margin = zone_margin_m(space)
        for k, z in enumerate(self.zones):
            problem = reach_problem(z, low, high, margin)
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
            raise fail(f"uavs[{u}].{which}", f"{problem}; no plan can avoid it",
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
                raise fail(f"uavs[{u}].{which}",
                           f"lies in hole {h} of no-fly zone {plain(zone.name)}, which walls off every "
                           f"altitude up to the space's ceiling, and its {other} lies outside that hole; "
                           "no plan can link them", list(getattr(self.uavs[u], which)))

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
            raise fail("targets", f"need one target per start ({len(starts)})", len(targets))
        z_max = kwargs.get("space", PAPER_SPACE)[2]
        if safe_altitudes is None:
            safe_altitudes = default_safe_altitudes(len(starts), z_max)
        if len(safe_altitudes) != len(starts):
            raise fail("safe_altitudes", f"need one per UAV ({len(starts)})", safe_altitudes)
        uavs = tuple(
            UAV(tuple(s), tuple(t), h)  # type: ignore[arg-type]
            for s, t, h in zip(starts, targets, safe_altitudes, strict=True)
        )
        return cls(uavs=uavs, **kwargs)

    @classmethod
    def paper_case(cls, case: int, **kwargs: Any) -> Scenario:
        """Case 1, 2 or 3 of §3.2 (Tables 5, 7, 9) with the paper's terrain and parameters."""
        starts, targets = paper_ends(case)
        kwargs.setdefault("name", f"paper case {case}")
        return cls.make(starts, targets, **kwargs)

    # -- files: read and written by :mod:`.files`, attached by the package ------------------
    #: ``Scenario.from_dict(data, *, base_dir=None)``: :func:`.files.from_dict`.
    from_dict: ClassVar[Callable[..., Scenario]]
    #: ``Scenario.from_file(path)``: :func:`.files.from_file`.
    from_file: ClassVar[Callable[..., Scenario]]
    #: ``scenario.to_dict()``: :func:`.files.to_dict`.
    to_dict: ClassVar[Callable[[Scenario], dict[str, Any]]]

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
        return self.terrain.area_m is not None

    @property
    def cone_peaks(self) -> tuple[Peak, ...]:
        """The peaks the threat cones of eqs. (9)-(10) stand on: the analytic terrain's (Table 4
        by default); none over elevation data, where threats are declared as zones."""
        return self.terrain.cone_peaks

    @property
    def envelopes(self) -> tuple[Envelope | None, ...] | None:
        """Each UAV's flight envelope, or None when no UAV has one (the paper's vehicle)."""
        found = tuple(u.vehicle for u in self.uavs)
        return None if all(e is None for e in found) else found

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
        raise missing_attribute(type(self).__name__, name)

