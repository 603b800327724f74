"""Re-planning the rest of a mission from the fleet's state, under a wall-time deadline.

Each flying UAV ``u`` continues straight along its ground track for ``LEAD_S`` seconds, climbing
at its present path angle: the lead point ``L_u = p_u + LEAD_S |g_u| (cos chi, sin chi, tan
gamma)`` (kept inside the space and above the ground's clearance). The rest, ``L_u -> E_u`` to
its (possibly moved) target, is a new cooperative plan of the UAVs that remain (the scenario as
known now: its zones and those learned, the wind in the envelopes); its common arrival follows
from the schedule of the whole flown remainder ``[p_u, L_u, P_1 .. P_n, E_u]``. The planner is
warm-started (``policy="warm"``) from what is left of the current plan (its points after the leg
flown, from ``L_u``, resampled to ``n + 2`` points by arc length) and the straight lines; ``"cold"``
starts from a random population. It is stepped generation by generation until the deadline or
the generation cap, keeping each plan that improved; the best of them that passes the dense check
(:func:`~torchiso.uav.feasibility.check_plan`) is flown. With none, each UAV flies on along its
plan if that keeps clear of every known no-fly zone and the ground, else the best plan's detour if
that is clear, else holds in an orbit ahead, else returns along the route it flew: ``status`` and
``actions`` say which, never silently. docs/MODEL.md, "Closed-loop missions".
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor

from ...core.stop import StopFlag
from ..encoding import PlaneEncoding
from ..feasibility import check_plan, densify
from ..planner import Planner
from ..scenario import Scenario, ScenarioError
from ..vehicle.segments import schedule, vehicle_params
from ..zones import ZoneSet
from .state import FleetState
from .world import World

__all__ = ["LEAD_S", "HOLD_LOOPS", "Replan", "fleet_schedule", "lead_points", "pad_paths", "replan",
           "resample"]

#: Seconds each UAV flies on along its track before the new plan's first free leg.
LEAD_S = 10.0
#: Orbits of a holding pattern (its radius: three turn radii at the present speed, at least 150 m).
HOLD_LOOPS = 10
_HOLD_MIN_RADIUS_M = 150.0
#: The spread of the seeds around what is left of the plan, a fraction of each coordinate's range.
SEED_SPREAD = 0.03


@dataclass
class Replan:
    """One re-plan: ``paths (U, P, 3)`` from the aircraft's positions, for ``uavs``, and what each
    does, ``actions``: ``"replanned"``, ``"finish"`` (near its target, on its plan), or a
    fallback's (:func:`_fallback`); ``status`` ``"replanned"``, ``"kept"`` or ``"fallback"``;
    ``generations``, ``wall_s``; ``cost`` the best plan's fleet total and ``history`` the fleet
    total after each generation; ``feasible`` and ``violations`` of the plan chosen (or of the
    best found, for a fallback); ``scenario`` the re-planned scenario (None for a fallback)."""

    uavs: tuple[int, ...]
    paths: Tensor
    actions: list[str]
    status: str
    generations: int = 0
    wall_s: float = 0.0
    cost: float | None = None
    history: list[float] = field(default_factory=list)
    feasible: bool = True
    violations: list[str] = field(default_factory=list)
    scenario: Scenario | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"uavs": [u + 1 for u in self.uavs], "status": self.status,
                "actions": self.actions, "generations": self.generations, "wall_s": self.wall_s,
                "cost": self.cost, "feasible": self.feasible, "violations": self.violations[:5],
                "history": self.history}


def pad_paths(paths: Sequence[Tensor]) -> Tensor:
    """Polylines of different lengths as one ``(U, P, 3)``: each shorter one gains points that
    split its longest legs, so its geometry is unchanged."""
    p_max = max(len(p) for p in paths)
    out = []
    for p in paths:
        p = p.clone()
        while len(p) < p_max:
            k = int(torch.linalg.vector_norm(p[1:] - p[:-1], dim=-1).argmax())
            p = torch.cat([p[:k + 1], (0.5 * (p[k] + p[k + 1]))[None], p[k + 1:]])
        out.append(p)
    return torch.stack(out)


def resample(path: Tensor, points: int) -> Tensor:
    """``points`` points along the polyline ``(P, 3)`` at equal arc length, its ends kept."""
    seg = torch.linalg.vector_norm(path[1:] - path[:-1], dim=-1)
    arc = torch.cat([seg.new_zeros(1), seg.cumsum(0)])
    s = torch.linspace(0.0, float(arc[-1]), points, dtype=path.dtype)
    k = torch.searchsorted(arc, s, right=True).clamp(1, len(path) - 1) - 1
    f = ((s - arc[k]) / seg[k].clamp(min=1e-12)).clamp(0.0, 1.0).unsqueeze(-1)
    return path[k] + f * (path[k + 1] - path[k])


def fleet_schedule(world: World, uavs: Sequence[int], paths: Tensor) -> Any:
    """The :func:`~torchiso.uav.vehicle.segments.schedule` of ``paths`` flown by ``uavs`` (their
    envelopes against the wind known), to their common arrival."""
    envs = [world.envelope(u) for u in uavs]
    return schedule(paths.double(), vehicle_params(envs, world.base.v_min, world.base.v_max))


def lead_points(world: World, state: FleetState, wind_mps: Sequence[float]) -> Tensor:
    """``(U, 3)`` each UAV's lead point (module docstring), inside the space and clear of the
    ground by the scenario's clearance."""
    p = state.position_m.double()
    g = state.ground_velocity(torch.tensor(wind_mps, dtype=torch.float64)).double()
    speed = torch.linalg.vector_norm(g[:, :2], dim=-1).clamp(min=1.0)
    step = LEAD_S * g
    step[:, 2] = LEAD_S * speed * torch.tan(state.gamma_rad.double())
    lead = p + step
    base = world.base
    (x0, y0, _), (x1, y1, z1) = base.space_box
    lo = torch.tensor([x0, y0, 0.0], dtype=torch.float64)
    hi = torch.tensor([x1, y1, z1], dtype=torch.float64)
    lead = torch.maximum(torch.minimum(lead, hi), lo)
    ground = base.terrain.surface("cpu", torch.float64).height(lead[:, 0], lead[:, 1])
    floor = ground + base.clearance_m + 1.0 if base.terrain.ends_above_ground else ground
    lead[:, 2] = torch.minimum(torch.maximum(lead[:, 2], floor), hi[2])
    return lead


