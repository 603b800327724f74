"""The ``QGC WPL 110`` text (``.waypoints``), one file per UAV, as ArduPilot, Mission Planner
and pymavlink's ``MAVWPLoader`` read it.

Line ``QGC WPL 110``, then one line per item with twelve TAB-separated fields (seq, current,
frame, command, params 1-4, latitude, longitude, altitude, autocontinue); item 0 is the home
position, above sea level, and ``current``. The format has no null: a "no value" param is
written as 0 (ArduPilot ignores yaw on waypoints). Latitudes and longitudes at 9 decimals
(1e-9 degree, 0.1 mm), the rest at 6. A writer: text from a validated
:class:`~torchiso.uav.mission.items.Mission`, no checks. docs/MODEL.md, "Mission formats".
"""

from __future__ import annotations

from .items import CMD_WAYPOINT, FRAME_GLOBAL, Mission, MissionItem, UavMission

__all__ = ["write"]


def _num(v: float | None, digits: int) -> str:
    return f"{0.0 if v is None else v:.{digits}f}"


def write(mission: Mission, uav: UavMission) -> str:
    """The ``.waypoints`` text of ``uav``."""
    home = MissionItem(CMD_WAYPOINT, FRAME_GLOBAL, (0.0, 0.0, 0.0, 0.0, *uav.home))
    lines = ["QGC WPL 110"]
    for seq, (cmd, frame, p) in enumerate((home, *uav.items)):
        fields = [str(seq), "1" if seq == 0 else "0", str(frame), str(cmd)]
        fields += [_num(v, 6) for v in p[:4]] + [_num(p[4], 9), _num(p[5], 9), _num(p[6], 6), "1"]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"
