"""The flown tracks of a simulated flight (:mod:`torchiso.uav.flight.simulate`) in a recording.

Beside the plan: ``/world/planned`` the planned paths (static); per UAV ``/world/flown/uav<i>``
the aircraft of the recorded draws as points on the ``mission_time`` timeline (seconds since the
start, one row per recorded instant), and ``/world/flown/uav<i>/track`` their whole tracks up to
the arrival (static). Sent as columns, one ``send_columns`` per UAV; through the recorder's
display transform like the rest of ``/world``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ...monitors.rerun.recorder import RerunRecorder
from ...monitors.rerun.stream import color, to_numpy
from ..flight.simulate import FlightResult

__all__ = ["MISSION_TIME", "log_flight"]

#: The timeline of the flown tracks (a duration, seconds of mission).
MISSION_TIME = "mission_time"


def log_flight(recorder: RerunRecorder, result: FlightResult, planned_m: Any,
               uav_names: Sequence[str] | None = None) -> None:
    """Log ``result``'s recorded tracks (``result.track_m (T, R, U, 3)``, metres) beside the
    planned paths ``planned_m (U, P, 3)``."""
    if result.track_m is None or result.times_s is None:
        raise ValueError("the flight kept no track: simulate it with record_every_s")
    rec = recorder
    rec.check_open()
    rr = rec.rr
    planned = to_numpy(planned_m)
    track = to_numpy(result.track_m)  # (T, R, U, 3)
    times = to_numpy(result.times_s)
    arrival = to_numpy(result.arrival_s)[: track.shape[1]]  # (R, U)
    t_n, r_n, u_n = track.shape[:3]
    if planned.shape[0] != u_n:
        raise ValueError(f"planned_m has {planned.shape[0]} paths for {u_n} UAVs")
    names = list(uav_names) if uav_names is not None else [f"UAV {i + 1}" for i in range(u_n)]
    colors = [color(i) for i in range(u_n)]
    rec.stream.log("world/planned", rr.LineStrips3D(
        [rec.to_display(p) for p in planned], radii=rr.Radius.ui_points(1.0),
        colors=[color(i, 140) for i in range(u_n)], labels=[f"{n} planned" for n in names]), static=True)
    for u in range(u_n):
        entity = f"world/flown/uav{u + 1}"
        # up to the last recorded instant at or after the arrival of every recorded draw
        end = np.nanmax(np.where(np.isnan(arrival[:, u]), np.inf, arrival[:, u]))
        rows = t_n if not np.isfinite(end) else min(t_n, int(np.searchsorted(times, end)) + 1)
        points = rec.to_display(track[:rows, :, u]).astype(np.float32)  # (rows, R, 3)
        strips = [points[: _rows_to(times, arrival[r, u], rows), r] for r in range(r_n)]
        rec.stream.log(f"{entity}/track", rr.LineStrips3D(
            strips, radii=rr.Radius.ui_points(1.5), colors=[colors[u]],
            labels=[f"{names[u]} flown" + (f" (draw {r + 1})" if r_n > 1 else "") for r in range(r_n)]),
            static=True)
        rec.stream.log(entity, rr.Points3D.from_fields(
            radii=rr.Radius.ui_points(5.0), colors=np.array([colors[u]], np.uint8)), static=True)
        rec.stream.send_columns(
            entity, indexes=[rr.TimeColumn(MISSION_TIME, duration=times[:rows])],
            columns=rr.Points3D.columns(positions=points.reshape(-1, 3)).partition(np.full(rows, r_n)))


def _rows_to(times: np.ndarray, arrival: float, rows: int) -> int:
    """The recorded instants up to the first at or after ``arrival`` (all where it is NaN)."""
    if np.isnan(arrival):
        return rows
    return max(2, min(rows, int(np.searchsorted(times, arrival)) + 1))
