"""A mission in one Rerun recording, on the ``mission_time`` timeline beside each re-plan's
``generation`` timeline.

Static: the scenario's scene (:func:`~torchiso.uav.recording.scene`), the first plan
(``/world/planned``) and each UAV's whole flown track (``/world/flown/uav<i>/track``, up to its
arrival, loss or landing), logged by :func:`~torchiso.uav.recording.flown.log_flight` from the
stitched stretches, which also puts the aircraft on ``mission_time``. On ``mission_time``:
``/world/plan`` the plan in force (the first at 0 s, each re-plan at its switch), each event's
zone outline under ``/world/events/<k>`` from when it happens, and ``/events`` the log of what
happened, what became known and what each decision did (its status, per UAV action, wall time,
generations). Each re-plan's fleet cost per generation goes to ``/replan/<k>/cost`` on the
``generation`` timeline, stamped with its ``mission_time``, so a reviewer scrubbing the mission
sees each decision and what it cost.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from ...monitors.rerun.recorder import RerunRecorder
from ...monitors.rerun.stream import color, to_numpy
from ..flight.simulate import FlightResult
from ..recording import scene
from ..recording.flown import MISSION_TIME, log_flight
from ..recording.mesh import zone_outline

if TYPE_CHECKING:
    from .mission import Mission

__all__ = ["MissionRecording", "stitched_flight"]


def stitched_flight(mission: Mission) -> FlightResult:
    """The mission's flown stretches as one :class:`~torchiso.uav.flight.simulate.FlightResult`
    of one draw: ``track_m (T, 1, U, 3)`` on the union of the recorded instants, each UAV's
    ``arrival_s`` its arrival, loss or landing (where its track ends)."""
    u_n = mission.scenario.n_uavs
    times = torch.cat([s["times_s"] for s in mission.stretches])
    # a stretch's first instant repeats the last of the one before it when they meet on the grid
    keep = torch.ones(len(times), dtype=torch.bool)
    keep[:-1] = times[1:] > times[:-1] + 1e-9
    track = torch.full((len(times), u_n, 3), math.nan, dtype=torch.float64)
    row = 0
    for s in mission.stretches:
        n = len(s["times_s"])
        for i, u in enumerate(s["uavs"]):
            track[row:row + n, u] = s["track_m"][:, i]
        row += n
    times, track = times[keep], track[keep]
    # the instants after a UAV's end hold its last position (never drawn past its end)
    for u in range(u_n):
        good = ~torch.isnan(track[:, u, 0])
        last = torch.cummax(torch.where(good, torch.arange(len(times)), 0), 0).values
        track[:, u] = track[last, u]
    ends = [mission.arrived.get(u, mission.lost.get(u, mission.ended.get(u, math.nan))) for u in range(u_n)]
    arrival = torch.tensor([ends], dtype=torch.float64)
    nan = torch.full((1, u_n), math.nan, dtype=torch.float64)
    return FlightResult(arrival, nan, nan, nan, nan, nan, nan, mission.plans[0].arrival_s,
                        mission.dt_s, 0, times, track[:, None])


class MissionRecording:
    """Logs a flown :class:`~torchiso.uav.closedloop.mission.Mission` (module docstring)."""

    def __init__(self, recorder: RerunRecorder) -> None:
        self.recorder = recorder

    def log(self, mission: Mission) -> None:
        rec = self.recorder
        rec.check_open()
        rr = rec.rr
        sc = mission.scenario
        surface = sc.terrain.surface("cpu", torch.float64)
        scene(rec).log_scenario(sc, lambda x, y: surface.height(x.double(), y.double()),
                                float(surface.lowest_m))
        if not mission.plans:
            return
        names = [f"UAV {u + 1}" for u in range(sc.n_uavs)]
        if mission.stretches:
            log_flight(rec, stitched_flight(mission), mission.plans[0].paths, names)
        stream = rec.stream
        for plan in mission.plans:
            stream.set_time(MISSION_TIME, duration=plan.t0_s)
            stream.log("world/plan", rr.LineStrips3D(
                [rec.to_display(to_numpy(p)) for p in plan.paths], radii=rr.Radius.ui_points(2.0),
                colors=[color(u) for u in plan.uavs],
                labels=[f"{names[u]} {a} (plan {plan.index})" for u, a in zip(plan.uavs, plan.actions,
                                                                              strict=True)]))
        top = sc.space_box[1][2]
        low = float(surface.lowest_m)
        for e in mission.events:
            stream.set_time(MISSION_TIME, duration=e.at_s)
            stream.log("events", rr.TextLog(f"{e.at_s:.1f} s: {e.label}", level="WARN"))
            if e.zone is not None:
                ring = zone_outline(e.zone)
                rgb = (220, 40, 40) if e.kind == "no_fly" else (240, 150, 30)
                strips = [rec.to_display(np.column_stack([ring, np.full(len(ring), h)])) for h in (low, top)]
                stream.log(f"world/events/{e.index}", rr.LineStrips3D(
                    strips, radii=rr.Radius.ui_points(2.5), colors=[rgb], labels=[e.zone.name]))
            if e.known_s != e.at_s or e.zone is None:
                stream.set_time(MISSION_TIME, duration=e.known_s)
                stream.log("events", rr.TextLog(f"{e.known_s:.1f} s: known: {e.label}"))
        for d in mission.decisions:
            stream.set_time(MISSION_TIME, duration=d["switch_s"])
            stream.log("events", rr.TextLog(_decision_text(d), level="INFO" if d["status"] != "fallback"
                                            else "ERROR"))
            history = d.get("history") or []
            if history:
                stream.send_columns(
                    f"replan/{d['index']}/cost",
                    indexes=[rr.TimeColumn("generation", sequence=np.arange(1, len(history) + 1)),
                             rr.TimeColumn(MISSION_TIME, duration=np.full(len(history), d["switch_s"]))],
                    columns=rr.Scalars.columns(scalars=np.asarray(history, dtype=np.float64)))
        stream.reset_time()


def _decision_text(d: dict[str, Any]) -> str:
    head = f"{d['switch_s']:.1f} s: decision {d['index']} ({'; '.join(d['labels'])}): {d['status']}"
    if d["status"] == "kept":
        return head
    acts = ", ".join(f"UAV {u} {a}" for u, a in zip(d["uavs"], d["actions"], strict=True))
    return (f"{head} in {d['wall_s']:.2f} s, {d['generations']} generations, cost "
            f"{'-' if d['cost'] is None else format(d['cost'], '.4g')}: {acts}")
