"""What a mission meets that its plan did not know: the events file, read and checked once.

An event takes effect at ``at_s`` (seconds of mission) and the fleet learns of it at ``known_s``
(default ``at_s``; earlier is a forecast, later a report that comes late). Kinds: ``threat`` and
``no_fly`` (a zone appears: a circle ``center``/``center_geo`` + ``radius_m``, or a polygon
``polygon`` in metres or ``polygon_geo`` as ``[lat, lon]`` vertices, with the scenario's zone
keys), ``lose_uav`` (``uav``, 1-based as the exports name them), ``move_target`` (``uav`` and
``target`` metres or ``target_geo``) and ``wind`` (``speed_mps``, ``from_deg``: the bearing it
blows from). :func:`read_events` refuses a bad file in one line naming the field, before any
work: a time before the start or after the mission's end (``end_s``, default
:func:`default_end_s`), a zone outside the planning area, a UAV that does not exist or is already
lost, a target outside the space or inside a no-fly zone. docs/MODEL.md, "Closed-loop missions".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from ..scenario import Scenario, ScenarioError
from ..scenario.checks import fail, integer, number, table, vector
from ..scenario.files import geo_point, toml_module, zone_from_dict
from ..scenario.record import reach_problem, zone_margin_m
from ..zones import Zone, ZoneSet
from .world import World

__all__ = ["EVENT_KINDS", "Event", "EventError", "Events", "default_end_s", "events_from_dict", "read_events",
           "read_raw"]

#: The kinds of event and the keys each takes besides ``kind``, ``at_s``, ``known_s``.
EVENT_KINDS: dict[str, set[str]] = {
    "threat": {"center", "center_geo", "radius_m", "polygon", "polygon_geo", "holes", "floor_m",
               "ceiling_m", "altitude_ref", "name"},
    "no_fly": {"center", "center_geo", "radius_m", "polygon", "polygon_geo", "holes", "floor_m",
               "ceiling_m", "altitude_ref", "name"},
    "lose_uav": {"uav"},
    "move_target": {"uav", "target", "target_geo"},
    "wind": {"speed_mps", "from_deg"},
}
_COMMON = {"kind", "at_s", "known_s"}
#: The default mission end, in multiples of the slowest straight flight of any UAV.
END_FACTOR = 3.0


class EventError(ScenarioError):
    """A bad events file; the message is one line naming the field and the value."""


@dataclass(frozen=True)
class Event:
    """One event: ``kind``, ``at_s``, ``known_s``, and what it carries: ``zone`` (threat,
    no_fly), ``uav`` (0-based; lose_uav, move_target), ``target_m`` (move_target), ``wind``
    (``(speed_mps, from_deg)``). ``index`` its position in the file, ``label`` a line for reports."""

    index: int
    kind: str
    at_s: float
    known_s: float
    zone: Zone | None = None
    uav: int | None = None
    target_m: tuple[float, float, float] | None = None
    wind: tuple[float, float] | None = None

    @property
    def label(self) -> str:
        what = {"threat": lambda: f"threat {self.zone.name!r} appears",  # type: ignore[union-attr]
                "no_fly": lambda: f"no-fly zone {self.zone.name!r} appears",  # type: ignore[union-attr]
                "lose_uav": lambda: f"UAV {self.uav + 1} lost",  # type: ignore[operator]
                "move_target": lambda: f"UAV {self.uav + 1}'s target moves",  # type: ignore[operator]
                "wind": lambda: "the wind turns: {:g} m/s from {:g} deg".format(*self.wind)}
        return what[self.kind]()  # type: ignore[no-untyped-call]


@dataclass(frozen=True)
class Events:
    """The events of a mission in file order, and the mission's end ``end_s``."""

    events: tuple[Event, ...]
    end_s: float

    def __iter__(self):  # type: ignore[no-untyped-def]
        return iter(self.events)

    def __len__(self) -> int:
        return len(self.events)

    def times_s(self) -> list[float]:
        """Every instant something happens or becomes known, sorted, without repeats."""
        return sorted({t for e in self.events for t in (e.at_s, e.known_s)})

    def to_list(self) -> list[dict[str, Any]]:
        """A JSON-ready list (for records and checkpoints)."""
        return [{"index": e.index, "kind": e.kind, "at_s": e.at_s, "known_s": e.known_s,
                 "label": e.label} for e in self.events]


