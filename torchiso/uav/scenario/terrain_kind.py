"""Every place where the scenario depends on which kind of ground it holds: the paper's analytic
terrain (eqs. 1-3, :class:`~torchiso.uav.terrain.Terrain`) or elevation data
(:class:`~torchiso.uav.raster.RasterTerrain`).

This is the only module of the scenario that asks the terrain's kind. Each function is one
decision, and its ``# ground protocol:`` line names the member of
:class:`~torchiso.uav.ground.protocol.Ground` that replaces it once both grounds implement the
protocol; the record and the file reader call these functions, never ``isinstance``.
"""

from __future__ import annotations

from typing import Any

from ..raster import RasterError, RasterTerrain
from ..terrain import PAPER_COEFFICIENTS, Peak, Terrain
from .checks import ScenarioError, fail, number, vector

# ground protocol: Ground
GroundData = Terrain | RasterTerrain


def check_ground(terrain: Any, low: tuple[float, ...], high: tuple[float, ...], clearance_m: float,
                 space_min: Any, space: Any) -> None:
    """Refuse a ground that cannot serve the planning space ``[low, high]`` (metres): elevation
    data that does not cover it or reaches within ``clearance_m`` of its ceiling, or an analytic
    terrain with a coefficient that is not a number or a peak that is not positive."""
    # ground protocol: terrain.validate(low, high), after isinstance(terrain, Ground) for the
    # type message; the ceiling test needs clearance_m (an argument, or the highest ground)
    if isinstance(terrain, RasterTerrain):
        grid = terrain.grid
        if not grid.covers(low[0], low[1], high[0], high[1]):
            w, s, e, n = grid.bounds_m
            raise fail(
                "space",
                f"the planning space x [{low[0]:.1f}, {high[0]:.1f}] y [{low[1]:.1f}, {high[1]:.1f}] m "
                f"is not covered by the elevation data (x [{w:.1f}, {e:.1f}] y [{s:.1f}, {n:.1f}] m)",
                [list(space_min), list(space)],
            )
        top = float(grid.heights.max())
        if high[2] <= top + clearance_m:
            raise fail("space[2]", f"the ceiling must lie above the highest ground ({top:.1f} m) "
                       "plus clearance_m", high[2])
    elif not isinstance(terrain, Terrain):
        raise fail("terrain", "must be a Terrain or a RasterTerrain", terrain)
    else:
        for c in PAPER_COEFFICIENTS:
            number(f"terrain.{c}", getattr(terrain, c))
        for k, p in enumerate(terrain.peaks):
            if number(f"terrain.peaks[{k}].height", p.height) <= 0:
                raise fail(f"terrain.peaks[{k}].height", "must be > 0", p.height)
            vector(f"terrain.peaks[{k}].center", p.center, 2)
            for j, s in enumerate(vector(f"terrain.peaks[{k}].slope_km", p.slope_km, 2)):
                if s <= 0:
                    raise fail(f"terrain.peaks[{k}].slope_km[{j}]", "must be > 0", s)


def is_elevation_data(terrain: GroundData) -> bool:
    """The ground covers a bounded area (elevation data) rather than the whole plane."""
    # ground protocol: terrain.area_m is not None
    return isinstance(terrain, RasterTerrain)


def end_ground_m(terrain: GroundData, x_m: float, y_m: float) -> float | None:
    """The ground under a start or target that must clear it (elevation data), metres; None where
    starts and targets may lie below the ground (the analytic terrain's take-off at ``z = 0``)."""
    # ground protocol: float(terrain.height(x, y)) if terrain.area_m is not None else None
    if isinstance(terrain, RasterTerrain):
        return float(terrain.grid.height(x_m, y_m))
    return None


def highest_ground_m(terrain: RasterTerrain) -> float:
    """The highest ground of elevation data, metres."""
    # ground protocol: (no member yet) the highest ground over terrain.area_m
    return float(terrain.grid.heights.max())


def cone_peaks(terrain: GroundData) -> tuple[Peak, ...]:
    """The peaks the threat cones of eqs. (9)-(10) stand on: none over elevation data."""
    # ground protocol: terrain.cone_peaks
    return () if isinstance(terrain, RasterTerrain) else terrain.peaks


def terrain_table(terrain: GroundData) -> dict[str, Any]:
    """The scenario file's ``[terrain]`` table."""
    # ground protocol: terrain.to_dict()
    if isinstance(terrain, RasterTerrain):
        try:
            return terrain.to_dict()
        except RasterError as err:
            raise ScenarioError(str(err)) from None
    return {
        **{c: getattr(terrain, c) for c in PAPER_COEFFICIENTS},
        "peaks": [
            {"height": p.height, "center": list(p.center), "slope_km": list(p.slope_km)}
            for p in terrain.peaks
        ],
    }
