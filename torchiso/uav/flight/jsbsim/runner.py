"""Fly a mission in JSBSim with torchiso's autopilot and measure it against the plan.

The aircraft starts in the air ``run_in_s`` before the first waypoint on the first leg's line,
at the first leg's speed and slope (trimmed when JSBSim's trim converges), and flies that run-in
under the autopilot; time zero is the crossing of the first waypoint's plane. JSBSim integrates
at ``dt`` (it does not pace itself); the autopilot runs every step. Positions are JSBSim's
geodetic latitude, longitude and altitude, mapped to the local frame of a
:class:`~torchiso.uav.geo.GeoOrigin` by the WGS 84 tangent plane at the origin (the map's own
definition, one Newton step on the plane's height). Arrival at a waypoint is the crossing of its
plane (:mod:`~torchiso.uav.flight.jsbsim.route`), interpolated within the step. The state must
stay finite and above the ground, or the run stops with one :class:`FlightError` line.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ....core.optional import require
from ...geo import GeoOrigin
from .aircraft import AIRCRAFT, aircraft_root
from .autopilot import Autopilot, State
from .errors import FlightError
from .route import Route, track_errors

__all__ = ["FlightError", "FlightResult", "fly_mission"]

FT = 0.3048
#: How far (radians of latitude or longitude, about 25 m) the aircraft moves before the local
#: map's linearisation is taken anew.
RELINEARISE_RAD = 4e-6


@dataclass(frozen=True)
class FlightResult:
    """A flown mission. Series ``(N,)`` at ``record_hz`` from time zero (the first waypoint):
    ``t_s``, local ``x_m, y_m, z_m``, ``airspeed_mps``, horizontal ``ground_speed_mps``,
    ``bank_rad``, ``cross_track_m``, ``altitude_error_m``. ``arrival_time_s``: crossing of the final
    waypoint's plane (``nan`` if not reached); ``leg_times_s (P - 1,)``; ``planned_time_s``:
    ``sum(L_k / V_k)`` of the horizontal leg lengths."""

    aircraft: str
    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    airspeed_mps: np.ndarray
    ground_speed_mps: np.ndarray
    bank_rad: np.ndarray
    cross_track_m: np.ndarray
    altitude_error_m: np.ndarray
    arrival_time_s: float
    leg_times_s: np.ndarray
    planned_time_s: float
    max_cross_track_m: float
    max_altitude_error_m: float
    min_airspeed_mps: float
    trimmed: bool

    @property
    def arrived(self) -> bool:
        return math.isfinite(self.arrival_time_s)


class _Plane:
    """Geodetic -> the local map of a :class:`GeoOrigin`: its own ``to_local`` (pymap3d) at a
    point and the map's first-order change around it, taken anew once the aircraft is
    :data:`RELINEARISE_RAD` away (about 1 s of flight): the flat-map error between is the second
    order of that distance over the Earth's radius, far below a micrometre."""

    def __init__(self, origin: GeoOrigin) -> None:
        self.origin = origin
        self.at: tuple[float, float] | None = None

    def _exact(self, lat: float, lon: float) -> tuple[float, float]:
        x, y, _ = self.origin.to_local(math.degrees(lat), math.degrees(lon), warn_beyond_m=None)
        return float(x), float(y)

    def xy(self, lat_rad: float, lon_rad: float) -> tuple[float, float]:
        if self.at is None or max(abs(lat_rad - self.at[0]), abs(lon_rad - self.at[1])) > RELINEARISE_RAD:
            self.at = (lat_rad, lon_rad)
            self.xy0 = self._exact(lat_rad, lon_rad)
            d = RELINEARISE_RAD
            north, east = self._exact(lat_rad + d, lon_rad), self._exact(lat_rad, lon_rad + d)
            self.jac = ((north[0] - self.xy0[0]) / d, (east[0] - self.xy0[0]) / d,
                        (north[1] - self.xy0[1]) / d, (east[1] - self.xy0[1]) / d)
        dlat, dlon = lat_rad - self.at[0], lon_rad - self.at[1]
        j = self.jac
        return self.xy0[0] + j[0] * dlat + j[1] * dlon, self.xy0[1] + j[2] * dlat + j[3] * dlon


