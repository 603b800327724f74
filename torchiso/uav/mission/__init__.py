"""Mission files of a plan: one format-neutral mission, validated once, then one writer per format.

:mod:`.items` builds the :class:`Mission` (per UAV the home, the MAVLink items, the speed, the
track, the rally points; the zones and fences in latitude/longitude) and refuses what cannot be
written; :mod:`.qgc_plan`, :mod:`.wpl` and :mod:`.geojson` turn it into text; :mod:`.registry`
names them; :mod:`.write` puts the files in place all or nothing; :mod:`.export` is the entry
point. How to add a format: README.md beside this file. docs/MODEL.md, "Mission formats".
"""

from .export import export_mission, export_plan
from .items import (
    FIRMWARE,
    ROUND_TRIP_TOLERANCE_M,
    VEHICLE,
    ExportError,
    GeoZone,
    Mission,
    MissionItem,
    UavMission,
    build_mission,
    mission_items,
)
from .registry import FORMATS, Format, register
from .write import check_export_dir, write_files

__all__ = [
    "FIRMWARE",
    "FORMATS",
    "ROUND_TRIP_TOLERANCE_M",
    "VEHICLE",
    "ExportError",
    "Format",
    "GeoZone",
    "Mission",
    "MissionItem",
    "UavMission",
    "build_mission",
    "check_export_dir",
    "export_mission",
    "export_plan",
    "mission_items",
    "register",
    "write_files",
]