def _free_waypoints(base: Scenario, sub: Scenario) -> int:
    """The free waypoints of a re-plan: the first plan's spacing over the longest straight line
    left (at least 2, at most the first plan's), so that the planes of the encoding fall near the
    waypoints of the plan being continued."""
    first = max(math.dist(u.start[:2], u.target[:2]) for u in base.uavs)
    left = max(math.dist(u.start[:2], u.target[:2]) for u in sub.uavs)
    return max(2, min(base.n_waypoints, round(base.n_waypoints * left / first)))


def _remaining(current: Tensor, passed: Tensor, lead: Tensor, targets: Tensor, points: int) -> Tensor:
    """What is left of the current plan ``(U, P, 3)`` after the legs ``passed (U,)``, from the
    lead points to the targets, resampled to ``points`` points ``(U, points, 3)``."""
    rows = []
    for u in range(len(current)):
        rest = current[u, int(passed[u]) + 1:].double()
        rest = torch.cat([lead[u:u + 1], rest[:-1], targets[u:u + 1]])
        rows.append(resample(rest, points))
    return torch.stack(rows)


def _around(sub: Scenario, paths: Tensor, pop: int, seed: int, spread: Tensor) -> Tensor:
    """Seeds ``(K, U, D)``: the encoded ``paths (2, U, P, 3)`` (what is left of the plan, the
    straight lines), then up to half the population more: for a UAV whose plan is worth keeping
    (``spread (U,)`` false) what is left moved by ``SEED_SPREAD`` of the box at random, so that
    the search starts around the plan it continues; for the others, points drawn uniformly in the
    box, as a cold start has them (a plan that runs into a zone just learned, or an orbit)."""
    enc = PlaneEncoding(sub)
    x = enc.encode(paths)  # (2, U, D)
    lo, hi = enc.bounds(dtype=x.dtype)
    k = max(0, pop // 2 - 2)
    gen = torch.Generator().manual_seed(int(seed))
    noise = torch.randn(k, *x.shape[1:], generator=gen, dtype=x.dtype) * (SEED_SPREAD * (hi - lo))
    wide = lo + (hi - lo) * torch.rand(k, *x.shape[1:], generator=gen, dtype=x.dtype)
    near = (x[:1] + noise).clamp(lo, hi)
    return torch.cat([x, torch.where(spread[None, :, None], wide, near)])


def _safe(world: World, path: Tensor) -> bool:
    """The polyline ``(P, 3)`` keeps out of the known no-fly zones and clear of the ground."""
    dense, _ = densify(path.double(), 25.0)
    base = world.base
    surface = base.terrain.surface("cpu", torch.float64)
    clear = dense[:, 2] - surface.height(dense[:, 0], dense[:, 1])
    if bool((clear < (base.clearance_m if base.terrain.ends_above_ground else 0.0)).any()):
        return False
    if not world.no_fly_zones:
        return True
    zones = ZoneSet(world.no_fly_zones, "cpu", torch.float64)
    return not bool(zones.inside(dense, surface).any())


def _fallback(world: World, state: FleetState, rests: Sequence[Tensor], routes: Sequence[Tensor],
              lead: Tensor, wind_mps: Sequence[float],
              best: Tensor | None = None) -> tuple[list[Tensor], list[str]]:
    """Per UAV, the first that keeps clear of every known no-fly zone and the ground: on along
    what is left of its plan (``rests[u]``, "continue"); its path in the best re-plan found
    (``best (U, P, 3)``, "detour": not the fleet's common arrival); a holding orbit ahead of it at
    its altitude ("hold", until the next decision); back along the route flown (``routes[u]
    (Q, 3)``, oldest point first, "return"); a hold where nothing is clear."""
    p = state.position_m.double()
    g = state.ground_velocity(torch.tensor(wind_mps, dtype=torch.float64)).double()
    paths, actions = [], []
    for u in range(len(p)):
        if _safe(world, rests[u]):
            paths.append(rests[u])
            actions.append("continue")
            continue
        if best is not None and _safe(world, best[u]):
            paths.append(best[u])
            actions.append("detour")
            continue
        speed = float(torch.linalg.vector_norm(g[u, :2]).clamp(min=1.0))
        radius = max(_HOLD_MIN_RADIUS_M, 3.0 * speed ** 2 / (9.80665 * math.tan(math.radians(30.0))))
        chi = math.atan2(float(g[u, 1]), float(g[u, 0]))
        # the orbit's centre to the left of the lead point: the aircraft enters it turning left
        cx = float(lead[u, 0]) - radius * math.sin(chi)
        cy = float(lead[u, 1]) + radius * math.cos(chi)
        angles = torch.linspace(0.0, 2 * math.pi * HOLD_LOOPS, 8 * HOLD_LOOPS + 1,
                                dtype=torch.float64) + chi - math.pi / 2
        ring = torch.stack([cx + radius * torch.cos(angles), cy + radius * torch.sin(angles),
                            torch.full_like(angles, float(lead[u, 2]))], -1)
        hold = torch.cat([p[u:u + 1], ring])
        back = torch.cat([p[u:u + 1], lead[u:u + 1], routes[u].double().flip(0)])
        if not _safe(world, hold) and _safe(world, back):
            paths.append(back)
            actions.append("return")
            continue
        paths.append(hold)
        actions.append("hold")
    return paths, actions


def replan(world: World, state: FleetState, current: Tensor, routes: Sequence[Tensor], *,
           wind_mps: Sequence[float] | None = None, budget_s: float = 0.5, iters: int = 1000,
           pop: int = 30, algorithm: str = "gwo", seed: int = 0, policy: str = "warm",
           stop: StopFlag | None = None, off_plan: Sequence[bool] | None = None,
           spread_out: Sequence[bool] | None = None) -> Replan:
    """Re-plan ``state.uavs`` of ``world`` (what the fleet knows now) from ``state``, whose current
    plan is ``current (U, P, 3)``; ``routes`` the points each UAV has flown through (for a
    return); ``wind_mps`` the steady wind flown (default the world's). At most ``iters``
    generations and ``budget_s`` seconds of wall time (module docstring). A UAV within two lead
    distances of its target finishes on its current plan; a UAV ``off_plan`` (holding or
    returning) is warm-started from its straight line instead of what is left of its path, and the
    population of one ``spread_out`` (on a fallback's detour) is seeded across its box."""
    t0 = time.perf_counter()
    wind_mps = world.wind_mps() if wind_mps is None else wind_mps
    lead = lead_points(world, state, wind_mps)
    here = state.position_m.double()
    targets_all = torch.tensor([world.targets[u] for u in state.uavs], dtype=torch.float64)
    reach = torch.linalg.vector_norm(lead[:, :2] - here[:, :2], dim=-1)
    left = torch.linalg.vector_norm(targets_all[:, :2] - here[:, :2], dim=-1)
    rows = [i for i in range(len(state.uavs)) if float(left[i]) > 2.0 * float(reach[i]) + 1.0]
    rests = [torch.cat([here[i:i + 1], current[i, int(state.passed[i]) + 1:].double()])
             for i in range(len(state.uavs))]

    def whole(planned: Sequence[Tensor] | None, done: Sequence[str]) -> tuple[Tensor, list[str]]:
        """The fleet's paths and actions: the re-planned rows, the others finishing their plan."""
        out, acts = list(rests), ["finish"] * len(rests)
        for j, i in enumerate(rows):
            if planned is not None:
                out[i], acts[i] = planned[j], done[j]
        return pad_paths(out), acts

    if not rows:
        return Replan(state.uavs, *whole(None, []), "kept", wall_s=time.perf_counter() - t0)
    part = state.select(rows)
    lead = lead[rows]
    uavs = part.uavs

    def fallback(violations: list[str], generations: int = 0, cost: float | None = None,
                 history: list[float] | None = None, best: Tensor | None = None) -> Replan:
        paths, actions = _fallback(world, part, [rests[i] for i in rows], [routes[i] for i in rows],
                                   lead, wind_mps, best)
        return Replan(state.uavs, *whole(paths, actions), "fallback", generations,
                      time.perf_counter() - t0, cost, history or [], feasible=False,
                      violations=violations)

    try:
        sub = world.scenario(uavs, lead)
        sub = dataclasses.replace(sub, n_waypoints=_free_waypoints(world.base, sub))
    except ScenarioError as err:
        return fallback([f"no plan can start here: {err}"])
    targets = targets_all[rows]
    points = sub.n_points
    seeds = None
    if policy == "warm":
        rest = _remaining(current[rows], part.passed, lead, targets, points)
        straight = torch.stack([resample(torch.stack([lead[j], targets[j]]), points)
                                for j in range(len(uavs))])
        off = torch.tensor([bool(off_plan[i]) if off_plan is not None else False for i in rows])
        rest = torch.where(off[:, None, None], straight, rest)
        wide = [False] * len(rests) if spread_out is None else list(spread_out)
        unsafe = torch.tensor([bool(off[j]) or wide[i] or not _safe(world, rests[i])
                               for j, i in enumerate(rows)])
        seeds = _around(sub, torch.stack([rest, straight]), pop, seed, unsafe)
    planner = Planner(sub, algorithm, pop, iters, seed=seed, dtype=torch.float64, x0=seeds,
                      stop=stop)
    snapshots: list[tuple[float, Tensor]] = []
    best = math.inf
    # the dense checks of the kept plans run after the search: keep a share of the deadline for them
    search_s = 0.8 * budget_s
    while planner.generation < iters and time.perf_counter() - t0 < search_s:
        if stop is not None and stop.requested:
            break
        total = float(planner.step())
        if total < best:
            best = total
            snapshots.append((total, planner.best_paths().detach().clone()))
    chosen, report = None, None
    for total, paths in reversed(snapshots):
        checked = check_plan(sub, paths)
        report = checked if report is None else report  # the best plan's, for a fallback
        if checked["feasible"]:
            chosen = (total, paths)
            break
        if time.perf_counter() - t0 > budget_s:
            break
    history = [float(h) for h in planner.history] if planner.generation else []
    if chosen is None:
        top = None if not snapshots else torch.cat([here[rows][:, None], snapshots[-1][1]], 1)
        return fallback(list(report["violations"]) if report is not None else ["no generation ran"],
                        planner.generation, best if snapshots else None, history, top)
    full = torch.cat([here[rows][:, None], chosen[1]], 1)
    return Replan(state.uavs, *whole(list(full), ["replanned"] * len(rows)), "replanned",
                  planner.generation, time.perf_counter() - t0, chosen[0], history, scenario=sub)