def default_end_s(scenario: Scenario) -> float:
    """The mission's end when the file gives none: :data:`END_FACTOR` times the longest time any
    UAV takes on its straight line at the slowest speed, s."""
    longest = max(math.dist(u.start, u.target) for u in scenario.uavs)
    return END_FACTOR * longest / scenario.v_min


def _polygon_geo(name: str, raw: Any, scenario: Scenario) -> list[list[float]]:
    if scenario.origin is None:
        raise fail(name, "needs the scenario's [origin] (lat_deg, lon_deg)", raw)
    if isinstance(raw, (str, bytes)) or not isinstance(raw, Sequence) or len(raw) < 3:
        raise fail(name, "must be a list of at least 3 [lat_deg, lon_deg] points", raw)
    out = []
    for i, p in enumerate(raw):
        lat, lon = vector(f"{name}[{i}]", p, 2)
        x, y, _ = scenario.origin.to_local(lat, lon, warn_beyond_m=None)
        out.append([float(x), float(y)])
    return out


def _zone(name: str, raw: Mapping[str, Any], kind: str, scenario: Scenario) -> Zone:
    keys = {k: v for k, v in raw.items() if k not in _COMMON}
    if "polygon_geo" in keys:
        if "polygon" in keys:
            raise fail(name, "give one of polygon (m) and polygon_geo", dict(raw))
        keys["polygon"] = _polygon_geo(f"{name}.polygon_geo", keys.pop("polygon_geo"), scenario)
    keys.setdefault("name", f"{name} ({kind})")
    zone = zone_from_dict(name, keys, kind, scenario.origin)
    low, high = scenario.space_box
    problem = reach_problem(zone, low, high, zone_margin_m(scenario.space))
    if problem is not None:
        raise EventError(f"{name}: {problem}")
    return zone


def _uav(name: str, raw: Mapping[str, Any], n_uavs: int) -> int:
    if "uav" not in raw:
        raise fail(f"{name}.uav", "missing (the UAV's number, 1 to the fleet's size)", None)
    u = integer(f"{name}.uav", raw["uav"], 1)
    if u > n_uavs:
        raise fail(f"{name}.uav", f"no such UAV: the fleet has UAVs 1 to {n_uavs}", raw["uav"])
    return u - 1


def _event(k: int, raw: Any, scenario: Scenario, end_s: float) -> Event:
    name = f"events[{k}]"
    if not isinstance(raw, Mapping):
        raise fail(name, "must be a table", raw)
    kind = raw.get("kind")
    if kind not in EVENT_KINDS:
        raise fail(f"{name}.kind", f"must be one of {', '.join(EVENT_KINDS)}", kind)
    raw = table(name, raw, EVENT_KINDS[kind] | _COMMON)
    if "at_s" not in raw:
        raise fail(f"{name}.at_s", "missing (seconds of mission when it happens)", None)
    times = {}
    for key in ("at_s", "known_s"):
        t = number(f"{name}.{key}", raw.get(key, raw["at_s"]))
        if t < 0:
            raise fail(f"{name}.{key}", "is before the mission's start (0 s)", t)
        if t > end_s:
            raise fail(f"{name}.{key}", f"is after the mission's end ({end_s:.1f} s; set end_s)", t)
        times[key] = t
    out = Event(k, kind, times["at_s"], times["known_s"])
    if kind in ("threat", "no_fly"):
        return dataclasses.replace(out, zone=_zone(name, raw, kind, scenario))
    if kind == "wind":
        speed = number(f"{name}.speed_mps", raw.get("speed_mps", 0.0))
        frm = number(f"{name}.from_deg", raw.get("from_deg", 0.0))
        if speed < 0:
            raise fail(f"{name}.speed_mps", "must be >= 0", speed)
        if not 0.0 <= frm < 360.0:
            raise fail(f"{name}.from_deg", "must be in [0, 360) degrees", frm)
        return dataclasses.replace(out, wind=(speed, frm))
    u = _uav(name, raw, scenario.n_uavs)
    if kind == "lose_uav":
        return dataclasses.replace(out, uav=u)
    if ("target" in raw) == ("target_geo" in raw):
        raise fail(name, "give exactly one of target (m) and target_geo", dict(raw))
    if "target" in raw:
        target = vector(f"{name}.target", raw["target"], 3)
    else:
        target = geo_point(f"{name}.target_geo", raw["target_geo"], scenario.origin, scenario.terrain)
    return dataclasses.replace(out, uav=u, target_m=tuple(target))  # type: ignore[arg-type]


