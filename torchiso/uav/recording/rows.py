"""The rows of a co-evolution planner in a recording (:class:`PlanRows`, a monitor of the planner).

Attached, it logs the planner's scene (:mod:`.scene`: the ground through the problem's surface,
zones, starts and targets, the map view of a geographic scenario) and the run's settings as
recording properties; then, at the generations the recorder's rule logs
(:meth:`~torchiso.monitors.rerun.recorder.RerunRecorder.should_log`), every UAV's best path, a
population sample, the per-UAV and fleet costs, the weighted terms of eq. 4 (they add up to the
total) and the engine's changing parameters; the events (new fleet bests, generations without a
common arrival time) of every generation. A generation costs the planner one copy of decision
vectors on its device (:class:`HeldRows`); see docs/MODEL.md, "Recording a plan".

``recorder.attach(planner, rows=PlanRows)`` names these rows; they are registered for
:class:`~torchiso.uav.planner.Planner` (:mod:`torchiso.monitors.rerun.rows`), so
``recorder.attach(planner)`` uses them too.
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch

from ...monitors.rerun.optimizer import scalar_params
from ...monitors.rerun.recorder import RerunRecorder
from ...monitors.rerun.rows import register_rows
from ...monitors.rerun.stream import Columns, color, to_numpy
from ..cost import CostBreakdown
from ..planner import Planner
from .scene import queue_plan, scene


class HeldRows:
    """The generations of one planner held back on its device: per generation the fleet cost
    (every generation, for the events) and, for the logged ones, the decision vectors of the best
    and of the sample. :meth:`queue` decodes and copies them all at once. Holds no reference to
    the recorder (the recorder's stream holds this object until it closes)."""

    def __init__(self, planner: Planner, run: int, sample: int) -> None:
        self.planner = planner
        self.problem = planner.problem
        self.run = run
        self.batched = len(planner.optimizer.batch_shape) > 1
        self.u = planner.problem.n_uavs
        self.sample = sample
        self.best = math.inf
        self._clear()

    def _clear(self) -> None:
        self.gens: list[int] = []
        self.elapsed: list[float] = []
        self.costs: list[CostBreakdown] = []
        self.logged: list[bool] = []
        self.xs: list[torch.Tensor] = []
        self.params: list[list[float]] = []

    def pick(self, t: torch.Tensor) -> torch.Tensor:
        return t[self.run] if self.batched else t

    def add(self, planner: Planner, elapsed: float, params: list[float], logged: bool) -> None:
        """Hold the planner's current generation; ``logged``: whether its paths, terms and
        parameters are logged (the events always are)."""
        self.gens.append(planner.generation)
        self.elapsed.append(elapsed)
        self.costs.append(planner.cost)
        self.logged.append(logged)
        if logged:
            xs = self.pick(planner.best_x).unsqueeze(-2)
            if self.sample:
                xs = torch.cat([xs, self.pick(planner.population(self.sample))], -2)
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
    """The rows of ``planner`` (run ``run`` of a batched one) for ``recorder``: a
    :class:`~torchiso.core.hooks.Monitor` of that planner, and the row maker
    ``recorder.attach(planner, rows=PlanRows, run=...)`` names (see the module docstring)."""

    def __init__(self, recorder: RerunRecorder, planner: Planner, /, *, run: int = 0) -> None:
        batch = tuple(planner.optimizer.batch_shape)
        runs = batch[0] if len(batch) > 1 else 1
        if isinstance(run, bool) or not isinstance(run, int) or not 0 <= run < runs:
            raise ValueError(f"run must be an index of the planner's {runs} run(s), 0 to {runs - 1}, "
                             f"got {run!r}")
        self.recorder = recorder
        self.planner = planner
        self.run = run
        self.rows: HeldRows | None = None
        self.start = time.perf_counter()
        self.params: list[str] | None = None

    def on_attach(self, planner: Planner) -> None:
        if planner is not self.planner:
            raise ValueError("these rows were made for another planner: attach them to the one "
                             "given to PlanRows")
        rec = self.recorder
        rec.check_open()
        problem = planner.problem
        sc = problem.scenario
        surface = problem.surface

        def height(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
            # the ground the cost sees, on the problem's device and dtype
            return surface.height(x.to(problem.device, problem.dtype), y.to(problem.device, problem.dtype))

        scene(rec).log_scenario(sc, height, float(surface.lowest_m))
        opt = planner.optimizer
        rec.set_property("plan", {
            "scenario": sc.name or "custom", "algorithm": opt.name,
            "seed": opt.generator.initial_seed(), "pop_size": opt.pop_size, "iters": opt.iters,
            "uavs": sc.n_uavs, "waypoints": sc.n_waypoints, "device": str(opt.device),
            "dtype": str(opt.dtype)})
        rec.set_property("plan.params", dict(opt.params))
        self.rows = HeldRows(planner, self.run, min(rec.population_sample, opt.pop_size))
        rec.columns.producers.append(self.rows)
        # a resumed planner has spent time in earlier sessions: ``elapsed`` continues from there
        self.start = time.perf_counter() - planner.seconds

    def on_generation(self, planner: Planner) -> None:
        rec, rows = self.recorder, self.rows
        if rec.closed or rows is None:
            return
        values = scalar_params(planner.dynamic_params())
        if self.params is None:
            scene(rec).path_styles(rows.u, rows.sample)
            terms = list(planner.problem.params.terms.contribution_labels)
            rec.style("cost/terms", terms, [color(i) for i in range(len(terms))])
            self.params = list(values)
            if self.params:
                rec.style("params/plan", self.params, [color(i) for i in range(len(self.params))])
        g = planner.generation
        rows.add(planner, time.perf_counter() - self.start, [values[k] for k in self.params],
                 rec.should_log(g, g == planner.iters))
        rec.columns.maybe_send(rec.sync)


def plan_rows(recorder: RerunRecorder, planner: Planner, *, run: int = 0) -> PlanRows:
    """The :class:`PlanRows` of ``planner`` for ``recorder`` (attach them to the planner)."""
    return PlanRows(recorder, planner, run=run)


register_rows(Planner, PlanRows)
