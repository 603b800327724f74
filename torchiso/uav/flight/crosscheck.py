"""One mission flown twice: in JSBSim with torchiso's autopilot (:func:`.jsbsim.fly_mission`) and
in the batched point-mass simulation (:func:`.simulate.simulate`), with the same envelope (default
the aircraft's measured one, :data:`.jsbsim.envelopes.ENVELOPES`), the same per-leg ground speeds,
acceptance radii and steady wind.

Both clocks start at the first waypoint (JSBSim's after its run-in on the first leg's line, the
simulation's there at the first leg's speed) and stop at the crossing of the final waypoint's
plane. Compared: the arrivals, against each other and against the plan (the horizontal legs at
their ground speeds), and the tracks at matched times: the simulation's positions, linear in time
between its records, at JSBSim's record times from ``skip_s`` to the earlier arrival; the gap is
the horizontal distance between them (an along-track lag counts, so the gap bounds both the
arrival drift and the cross-track difference). ``docs/MODEL.md``, "Flying a mission in JSBSim".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ..geo import GeoOrigin
from ..vehicle import Envelope
from . import jsbsim as jsb
from .jsbsim.envelopes import ENVELOPES
from .pointmass import airframes
from .simulate import FlightResult, simulate

__all__ = ["Comparison", "compare", "simulate_mission", "track_gap_m"]


@dataclass(frozen=True)
class Comparison:
    """``planned_s`` (sum of horizontal leg over ground speed), ``jsbsim_s`` and ``sim_s`` the
    arrivals flown (s from the first waypoint), ``track_gap_m`` the largest horizontal distance
    between the tracks at matched times after ``skip_s``, and both flights."""

    aircraft: str
    planned_s: float
    jsbsim_s: float
    sim_s: float
    track_gap_m: float
    jsbsim: jsb.FlightResult
    sim: FlightResult

    @property
    def difference_s(self) -> float:
        """The simulation's arrival minus JSBSim's."""
        return self.sim_s - self.jsbsim_s


def compare(waypoints_m: Any, ground_speeds_mps: Any, *, aircraft: str, origin: GeoOrigin,
            envelope: Envelope | None = None, wind_mps: Sequence[float] = (0.0, 0.0),
            acceptance_radius_m: Any = None, ground_elevation_m: float = 0.0,
            jsbsim_dt_s: float = 1.0 / 60.0, sim_dt_s: float = 0.05, skip_s: float = 20.0) -> Comparison:
    """Fly ``waypoints_m (P, 3)`` (local metres, altitude above sea level) at the horizontal
    ground speeds ``(P - 1,)`` in JSBSim as ``aircraft`` and in the simulation with ``envelope``
    (default ``ENVELOPES[aircraft]``), in the steady ``wind_mps`` (east, north; the air moves
    that way). Bad input: the one-line errors of :func:`~.jsbsim.fly_mission`."""
    if envelope is None:
        if aircraft not in ENVELOPES:
            raise jsb.FlightError(f"aircraft: no measured envelope for {aircraft!r} "
                                  f"(known: {', '.join(sorted(ENVELOPES))})")
        envelope = ENVELOPES[aircraft]
    flown = jsb.fly_mission(waypoints_m, ground_speeds_mps, aircraft=aircraft, origin=origin,
                            wind_mps=wind_mps, ground_elevation_m=ground_elevation_m,
                            acceptance_radius_m=acceptance_radius_m, dt=jsbsim_dt_s)
    sim = simulate_mission(waypoints_m, ground_speeds_mps, envelope, wind_mps=wind_mps, dt_s=sim_dt_s,
                           planned_arrival_s=flown.planned_time_s)
    sim_s = float(sim.arrival_s[0, 0])
    return Comparison(aircraft, flown.planned_time_s, flown.arrival_time_s, sim_s,
                      track_gap_m(flown, sim, skip_s), flown, sim)


def simulate_mission(waypoints_m: Any, ground_speeds_mps: Any, envelope: Envelope, *,
                     wind_mps: Sequence[float] = (0.0, 0.0), dt_s: float = 0.05,
                     planned_arrival_s: float | None = None) -> FlightResult:
    """One mission ``(P, 3)`` at its ground speeds ``(P - 1,)`` in the batched simulation, as
    one UAV of one draw, its positions recorded every 0.1 s."""
    pts = torch.as_tensor(np.asarray(waypoints_m, dtype=np.float64))[None]  # (1, P, 3)
    speeds = torch.as_tensor(np.asarray(ground_speeds_mps, dtype=np.float64))[None]  # (1, S)
    low = envelope.lowest_airspeed_mps or float(speeds.min())
    frame = airframes([envelope], low, envelope.max_airspeed_mps or max(float(speeds.max()), low + 1))
    return simulate(pts, frame, speeds, wind_mps=tuple(float(w) for w in wind_mps), dt_s=dt_s,
                    planned_arrival_s=planned_arrival_s, record_every_s=0.1)


def track_gap_m(flown: jsb.FlightResult, sim: FlightResult, skip_s: float = 20.0, uav: int = 0) -> float:
    """The largest horizontal distance between JSBSim's track and the simulation's (its first
    draw, UAV ``uav``) at JSBSim's record times from ``skip_s`` to the earlier arrival (NaN if
    none)."""
    end = min(flown.arrival_time_s, float(sim.arrival_s[0, uav]))
    keep = (flown.t_s >= skip_s) & (flown.t_s <= end)
    if not keep.any() or sim.times_s is None or sim.track_m is None:
        return float("nan")
    t, xy, ts = flown.t_s[keep], sim.track_m[:, 0, uav, :2].numpy(), sim.times_s.numpy()  # xy (T, 2)
    return float(np.hypot(np.interp(t, ts, xy[:, 0]) - flown.x_m[keep],
                          np.interp(t, ts, xy[:, 1]) - flown.y_m[keep]).max())
