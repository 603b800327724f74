"""What one aircraft can fly: its kind, airspeeds, climb and descent limits, turn limit and the
wind its plan must hold against (:class:`Envelope`, :class:`Limit`).

A record, validated on construction with one-line :class:`VehicleError` messages naming the key
(``stall_speed_mps: must be > 0, got -1``); the scenario prefixes them with the UAV
(``uavs[2].vehicle.``). Units: m/s, metres, degrees at this boundary (radians inside the model).
A climb or descent limit is the steepest path angle through the air at each airspeed (a table,
linear between its speeds, constant beyond), a vertical speed, or both (the stricter applies). The
lowest safe airspeed defaults to :data:`STALL_MARGIN` times the stall speed. How the model uses
them: ``docs/MODEL.md``, "Vehicle envelopes".
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ...core.messages import fail, number, plain

__all__ = ["KINDS", "STALL_MARGIN", "Envelope", "Limit", "VehicleError"]

#: The vehicle kinds, as the mission formats name them.
KINDS = ("fixed_wing", "multirotor")
#: The lowest safe airspeed over the stall speed when only the stall speed is given: the 1.3 of
#: the approach reference speed (V_REF = 1.3 V_S0), a margin for gusts and the load of a turn.
STALL_MARGIN = 1.3
#: Standard gravity, m/s^2 (turn radius ``v^2 / (g tan(bank))``).
GRAVITY_MPS2 = 9.80665


class VehicleError(ValueError):
    """Invalid vehicle envelope; the message is one line naming the key and the value."""


def _positive(name: str, value: Any) -> float:
    v = number(name, value, VehicleError)
    if v <= 0:
        raise fail(VehicleError, name, "must be > 0", value)
    return v


def _numbers(name: str, value: Any) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or not value:
        raise fail(VehicleError, name, "must be a non-empty list of numbers", value)
    return tuple(number(f"{name}[{i}]", v, VehicleError) for i, v in enumerate(value))


@dataclass(frozen=True)
class Limit:
    """The steepest climb (or descent) an aircraft holds, as a positive path angle through the air.

    ``angle_deg``: one angle (degrees), or one per airspeed of ``speeds_mps`` (increasing; linear
    between them, constant beyond); ``rate_mps``: a vertical speed limit (m/s), the angle
    ``asin(rate / v)`` at airspeed ``v``. Give either or both; with both the stricter applies.
    """

    angle_deg: tuple[float, ...] = ()
    speeds_mps: tuple[float, ...] = ()
    rate_mps: float | None = None

    def __post_init__(self) -> None:
        angles = tuple(self.angle_deg) if isinstance(self.angle_deg, Sequence) else (self.angle_deg,)
        angles = _numbers("angle_deg", angles) if angles else ()
        speeds = _numbers("speeds_mps", self.speeds_mps) if len(self.speeds_mps) else ()
        for i, a in enumerate(angles):
            if not 0.0 < a < 90.0:
                raise fail(VehicleError, f"angle_deg[{i}]" if len(angles) > 1 else "angle_deg",
                           "must be in (0, 90) degrees", a)
        if speeds:
            if len(speeds) != len(angles):
                raise fail(VehicleError, "speeds_mps", f"need one speed per angle ({len(angles)})",
                           list(speeds))
            for i, s in enumerate(speeds):
                if s <= 0 or (i and s <= speeds[i - 1]):
                    raise fail(VehicleError, f"speeds_mps[{i}]", "must be > 0 and increasing", s)
        elif len(angles) > 1:
            raise fail(VehicleError, "angle_deg", "a table of angles needs speeds_mps", list(angles))
        rate = None if self.rate_mps is None else _positive("rate_mps", self.rate_mps)
        if not angles and rate is None:
            raise VehicleError("limit: give angle_deg, rate_mps or both, got neither")
        object.__setattr__(self, "angle_deg", angles)
        object.__setattr__(self, "speeds_mps", speeds)
        object.__setattr__(self, "rate_mps", rate)

    def angle_rad(self, airspeed_mps: np.ndarray) -> np.ndarray:
        """The steepest path angle (radians, > 0) at each airspeed (float64 array)."""
        v = np.asarray(airspeed_mps, dtype=np.float64)
        out = np.full(v.shape, math.pi / 2)
        if self.angle_deg:
            table = np.radians(self.angle_deg)
            out = np.minimum(out, np.interp(v, self.speeds_mps, table) if self.speeds_mps
                             else np.full(v.shape, table[0]))
        if self.rate_mps is not None:
            out = np.minimum(out, np.arcsin(np.minimum(self.rate_mps / np.maximum(v, 1e-9), 1.0)))
        return out

    @classmethod
    def from_dict(cls, raw: Any) -> Limit:
        """A limit from a file's value: a number (an angle, degrees) or a table with
        ``angle_deg`` (a number or a list), ``speeds_mps`` and ``rate_mps``."""
        if isinstance(raw, (int, float)) and not isinstance(raw, bool):
            return cls(angle_deg=(raw,))
        if not isinstance(raw, Mapping):
            raise fail(VehicleError, "limit", "must be an angle in degrees or a table", raw)
        unknown = sorted(set(raw) - {"angle_deg", "speeds_mps", "rate_mps"})
        if unknown:
            raise fail(VehicleError, unknown[0], "unknown key (allowed: angle_deg, rate_mps, "
                       "speeds_mps)", raw[unknown[0]])
        angle = raw.get("angle_deg", ())
        angle = (angle,) if isinstance(angle, (int, float)) and not isinstance(angle, bool) else angle
        return cls(angle_deg=tuple(angle) if isinstance(angle, Sequence) else angle,
                   speeds_mps=tuple(raw.get("speeds_mps", ())), rate_mps=raw.get("rate_mps"))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.angle_deg:
            out["angle_deg"] = list(self.angle_deg) if self.speeds_mps else self.angle_deg[0]
        if self.speeds_mps:
            out["speeds_mps"] = list(self.speeds_mps)
        if self.rate_mps is not None:
            out["rate_mps"] = self.rate_mps
        return out


#: The keys of a vehicle table in a scenario file.
KEYS = ("kind", "stall_speed_mps", "min_airspeed_mps", "max_airspeed_mps", "climb", "descent",
        "max_bank_deg", "min_turn_radius_m", "wind_speed_mps", "wind_from_deg", "source")


@dataclass(frozen=True)
class Envelope:
    """One aircraft's flight envelope (every field optional; what is not given is not limited).

    Attributes:
        kind: ``"fixed_wing"`` (turns on a radius, cannot hover) or ``"multirotor"``.
        stall_speed_mps: wings-level stall speed (fixed-wing).
        min_airspeed_mps: the lowest airspeed a plan may command; default ``STALL_MARGIN`` x stall.
        max_airspeed_mps: the highest.
        climb, descent: :class:`Limit` s (the steepest path angles through the air).
        max_bank_deg: the bank limit of turns (fixed-wing): radius ``v^2 / (g tan(bank))``.
        min_turn_radius_m: a radius floor besides (or instead of) the bank limit.
        wind_speed_mps, wind_from_deg: the steady wind the plan holds against, and the bearing it
            blows from (degrees clockwise from north, as a forecast gives it).
        source: where the numbers come from (free text, kept in files and reports).
    """

    kind: Literal["fixed_wing", "multirotor"] = "fixed_wing"
    stall_speed_mps: float | None = None
    min_airspeed_mps: float | None = None
    max_airspeed_mps: float | None = None
    climb: Limit | None = None
    descent: Limit | None = None
    max_bank_deg: float | None = None
    min_turn_radius_m: float | None = None
    wind_speed_mps: float = 0.0
    wind_from_deg: float = 0.0
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise fail(VehicleError, "kind", f"must be one of {', '.join(KINDS)}", self.kind)
        for name in ("stall_speed_mps", "min_airspeed_mps", "max_airspeed_mps", "min_turn_radius_m"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _positive(name, value))
        if self.kind == "multirotor" and self.stall_speed_mps is not None:
            raise fail(VehicleError, "stall_speed_mps", "a multirotor does not stall; leave it out",
                       self.stall_speed_mps)
        if self.max_bank_deg is not None:
            bank = number("max_bank_deg", self.max_bank_deg, VehicleError)
            if not 0.0 < bank < 90.0:
                raise fail(VehicleError, "max_bank_deg", "must be in (0, 90) degrees", bank)
            object.__setattr__(self, "max_bank_deg", bank)
        for name in ("climb", "descent"):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), Limit):
                raise fail(VehicleError, name, "must be a Limit", getattr(self, name))
        stall, low = self.stall_speed_mps, self.min_airspeed_mps
        if stall is not None and low is not None and low <= stall:
            raise fail(VehicleError, "min_airspeed_mps", f"must be > stall_speed_mps = {plain(stall)}",
                       low)
        high = self.max_airspeed_mps
        if high is not None and high <= (self.lowest_airspeed_mps or 0.0):
            raise fail(VehicleError, "max_airspeed_mps",
                       f"must be > the lowest safe airspeed {self.lowest_airspeed_mps:.3g} m/s", high)
        speed = number("wind_speed_mps", self.wind_speed_mps, VehicleError)
        if speed < 0:
            raise fail(VehicleError, "wind_speed_mps", "must be >= 0", speed)
        frm = number("wind_from_deg", self.wind_from_deg, VehicleError)
        if not 0.0 <= frm < 360.0:
            raise fail(VehicleError, "wind_from_deg", "must be in [0, 360) degrees", frm)
        object.__setattr__(self, "wind_speed_mps", speed)
        object.__setattr__(self, "wind_from_deg", frm)
        if not isinstance(self.source, str):
            raise fail(VehicleError, "source", "must be a string", self.source)

    # -- what the model reads ------------------------------------------------------------
    @property
    def lowest_airspeed_mps(self) -> float | None:
        """The lowest safe airspeed: ``min_airspeed_mps``, else ``STALL_MARGIN`` x stall."""
        if self.min_airspeed_mps is not None:
            return self.min_airspeed_mps
        return None if self.stall_speed_mps is None else STALL_MARGIN * self.stall_speed_mps

    @property
    def wind_mps(self) -> tuple[float, float]:
        """The wind as the air's velocity (east, north), m/s: it blows towards the bearing
        opposite ``wind_from_deg``."""
        frm = math.radians(self.wind_from_deg)
        return (-self.wind_speed_mps * math.sin(frm), -self.wind_speed_mps * math.cos(frm))

    def airspeed_range(self, v_min: float, v_max: float) -> tuple[float, float]:
        """The airspeeds a plan may command: the scenario's ``[v_min, v_max]`` within this
        envelope's. Raises :class:`VehicleError` when they do not meet."""
        low, high = self.lowest_airspeed_mps, self.max_airspeed_mps
        if low is not None and v_min < low:
            why = (f"{STALL_MARGIN} x stall_speed_mps = {plain(self.stall_speed_mps)}"
                   if self.min_airspeed_mps is None else "min_airspeed_mps")
            raise fail(VehicleError, "v_min", f"below the lowest safe airspeed {low:.3g} m/s ({why})",
                       v_min)
        if high is not None and v_max > high:
            raise fail(VehicleError, "v_max", f"above max_airspeed_mps = {plain(high)}", v_max)
        return v_min, v_max

    def turn_radius_m(self, airspeed_mps: float) -> float:
        """The tightest turn radius over the ground at ``airspeed_mps`` with the wind behind
        (``(v + |w|)^2 / (g tan(bank))``, at least ``min_turn_radius_m``; 0 without a limit)."""
        r = self.min_turn_radius_m or 0.0
        if self.max_bank_deg is not None:
            v = airspeed_mps + self.wind_speed_mps
            r = max(r, v * v / (GRAVITY_MPS2 * math.tan(math.radians(self.max_bank_deg))))
        return r

    # -- files ---------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, raw: Any) -> Envelope:
        """An envelope from a scenario file's ``vehicle`` table (keys: :data:`KEYS`; the wind as
        ``wind_speed_mps`` and ``wind_from_deg``, given together)."""
        if not isinstance(raw, Mapping):
            raise fail(VehicleError, "vehicle", "must be a table", raw)
        unknown = sorted(set(raw) - set(KEYS))
        if unknown:
            raise fail(VehicleError, unknown[0], f"unknown key (allowed: {', '.join(sorted(KEYS))})",
                       raw[unknown[0]])
        kw: dict[str, Any] = {k: raw[k] for k in KEYS if k in raw and k not in ("climb", "descent")}
        for name in ("climb", "descent"):
            if name in raw:
                try:
                    kw[name] = Limit.from_dict(raw[name])
                except VehicleError as err:
                    raise VehicleError(f"{name}.{err}") from None
        if ("wind_from_deg" in raw) != ("wind_speed_mps" in raw):
            given, missing = (("wind_speed_mps", "wind_from_deg") if "wind_speed_mps" in raw
                              else ("wind_from_deg", "wind_speed_mps"))
            raise fail(VehicleError, missing, f"give it with {given}", None)
        return cls(**kw)

    def to_dict(self) -> dict[str, Any]:
        """The file table :meth:`from_dict` reads back to an equal envelope."""
        out: dict[str, Any] = {"kind": self.kind}
        for name in ("stall_speed_mps", "min_airspeed_mps", "max_airspeed_mps", "max_bank_deg",
                     "min_turn_radius_m"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        for name in ("climb", "descent"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name).to_dict()
        if self.wind_speed_mps > 0:
            out["wind_speed_mps"] = self.wind_speed_mps
            out["wind_from_deg"] = self.wind_from_deg
        if self.source:
            out["source"] = self.source
        return out
