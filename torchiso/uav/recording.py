"""The UAV planning scene and plan rows in a Rerun recording.

Under ``/world`` (static): the terrain as a height-coloured mesh (the analytic terrain or the
elevation grid, through the problem's surface), the peaks, the declared threat sites and no-fly
zones (outlines at their floor and ceiling), the start and target points; then per generation every
UAV's best path and a faint population sample; ``/cost/uav`` the per-UAV costs with the fleet
total, ``/cost/terms`` the weighted terms of eq. 4 (they add up to the total), ``/params/plan`` the
engine's changing parameters, ``/events`` new fleet bests and generations without a common arrival
time; the run's settings as recording properties. Everything goes through the recorder's display
transform (km, height exaggerated). When the scenario has a geographic origin, ``/map`` holds the
same plan in WGS 84 for Rerun's map view: the starts and targets (``GeoPoints``), the zones and,
per logged generation, the best paths (``GeoLineStrings``).

:func:`plan_rows` is what ``RerunRecorder.attach(planner)`` attaches (through
:meth:`~torchiso.uav.planner.Planner.rerun_rows`). :class:`PlanningScene` holds the scene of one
recorder (``scene(recorder)``) and logs from arrays too (:meth:`PlanningScene.log_scene`,
:meth:`PlanningScene.log_plan_generation`), for plans made elsewhere.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch

from ..monitors.rerun.optimizer import scalar_params
from ..monitors.rerun.read import read_properties, read_rows, read_static
from ..monitors.rerun.recorder import RerunRecorder as _RerunRecorder
from ..monitors.rerun.stream import (
    TOTAL_COLOR,
    Columns,
    check_recording_path,
    color,
    partial_path,
    to_numpy,
)

# Terrain colour map: (normalised height, RGB), linearly interpolated.
TERRAIN_STOPS: tuple[tuple[float, tuple[int, int, int]], ...] = (
    (0.0, (38, 115, 54)), (0.25, (120, 170, 80)), (0.5, (205, 190, 120)),
    (0.75, (150, 105, 70)), (1.0, (245, 245, 245)),
)


def terrain_colors(z: np.ndarray) -> np.ndarray:
    """RGB ``uint8`` colours ``(*z.shape, 3)`` of heights ``z`` by :data:`TERRAIN_STOPS`."""
    lo, hi = float(np.min(z)), float(np.max(z))
    t = (z - lo) / (hi - lo) if hi > lo else np.zeros_like(z)
    stops = np.array([s for s, _ in TERRAIN_STOPS])
    rgb = np.array([c for _, c in TERRAIN_STOPS], dtype=np.float64)
    out = np.stack([np.interp(t, stops, rgb[:, k]) for k in range(3)], axis=-1)
    return np.round(out).astype(np.uint8)


def grid_triangles(nx: int, ny: int) -> np.ndarray:
    """Triangle indices ``(2 (nx-1) (ny-1), 3)`` of an ``nx x ny`` vertex grid in row-major order."""
    i, j = np.meshgrid(np.arange(ny - 1), np.arange(nx - 1), indexing="ij")
    v00 = (i * nx + j).ravel()
    v01, v10, v11 = v00 + 1, v00 + nx, v00 + nx + 1
    return np.concatenate([np.stack([v00, v01, v11], 1), np.stack([v00, v11, v10], 1)]).astype(
        np.uint32)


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


def zone_outline(zone: Any, points: int = 64) -> np.ndarray:
    """The closed horizontal outline ``(k, 2)`` metres of a circle or polygon zone (a polygon's
    outer ring)."""
    if hasattr(zone, "radius_m"):
        a = np.linspace(0.0, 2.0 * math.pi, points + 1)
        return np.column_stack([zone.center_m[0] + zone.radius_m * np.cos(a),
                                zone.center_m[1] + zone.radius_m * np.sin(a)])
    ring = np.asarray(zone.rings_m[0], dtype=np.float64)
    return np.vstack([ring, ring[:1]])


def _grid_normals(v: np.ndarray) -> np.ndarray:
    """Unit vertex normals of a ``(ny, nx, 3)`` height-field grid (central differences)."""
    dy = np.gradient(v, axis=0)
    dx = np.gradient(v, axis=1)
    n = np.cross(dx, dy)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    return (n / np.where(norm > 0, norm, 1.0)).astype(np.float32)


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

    def __init__(self, recorder: _RerunRecorder) -> None:
        self.recorder = recorder
        self.active = False
        self.origin: Any = None  # a GeoOrigin once the map view is logged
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
            vertex_normals=_grid_normals(vertices.reshape(grid, grid, 3)).reshape(-1, 3),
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

    def log_zones(self, zones: Sequence[Any], bottom_m: float, top_m: float) -> None:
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

    def log_geo_scene(self, origin: Any, *, starts: Any, targets: Any, zones: Sequence[Any] = ()) -> None:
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
        """Log one planning generation; returns whether it was logged (see ``every``; ``final``
        forces it). Events are logged in every case.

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

    def _path_styles(self, u: int, s: int) -> None:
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
        self._path_styles(u, 0 if pop is None else pop.shape[1])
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