def _check_together(events: Sequence[Event], scenario: Scenario) -> None:
    """What only the events together decide: a UAV lost twice or given a target after its loss;
    a target outside the space or inside a no-fly zone known by then (checked by the scenario
    record with the moved target and the zones)."""
    lost: dict[int, Event] = {}
    for e in sorted(events, key=lambda e: (e.at_s, e.index)):
        if e.uav is not None and e.uav in lost:
            gone = lost[e.uav]
            raise EventError(f"events[{e.index}].uav: UAV {e.uav + 1} is lost at {gone.at_s:g} s "
                             f"(events[{gone.index}]), got {e.uav + 1}")
        if e.kind == "lose_uav":
            lost[e.uav] = e  # type: ignore[index]
    if len(lost) == scenario.n_uavs:
        raise EventError(f"events: every UAV is lost ({scenario.n_uavs}); nothing is left to plan for")
    for e in (e for e in events if e.kind == "wind"):
        try:
            dataclasses.replace(World.of(scenario), wind=e.wind).scenario(
                range(scenario.n_uavs), torch.tensor([u.start for u in scenario.uavs]))
        except ScenarioError as err:
            raise EventError(f"events[{e.index}]: {err}") from None
    fenced = [e for e in events if e.kind == "no_fly"]
    for e in (e for e in events if e.kind == "move_target"):
        uavs = list(scenario.uavs)
        uavs[e.uav] = dataclasses.replace(uavs[e.uav], target=e.target_m)  # type: ignore[index]
        try:
            dataclasses.replace(scenario, uavs=tuple(uavs))
        except ScenarioError as err:
            raise EventError(f"events[{e.index}]: {err}") from None
        _outside_fences(e, [e.target_m], fenced, scenario)  # type: ignore[list-item]
    targets = [u.target for u in scenario.uavs]
    for z in fenced:
        _outside_fences(z, targets, [z], scenario)


def _outside_fences(event: Event, points: Sequence[Sequence[float]], fenced: Sequence[Event],
                    scenario: Scenario) -> None:
    """No target among ``points`` lies in a no-fly zone of ``fenced``: no plan could reach it."""
    surface = scenario.terrain.surface("cpu", torch.float64)
    pts = torch.tensor([list(p) for p in points], dtype=torch.float64)
    for f in fenced:
        inside = ZoneSet([f.zone], "cpu", torch.float64).inside(pts, surface)  # type: ignore[list-item]
        if bool(inside.any()):
            p = [round(v, 1) for v in points[int(inside.nonzero()[0, 0])]]
            raise EventError(f"events[{event.index}]: the target {p} lies in no-fly zone "
                             f"{f.zone.name!r}; no plan can reach it")  # type: ignore[union-attr]


def events_from_dict(data: Mapping[str, Any], scenario: Scenario) -> Events:
    """The :class:`Events` of a parsed file (``end_s``, ``[[events]]``) for ``scenario``."""
    data = table("", data, {"end_s", "events"})
    end_s = number("end_s", data.get("end_s", default_end_s(scenario)))
    if end_s <= 0:
        raise fail("end_s", "must be > 0 s", end_s)
    raw = data.get("events", [])
    if isinstance(raw, (str, bytes, Mapping)) or not isinstance(raw, Sequence):
        raise fail("events", "must be a list of tables ([[events]])", raw)
    try:
        events = tuple(_event(k, e, scenario, end_s) for k, e in enumerate(raw))
    except ScenarioError as err:
        raise EventError(str(err)) from None
    _check_together(events, scenario)
    return Events(events, end_s)


def read_raw(path: str | Path) -> dict[str, Any]:
    """The parsed TOML of an events file; :class:`EventError` in one line."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            return toml_module().load(fh)
    except FileNotFoundError:
        raise EventError("the file does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise EventError(f"cannot be read ({type(exc).__name__})") from None
    except ValueError as exc:  # tomllib.TOMLDecodeError
        raise EventError(f"not valid TOML ({str(exc).splitlines()[0]})") from None


def read_events(path: str | Path, scenario: Scenario) -> Events:
    """Read and check an events file (TOML) for ``scenario``; :class:`EventError` in one line."""
    return events_from_dict(read_raw(path), scenario)