def _array(name: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise FlightError(f"{name}: must be numbers, got {type(value).__name__}") from None
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape, strict=True)):
        dims = ["n" if s is None else str(s) for s in shape]
        want = f"({dims[0]},)" if len(dims) == 1 else f"({', '.join(dims)})"
        raise FlightError(f"{name}: must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise FlightError(f"{name}: must be finite, got {a.tolist()!r}")
    return a


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value < math.inf):
        raise FlightError(f"{name}: must be a finite number > 0, got {value!r}")
    return float(value)


def _acceptance(value: Any, n: int) -> np.ndarray:
    if value is None:
        return np.zeros(n)
    a = np.asarray(value, dtype=np.float64) if np.ndim(value) <= 1 else np.full(0, np.nan)
    if a.size not in (1, n) or not np.all(np.isfinite(a) & (a >= 0)):
        raise FlightError(f"acceptance_radius_m: must be >= 0, one number or one per waypoint ({n}), "
                          f"got {np.asarray(value).tolist()!r}")
    return np.broadcast_to(a.reshape(-1), (n,)).copy()


def fly_mission(
    waypoints_m: Any,
    ground_speeds_mps: Any,
    *,
    aircraft: str,
    origin: GeoOrigin,
    wind_mps: Sequence[float] = (0.0, 0.0),
    ground_elevation_m: float = 0.0,
    acceptance_radius_m: Any = None,
    dt: float = 1.0 / 120.0,
    max_time_s: float | None = None,
    record_hz: float = 10.0,
) -> FlightResult:
    """Fly ``waypoints_m (P, 3)`` (local east/north metres, altitude above sea level) at the
    horizontal ground speeds ``ground_speeds_mps (P - 1,)`` of each leg in JSBSim.

    ``aircraft``: a key of :data:`~torchiso.uav.flight.jsbsim.aircraft.AIRCRAFT`; ``wind_mps``:
    the steady wind's velocity (east, north; the air moves that way); ``ground_elevation_m``:
    JSBSim's (flat) terrain, metres above sea level; ``acceptance_radius_m``: per waypoint
    ``(P,)`` or one number (default 0: the turn lead and the plane only); ``max_time_s``: default
    1.5 times the planned time plus 120 s. Raises :class:`FlightError` (one line) on bad input
    before any work, and when the state leaves the finite or reaches the ground.
    """
    if aircraft not in AIRCRAFT:
        raise FlightError(f"aircraft: unknown {aircraft!r} (known: {', '.join(sorted(AIRCRAFT))})")
    ac = AIRCRAFT[aircraft]
    if not isinstance(origin, GeoOrigin):
        raise FlightError(f"origin: must be a GeoOrigin, got {type(origin).__name__}")
    pts = _array("waypoints_m", waypoints_m, (None, 3))
    if len(pts) < 2:
        raise FlightError(f"waypoints_m: need at least 2 waypoints, got {len(pts)}")
    speeds = _array("ground_speeds_mps", ground_speeds_mps, (len(pts) - 1,))
    if not np.all(speeds > 0):
        raise FlightError(f"ground_speeds_mps: must be > 0, got {speeds.tolist()!r}")
    legs_h = np.hypot(*np.diff(pts[:, :2], axis=0).T)
    if not np.all(legs_h >= 1.0):
        k = int(np.argmin(legs_h))
        raise FlightError(f"waypoints_m: leg {k} is {legs_h[k]:.3g} m long horizontally; a fixed wing "
                          "needs at least 1 m")
    wind = _array("wind_mps", wind_mps, (2,))
    ground = float(_array("ground_elevation_m", ground_elevation_m, ()))
    accept = _acceptance(acceptance_radius_m, len(pts))
    dt = _positive("dt", dt)
    if dt > 0.05:
        raise FlightError(f"dt: must be at most 0.05 s for the flight dynamics, got {dt!r}")
    record_hz = _positive("record_hz", record_hz)
    planned = float(np.sum(legs_h / speeds))
    max_time_s = 1.5 * planned + 120.0 if max_time_s is None else _positive("max_time_s", max_time_s)
    if float(np.min(pts[:, 2])) <= ground:
        raise FlightError(f"ground_elevation_m: {ground:g} m is not below the lowest waypoint "
                          f"({float(np.min(pts[:, 2])):g} m)")

    jsbsim = require("jsbsim", "flying a mission in JSBSim", "sim")
    # the run-in: a leg on the first leg's line, at its slope and speed, ending at waypoint 0
    u0 = np.diff(pts[:2, :2], axis=0)[0] / legs_h[0]
    slope0 = (pts[1, 2] - pts[0, 2]) / legs_h[0]
    start = pts[0] - ac.run_in_s * speeds[0] * np.array([u0[0], u0[1], slope0])
    route = Route.build(np.concatenate([start[None], pts]), np.concatenate([speeds[:1], speeds]),
                        ac.gains.bank_limit_rad, ac.gains.l1_damping * ac.gains.l1_period_s / math.pi,
                        np.concatenate([[0.0], accept]))
    lat0, lon0, _ = origin.to_geodetic(start[0], start[1], warn_beyond_m=None)
    # the shipped aircraft declare log files and sockets: their files go to a scratch folder,
    # and no output runs
    logs = tempfile.mkdtemp(prefix="torchiso-jsbsim-")
    try:
        init = _Start(jsbsim, ac, logs, dt, float(lat0), float(lon0), start[2], ground, wind,
                      speeds[0] * u0, speeds[0] * slope0)
        try:
            fdm, trimmed = init.fdm(trim=True), True
        except jsbsim.TrimFailureError:
            # a failed trim leaves the model in its last iterate: start afresh, untrimmed
            fdm, trimmed = init.fdm(trim=False), False
        pilot = Autopilot(ac.gains, route, ac.min_airspeed_mps, dt)
        if trimmed:
            pilot.i_speed = float(fdm["fcs/throttle-cmd-norm"])
            pilot.i_pitch = -float(fdm["fcs/elevator-cmd-norm"])
        rec, passed = _fly(fdm, pilot, _Plane(origin), aircraft, ground, dt, record_hz,
                           ac.run_in_s, max_time_s)
    finally:
        shutil.rmtree(logs, ignore_errors=True)

    times = passed[1:] - passed[1]  # (P,) from the first waypoint
    rec = rec[rec[:, 0] >= passed[1]]
    cross, dz = track_errors(pts, rec[:, 1:4])
    return FlightResult(
        aircraft=aircraft, t_s=rec[:, 0] - passed[1], x_m=rec[:, 1], y_m=rec[:, 2], z_m=rec[:, 3],
        airspeed_mps=rec[:, 4], ground_speed_mps=rec[:, 5], bank_rad=rec[:, 6],
        cross_track_m=cross, altitude_error_m=dz, arrival_time_s=float(times[-1]),
        leg_times_s=np.diff(times), planned_time_s=planned,
        max_cross_track_m=float(cross.max(initial=0.0)),
        max_altitude_error_m=float(np.abs(dz).max(initial=0.0)),
        min_airspeed_mps=float(rec[:, 4].min(initial=np.inf)), trimmed=trimmed,
    )