def scene(recorder: _RerunRecorder) -> PlanningScene:
    """The :class:`PlanningScene` of ``recorder`` (made on first use)."""
    return recorder.extension("planning", PlanningScene)


class HeldRows:
    """The generations of one planner held back on its device (see :func:`plan_rows`): per
    generation the fleet cost (every generation, for the events) and, for the logged ones, the
    decision vectors of the best and of the sample. :meth:`queue` decodes and copies them all at
    once. Holds no reference to the recorder."""

    def __init__(self, planner: Any, run: int, sample: int, every: int) -> None:
        opt = planner.optimizer
        self.planner = planner
        self.problem = planner.problem
        self.run = run
        self.batched = len(opt.batch_shape) > 1
        self.u = planner.problem.n_uavs
        self.sample = sample
        self.every = every
        self.best = math.inf
        self._clear()

    def _clear(self) -> None:
        self.gens: list[int] = []
        self.elapsed: list[float] = []
        self.costs: list[Any] = []
        self.logged: list[bool] = []
        self.xs: list[torch.Tensor] = []
        self.params: list[list[float]] = []

    def pick(self, t: torch.Tensor) -> torch.Tensor:
        return t[self.run] if self.batched else t

    def add(self, p: Any, elapsed: float, params: list[float]) -> None:
        g = p.generation
        log = g == p.iters or g == 1 or g % self.every == 0
        self.gens.append(g)
        self.elapsed.append(elapsed)
        self.costs.append(p.cost)
        self.logged.append(log)
        if log:
            xs = self.pick(p.best_x).unsqueeze(-2)
            if self.sample:
                xs = torch.cat([xs, self.pick(self.planner.population(self.sample))], -2)
            else:
                xs = xs.clone()
            self.xs.append(xs)
            self.params.append(params)

    def queue(self, cols: Columns) -> None:
        if not self.gens:
            return
        gens = np.asarray(self.gens, np.int64)
        elapsed = np.asarray(self.elapsed, np.float64)
        logged = np.asarray(self.logged, bool)
        costs, xs, params = self.costs, self.xs, self.params
        self._clear()
        n, u, k = len(gens), self.u, len(xs)
        stacked = type(costs[0])(*(torch.stack(f) for f in zip(*costs, strict=True)))
        pick = (lambda t: t[:, self.run]) if self.batched else (lambda t: t)
        parts = [pick(stacked.total).reshape(-1), pick(stacked.coop).reshape(-1)]
        nt = 0
        if k:
            mask = torch.from_numpy(logged).to(stacked.total.device)
            terms = self.problem.contributions(stacked)
            nt = len(terms)
            parts += [pick(stacked.single)[mask].reshape(-1),
                      torch.stack([pick(v)[mask] for v in terms.values()], -1).reshape(-1),
                      self.problem.decode_population(torch.stack(xs)).reshape(-1)]
        dtype = parts[0].dtype
        flat = to_numpy(torch.cat([t.to(dtype) for t in parts]))  # one host copy
        totals, coops = flat[:n], flat[n:2 * n]
        ev_gens, ev_secs, ev_text = [], [], []
        for i, (total, coop) in enumerate(zip(totals.tolist(), coops.tolist(), strict=True)):
            g = int(gens[i])
            if total < self.best:
                ev_text.append(f"generation {g}: new fleet best {total:.6g}")
                self.best = total
            if coop >= 1.0:
                ev_text.append(f"generation {g}: time windows do not intersect (coop = 1)")
            ev_gens += [g] * (len(ev_text) - len(ev_gens))
            ev_secs += [float(elapsed[i])] * (len(ev_text) - len(ev_secs))
        if ev_text:
            cols.add("events", "text", ev_gens, ev_secs, ev_text)
        if k:
            o = 2 * n
            single = flat[o:o + k * u].reshape(k, u)
            term_rows = flat[o + k * u:o + k * (u + nt)].reshape(k, nt)
            paths = flat[o + k * (u + nt):].reshape(k, u, 1 + self.sample, -1, 3)
            queue_plan(cols, gens[logged], elapsed[logged], paths[:, :, 0],
                        paths[:, :, 1:] if self.sample else None, single, totals[logged],
                        term_rows, np.array(params, np.float64).reshape(k, -1))
            origin = self.problem.scenario.origin
            if origin is not None:
                best = paths[:, :, 0]
                lat, lon, _ = origin.to_geodetic(best[..., 0], best[..., 1], warn_beyond_m=None)
                cols.add("map/paths", "geo_strips", gens[logged], elapsed[logged],
                         np.stack([lat, lon], -1))


