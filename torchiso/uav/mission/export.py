"""Exporting a plan: validate once, then write every format, all or nothing.

:func:`export_mission` builds the format-neutral mission of local-frame paths
(:func:`~torchiso.uav.mission.items.build_mission`: every check, before any writer runs), runs
the writers of the formats asked for (:mod:`.registry`; by default per UAV a QGroundControl
``.plan`` and a ``QGC WPL 110`` ``.waypoints``, and ``fleet.geojson``) and writes their files
atomically (:mod:`.write`): a refused export writes nothing. :func:`export_plan` exports a
scenario's plan with its zones, its ground, its vehicles and the schedule of the fleet's common
arrival (:func:`~torchiso.uav.vehicle.schedule`: each leg's ground speed). docs/MODEL.md,
"Mission formats".
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import torch

from ..geo import GeoOrigin
from ..vehicle import Envelope, VehicleError, schedule, vehicle_params
from ..zones import Zone
from .items import ExportError, build_mission
from .registry import Format, render, resolve
from .write import write_files

__all__ = ["export_mission", "export_plan"]


def export_mission(
    paths: Any,
    directory: str | os.PathLike,
    *,
    origin: GeoOrigin | None,
    leg_speeds_mps: Any = None,
    speeds_mps: Sequence[float] | None = None,
    arrival_time_s: float | None = None,
    zones: Sequence[Zone] | None = None,
    frame: Literal["amsl", "relative"] = "amsl",
    names: Sequence[str] | None = None,
    firmware: Literal["px4", "ardupilot"] = "px4",
    vehicle: Literal["multirotor", "fixed_wing"] = "multirotor",
    vehicles: Sequence[Envelope | None] | None = None,
    terrain: Any = None,
    rally_m: Any = None,
    fence: bool = True,
    ground_station: str = "torchiso",
    formats: Sequence[str | Format] | None = None,
) -> list[Path]:
    """Write ``<name>.plan`` and ``<name>.waypoints`` per UAV and ``fleet.geojson`` (or the files
    of ``formats``).

    Args:
        paths: ``(U, P, 3)`` local metres (``P >= 3``: start, waypoints, target; ``z`` above sea
            level), a tensor or array.
        directory: target directory (created if missing).
        origin: the local frame's geographic origin; required.
        leg_speeds_mps: ``(U, S)`` the horizontal ground speed of every leg, m/s (a
            :class:`~torchiso.uav.vehicle.Schedule`'s ``ground_speed_mps``); or ``speeds_mps``, one
            3-D speed per UAV, or ``arrival_time_s``, each UAV at its path length over that time
            (the paper's vehicle): each leg then at the horizontal part of that speed.
        zones: no-fly zones (fences, and in the GeoJSON) and threats (GeoJSON only).
        frame: ``"amsl"`` (MAV_FRAME_GLOBAL) or ``"relative"`` (to each UAV's home).
        names: file stems per UAV (default ``uav0``, ``uav1``, ...).
        firmware, vehicle: QGC's ``firmwareType`` / ``vehicleType``; ``vehicle`` also shapes
            the items (a fixed-wing's turns, climb-out and landing approach).
        vehicles: one :class:`~torchiso.uav.vehicle.Envelope` (or None) per UAV, of ``vehicle``'s
            kind: its turn, climb and descent limits and wind.
        terrain: ``height(x_m, y_m)`` for the ground at starts and targets.
        rally_m: ``(R, 3)`` rally points, local metres, ``z`` above sea level.
        fence: write the no-fly zones as exclusion fences.
        ground_station: QGC's ``groundStation``.
        formats: names in :data:`~torchiso.uav.mission.registry.FORMATS` (or formats); default
            all of them.

    Returns:
        The written paths, per UAV ``.plan`` then ``.waypoints``, then the GeoJSON.
    """
    chosen = resolve(formats)
    mission = build_mission(
        paths, origin=origin, leg_speeds_mps=leg_speeds_mps, speeds_mps=speeds_mps,
        arrival_time_s=arrival_time_s, zones=zones, frame=frame, names=names, firmware=firmware,
        vehicle=vehicle, vehicles=vehicles, terrain=terrain,
        rally_m=rally_m, fence=fence, ground_station=ground_station,
    )
    return write_files(Path(directory), render(mission, chosen))


def export_plan(
    scenario: Any,
    paths: Any,
    directory: str | os.PathLike,
    *,
    arrival_time_s: float | None = None,
    frame: Literal["amsl", "relative"] = "amsl",
    firmware: Literal["px4", "ardupilot"] = "px4",
    vehicle: Literal["multirotor", "fixed_wing"] | None = None,
    formats: Sequence[str | Format] | None = None,
) -> list[Path]:
    """:func:`export_mission` of a plan ``paths (U, n+2, 3)`` for ``scenario`` (a
    :class:`~torchiso.uav.scenario.Scenario` with an ``origin``): its declared zones, its terrain
    for the ground at launch and landing, files ``uav1``, ``uav2``, ... and the ground speed of
    every leg from :func:`~torchiso.uav.vehicle.schedule` under each UAV's ``vehicle`` envelope
    (None: the paper's vehicle) to ``arrival_time_s`` (default: the middle of the intersection of
    the arrival windows), so that the fleet reaches its targets together. ``vehicle``: the
    envelopes' kind (default; multirotor without envelopes). ``formats`` as for
    :func:`export_mission`."""
    if scenario.origin is None:
        raise ExportError(
            "origin: the scenario has no [origin] (lat_deg, lon_deg); its plan is in a local frame "
            "and cannot be exported"
        )
    chosen = resolve(formats)
    envs = [getattr(uav, "vehicle", None) for uav in scenario.uavs]
    kinds = sorted({e.kind for e in envs if e is not None})
    if len(kinds) > 1:
        raise ExportError(f"vehicle: the fleet mixes kinds {kinds!r}; one mission kind per fleet")
    if vehicle is None:
        vehicle = kinds[0] if kinds else "multirotor"  # type: ignore[assignment]
    p = torch.as_tensor(paths).detach().to("cpu", torch.float64)
    try:
        plan = schedule(p, vehicle_params(envs, scenario.v_min, scenario.v_max), arrival_time_s)
    except VehicleError as err:
        raise ExportError(f"vehicle: {err}") from None
    if arrival_time_s is None and not plan.common:
        raise ExportError(
            f"arrival_time_s: the UAVs' arrival windows do not meet (earliest common "
            f"{float(plan.t_early_s.max()):.1f} s, latest {float(plan.t_late_s.min()):.1f} s)"
        )
    outside = (plan.t_early_s > plan.arrival_s * (1 + 1e-9)) | (plan.t_late_s < plan.arrival_s * (1 - 1e-9))
    if bool(outside.any()):
        u = int(outside.nonzero()[0, 0])
        raise ExportError(
            f"arrival_time_s: {plan.arrival_s:.1f} s is outside UAV uav{u + 1}'s window "
            f"[{float(plan.t_early_s[u]):.1f}, {float(plan.t_late_s[u]):.1f}] s"
        )
    surface = scenario.terrain.surface("cpu", torch.float64)
    return export_mission(
        p, directory, origin=scenario.origin, leg_speeds_mps=plan.ground_speed_mps.numpy(),
        zones=scenario.zones, frame=frame, firmware=firmware, vehicle=vehicle, vehicles=envs,
        terrain=surface, names=[f"uav{u + 1}" for u in range(scenario.n_uavs)], formats=chosen,
    )
