"""Read an exported mission back as the legs to fly: a ``QGC WPL 110`` file through pymavlink.

Item 0 is the home (latitude, longitude, ground altitude above sea level). The path starts at
the take-off item (NAV_TAKEOFF, 22) and continues through each NAV_WAYPOINT (16) up to the landing
(NAV_LAND, 21, or a fixed-wing's NAV_LOITER_TO_ALT, 31, before it: not legs, the landing is the
descent after the last waypoint); a NAV_LOITER_TO_ALT right after the take-off is a climb over the
start, where the legs then begin. A DO_CHANGE_SPEED
(178) of ground speed (param1 = 1; param2 the speed, -1 for no change) applies from the waypoint
before it onward, so leg ``k`` flies the last speed set before waypoint ``k + 1``. A waypoint's
acceptance radius is its param2 (0: none). Altitudes in the global frame (0, 5) are above sea
level; in the relative frame (3, 6) above home. Positions map to local metres through a
:class:`~torchiso.uav.geo.GeoOrigin` (default: the home, at its ground altitude). Anything the
reader cannot fly is one :class:`~torchiso.uav.flight.jsbsim.errors.FlightError` line.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ....core.optional import require
from ...geo import GeoOrigin
from .errors import FlightError

__all__ = ["MissionLegs", "legs_from_waypoints"]

TAKEOFF, WAYPOINT, LAND, LOITER_TO_ALT, CHANGE_SPEED = 22, 16, 21, 31, 178
#: MAV_FRAME ids whose altitude is above sea level, and above home.
FRAMES_AMSL, FRAMES_RELATIVE = (0, 5), (3, 6)
SPEED_AIR, SPEED_GROUND = 0, 1
#: MAV_CMD ids below this one are navigation commands (they move the vehicle).
NAV_LAST = 95


@dataclass(frozen=True)
class MissionLegs:
    """A mission's flyable part: ``waypoints_m (P, 3)`` local metres (altitude above sea level),
    ``ground_speeds_mps (P - 1,)``, ``acceptance_radius_m (P,)`` (0: none), the ``origin`` of
    the local frame, ``home`` (lat, lon, ground altitude) and the ground altitude of the landing
    (``nan`` without a landing)."""

    waypoints_m: np.ndarray
    ground_speeds_mps: np.ndarray
    acceptance_radius_m: np.ndarray
    origin: GeoOrigin
    home: tuple[float, float, float]
    land_alt_m: float


def legs_from_waypoints(path: str | os.PathLike, origin: GeoOrigin | None = None) -> MissionLegs:
    """The :class:`MissionLegs` of the ``.waypoints`` file at ``path``."""
    mavwp = require("pymavlink.mavwp", "reading .waypoints files", "mission")
    loader = mavwp.MAVWPLoader()
    try:
        loader.load(str(path))
    except (OSError, mavwp.MAVWPError) as err:
        raise FlightError(f"path: cannot read {str(path)!r} as a QGC WPL file: {err}") from None
    items = [loader.wp(i) for i in range(loader.count())]
    if not items:
        raise FlightError(f"path: {str(path)!r} holds no mission items")
    home = (float(items[0].x), float(items[0].y), float(items[0].z))
    origin = GeoOrigin(*home) if origin is None else origin
    lat, lon, alt, radius, speed_at = [], [], [], [], []
    speed, land_alt, legs_done = None, float("nan"), False
    # speed_at[k]: the speed set when waypoint k was reached, updated by the items after it
    for it in items[1:]:
        cmd, where = int(it.command), f"{str(path)!r} item {int(it.seq)}"
        if cmd == CHANGE_SPEED:
            if int(it.param1) == SPEED_AIR:
                continue  # a fixed-wing's airspeed beside its ground speed: the autopilot holds the latter
            if int(it.param1) != SPEED_GROUND:
                raise FlightError(f"path: {where}: DO_CHANGE_SPEED of speed type {it.param1:g}; only "
                                  f"ground speed ({SPEED_GROUND}) is flown, airspeed ({SPEED_AIR}) read past")
            if it.param2 > 0:
                speed = float(it.param2)
                if speed_at:
                    speed_at[-1] = speed
            continue
        if cmd > NAV_LAST:
            continue  # DO_ and condition items other than the speed move nothing
        if cmd not in (TAKEOFF, WAYPOINT, LAND, LOITER_TO_ALT):
            raise FlightError(f"path: {where}: navigation command {cmd} is not flown (take-off 22, "
                              "waypoint 16, loiter to altitude 31 and land 21)")
        frame = int(it.frame)
        if frame not in FRAMES_AMSL + FRAMES_RELATIVE:
            raise FlightError(f"path: {where}: frame {frame} is not flown (global 0/5, relative 3/6)")
        z = float(it.z) + (home[2] if frame in FRAMES_RELATIVE else 0.0)
        if cmd == LAND:
            land_alt = z
            break
        if cmd == LOITER_TO_ALT and len(lat) == 1 and not any(r for r in radius):
            # a climbing loiter over the start after the take-off: the legs start at its centre
            lat[0], lon[0], alt[0] = float(it.x), float(it.y), z
            continue
        if cmd == LOITER_TO_ALT:
            legs_done = True  # the landing approach: what follows is not a leg
        if legs_done:
            continue
        if cmd == TAKEOFF and lat:
            raise FlightError(f"path: {where}: a take-off after the first waypoint")
        lat.append(float(it.x))
        lon.append(float(it.y))
        alt.append(z)
        radius.append(float(it.param2) if cmd == WAYPOINT else 0.0)
        speed_at.append(speed)
    if len(lat) < 2:
        raise FlightError(f"path: {str(path)!r} has {len(lat)} waypoints; a leg needs 2")
    speeds = speed_at[:-1]
    if speeds[0] is None:
        raise FlightError(f"path: {str(path)!r} sets no ground speed (DO_CHANGE_SPEED) before its first leg")
    x, y, z = origin.to_local(np.asarray(lat), np.asarray(lon), np.asarray(alt), warn_beyond_m=None)
    return MissionLegs(
        waypoints_m=np.stack([x, y, z], axis=1), ground_speeds_mps=np.asarray(speeds, dtype=np.float64),
        acceptance_radius_m=np.asarray(radius, dtype=np.float64), origin=origin, home=home,
        land_alt_m=land_alt,
    )
