"""The planning scene of one recorder (:class:`PlanningScene`, a recorder extension: ``scene(rec)``).

Under ``/world`` (static): the terrain as a height-coloured mesh (:mod:`.mesh`) from a height
function, the peaks, the declared zones (outlines at their floor and ceiling), the starts and
targets; with a geographic origin, the same under ``/map`` in WGS 84 for Rerun's map view. Per
generation, from arrays in metres (:meth:`PlanningScene.log_plan_generation`, for plans made
anywhere): each UAV's best path and a population sample, ``/cost/uav`` the per-UAV costs and the
fleet total, ``/cost/terms``, ``/params/plan`` and ``/events``. Everything goes through the
recorder's display transform (km, height exaggerated). :func:`queue_plan` is the one step that
queues a block of generations as columns, here and in the planner's rows (:mod:`.rows`). The
scene contributes the "Planning" tab to the recorder's layout.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch

from ...monitors.rerun.recorder import RerunRecorder
from ...monitors.rerun.stream import TOTAL_COLOR, Columns, color, to_numpy
from ..geo import GeoOrigin
from ..zones import Zone
from .mesh import grid_normals, grid_triangles, terrain_colors, zone_outline


def _call_height(fn: Callable[[Any, Any], Any], x: torch.Tensor, y: torch.Tensor) -> np.ndarray:
    """``fn(x, y)`` on float64 tensors, or on arrays if it rejects tensors, as an array."""
    try:
        z = fn(x, y)
    except TypeError:
        z = fn(x.numpy(), y.numpy())
    z = to_numpy(z)
    if z.shape != tuple(x.shape):
        raise ValueError(f"terrain_height_fn returned shape {z.shape} for inputs of shape {tuple(x.shape)}")
    return z


def queue_plan(cols: Columns, gens: np.ndarray, elapsed: np.ndarray, paths: np.ndarray,
               pop: np.ndarray | None, costs: np.ndarray, totals: np.ndarray, terms: np.ndarray,
               params: np.ndarray) -> None:
    """Queue the rows of ``n`` planning generations: paths ``(n, U, n+2, 3)`` and
    ``pop (n, U, S, n+2, 3)`` in metres, ``costs (n, U)``, ``totals (n,)``, the term and
    parameter values ``(n, k)`` in the order of their styles (``k`` may be 0)."""
    n, u = paths.shape[:2]
    cols.add("world/paths/best", "strips", gens, elapsed, (paths * cols.scale).astype(np.float32))
    if pop is not None and pop.shape[2]:
        cols.add("world/paths/population", "strips", gens, elapsed,
                 (pop.reshape(n, u * pop.shape[2], -1, 3) * cols.scale).astype(np.float32))
    cols.add("cost/uav", "scalars", gens, elapsed,
             np.concatenate([costs, totals.reshape(n, 1)], axis=1))
    if terms.size:
        cols.add("cost/terms", "scalars", gens, elapsed, terms)
    if params.size:
        cols.add("params/plan", "scalars", gens, elapsed, params)


class PlanningScene:
    """The planning scene of one recorder (its terrain, fleet and path styles) and the methods
    that log it; get it with :func:`scene`. Contributes the "Planning" tab to the layout."""

    def __init__(self, recorder: RerunRecorder) -> None:
        self.recorder = recorder
        self.active = False
        self.origin: GeoOrigin | None = None  # once the map view is logged
        self.uav_names: list[str] | None = None
        self.path_shapes: dict[str, tuple[int, ...]] = {}

    def log_scene(
        self,
        terrain_height_fn: Callable[[Any, Any], Any],
        *,
        starts: Any,
        targets: Any,
        extent_m: tuple[float, float, float, float] = (0.0, 100_000.0, 0.0, 100_000.0),
        peaks: Any | None = None,
        uav_names: Sequence[str] | None = None,
        grid: int = 120,
    ) -> None:
        """Log the static planning scene under ``/world``.

        Args:
            terrain_height_fn: ``height(x_m, y_m) -> z_m`` on tensors (or arrays) of equal shape.
            starts, targets: ``(U, 3)`` start and target points in metres.
            extent_m: ``(x_min, x_max, y_min, y_max)`` of the terrain mesh, metres.
            peaks: ``(K, >=3)`` rows ``(x_m, y_m, height_m, ...)`` (extra columns ignored).
            uav_names: ``U`` labels (default ``UAV 1``...).
            grid: vertices per side of the terrain mesh.
        """
        rec = self.recorder
        rec.check_open()
        rr = rec.rr
        starts_m, targets_m = to_numpy(starts), to_numpy(targets)
        if starts_m.ndim != 2 or starts_m.shape[1] != 3 or starts_m.shape != targets_m.shape:
            raise ValueError(
                f"starts and targets must both have shape (U, 3), got {starts_m.shape} and {targets_m.shape}")
        u = starts_m.shape[0]
        names = list(uav_names) if uav_names is not None else [f"UAV {i + 1}" for i in range(u)]
        if len(names) != u:
            raise ValueError(f"uav_names has {len(names)} names for {u} UAVs")
        if isinstance(grid, bool) or not isinstance(grid, int) or grid < 2:
            raise ValueError(f"grid must be an integer >= 2, got {grid!r}")
        self.uav_names = names
        self.active = True

        x0, x1, y0, y1 = (float(v) for v in extent_m)
        xs = torch.linspace(x0, x1, grid, dtype=torch.float64)
        ys = torch.linspace(y0, y1, grid, dtype=torch.float64)
        gy, gx = torch.meshgrid(ys, xs, indexing="ij")
        z = _call_height(terrain_height_fn, gx, gy)
        vertices = rec.to_display(np.stack([gx.numpy(), gy.numpy(), z], axis=-1)).reshape(-1, 3)
        rec.stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.stream.log("world/terrain", rr.Mesh3D(
            vertex_positions=vertices,
            triangle_indices=grid_triangles(grid, grid),
            vertex_normals=grid_normals(vertices.reshape(grid, grid, 3)).reshape(-1, 3),
            vertex_colors=terrain_colors(z).reshape(-1, 3),
        ), static=True)
        if peaks is not None:
            pk = to_numpy(peaks)
            if pk.ndim != 2 or pk.shape[1] < 3:
                raise ValueError(f"peaks must have shape (K, >=3) rows (x_m, y_m, height_m), got {pk.shape}")
            rec.stream.log("world/peaks", rr.Points3D(
                rec.to_display(pk[:, :3]), radii=rr.Radius.ui_points(4.0), colors=[(90, 60, 40)],
                labels=[f"peak {k + 1}: {h:.0f} m" for k, h in enumerate(pk[:, 2])]), static=True)
        colors = [color(i) for i in range(u)]
        rec.stream.log("world/starts", rr.Points3D(
            rec.to_display(starts_m), radii=rr.Radius.ui_points(6.0), colors=colors,
            labels=[f"{n} start" for n in names]), static=True)
        rec.stream.log("world/targets", rr.Points3D(
            rec.to_display(targets_m), radii=rr.Radius.ui_points(6.0), colors=colors,
            labels=[f"{n} target" for n in names]), static=True)
        rec.style("cost/uav", [*names, "fleet total"], [*colors, (*TOTAL_COLOR, 255)],
                  widths=[1.5] * u + [3.0])

    def log_scenario(self, sc: Any, height: Callable[[Any, Any], Any], lowest_m: float) -> None:
        """Log a scenario's static scene: its ground through ``height`` (:meth:`log_scene`), its
        zones drawn from ``lowest_m`` (:meth:`log_zones`) and, with a geographic origin, the map
        view (:meth:`log_geo_scene`)."""
        peaks = sc.cone_peaks
        (x0, y0, _), (x1, y1, z1) = sc.space_box
        starts = np.array([u.start for u in sc.uavs])
        targets = np.array([u.target for u in sc.uavs])
        self.log_scene(
            height, starts=starts, targets=targets, extent_m=(x0, x1, y0, y1),
            peaks=np.array([[*p.center, p.height] for p in peaks]) if peaks else None)
        if sc.zones:
            self.log_zones(sc.zones, lowest_m, z1)
        if sc.origin is not None:
            self.log_geo_scene(sc.origin, starts=starts, targets=targets, zones=sc.zones)

    def log_zones(self, zones: Sequence[Zone], bottom_m: float, top_m: float) -> None:
        """Log declared zones (:mod:`torchiso.uav.zones`) under ``/world/zones``: each outline at
        its floor and its ceiling (``bottom_m`` / ``top_m`` where it has none; AGL limits are
        drawn from ``bottom_m``, the lowest ground), no-fly zones red, threat sites orange."""
        rec = self.recorder
        rr = rec.rr
        for kind, rgb in (("no_fly", (220, 40, 40)), ("threat", (240, 150, 30))):
            strips = []
            for z in (z for z in zones if z.kind == kind):
                ring = zone_outline(z)
                ref = bottom_m if z.altitude_ref == "agl" else 0.0
                lo = bottom_m if z.floor_m is None else ref + z.floor_m
                hi = top_m if z.ceiling_m is None else ref + z.ceiling_m
                for h in (lo, hi):
                    strips.append(rec.to_display(np.column_stack([ring, np.full(len(ring), h)])))
            if strips:
                rec.stream.log(f"world/zones/{kind}", rr.LineStrips3D(
                    strips, radii=rr.Radius.ui_points(1.5), colors=[rgb]), static=True)

    def log_geo_scene(self, origin: GeoOrigin, *, starts: Any, targets: Any,
                      zones: Sequence[Zone] = ()) -> None:
        """Log the static part of the map view under ``/map``: starts, targets and zone outlines
        in latitude/longitude of ``origin`` (a :class:`~torchiso.uav.geo.GeoOrigin`)."""
        rec = self.recorder
        rr = rec.rr
        self.origin = origin
        names = self.uav_names or []
        colors = [color(i) for i in range(len(names))]
        for entity, pts in (("map/starts", starts), ("map/targets", targets)):
            p = to_numpy(pts)
            lat, lon, _ = origin.to_geodetic(p[:, 0], p[:, 1], warn_beyond_m=None)
            rec.stream.log(entity, rr.GeoPoints(lat_lon=np.column_stack([lat, lon]),
                                                radii=rr.Radius.ui_points(6.0), colors=colors), static=True)
        for kind, rgb in (("no_fly", (220, 40, 40)), ("threat", (240, 150, 30))):
            strips = []
            for z in (z for z in zones if z.kind == kind):
                ring = zone_outline(z)
                lat, lon, _ = origin.to_geodetic(ring[:, 0], ring[:, 1], warn_beyond_m=None)
                strips.append(np.column_stack([lat, lon]))
            if strips:
                rec.stream.log(f"map/zones/{kind}", rr.GeoLineStrings(
                    lat_lon=strips, radii=rr.Radius.ui_points(2.0), colors=[rgb]), static=True)
        rec.stream.log("map/paths", rr.GeoLineStrings.from_fields(
            radii=rr.Radius.ui_points(2.5), colors=np.array(colors, np.uint8)), static=True)

    def log_plan_generation(
        self,
        generation: int,
        elapsed_s: float,
        best_paths: Any,
        population_paths: Any | None,
        uav_costs: Any,
        total: float,
        breakdown: Mapping[str, float] | None = None,
        params: Mapping[str, float] | None = None,
        events: Sequence[str] = (),
        *,
        final: bool = False,
    ) -> bool:
        """Log one planning generation; returns whether it was logged (the recorder's
        ``should_log``; ``final`` marks the last generation). Events are logged in every case.

        Args:
            best_paths: ``(U, n+2, 3)`` each UAV's best path, metres.
            population_paths: ``(U, S, n+2, 3)`` a population sample (the first
                ``population_sample`` per UAV are drawn) or ``None``.
            uav_costs: ``(U,)`` best cost per UAV; ``total`` the fleet's cost.
            breakdown: cost terms ``name -> value`` (same names every generation).
            params: changing parameters ``name -> value`` (e.g. ``a``, ``levy_scale``).
            events: lines for the text log.

        The rows are held back and sent as columns (one ``send_columns`` per entity) once a
        second, by :meth:`flush` and on close; with ``sync=True`` after every generation.
        """
        rec = self.recorder
        rec.check_open()
        if not rec.should_log(int(generation), final):
            self._log_events(generation, elapsed_s, events)
            return False
        paths = to_numpy(best_paths)
        costs = to_numpy(uav_costs).reshape(-1)
        if paths.ndim != 3 or paths.shape[-1] != 3:
            raise ValueError(f"best_paths must have shape (U, n+2, 3), got {paths.shape}")
        u = paths.shape[0]
        if costs.shape != (u,):
            raise ValueError(f"uav_costs must have shape ({u},), got {costs.shape}")
        if self.uav_names is not None and len(self.uav_names) != u:
            raise ValueError(f"the scene has {len(self.uav_names)} UAVs, best_paths {u}")
        pop = None
        if population_paths is not None and rec.population_sample > 0:
            pop = to_numpy(population_paths)
            if pop.ndim != 4 or pop.shape[0] != u or pop.shape[-1] != 3:
                raise ValueError(f"population_paths must have shape ({u}, S, n+2, 3), got {pop.shape}")
            pop = pop[:, : rec.population_sample]
        self._log_plan(int(generation), float(elapsed_s), paths, pop, costs, float(total),
                       {k: float(v) for k, v in (breakdown or {}).items()},
                       {k: float(v) for k, v in (params or {}).items()}, events)
        return True

    def _log_events(self, generation: int, elapsed_s: float, events: Sequence[str]) -> None:
        rec = self.recorder
        if events:
            rec.columns.add("events", "text", [int(generation)] * len(events),
                            [float(elapsed_s)] * len(events), [str(t) for t in events])
            rec.columns.maybe_send(rec.sync)

    def path_styles(self, u: int, s: int) -> None:
        """Static colours, widths and labels of the best paths and the population sample (sent
        once; the rows then carry only the strips)."""
        rec = self.recorder
        rr = rec.rr
        names = self.uav_names or [f"UAV {i + 1}" for i in range(u)]
        if self.uav_names is None:
            rec.style("cost/uav", [*names, "fleet total"],
                      [*[color(i) for i in range(u)], (*TOTAL_COLOR, 255)])
        if self.path_shapes.get("best") != (u,):
            self.path_shapes["best"] = (u,)
            rec.stream.log("world/paths/best", rr.LineStrips3D.from_fields(
                radii=rr.Radius.ui_points(2.5), colors=np.array([color(i) for i in range(u)], np.uint8),
                labels=names), static=True)
        if s and self.path_shapes.get("population") != (u, s):
            self.path_shapes["population"] = (u, s)
            rec.stream.log("world/paths/population", rr.LineStrips3D.from_fields(
                radii=rr.Radius.ui_points(0.75),
                colors=np.array([color(i, 50) for i in range(u) for _ in range(s)], np.uint8)),
                static=True)

    def _log_plan(self, g: int, elapsed: float, paths: np.ndarray, pop: np.ndarray | None,
                  costs: np.ndarray, total: float, breakdown: Mapping[str, float],
                  params: Mapping[str, float], events: Sequence[str]) -> None:
        """Queue one generation's rows (arrays on the host, metres)."""
        rec = self.recorder
        u = paths.shape[0]
        self.path_styles(u, 0 if pop is None else pop.shape[1])
        for entity, values in (("cost/terms", breakdown), ("params/plan", params)):
            if values:
                rec.style(entity, list(values), [color(i) for i in range(len(values))])
        if events:
            rec.columns.add("events", "text", [g] * len(events), [elapsed] * len(events),
                            [str(t) for t in events])
        queue_plan(rec.columns, np.array([g]), np.array([elapsed]), paths[None],
                   None if pop is None else pop[None], costs[None], np.array([total]),
                   np.array([list(breakdown.values())]), np.array([list(params.values())]))
        rec.columns.maybe_send(rec.sync)

    def layout(self) -> Any:
        """The "Planning" tab: the 3-D scene, the cost and term series, events and parameters."""
        if not self.active:
            return None
        import rerun.blueprint as rrb

        space = rrb.Spatial3DView(origin="/world", name="Flight space (km, height exaggerated)")
        if self.origin is not None:
            space = rrb.Tabs(space, rrb.MapView(origin="/map", name="Map (WGS 84)"))
        return rrb.Horizontal(
            space,
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/cost/uav", name="Path cost per UAV"),
                rrb.TimeSeriesView(origin="/cost/terms", name="Cost terms"),
                rrb.Tabs(rrb.TextLogView(origin="/events", name="Events"),
                         rrb.TimeSeriesView(origin="/params", name="Parameters")),
                row_shares=[2, 2, 1.5]),
            column_shares=[3, 2], name="Planning")


def scene(recorder: RerunRecorder) -> PlanningScene:
    """The :class:`PlanningScene` of ``recorder`` (made on first use)."""
    return recorder.extension("planning", PlanningScene)