class PlanRows:
    """The rows of one planner (run ``run`` of a batched one): a
    :class:`~torchiso.core.hooks.Monitor` that logs the scene when attached, then after every
    ``every``-th generation the best paths, a population sample, the per-UAV and fleet costs, the
    weighted terms of eq. 4, the engine's changing parameters and events.

    A generation costs the planner only a copy of the decision vectors of the best and of the
    sample (on its device): the paths are decoded, the terms computed and everything copied to the
    host once per send (see :class:`~torchiso.monitors.rerun.stream.Columns`), for all the
    generations held back.
    """

    def __init__(self, recorder: _RerunRecorder, *, run: int = 0) -> None:
        self.recorder = recorder
        self.run = run
        self.rows: HeldRows | None = None
        self.start = time.perf_counter()
        self.params: list[str] | None = None

    def on_attach(self, planner: Any) -> None:
        rec = self.recorder
        rec.check_open()
        problem = planner.problem
        sc = problem.scenario
        surface = problem.surface

        def height(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
            # the ground the cost sees, on the problem's device and dtype
            return surface.height(x.to(problem.device, problem.dtype), y.to(problem.device, problem.dtype))

        peaks = sc.cone_peaks
        (x0, y0, _), (x1, y1, z1) = sc.space_box
        starts = np.array([u.start for u in sc.uavs])
        targets = np.array([u.target for u in sc.uavs])
        sc_scene = scene(rec)
        sc_scene.log_scene(
            height, starts=starts, targets=targets, extent_m=(x0, x1, y0, y1),
            peaks=np.array([[*p.center, p.height] for p in peaks]) if peaks else None)
        if sc.zones:
            bottom = float(surface.lowest_m)
            sc_scene.log_zones(sc.zones, bottom, z1)
        if sc.origin is not None:
            sc_scene.log_geo_scene(sc.origin, starts=starts, targets=targets, zones=sc.zones)
        opt = planner.optimizer
        rec.set_property("plan", {
            "scenario": sc.name or "custom", "algorithm": opt.name,
            "seed": opt.generator.initial_seed(), "pop_size": opt.pop_size, "iters": opt.iters,
            "uavs": sc.n_uavs, "waypoints": sc.n_waypoints, "device": str(opt.device),
            "dtype": str(opt.dtype)})
        rec.set_property("plan.params", dict(opt.params))
        self.rows = HeldRows(planner, self.run, min(rec.population_sample, opt.pop_size), rec.every)
        rec.columns.producers.append(self.rows)
        # a resumed planner has spent time in earlier sessions: ``elapsed`` continues from there
        self.start = time.perf_counter() - getattr(planner, "seconds", 0.0)

    def on_generation(self, planner: Any) -> None:
        rec, rows = self.recorder, self.rows
        if rec.closed or rows is None:
            return
        values = scalar_params(planner.dynamic_params())
        if self.params is None:
            scene(rec)._path_styles(rows.u, rows.sample)
            terms = list(planner.contributions())
            rec.style("cost/terms", terms, [color(i) for i in range(len(terms))])
            self.params = list(values)
            if self.params:
                rec.style("params/plan", self.params, [color(i) for i in range(len(self.params))])
        rows.add(planner, time.perf_counter() - self.start, [values[k] for k in self.params])
        rec.columns.maybe_send(rec.sync)


def plan_rows(recorder: _RerunRecorder, planner: Any, *, run: int = 0) -> PlanRows:
    """The :class:`PlanRows` monitor of ``planner`` for ``recorder`` (attach it to the planner)."""
    return PlanRows(recorder, run=run)


class RerunRecorder(_RerunRecorder):
    """The 0.1 recorder, with the planning methods it had: :meth:`log_scene`,
    :meth:`log_plan_generation` (now :class:`PlanningScene`'s, through :func:`scene`) and
    :meth:`attach_planner` (now ``attach(planner)``). Kept for one release."""

    def log_scene(self, *args: Any, **kwargs: Any) -> None:
        scene(self).log_scene(*args, **kwargs)

    def log_plan_generation(self, *args: Any, **kwargs: Any) -> bool:
        return scene(self).log_plan_generation(*args, **kwargs)

    def attach_planner(self, planner: Any, *, run: int = 0) -> Any:
        return self.attach(planner, run=run)


PlanRecorder = RerunRecorder

__all__ = ["HeldRows", "PlanRecorder", "PlanRows", "PlanningScene", "RerunRecorder", "check_recording_path",
           "grid_triangles", "partial_path", "plan_rows", "queue_plan", "read_properties",
           "read_rows", "read_static", "scene", "terrain_colors", "zone_outline"]
