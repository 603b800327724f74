"""A mission's plans as mission updates for a ground station, numbered in upload order.

``<dir>/00-t0000.0s/`` holds the first plan as :func:`~torchiso.uav.mission.export_plan` writes
it (take-off to landing); ``<dir>/<NN>-t<switch>s/`` decision ``NN``'s plan: per UAV it flies the
remaining items only, from where the aircraft is at the switch (the ground speed of each leg of
the new schedule, the waypoints, the landing; no take-off, it is in the air), with the home of its
launch site, in every per-UAV format of the registry (``.plan``, ``.waypoints``) and with every
zone known then as fences. ``manifest.json`` lists the updates in order (time, UAVs, status,
actions, files). Every re-plan's update is built (:func:`~torchiso.uav.mission.build_mission`, all
checks) before any file is written; each directory is written all or nothing
(:func:`~torchiso.uav.mission.write_files`), the manifest last.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from ...core.messages import plain
from ..geo import require_pymap3d
from ..mission import ExportError, build_mission, check_export_dir, export_plan, write_files
from ..mission.items import CMD_CHANGE_SPEED, CMD_WAYPOINT
from ..mission.json_text import dump_json
from ..mission.registry import FORMATS, render, resolve
from ..scenario import Scenario

if TYPE_CHECKING:
    from .mission import Mission

__all__ = ["check_updates", "export_updates", "update_formats", "update_name"]

def update_formats() -> list[str]:
    """The formats of an update: the per-UAV ones of the registry, in its order (an update is
    uploaded to each vehicle; a fleet file such as GeoJSON describes the whole plan)."""
    return [f.name for f in FORMATS.values() if f.per_uav]


def check_updates(scenario: Scenario, directory: str | os.PathLike) -> Path:
    """Before any work: the updates can be written (a geographic origin, pymap3d, a directory)."""
    if scenario.origin is None:
        raise ValueError("the scenario has no [origin] (lat_deg, lon_deg): its plans are in a local "
                         "frame and cannot be exported")
    require_pymap3d()
    return check_export_dir(directory)


def update_name(index: int, t_s: float) -> str:
    """``NN-t<seconds>s``: sorts in upload order."""
    return f"{index:02d}-t{t_s:06.1f}s"


def export_updates(mission: Mission, directory: str | os.PathLike, *,
                   firmware: str = "px4") -> list[Path]:
    """Write the first plan and every re-plan of ``mission`` (module docstring); the update
    directories in upload order."""
    sc = mission.scenario
    directory = Path(directory)
    homes = _homes(sc)
    envs = [u.vehicle for u in sc.uavs]
    kinds = sorted({e.kind for e in envs if e is not None})
    vehicle = kinds[0] if kinds else "multirotor"
    surface = sc.terrain.surface("cpu", torch.float64)
    formats = resolve(update_formats())
    first = mission.plans[0]
    name0 = update_name(0, 0.0)
    manifest = [{"update": 0, "name": name0, "t_s": 0.0, "uavs": [u + 1 for u in first.uavs],
                 "status": first.status, "actions": list(first.actions)}]
    updates: dict[str, dict[str, str]] = {}
    for plan in mission.plans[1:]:
        world = mission.world_of(plan.index)
        name = update_name(plan.index, plan.t0_s)
        uavs = list(plan.uavs)
        with warnings.catch_warnings():
            if plan.status == "fallback":  # not a common arrival, as its manifest entry says
                warnings.simplefilter("ignore", UserWarning)
            try:
                built = build_mission(
                    plan.paths, origin=sc.origin, leg_speeds_mps=plan.ground_speed_mps.numpy(),
                    zones=world.all_zones, firmware=firmware, vehicle=vehicle,  # type: ignore[arg-type]
                    vehicles=[world.envelope(u) for u in uavs], terrain=surface,
                    names=[f"uav{u + 1}" for u in uavs])
            except ExportError as err:
                raise ExportError(f"update {name}: {err}") from None
        # in the air: from the first speed or waypoint item on, homed at the launch site
        remaining = tuple(dataclasses.replace(m, home=homes[u], items=_in_the_air(m.items))
                          for u, m in zip(uavs, built.uavs, strict=True))
        updates[name] = render(dataclasses.replace(built, uavs=remaining), formats)
        manifest.append({"update": plan.index, "name": name, "t_s": plan.t0_s,
                         "uavs": [u + 1 for u in uavs], "status": plan.status,
                         "actions": list(plan.actions)})
    written = export_plan(sc, first.paths, directory / name0,
                          arrival_time_s=first.arrival_s - first.t0_s, firmware=firmware,  # type: ignore[arg-type]
                          formats=[f.name for f in formats])
    manifest[0]["files"] = [f"{name0}/{p.name}" for p in written]
    for m in manifest[1:]:
        write_files(directory / m["name"], updates[m["name"]])
        m["files"] = [f"{m['name']}/{k}" for k in updates[m["name"]]]
    write_files(directory, {"manifest.json": dump_json({"updates": manifest})})
    return [directory / m["name"] for m in manifest]


def _in_the_air(items: tuple) -> tuple:
    for k, it in enumerate(items):
        if it.command in (CMD_CHANGE_SPEED, CMD_WAYPOINT):
            return items[k:]
    raise ExportError(f"items: no speed or waypoint item, got {plain([i.command for i in items])}")


def _homes(sc: Scenario) -> list[tuple[float, float, float]]:
    """Each UAV's launch site: latitude, longitude, ground altitude above sea level."""
    surface = sc.terrain.surface("cpu", torch.float64)
    out = []
    for u in sc.uavs:
        x, y, _ = u.start
        lat, lon, _ = sc.origin.to_geodetic(x, y, 0.0, warn_beyond_m=None)  # type: ignore[union-attr]
        ground = float(surface.height(*torch.tensor([x, y], dtype=torch.float64)))
        out.append((float(lat), float(lon), ground))
    return out