@dataclass(frozen=True)
class _Start:
    """The initial condition: in the air at ``(lat, lon, alt)``, moving over the ground at
    ``ground_v`` (east, north) and climbing at ``climb_mps`` in the steady ``wind``."""

    jsbsim: Any
    ac: Any
    logs: str
    dt: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    ground_m: float
    wind: np.ndarray
    ground_v: np.ndarray
    climb_mps: float

    def fdm(self, trim: bool) -> Any:
        self.jsbsim.FGJSBBase().debug_lvl = 0  # no banner
        fdm = self.jsbsim.FGFDMExec(str(aircraft_root(self.ac)))
        fdm.set_debug_level(0)
        fdm.set_output_path(self.logs)
        if not fdm.load_model(self.ac.name):
            raise FlightError(f"aircraft: JSBSim could not load {self.ac.name!r}")
        fdm.disable_output()
        fdm.set_dt(self.dt)
        self._initial(fdm)
        fdm["propulsion/set-running"] = -1
        fdm["fcs/throttle-cmd-norm"] = self.ac.gains.throttle_trim
        fdm["fcs/mixture-cmd-norm"] = 1.0
        if fdm["propulsion/engine/propeller-rpm"] < 1.0:
            # an electric motor starts at rest, and a propeller at rest cannot be trimmed: spin
            # it up for half a second, then start again from the same point (the propeller keeps
            # its speed; a second run_ic() would reopen a shipped aircraft's log file)
            for _ in range(int(0.5 / self.dt)):
                fdm.run()
            self._initial(fdm)
        if trim:
            fdm["simulation/do_simple_trim"] = 1
        return fdm

    def _initial(self, fdm: Any) -> None:
        (we, wn), (ge, gn) = self.wind, self.ground_v
        fdm["ic/lat-geod-deg"] = self.lat_deg
        fdm["ic/long-gc-deg"] = self.lon_deg
        fdm["ic/h-sl-ft"] = self.alt_m / FT
        fdm["ic/terrain-elevation-ft"] = self.ground_m / FT
        # nose into the air velocity, moving along the leg over the ground; run_ic() sets the
        # wind from the initial condition's, which blows toward vw-dir-deg
        fdm["ic/psi-true-deg"] = math.degrees(math.atan2(ge - we, gn - wn)) % 360.0
        fdm["ic/vw-mag-fps"] = math.hypot(we, wn) / FT
        fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(we, wn)) % 360.0
        fdm["ic/ve-fps"] = ge / FT
        fdm["ic/vn-fps"] = gn / FT
        fdm["ic/vd-fps"] = -self.climb_mps / FT
        fdm.run_ic()


