"""A closed-loop mission: the fleet flies its plan in the batched flight simulation, meets the
events of :mod:`.events` at their times and re-plans when it learns of them (:mod:`.replan`).

:class:`Mission` advances from one instant to the next (an event happening or becoming known):
it flies the plan in force to it (:func:`~torchiso.uav.flight.simulate.simulate` from the
aircraft where the last stretch left them, in the steady wind of the moment), applies what
happens (a UAV lost leaves the flight, the wind turns) and, at a ``known_s``, decides: the fleet
flies on for ``replan_budget_s`` of mission time on the old plan while the planner runs under the
same wall-time deadline, then switches to the new plan from where the aircraft are. ``policy``:
``"warm"`` (from what is left of the plan), ``"cold"`` (a random population, the same deadline) or
``"none"`` (fly the first plan to the end). Every stretch (tracks every ``RECORD_S``), plan and
decision is kept; :meth:`Mission.summary` gives the flown outcome (entries into the zones known,
the survivors' arrival spread, the least separation and clearance). A step is whole or not at all:
:meth:`state_dict` after any step resumes bit for bit, when each re-plan ends at its generation cap
(a wall-time deadline depends on the machine). docs/MODEL.md, "Closed-loop missions".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

from ...core.stop import StopFlag
from ..flight.pointmass import airframes
from ..flight.simulate import Start, simulate
from ..planner import Planner
from ..scenario import Scenario
from ..zones import ZoneSet
from .events import Event, Events
from .replan import Replan, fleet_schedule, replan
from .state import FleetState
from .world import World

__all__ = ["POLICIES", "RECORD_S", "FlownPlan", "Mission"]

#: The re-planning policies.
POLICIES = ("warm", "cold", "none")
#: Period of the recorded tracks, s (separation and zone entries are read from them).
RECORD_S = 0.5
#: After a fallback that leaves a UAV off a cooperative plan, the fleet re-plans again this long
#: after the switch, at most ``MAX_RETRIES`` times in a row.
RETRY_S, MAX_RETRIES = 30.0, 5


@dataclass
class FlownPlan:
    """A plan in force from ``t0_s``: ``paths (U, P, 3)`` of ``uavs`` (from the aircraft's
    positions then), each leg's ground speed ``(U, S)``, the common ``arrival_s`` (mission time);
    ``index`` 0 for the first plan, ``k`` for the decision ``k``; ``status`` what made it."""

    index: int
    t0_s: float
    uavs: tuple[int, ...]
    paths: Tensor
    ground_speed_mps: Tensor
    arrival_s: float
    status: str
    actions: tuple[str, ...]

    def select(self, keep: list[int]) -> FlownPlan:
        idx = torch.as_tensor(keep, dtype=torch.long)
        return dataclasses.replace(self, uavs=tuple(self.uavs[i] for i in keep), paths=self.paths[idx],
                                   ground_speed_mps=self.ground_speed_mps[idx],
                                   actions=tuple(self.actions[i] for i in keep))

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "t0_s": self.t0_s, "uavs": list(self.uavs), "paths": self.paths,
                "ground_speed_mps": self.ground_speed_mps, "arrival_s": self.arrival_s,
                "status": self.status, "actions": list(self.actions)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FlownPlan:
        return cls(int(d["index"]), float(d["t0_s"]), tuple(int(u) for u in d["uavs"]), d["paths"],
                   d["ground_speed_mps"], float(d["arrival_s"]), str(d["status"]),
                   tuple(str(a) for a in d["actions"]))


def _plan_of(world: World, uavs: tuple[int, ...], paths: Tensor, t0_s: float, index: int,
             status: str, actions: tuple[str, ...]) -> FlownPlan:
    plan = fleet_schedule(world, uavs, paths)
    return FlownPlan(index, t0_s, uavs, paths.double(), plan.ground_speed_mps.double(),
                     t0_s + float(plan.arrival_s), status, actions)


class Mission:
    """A mission of ``scenario`` meeting ``events`` (module docstring).

    Args:
        scenario, events: what is flown and what happens.
        policy: ``"warm"``, ``"cold"`` or ``"none"``.
        replan_budget_s: the wall-time deadline of a re-plan, and the mission time the fleet flies
            the old plan while it runs.
        replan_iters: the generation cap of a re-plan.
        pop, algorithm, plan_iters: the planner's sub-population, engine, and the first plan's
            generations (or ``plan_paths (U, P, 3)``, a plan made before).
        seed: the first plan's seed; re-plan ``k`` uses ``seed + k``.
        dt_s: the simulation's step.
    """

    def __init__(self, scenario: Scenario, events: Events, *, policy: str = "warm",
                 replan_budget_s: float = 0.5, replan_iters: int = 1000, pop: int = 30,
                 algorithm: str = "gwo", plan_iters: int = 100, plan_paths: Tensor | None = None,
                 seed: int = 0, dt_s: float = 0.1) -> None:
        if policy not in POLICIES:
            raise ValueError(f"policy: must be one of {', '.join(POLICIES)}, got {policy!r}")
        if not (math.isfinite(replan_budget_s) and replan_budget_s > 0):
            raise ValueError(f"replan_budget_s: must be a number > 0, got {replan_budget_s!r}")
        self.scenario, self.events, self.policy = scenario, events, policy
        self.budget_s, self.replan_iters, self.pop = float(replan_budget_s), replan_iters, pop
        self.algorithm, self.plan_iters, self.seed, self.dt_s = algorithm, plan_iters, seed, dt_s
        self._plan_paths = plan_paths
        self.frame = airframes([u.vehicle for u in scenario.uavs], scenario.v_min, scenario.v_max)
        self.surface = scenario.terrain.surface("cpu", torch.float64)
        self.t_s = 0.0
        self.applied: set[int] = set()
        self.learned: set[int] = set()
        self.lost: dict[int, float] = {}
        self.arrived: dict[int, float] = {}
        self.ended: dict[int, float] = {}
        self.plans: list[FlownPlan] = []  # every plan as made
        self._in_force: FlownPlan | None = None  # the rows of the last still flying
        self.decisions: list[dict[str, Any]] = []
        self.stretches: list[dict[str, Any]] = []
        self.routes: list[list[Tensor]] = [[torch.tensor(u.start, dtype=torch.float64)]
                                           for u in scenario.uavs]
        self.state: FleetState | None = None
        self.retry_s: float | None = None  # the next retry of a fallback, mission time
        self.retries = 0
        self.first_plan: dict[str, Any] | None = None
        #: ``hook(mission, replan, inputs)`` after each re-plan, ``inputs`` what it was given
        #: (``world``, ``state``, ``current``, ``routes``, ``wind_mps``, ``seed``)
        self.on_replan: list[Callable[[Mission, Replan, dict[str, Any]], None]] = []

    # --- what is known and in force -------------------------------------------------------------
    def _event_list(self, indices: set[int]) -> list[Event]:
        return [e for e in self.events if e.index in indices]

    def world(self, learned: set[int] | None = None) -> World:
        """What the fleet knows now (or after learning the events ``learned``)."""
        w = World.of(self.scenario)
        zones, targets, wind = [], list(w.targets), None
        known = self.learned if learned is None else learned
        for e in sorted(self._event_list(known), key=lambda e: (e.known_s, e.index)):
            if e.zone is not None:
                zones.append(e.zone)
            elif e.kind == "move_target":
                targets[e.uav] = e.target_m  # type: ignore[index,call-overload]
            elif e.kind == "wind":
                wind = e.wind
        return World(self.scenario, tuple(zones), tuple(targets), wind)

    def world_of(self, plan: int) -> World:
        """What the fleet knew when it made plan ``plan`` (0: the scenario)."""
        for d in self.decisions:
            if d["index"] == plan:
                return self.world(set(d["known"]))
        return World.of(self.scenario)

    def wind_mps(self) -> tuple[float, float]:
        """The steady wind blowing now (the last wind event that happened, else the envelope's)."""
        winds = sorted((e for e in self._event_list(self.applied) if e.kind == "wind"),
                       key=lambda e: (e.at_s, e.index))
        base = World.of(self.scenario)
        return dataclasses.replace(base, wind=winds[-1].wind).wind_mps() if winds else base.wind_mps()

    @property
    def plan(self) -> FlownPlan:
        """The plan in force: the rows of the last plan made whose UAVs still fly."""
        assert self._in_force is not None
        return self._in_force

    @property
    def done(self) -> bool:
        return self.plans != [] and (self.state is None or not self.state.uavs
                                     or self.t_s >= self.events.end_s)

    # --- the first plan ------------------------------------------------------------------------
    def start(self, stop: StopFlag | None = None) -> None:
        """Plan before take-off (or take ``plan_paths``) and put the fleet on its starts."""
        sc = self.scenario
        if self._plan_paths is None:
            planner = Planner(sc, self.algorithm, self.pop, self.plan_iters, seed=self.seed,
                              dtype=torch.float64, stop=stop)
            result = planner.run()
            paths = result.paths.detach().double()
            self.first_plan = {"generations": planner.generation, "seconds": result.seconds,
                               "cost": float(result.cost.total), "interrupted": result.interrupted}
        else:
            paths = torch.as_tensor(self._plan_paths, dtype=torch.float64)
            self.first_plan = {"generations": 0, "seconds": 0.0, "cost": None, "interrupted": False}
        uavs = tuple(range(sc.n_uavs))
        plan = _plan_of(World.of(sc), uavs, paths, 0.0, 0, "planned", ("planned",) * len(uavs))
        self.plans = [plan]
        self._in_force = plan
        # the first step from the starts, along the first legs (simulate's own start)
        self._stretch(self.dt_s, first=True)
        self._apply()

    # --- flying -------------------------------------------------------------------------------
    def _pending_at(self) -> list[float]:
        return sorted(e.at_s for e in self.events if e.index not in self.applied)

    def _known_zones(self) -> ZoneSet | None:
        zones = self.world().no_fly_zones + tuple(e.zone for e in self._event_list(self.learned)
                                                    if e.kind == "threat")
        return ZoneSet(zones, "cpu", torch.float64) if zones else None

    def _apply(self) -> None:
        """What happens by now: a UAV lost leaves the flight (the wind is read when flown)."""
        for e in self.events:
            if e.index in self.applied or e.at_s > self.t_s + 1e-9:
                continue
            self.applied.add(e.index)
            if e.kind == "lose_uav" and self.state is not None and e.uav in self.state.uavs:
                self.lost[e.uav] = self.t_s  # type: ignore[index]
                self._keep([i for i, u in enumerate(self.state.uavs) if u != e.uav])

    def _keep(self, keep: list[int]) -> None:
        assert self.state is not None
        self.state = self.state.select(keep)
        self._in_force = self.plan.select(keep)

    def fly(self, t_to: float) -> None:
        """Fly the plan in force to mission time ``t_to`` (stopping at each event that happens)."""
        while self.state is not None and self.state.uavs and self.t_s < t_to - 1e-9:
            pending = [t for t in self._pending_at() if t > self.t_s + 1e-9]
            t_stop = min([t_to, *pending])
            self._stretch(t_stop)
            self._apply()

    def _stretch(self, t_stop: float, first: bool = False) -> None:
        st, plan = self.state, self.plan
        flying = plan.uavs if first or st is None else st.uavs
        if flying != plan.uavs:
            raise RuntimeError(f"the plan in force is for UAVs {plan.uavs}, the fleet is {flying}")
        frame = self.frame.select(list(plan.uavs))
        res = simulate(plan.paths, frame, plan.ground_speed_mps, wind_mps=self.wind_mps(),
                       dt_s=self.dt_s, max_time_s=t_stop - self.t_s,
                       planned_arrival_s=plan.arrival_s - self.t_s, surface=self.surface,
                       zones=self._known_zones(), record_every_s=RECORD_S,
                       start=None if first or st is None else st.start, check_every=10)
        t0 = self.t_s
        self.t_s = t0 + res.steps * self.dt_s
        arrived = res.arrived[0]
        self.stretches.append({
            "t0_s": t0, "plan": plan.index, "uavs": list(plan.uavs),
            "times_s": res.times_s + t0, "track_m": res.track_m[:, 0].clone(),
            "arrival_s": res.arrival_s[0] + t0, "min_clearance_m": res.min_clearance_m[0].clone(),
            "zone_depth_m": res.zone_depth_m[0].clone()})
        for i in torch.nonzero(arrived).flatten().tolist():
            # the end of a return or a hold is a landing away from the target
            ends = self.ended if plan.actions[i] in ("return", "hold") else self.arrived
            ends[plan.uavs[i]] = float(res.arrival_s[0, i]) + t0
        self.state = FleetState.of(self.t_s, flying, res.end)
        keep = [i for i in range(len(flying)) if not bool(arrived[i])]
        if len(keep) < len(flying):
            self._keep(keep)

    # --- deciding -----------------------------------------------------------------------------
    def _newly_known(self) -> list[Event]:
        return [e for e in self.events if e.index not in self.learned and e.known_s <= self.t_s + 1e-9]

    def _retry_due(self) -> bool:
        return self.retry_s is not None and self.retry_s <= self.t_s + 1e-9

    def decide(self, stop: StopFlag | None = None) -> None:
        """Learn what is known by now; re-plan (policy permitting) the UAVs still flying, also
        when a fallback's retry is due."""
        news = self._newly_known()
        retry = self._retry_due()
        if not news and not retry:
            return
        self.retry_s = None
        self.learned |= {e.index for e in news}
        k = len(self.decisions) + 1
        entry = {"index": k, "known_s": self.t_s, "events": [e.index for e in news],
                 "known": sorted(self.learned),
                 "labels": [e.label for e in news] or [f"retry {self.retries} after a fallback"],
                 "policy": self.policy}
        if self.policy == "none" or self.state is None or not self.state.uavs:
            self.decisions.append({**entry, "status": "kept", "switch_s": self.t_s})
            return
        # the fleet flies on while the planner runs: the switch comes a deadline later
        self.fly(self.t_s + self.budget_s)
        if self.state is None or not self.state.uavs:
            self.decisions.append({**entry, "status": "kept", "switch_s": self.t_s})
            return
        st, plan = self.state, self.plan
        world = self.world()
        wind = self.wind_mps()
        routes = [self._route(u, i) for i, u in enumerate(st.uavs)]
        out = replan(world, st, plan.paths, routes, wind_mps=wind, budget_s=self.budget_s,
                     iters=self.replan_iters, pop=self.pop, algorithm=self.algorithm,
                     seed=self.seed + k, policy=self.policy, stop=stop,
                     off_plan=[a in ("hold", "return") for a in plan.actions],
                     spread_out=[a in ("hold", "return", "detour") for a in plan.actions])
        if stop is not None and stop.requested:
            raise _Stopped
        for i, u in enumerate(st.uavs):
            self.routes[u] = list(routes[i].unbind(0))
        # flying on along a return or a hold is still one
        actions = tuple(a if not (a in ("continue", "finish") and b in ("return", "hold")) else b
                        for a, b in zip(out.actions, plan.actions, strict=True))
        new = _plan_of(world, st.uavs, out.paths, self.t_s, k, out.status, actions)
        self.plans.append(new)
        self._in_force = new
        self.state = dataclasses.replace(st, start=Start(st.start.state, torch.zeros_like(st.start.leg),
                                                         st.start.integral_mps))
        self.decisions.append({**entry, "switch_s": self.t_s, **out.to_dict(), "actions": list(actions),
                               "arrival_s": new.arrival_s})
        # a UAV left off the cooperative plan is re-planned again soon, a few times in a row
        if out.status == "fallback" and set(actions) - {"continue", "finish"} and self.retries < MAX_RETRIES:
            self.retries += 1
            self.retry_s = self.t_s + RETRY_S
        elif out.status != "fallback":
            self.retries = 0
        for hook in self.on_replan:
            hook(self, out, {"world": world, "state": st, "current": plan.paths, "routes": routes,
                             "wind_mps": wind, "seed": self.seed + k})

    def _route(self, u: int, row: int) -> Tensor:
        """The points UAV ``u`` has flown through: its route so far, the waypoints of the plan in
        force it has passed, and where it is."""
        assert self.state is not None
        passed = int(self.state.passed[row])
        done = self.plan.paths[row, 1:passed + 1]
        here = self.state.position_m[row:row + 1].double()
        return torch.cat([torch.stack(list(self.routes[u])), done, here])

    # --- the loop -----------------------------------------------------------------------------
    def step(self, stop: StopFlag | None = None) -> bool:
        """Fly to the next instant something happens or becomes known and act on it; False when
        the mission is over. A stop request leaves the mission as it was before the step."""
        if not self.plans:
            self.start(stop)
            return not self.done
        if self.done:
            return False
        saved = self.state_dict()
        try:
            if not self._newly_known() and not self._retry_due():
                # (what became known while the last re-plan ran comes first)
                upcoming = [t for e in self.events for t in (e.at_s, e.known_s) if t > self.t_s + 1e-9
                            and (e.index not in self.applied or e.index not in self.learned)]
                if self.retry_s is not None:
                    upcoming.append(self.retry_s)
                self.fly(min([self.events.end_s, *upcoming]))
            self.decide(stop)
        except _Stopped:
            self.load_state_dict(saved)
            return False
        return not self.done

    def run(self, stop: StopFlag | None = None, after_step: Callable[[Mission], None] | None = None) -> bool:
        """Fly the mission to its end; True when a stop request ended it early."""
        while True:
            if stop is not None and stop.requested:
                return True
            going = self.step(stop)
            if stop is not None and stop.requested:
                return True
            if after_step is not None:
                after_step(self)
            if not going:
                return False

    # --- state ----------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything the mission has done, as plain values and tensors (a checkpoint's state)."""
        return {
            "t_s": self.t_s, "applied": sorted(self.applied), "learned": sorted(self.learned),
            "lost": {str(k): v for k, v in self.lost.items()},
            "arrived": {str(k): v for k, v in self.arrived.items()},
            "ended": {str(k): v for k, v in self.ended.items()},
            "plans": [p.to_dict() for p in self.plans], "decisions": list(self.decisions),
            "in_force": None if self._in_force is None else self._in_force.to_dict(),
            "stretches": list(self.stretches), "routes": [[t.clone() for t in r] for r in self.routes],
            "state": None if self.state is None else self.state.to_dict(), "first_plan": self.first_plan,
            "retry_s": self.retry_s, "retries": self.retries}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        self.t_s = float(d["t_s"])
        self.applied, self.learned = set(d["applied"]), set(d["learned"])
        self.lost = {int(k): float(v) for k, v in d["lost"].items()}
        self.arrived = {int(k): float(v) for k, v in d["arrived"].items()}
        self.ended = {int(k): float(v) for k, v in d["ended"].items()}
        self.plans = [FlownPlan.from_dict(p) for p in d["plans"]]
        self._in_force = None if d["in_force"] is None else FlownPlan.from_dict(d["in_force"])
        self.decisions = list(d["decisions"])
        self.stretches = list(d["stretches"])
        self.routes = [list(r) for r in d["routes"]]
        self.state = None if d["state"] is None else FleetState.from_dict(d["state"])
        self.first_plan = d["first_plan"]
        self.retry_s, self.retries = d["retry_s"], int(d["retries"])

    # --- the outcome ----------------------------------------------------------------------------
    def tracks(self) -> dict[int, tuple[Tensor, Tensor]]:
        """Per UAV its flown track: ``(times_s (T,), positions (T, 3))`` up to its arrival or loss."""
        out: dict[int, tuple[list[Tensor], list[Tensor]]] = {}
        for s in self.stretches:
            for i, u in enumerate(s["uavs"]):
                t, p = s["times_s"], s["track_m"][:, i]
                end = float(s["arrival_s"][i])
                if not math.isnan(end):
                    keep = t <= end + 1e-9
                    t, p = t[keep], p[keep]
                ts, ps = out.setdefault(u, ([], []))
                ts.append(t)
                ps.append(p)
        return {u: (torch.cat(ts), torch.cat(ps)) for u, (ts, ps) in out.items()}

    def summary(self) -> dict[str, Any]:
        """The flown outcome (module docstring) and every decision, JSON-ready."""
        tracks = self.tracks()
        zone_entries = []
        for e in self.events:
            if e.zone is None:
                continue
            zs = ZoneSet([e.zone], "cpu", torch.float64)
            for u, (t, p) in tracks.items():
                inside = zs.inside(p, self.surface) & (t >= e.known_s)
                entries = int((inside[1:] & ~inside[:-1]).sum() + inside[:1].sum())
                if entries:
                    zone_entries.append({"event": e.index, "zone": e.zone.name, "kind": e.kind,
                                         "uav": u + 1, "entries": entries,
                                         "seconds_inside": float(inside.sum()) * RECORD_S})
        sep = math.inf
        for s in self.stretches:
            p = s["track_m"]  # (T, U, 3)
            if p.shape[1] < 2:
                continue
            flying = (s["times_s"][:, None] <= torch.nan_to_num(s["arrival_s"], nan=math.inf)[None])
            d = torch.linalg.vector_norm(p[:, :, None] - p[:, None], dim=-1)
            both = flying[:, :, None] & flying[:, None]
            eye = torch.eye(p.shape[1], dtype=torch.bool)
            d = torch.where(both & ~eye, d, math.inf)
            sep = min(sep, float(d.min()))
        clear = self._clearance(tracks)
        survivors = [u for u in range(self.scenario.n_uavs) if u not in self.lost]
        arrivals = [self.arrived.get(u, math.nan) for u in survivors]
        arrived = [a for a in arrivals if not math.isnan(a)]
        return {
            "policy": self.policy, "replan_budget_s": self.budget_s, "time_s": self.t_s,
            "end_s": self.events.end_s, "first_plan": self.first_plan,
            "events": self.events.to_list(), "decisions": [
                {k: v for k, v in d.items() if k != "history"} for d in self.decisions],
            "lost": {str(u + 1): t for u, t in self.lost.items()},
            "landed_away": {str(u + 1): t for u, t in self.ended.items()},
            "arrivals_s": {str(u + 1): self.arrived.get(u) for u in survivors},
            "all_survivors_arrived": len(arrived) == len(survivors),
            "arrival_spread_s": (max(arrived) - min(arrived)) if len(arrived) == len(survivors) and arrived
            else None,
            "zone_entries_after_known": zone_entries,
            "zone_entries_total": sum(z["entries"] for z in zone_entries),
            "no_fly_entries": sum(z["entries"] for z in zone_entries if z["kind"] == "no_fly"),
            "min_separation_m": None if not math.isfinite(sep) else sep,
            "min_clearance_m": clear,
            "replan_wall_s": [d["wall_s"] for d in self.decisions if "wall_s" in d],
        }


    def _clearance(self, tracks: dict[int, tuple[Tensor, Tensor]]) -> float:
        """The least height over the ground of the recorded tracks; on the paper's terrain, whose
        starts sit on the ground, not within 1 km of a start or target (as the dense check)."""
        sc = self.scenario
        ends = torch.tensor([list(u.start[:2]) for u in sc.uavs] + [list(u.target[:2]) for u in sc.uavs]
                            + [list(t[:2]) for t in self.world().targets], dtype=torch.float64)
        radius = 0.0 if sc.terrain.ends_above_ground else 1000.0
        least = math.inf
        for _, p in tracks.values():
            clear = p[:, 2] - self.surface.height(p[:, 0], p[:, 1])
            near = torch.cdist(p[:, :2], ends).min(-1).values < radius
            least = min(least, float(torch.where(near, math.inf, clear).min()))
        return least if math.isfinite(least) else math.nan


class _Stopped(Exception):
    """A stop request during a decision: the step is undone."""
