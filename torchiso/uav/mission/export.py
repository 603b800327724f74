"""Exporting a plan: validate once, then write every format, all or nothing.

:func:`export_mission` builds the format-neutral mission of local-frame paths
(:func:`~torchiso.uav.mission.items.build_mission`: every check, before any writer runs), runs
the writers of the formats asked for (:mod:`.registry`; by default per UAV a QGroundControl
``.plan`` and a ``QGC WPL 110`` ``.waypoints``, and ``fleet.geojson``) and writes their files
atomically (:mod:`.write`): a refused export writes nothing. :func:`export_plan` exports a
scenario's plan with its zones, its ground and the fleet's common arrival time. docs/MODEL.md,
"Mission formats".
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import torch

from ..feasibility import check_plan
from ..geo import GeoOrigin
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
    speeds_mps: Sequence[float] | None = None,
    arrival_time_s: float | None = None,
    zones: Sequence[Zone] | None = None,
    frame: Literal["amsl", "relative"] = "amsl",
    names: Sequence[str] | None = None,
    firmware: Literal["px4", "ardupilot"] = "px4",
    vehicle: Literal["multirotor", "fixed_wing"] = "multirotor",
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
        speeds_mps: per-UAV ground speed, m/s; or give ``arrival_time_s`` instead, and each UAV
            flies its path length over that time (the common arrival of the fleet).
        zones: no-fly zones (fences, and in the GeoJSON) and threats (GeoJSON only).
        frame: ``"amsl"`` (MAV_FRAME_GLOBAL) or ``"relative"`` (to each UAV's home).
        names: file stems per UAV (default ``uav0``, ``uav1``, ...).
        firmware, vehicle: QGC's ``firmwareType`` / ``vehicleType``.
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
        paths, origin=origin, speeds_mps=speeds_mps, arrival_time_s=arrival_time_s, zones=zones,
        frame=frame, names=names, firmware=firmware, vehicle=vehicle, terrain=terrain,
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
    vehicle: Literal["multirotor", "fixed_wing"] = "multirotor",
    formats: Sequence[str | Format] | None = None,
) -> list[Path]:
    """:func:`export_mission` of a plan ``paths (U, n+2, 3)`` for ``scenario`` (a
    :class:`~torchiso.uav.scenario.Scenario` with an ``origin``): its declared zones, its terrain
    for the ground at launch and landing, files ``uav1``, ``uav2``, ... and, by default, the
    common arrival time :func:`~torchiso.uav.feasibility.check_plan` uses (the middle of the
    intersection of the time windows), so that each UAV's ``DO_CHANGE_SPEED`` brings the fleet
    to its targets together. ``formats`` as for :func:`export_mission`."""
    if scenario.origin is None:
        raise ExportError(
            "origin: the scenario has no [origin] (lat_deg, lon_deg); its plan is in a local frame "
            "and cannot be exported"
        )
    chosen = resolve(formats)  # before the dense check, which takes a while
    if arrival_time_s is None:
        arrival_time_s = check_plan(scenario, torch.as_tensor(paths))["arrival_time_s"]
    surface = scenario.terrain.surface("cpu", torch.float64)
    return export_mission(
        paths, directory, origin=scenario.origin, arrival_time_s=float(arrival_time_s),
        zones=scenario.zones, frame=frame, firmware=firmware, vehicle=vehicle, terrain=surface,
        names=[f"uav{u + 1}" for u in range(scenario.n_uavs)], formats=chosen,
    )