def _fly(fdm: Any, pilot: Autopilot, plane: _Plane, aircraft: str, ground: float, dt: float,
         record_hz: float, run_in_s: float, max_time_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Step JSBSim and the autopilot until the route's last plane is crossed. Returns the rows
    ``(N, 7)`` (t, x, y, z, airspeed, ground speed, bank) and the crossing time of each route
    waypoint ``(P + 1,)`` (the run-in's start first), on the clock of the run-in's start."""
    route = pilot.route
    every = max(1, round(1.0 / (record_hz * dt)))
    rows: list[tuple[float, ...]] = []
    passed = np.full(len(route.points_m), np.nan)
    nxt, last_d, t, step = 1, 0.0, 0.0, 0
    # the run-in is flown at its leg's speed: time enough for it and for the mission
    t_end = 2.0 * run_in_s + max_time_s
    while t < t_end:
        lat, lon = fdm["position/lat-geod-rad"], fdm["position/long-gc-rad"]
        z = fdm["position/h-sl-ft"] * FT
        ve, vn = fdm["velocities/v-east-fps"] * FT, fdm["velocities/v-north-fps"] * FT
        vt, phi = fdm["velocities/vt-fps"] * FT, fdm["attitude/phi-rad"]
        if not all(map(math.isfinite, (lat, lon, z, ve, vn, vt, phi))):
            raise FlightError(f"{aircraft}: the state became non-finite {t:.2f} s after the start of the "
                              "run-in")
        x, y = plane.xy(lat, lon)
        if z - ground < 1.0:
            raise FlightError(f"{aircraft}: reached the ground ({ground:g} m) at ({x:.0f}, {y:.0f}) m, "
                              f"{t:.2f} s after the start of the run-in")
        d = route.plane(nxt, x, y)
        if d >= 0.0:
            passed[nxt] = t - dt * d / (d - last_d) if d > last_d else t
            nxt += 1
            if nxt == len(passed):
                break
            d = route.plane(nxt, x, y)
        last_d = d
        if step % every == 0 and nxt > 1:
            rows.append((t, x, y, z, vt, math.hypot(ve, vn), phi))
        c = pilot.step(State(
            x, y, z, ve, vn, -fdm["velocities/v-down-fps"] * FT, vt, phi, fdm["attitude/theta-rad"],
            fdm["velocities/p-rad_sec"], fdm["velocities/q-rad_sec"], fdm["aero/alpha-rad"],
            fdm["flight-path/gamma-rad"], fdm["aero/beta-rad"]))
        fdm["fcs/aileron-cmd-norm"] = c.aileron
        fdm["fcs/elevator-cmd-norm"] = c.elevator
        fdm["fcs/rudder-cmd-norm"] = c.rudder
        fdm["fcs/throttle-cmd-norm"] = c.throttle
        fdm.run()
        t += dt
        step += 1
        if nxt > 1 and t - passed[1] > max_time_s:
            break
    if nxt == 1:
        raise FlightError(f"{aircraft}: did not reach the first waypoint at the end of the run-in")
    return np.asarray(rows, dtype=np.float64).reshape(-1, 7), passed
