"""QGroundControl's ``.plan`` (JSON), one file per UAV, as QGroundControl and MAVSDK read it.

``fileType`` ``"Plan"``, ``version`` 1; the mission ``version`` 2 with ``SimpleItem``\\ s of
exactly seven params (``null``: no value, which QGC reads as NaN, "keep current"); the
geofence ``version`` 2 with the no-fly zones as exclusion circles and clockwise, unclosed
polygons; rally points ``version`` 2, altitudes above home. Latitudes and longitudes at full
float precision (:mod:`.json_text`). A writer: it turns a
validated :class:`~torchiso.uav.mission.items.Mission` into text and checks nothing.
docs/MODEL.md, "Mission formats".
"""

from __future__ import annotations

import math
from typing import Any

from .items import FIRMWARE, VEHICLE, GeoZone, Mission, MissionItem, UavMission
from .json_text import dump_json

__all__ = ["write"]


def _item(item: MissionItem, seq: int) -> dict[str, Any]:
    return {
        "type": "SimpleItem",
        "autoContinue": True,
        "command": item.command,
        "doJumpId": seq,
        "frame": item.frame,
        "params": [
            None if p is None or (isinstance(p, float) and math.isnan(p)) else float(p) for p in item.params
        ],
    }


def _geofence(fence: tuple[GeoZone, ...]) -> dict[str, Any]:
    circles, polygons = [], []
    for g in fence:
        if g.center is not None:
            circles.append(
                {
                    "circle": {"center": [g.center[0], g.center[1]], "radius": float(g.zone.radius_m)},
                    "inclusion": False,
                    "version": 1,
                }
            )
        else:
            ring = g.rings[0][::-1] if g.ccw[0] else g.rings[0]  # QGC's fences are clockwise
            polygons.append({"inclusion": False, "polygon": [[lat, lon] for lat, lon in ring], "version": 1})
    return {"version": 2, "circles": circles, "polygons": polygons}


def write(mission: Mission, uav: UavMission) -> str:
    """The ``.plan`` text of ``uav``."""
    plan = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": mission.ground_station,
        "mission": {
            "version": 2,
            "firmwareType": FIRMWARE[mission.firmware],
            "vehicleType": VEHICLE[mission.vehicle],
            "cruiseSpeed": uav.speed_mps,
            "hoverSpeed": uav.speed_mps,
            "plannedHomePosition": list(uav.home),
            "items": [_item(it, k + 1) for k, it in enumerate(uav.items)],
        },
        "geoFence": _geofence(mission.fence),
        "rallyPoints": {"version": 2, "points": [list(r) for r in uav.rally]},
    }
    return dump_json(plan)
