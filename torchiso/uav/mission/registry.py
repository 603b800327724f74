"""The mission formats: name -> writer and the file it writes.

A :class:`Format` whose ``pattern`` holds ``{uav}`` writes one file per UAV
(``write(mission, uav)``); any other pattern, ``fleet.<suffix>``, one file for the fleet
(``write(mission)``). :data:`FORMATS` lists them in the order their files are written and
returned (per UAV in format order, then the fleet's); :func:`register` adds one after checking
that its name and file names cannot clash with those already there. :func:`resolve` checks the
formats asked for before any work, :func:`render` runs their writers on a validated mission.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from . import geojson, qgc_plan, wpl
from .items import ExportError, Mission, UavMission

__all__ = ["FORMATS", "Format", "register", "render", "resolve"]

_PATTERN = re.compile(r"^(\{uav\}|fleet)\.[A-Za-z0-9_.-]+$")


@dataclass(frozen=True)
class Format:
    """A mission file format: its ``name``, the file name ``pattern`` (``"{uav}.plan"`` per UAV,
    ``"fleet.geojson"`` per fleet), the ``write`` function and a one-line ``summary``."""

    name: str
    pattern: str
    write: Callable[[Mission, UavMission], str] | Callable[[Mission], str]
    summary: str

    @property
    def per_uav(self) -> bool:
        return self.pattern.startswith("{uav}")


#: Format name -> format, in writing order.
FORMATS: dict[str, Format] = {}


def register(fmt: Format) -> Format:
    """Add ``fmt`` to :data:`FORMATS`; ``ValueError`` (one line) when its name is taken or its
    pattern is not ``{uav}.<suffix>`` / ``fleet.<suffix>`` or is another format's."""
    if not re.fullmatch(r"[a-z0-9][a-z0-9-]*", fmt.name):
        raise ValueError(f"format name: {fmt.name!r} is not lower-case letters, digits and '-'")
    if fmt.name in FORMATS:
        raise ValueError(f"format name: {fmt.name!r} is already registered")
    if not _PATTERN.match(fmt.pattern):
        raise ValueError(f"format {fmt.name!r}: pattern {fmt.pattern!r} is not '{{uav}}.<suffix>' "
                         "or 'fleet.<suffix>'")
    taken = {f.pattern: f.name for f in FORMATS.values()}
    if fmt.pattern in taken:
        raise ValueError(f"format {fmt.name!r}: pattern {fmt.pattern!r} is already written by "
                         f"{taken[fmt.pattern]!r}")
    FORMATS[fmt.name] = fmt
    return fmt


register(Format("qgc-plan", "{uav}.plan", qgc_plan.write, "QGroundControl plan (PX4, QGC, MAVSDK)"))
register(Format("wpl", "{uav}.waypoints", wpl.write, "QGC WPL 110 (ArduPilot, Mission Planner)"))
register(Format("geojson", "fleet.geojson", geojson.write, "the fleet, its tracks and zones (RFC 7946)"))


def resolve(formats: Sequence[str | Format] | None) -> tuple[Format, ...]:
    """The formats asked for, by name or as :class:`Format` (``None``: all of :data:`FORMATS`);
    :class:`ExportError` names an unknown or repeated one."""
    if formats is None:
        return tuple(FORMATS.values())
    if isinstance(formats, str):
        formats = [formats]
    out: list[Format] = []
    for f in formats:
        fmt = f if isinstance(f, Format) else FORMATS.get(f)
        if fmt is None:
            raise ExportError(f"formats: unknown {f!r} (known: {', '.join(FORMATS)})")
        if any(o.pattern == fmt.pattern for o in out):
            raise ExportError(f"formats: {fmt.name!r} given twice")
        out.append(fmt)
    if not out:
        raise ExportError("formats: empty; give at least one of " + ", ".join(FORMATS))
    return tuple(out)


def render(mission: Mission, formats: Sequence[Format]) -> dict[str, str]:
    """``{file name: text}`` of ``mission`` in ``formats``: per UAV its files in format order,
    then the fleet's files."""
    files: dict[str, str] = {}
    for uav in mission.uavs:
        for fmt in formats:
            if fmt.per_uav:
                files[fmt.pattern.format(uav=uav.name)] = fmt.write(mission, uav)  # type: ignore[call-arg]
    for fmt in formats:
        if not fmt.per_uav:
            files[fmt.pattern] = fmt.write(mission)  # type: ignore[call-arg]
    return files
