"""Planning scenario: terrain, planning space, UAV fleet and cost parameters (§1, §3.2).

A :class:`Scenario` fixes everything the cost of eq. (4) depends on:

* the terrain of eqs. (1)-(3) (:class:`~torchiso.uav.terrain.Terrain`);
* the planning space ``[0, X] x [0, Y] x [0, Z]`` in metres (paper: 100 km x 100 km x 500 m);
* the UAVs: start ``S`` and target ``E`` in metres, and a per-UAV safe altitude
  ``safth_u`` (eq. 7) in metres **above the terrain**;
* the speed range ``[v_min, v_max]`` in m/s (paper: 40-60 m/s) used by eqs. (11)-(12);
* the weights ``w1..w5`` of eq. (4) (paper: 0.4, 0.2, 0.1, 0.2, 0.1);
* the number of waypoints ``n`` (paper: 10) and of threat samples per segment ``m`` (eq. 8);
* the threat cone slope ``theta`` (eq. 10) and the minimum distance ``d_Tmin`` (eq. 9);
* the clearance ``clearance_m`` the cost asks of every waypoint and threat sample above the
  terrain (10 m; not in the paper, see ``docs/MODEL.md``, "Terrain collision").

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
coordinates here are metres: ``(1, 1, 0)`` in a table is ``(1000, 1000, 0)`` m.

Files. :meth:`Scenario.from_file` reads TOML or JSON with the layout documented in
``docs/MODEL.md`` ("Scenario") (example: ``examples/scenario_example.toml``). Every field is
validated before any work; a problem raises :class:`ScenarioError` (a ``ValueError``) whose
one-line message names the field and the offending value.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .terrain import PAPER_COEFFICIENTS, PAPER_PEAKS, Peak, Terrain

__all__ = [
    "UAV",
    "Scenario",
    "ScenarioError",
    "default_safe_altitudes",
    "PAPER_WEIGHTS",
    "PAPER_SPACE",
]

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
    return ScenarioError(f"{name}: {problem}, got {value!r}")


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
}
_TERRAIN_KEYS = set(PAPER_COEFFICIENTS) | {"peaks"}
_PEAK_KEYS = {"height", "center", "slope_km"}
_UAV_KEYS = {"start", "target", "safe_altitude"}


@dataclass(frozen=True)
class Scenario:
    """A cooperative planning problem (see module docstring for units and defaults).

    Attributes:
        uavs: the fleet, ``U >= 1``.
        terrain: eqs. (1)-(3).
        space: ``(X, Y, Z)`` metres; the planning space is ``[0, X] x [0, Y] x [0, Z]``.
        v_min, v_max: speed range, m/s.
        weights: ``(w1, .., w5)`` of eq. (4): fuel, angle, height, threat, coop.
        n_waypoints: ``n``, free waypoints per path (paths have ``n + 2`` points).
        samples_per_segment: ``m`` of eq. (8), threat samples per path segment.
        cone_slope_deg: ``theta`` of eq. (10), degrees.
        d_t_min: ``d_Tmin`` of eq. (9), metres.
        clearance_m: height above the terrain below which the cost counts a collision, metres.
    """

    uavs: tuple[UAV, ...]
    terrain: Terrain = field(default_factory=Terrain.paper)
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
            raise _fail("v_max", f"must be > v_min={v_min!r}", self.v_max)
        weights = _vector("weights", self.weights, 5)
        for i, w in enumerate(weights):
            if w < 0:
                raise _fail(f"weights[{i}]", "must be >= 0", w)
        if abs(sum(weights) - 1.0) > 1e-6:
            raise _fail("weights", f"must sum to 1 (sum={sum(weights)!r})", list(self.weights))
        _integer("n_waypoints", self.n_waypoints, 1)
        _integer("samples_per_segment", self.samples_per_segment, 1)
        theta = _number("cone_slope_deg", self.cone_slope_deg)
        if not 0.0 < theta < 90.0:
            raise _fail("cone_slope_deg", "must be in (0, 90) degrees", self.cone_slope_deg)
        if _number("d_t_min", self.d_t_min) < 0:
            raise _fail("d_t_min", "must be >= 0", self.d_t_min)
        if not 0.0 <= _number("clearance_m", self.clearance_m) < space[2]:
            raise _fail("clearance_m", f"must be in [0, {space[2]!r}) m", self.clearance_m)
        if not isinstance(self.name, str):
            raise _fail("name", "must be a string", self.name)
        if not isinstance(self.terrain, Terrain):
            raise _fail("terrain", "must be a Terrain", self.terrain)
        for c in PAPER_COEFFICIENTS:
            _number(f"terrain.{c}", getattr(self.terrain, c))
        for k, p in enumerate(self.terrain.peaks):
            if _number(f"terrain.peaks[{k}].height", p.height) <= 0:
                raise _fail(f"terrain.peaks[{k}].height", "must be > 0", p.height)
            _vector(f"terrain.peaks[{k}].center", p.center, 2)
            for j, s in enumerate(_vector(f"terrain.peaks[{k}].slope_km", p.slope_km, 2)):
                if s <= 0:
                    raise _fail(f"terrain.peaks[{k}].slope_km[{j}]", "must be > 0", s)
        if isinstance(self.uavs, (str, bytes)) or not isinstance(self.uavs, Sequence):
            raise _fail("uavs", "must be a list of UAVs", self.uavs)
        if len(self.uavs) < 1:
            raise _fail("uavs", "need at least 1 UAV", list(self.uavs))
        for u, uav in enumerate(self.uavs):
            if not isinstance(uav, UAV):
                raise _fail(f"uavs[{u}]", "must be a UAV", uav)
            for which in ("start", "target"):
                pt = _vector(f"uavs[{u}].{which}", getattr(uav, which), 3)
                for i, (axis, v, hi) in enumerate(zip("xyz", pt, space, strict=True)):
                    if not 0.0 <= v <= hi:
                        raise _fail(
                            f"uavs[{u}].{which}[{i}]",
                            f"{axis} outside the planning space [0, {hi!r}] m",
                            v,
                        )
            s, e = uav.start, uav.target
            if math.hypot(e[0] - s[0], e[1] - s[1]) < 1.0:
                raise _fail(f"uavs[{u}].target", "must be >= 1 m horizontally from start", list(e))
            h = _number(f"uavs[{u}].safe_altitude", uav.safe_altitude)
            if not 0.0 <= h <= space[2]:
                raise _fail(
                    f"uavs[{u}].safe_altitude", f"must be in [0, {space[2]!r}] m", uav.safe_altitude
                )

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
    def from_dict(cls, data: Mapping[str, Any]) -> Scenario:
        """Build from a mapping with the file layout of ``docs/MODEL.md`` ("Scenario") (metres)."""
        data = _mapping("", data, _TOP_KEYS)
        if "uavs" not in data:
            raise _fail("uavs", "missing (need at least 1 UAV)", None)
        kw: dict[str, Any] = {}
        if "space" in data:
            kw["space"] = _vector("space", data["space"], 3)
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
        if "terrain" in data:
            kw["terrain"] = _terrain_from_dict(data["terrain"])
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
            for key in ("start", "target"):
                if key not in raw:
                    raise _fail(f"uavs[{u}].{key}", "missing", None)
            start = _vector(f"uavs[{u}].start", raw["start"], 3)
            target = _vector(f"uavs[{u}].target", raw["target"], 3)
            h = raw.get("safe_altitude", defaults[u])
            uavs.append(UAV(start, target, _number(f"uavs[{u}].safe_altitude", h)))  # type: ignore[arg-type]
        return cls(uavs=tuple(uavs), **kw)

    @classmethod
    def from_file(cls, path: str | Path) -> Scenario:
        """Read a ``.toml`` or ``.json`` scenario file (see ``docs/MODEL.md`` ("Scenario"))."""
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
        return cls.from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        """Inverse of :meth:`from_dict` (JSON/TOML-ready plain data)."""
        t = self.terrain
        return {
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
            "terrain": {
                **{c: getattr(t, c) for c in PAPER_COEFFICIENTS},
                "peaks": [
                    {"height": p.height, "center": list(p.center), "slope_km": list(p.slope_km)}
                    for p in t.peaks
                ],
            },
            "uavs": [
                {"start": list(u.start), "target": list(u.target), "safe_altitude": u.safe_altitude}
                for u in self.uavs
            ],
        }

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


def _terrain_from_dict(raw: Any) -> Terrain:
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
