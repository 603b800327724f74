"""The planning problem: a :class:`~torchiso.uav.scenario.Scenario` evaluated on one device and dtype.

:class:`PlanningProblem` is built from a scenario (data) and holds everything that evaluates it:
the terrain surface (eqs. 1-3, or a :class:`~torchiso.uav.ground.RasterSurface` over elevation
data), the cost parameters of eq. (4) (the normalisation ``k_i``, the weights, the threat cones of
eqs. 8-10, the speed range of eqs. 11-12), the decision-vector encoding (§1.1), and the functions
the planner, the recorder and a user call: :meth:`evaluate` (the fleet cost of eq. 4 of paths
``(*batch, U, n+2, 3)``), :meth:`objective` (the fleet total of decision vectors
``(*batch, U, D)``), :meth:`single_costs` (each individual's single-path cost, eq. 4 without the
coupling term), :meth:`fitness` (the co-evolution fitness of §2.3, Fig. 5, of one evaluation
round, as a :class:`~torchiso.problems.cooperative.CooperativeProblem` whose parts are the UAVs;
:meth:`fleet_fitness` is its per-candidate part) and :meth:`contributions` (the weighted terms of
eq. 4, which add up to the total).

Tensors given to it must be on its device and dtype (a one-line error says otherwise). The cost
and its API: docs/MODEL.md, "Cost, eqs. (4)-(12)".
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import torch
from torch import Tensor

from ..core.compile import CompileStats, maybe_compile
from ..core.devices import resolve_device
from . import fused as fused_route
from .cost import (
    COST_TERMS,
    CostBreakdown,
    CostParams,
    FleetOthers,
    PathTerms,
    Surface,
    contributions,
    evaluate,
    fleet_breakdown,
    fleet_others,
    fleet_totals,
    normalisation,
    path_terms,
)
from .encoding import FreeEncoding, PlaneEncoding
from .ground import wants_grad
from .scenario import Scenario
from .vehicle import vehicle_params
from .zones import CircleZone, Zone, ZoneSet

Encoding = PlaneEncoding | FreeEncoding

#: The path terms of eq. (4), by name, in the order of ``CostParams.scale``'s columns.
TERMS = COST_TERMS.path_names


def _reach_m(zone: Zone) -> float:
    """The deepest a point can be inside ``zone`` horizontally (a polygon: half its larger
    bounding-box side, an upper bound), the threat-site reference of ``k4``."""
    if isinstance(zone, CircleZone):
        return zone.radius_m
    xs, ys = zip(*zone.outer_m, strict=True)
    return 0.5 * max(max(xs) - min(xs), max(ys) - min(ys))


def cost_params(scenario: Scenario, device: torch.device, dtype: torch.dtype,
                surface: Surface) -> CostParams:
    """The scenario's :class:`~torchiso.uav.cost.CostParams` on ``device``/``dtype``: the cones of
    eqs. (9)-(10) on the analytic terrain's peaks (none over elevation data) and the declared
    zones as :class:`~torchiso.uav.zones.ZoneSet` s, the vehicle envelopes (if any UAV has one)
    on the airspeed grid of :func:`~torchiso.uav.vehicle.vehicle_params`."""
    sc = scenario
    widest = max((p.height / sc.tan_theta for p in sc.cone_peaks), default=0.0)
    reach = widest + sc.d_t_min
    sites, no_fly = sc.threat_zones, sc.no_fly_zones
    if sites:
        # a threat site counts like a cone: the reference is the deeper of the two
        reach = max(reach if sc.cone_peaks else 0.0, max(_reach_m(z) for z in sites))
    scales = normalisation([u.start for u in sc.uavs], [u.target for u in sc.uavs],
                           n_waypoints=sc.n_waypoints, samples=sc.samples_per_segment,
                           z_max_m=sc.space[2], cone_reach_m=reach)
    peak_h, peak_xy = surface.cone_peaks
    return CostParams(
        safe_alt=torch.tensor([u.safe_altitude for u in sc.uavs], dtype=dtype, device=device),
        scale=torch.tensor(scales, dtype=dtype, device=device),
        weights=tuple(float(w) for w in sc.weights),  # type: ignore[arg-type]
        peak_h=peak_h,
        peak_xy=peak_xy,
        cot_theta=1.0 / sc.tan_theta,
        d_t_min=float(sc.d_t_min),
        samples=int(sc.samples_per_segment),
        v_min=float(sc.v_min),
        v_max=float(sc.v_max),
        clearance_m=float(sc.clearance_m),
        n_points=sc.n_points,
        threat_zones=ZoneSet(sites, device, dtype) if sites else None,
        no_fly=ZoneSet(no_fly, device, dtype) if no_fly else None,
        vehicle=(None if sc.envelopes is None
                 else vehicle_params(sc.envelopes, sc.v_min, sc.v_max, device=device, dtype=dtype)),
    )


def _routed(method: Callable[..., Any]) -> Callable[..., Any]:
    """``method`` of a problem run with the problem's fused route pinned (not while
    ``torch.compile`` traces, where the kernel never runs)."""

    @functools.wraps(method)
    def routed(self: PlanningProblem, *args: Any, **kwargs: Any) -> Any:
        if self.fused is None or torch.compiler.is_compiling():
            return method(self, *args, **kwargs)
        with fused_route.pinned(self.fused):
            return method(self, *args, **kwargs)

    return routed


class _Representatives(NamedTuple):
    """A round's representatives as the candidates' scores need them: their single-path terms,
    what they bring to each other UAV's fleet total, their own fitness."""

    terms: PathTerms
    fitness: Tensor
    others: FleetOthers


def _normal(t: Any) -> Any:
    """``t``, a tensor made in inference mode copied into a normal one (which autograd, in-place
    edits and the optimizer's state accept outside inference mode)."""
    return t.clone() if isinstance(t, Tensor) and t.is_inference() else t


def _key(x: Tensor) -> tuple[Any, ...] | None:
    """What identifies the values of ``x`` while ``x`` is alive: its memory, layout and version
    (a fresh view of the same chunk has the same key; inference tensors have no version: None)."""
    if x.is_inference():
        return None
    return (x.data_ptr(), x.shape, x.stride(), x.dtype, x.device, x._version)


class PlanningProblem:
    """A scenario on ``device``/``dtype``: its surface, cost parameters and encoding.

    Args:
        scenario: the data.
        encoding: decision vectors -> paths (default :class:`~torchiso.uav.encoding.PlaneEncoding`
            of the scenario).
        device, dtype: where and in what precision it is evaluated (default CPU, float32).
    """

    def __init__(self, scenario: Scenario, *, encoding: Encoding | None = None,
                 device: torch.device | str | None = None, dtype: torch.dtype = torch.float32) -> None:
        if not isinstance(scenario, Scenario):
            raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        if not dtype.is_floating_point:
            raise ValueError(f"dtype must be a floating-point dtype, got {dtype}")
        self.scenario = scenario
        self.device = resolve_device(device)
        self.dtype = dtype
        self.encoding = PlaneEncoding(scenario) if encoding is None else encoding
        if self.encoding.scenario is not scenario:
            raise ValueError("encoding: built for another scenario")
        self.surface = self.encoding.surface(self.device, dtype)
        self.params = cost_params(scenario, self.device, dtype, self.surface)
        #: the fused kernel's route for every evaluation of this problem (``None``: by each
        #: call's size; :meth:`routed`)
        self.fused: bool | None = None
        self._population_kernel = self.population_terms
        self._compiled = False  # the candidates' terms through torch.compile (compiled)
        # the representatives of the running round and their terms and fitness (see fitness)
        self._round: tuple[Tensor, int, Tensor, _Representatives] | None = None
        # the first round's terms of the candidates scored alone, kept for their second call
        self._alone: dict[tuple[Any, ...], tuple[Tensor, PathTerms]] = {}

    # --- shapes -------------------------------------------------------------------------------
    @property
    def n_uavs(self) -> int:
        return self.scenario.n_uavs

    @property
    def n_parts(self) -> int:
        """The parts of the cooperative problem: the UAVs."""
        return self.scenario.n_uavs

    @property
    def dim(self) -> int:
        """``D``, decision variables per UAV."""
        return self.encoding.dim

    def bounds(self) -> tuple[Tensor, Tensor]:
        """Per-UAV box ``lower, upper (U, D)``."""
        return self.encoding.bounds(self.device, self.dtype)

    def _check(self, name: str, t: Tensor) -> None:
        d = t.device
        same = d.type == self.device.type and (d.index is None or self.device.index is None
                                               or d.index == self.device.index)
        if not same or t.dtype != self.dtype:
            raise ValueError(f"{name}: on {t.device} {t.dtype}, the problem on {self.device} "
                             f"{self.dtype} (build a PlanningProblem for that device and dtype)")

    # --- decoding -------------------------------------------------------------------------------
    @_routed
    def decode(self, x: Tensor) -> Tensor:
        """``x (*batch, U, D)`` -> paths ``(*batch, U, n+2, 3)`` metres."""
        return self.encoding.decode(x)

    @_routed
    def decode_population(self, x: Tensor) -> Tensor:
        """``x (*batch, U, N, D)`` -> paths ``(*batch, U, N, n+2, 3)`` metres."""
        return self.encoding.decode_population(x)

    def _decoded(self, x: Tensor, population: bool) -> tuple[Tensor, Tensor | None]:
        """``(paths, ground)``: the terrain heights under the waypoints from encodings that return
        them, else None (path_terms then computes them)."""
        decode = self.encoding.decode_population if population else self.encoding.decode
        if getattr(self.encoding, "returns_ground", False):
            return decode(x, with_ground=True)
        return decode(x), None

    # --- cost -----------------------------------------------------------------------------------
    @_routed
    def path_terms(self, paths: Tensor, uav: int | None = None, uav_dim: int = -1, *,
                   smooth: bool = False) -> PathTerms:
        """Single-path terms; see :func:`torchiso.uav.cost.path_terms`."""
        self._check("paths", paths)
        return path_terms(paths, self.params, self.surface, uav=uav, uav_dim=uav_dim, smooth=smooth)

    @_routed
    def evaluate(self, paths: Tensor, *, smooth: bool = False) -> CostBreakdown:
        """Fleet cost of eq. (4) for paths ``(*batch, U, n+2, 3)`` (metres). ``smooth``: the cost
        for gradients (``docs/MODEL.md``, "The smooth cost"); the shipped one decides what is kept."""
        self._check("paths", paths)
        return evaluate(paths, self.params, self.surface, smooth=smooth)

    def breakdown(self, x: Tensor, *, smooth: bool = False) -> CostBreakdown:
        """Fleet cost of eq. (4) of decision vectors ``x (*batch, U, D)``: :meth:`evaluate` of
        their paths (the planner's history, one call a generation)."""
        return self.evaluate(self.decode(x), smooth=smooth)

    def objective(self, x: Tensor, *, smooth: bool = False) -> Tensor:
        """Fleet total ``(*batch,)`` of decision vectors ``x (*batch, U, D)`` (differentiable in
        ``x``; ``smooth``: see :meth:`evaluate`)."""
        return self.breakdown(x, smooth=smooth).total

    @_routed
    def population_terms(self, x: Tensor, *, smooth: bool = False) -> PathTerms:
        """Single-path terms of the candidates ``x (*batch, U, N, D)``, ``(*batch, U, N)`` each
        (the decoding's terrain heights under the waypoints serve eq. 7 too)."""
        paths, ground = self._decoded(x, population=True)
        return path_terms(paths, self.params, self.surface, uav_dim=-2, ground=ground, smooth=smooth)

    def single_costs(self, x: Tensor) -> Tensor:
        """Each individual's single-path cost (eq. 4 without ``J_coop``), ``x (*batch, U, N, D)``
        -> ``(*batch, U, N)``."""
        self._check("x", x)
        return self.population_terms(x).single

    def fleet_fitness(self, x: Tensor, representatives: Tensor, *, smooth: bool = False,
                      rep_terms: PathTerms | None = None) -> Tensor:
        """Co-evolution fitness (§2.3, Fig. 5): individual ``i`` of UAV ``u`` in ``x (*batch, U, N,
        D)`` scored by the fleet total of it flown with ``representatives (*batch, U, D)`` of the
        other UAVs; ``(*batch, U, N)``. Each path is evaluated once (no ``U x N x U`` fleets);
        ``rep_terms`` (:meth:`representative_terms` of ``representatives``) saves evaluating the
        representatives again when several calls share them."""
        self._check("x", x)
        own = self.population_terms(x, smooth=smooth)
        if rep_terms is None:
            rep_terms = self.representative_terms(representatives, smooth=smooth)
        return fleet_totals(own, rep_terms, self.params)

    def fitness(self, x: Tensor, representatives: Tensor | None) -> tuple[Tensor, Tensor | None]:
        """One evaluation round of co-evolution (the
        :class:`~torchiso.problems.cooperative.CooperativeProblem` call): ``x (*batch, U, N, D)``
        -> (:meth:`fleet_fitness` against ``representatives (*batch, U, D)``, their own
        :meth:`representatives_fitness`). ``representatives=None``, the first round: each
        individual's :meth:`single_costs` (its path alone), and ``None``.

        One evaluation a round: the representatives' terms come from the same call as the
        candidates' (one batch; a path's terms do not depend on its place in it), and serve every
        call given the same tensor (the chunks of a round). The first round's candidates, scored
        alone, keep their terms for the call that scores the same tensor against the
        representatives.

        Without autograd the round runs in ``torch.inference_mode`` (its few hundred small
        operations skip autograd's bookkeeping: the same kernels, the same bits), and what it
        returns is a normal tensor."""
        self._check("x", x)
        if wants_grad(x, representatives):
            return self._round_fitness(x, representatives)
        with torch.inference_mode():
            f, f_rep = self._round_fitness(x, representatives)
        return _normal(f), _normal(f_rep)

    def _round_fitness(self, x: Tensor, representatives: Tensor | None) -> tuple[Tensor, Tensor | None]:
        if representatives is None:
            own = self._population_kernel(x)
            key = _key(x)
            if key is not None:
                self._alone[key] = (x, own)  # x held: its memory cannot be reused while kept
            return own.single, None
        kept = self._alone.pop(_key(x), None) if self._alone else None
        if kept is not None:
            own, rep = kept[1], self._representatives(representatives)
        else:
            self._alone.clear()  # a new round: what the first round kept is stale
            rep = self._kept_representatives(representatives)
            if rep is None and self._joins(x, representatives):
                return self._joined_round(x, representatives)
            own = self._population_kernel(x)
            # looked up just above: on a GPU each look-up by value waits for the device
            rep = rep if rep is not None else self._representatives(representatives, looked_up=True)
        return fleet_totals(own, rep.terms, self.params, others=rep.others), rep.fitness

    def _joined_round(self, x: Tensor, representatives: Tensor) -> tuple[Tensor, Tensor]:
        """A round's scores from one evaluation of the candidates with the representatives
        appended to each part, ``(*batch, U, N+1)``: a path's terms do not depend on its place in
        the batch, so the representatives' are those of evaluating them alone, and their own
        fitness is their column of the fleet totals (each scored as a candidate of its part)."""
        self._check("representatives", representatives)
        both = self._population_kernel(torch.cat([x, representatives.unsqueeze(-2)], -2))
        terms = type(both)(*(t[..., -1] for t in both))
        others = fleet_others(terms, self.params)
        f = fleet_totals(both, terms, self.params, others=others)
        self._keep(representatives, _Representatives(terms, f[..., -1], others))
        return f[..., :-1], f[..., -1]

    def _joins(self, x: Tensor, representatives: Tensor) -> bool:
        """Whether the representatives' terms may come from the candidates' call: the same batch,
        evaluated by torch eagerly on the CPU (a compiled graph is made for the candidates' shape
        alone, the fused kernel's bits follow its blocks of paths, and a GPU's reductions may
        order a sum by where its row lies in memory: there they are evaluated apart)."""
        if (self._compiled or self.fused is True or x.device.type != "cpu"
                or representatives.shape[:-1] != x.shape[:-2]):
            return False
        paths = representatives.shape[:-1].numel() * (x.shape[-2] + 1)
        return self.fused is False or not fused_route.wanted(paths)

    def _kept_representatives(self, representatives: Tensor) -> _Representatives | None:
        """What :meth:`_representatives` made for the same tensor or the same values, else None."""
        version = -1 if representatives.is_inference() else representatives._version
        cached = self._round
        if cached is None:
            return None
        if cached[0] is representatives and cached[1] == version >= 0:
            return cached[3]
        if cached[2].shape == representatives.shape and torch.equal(cached[2], representatives):
            # no part found a better best: the same values, the same terms
            self._round = (representatives, version, cached[2], cached[3])
            return cached[3]
        return None

    def _representatives(self, representatives: Tensor, *, looked_up: bool = False) -> _Representatives:
        """The terms, the others' contributions and the fitness of ``representatives``, computed
        once for the same values (``looked_up``: the caller found none kept for them)."""
        rep = None if looked_up else self._kept_representatives(representatives)
        if rep is not None:
            return rep
        self._check("representatives", representatives)
        terms = self.representative_terms(representatives)
        others = fleet_others(terms, self.params)
        return self._keep(representatives,
                          _Representatives(terms, self.representatives_fitness(terms, others=others), others))

    def _keep(self, representatives: Tensor, rep: _Representatives) -> _Representatives:
        """``rep`` kept for the calls given the same tensor or the same values."""
        version = -1 if representatives.is_inference() else representatives._version
        # a copy of the values: the caller's tensor may change in place
        self._round = (representatives, version, representatives.clone(), rep)
        return rep

    def representatives_breakdown(self, representatives: Tensor, *, copy: bool = True) -> CostBreakdown:
        """The fleet cost of eq. (4) of ``representatives (*batch, U, D)``, equal to
        :meth:`breakdown` bit for bit, in inference mode as a round is (the planner's history;
        the terms of the round's representatives where they are given again). ``copy=False``:
        its tensors as the round made them, inference tensors without autograd, which can be
        read, stacked and cloned but not edited in place outside inference mode."""
        def cost() -> CostBreakdown:
            kept = self._kept_representatives(representatives)
            terms = self.representative_terms(representatives) if kept is None else kept.terms
            return fleet_breakdown(terms, self.params)

        if wants_grad(representatives):
            return cost()
        with torch.inference_mode():
            made = cost()
        return type(made)(*(_normal(t) for t in made)) if copy else made

    def routed(self, fused: bool | None) -> PlanningProblem:
        """This problem with every evaluation taking the fused CPU kernel (``True``, wherever
        eligible) or torch (``False``) whatever a call's size, so that chunks and shards of a
        batch give each path the bits of the whole batch (:func:`torchiso.uav.fused.pinned`); a
        shallow copy sharing the surface and parameters. ``fused=None``: by each call's size."""
        if fused == self.fused:
            return self
        twin = copy.copy(self)
        twin.fused = fused
        twin._population_kernel = twin.population_terms
        twin._compiled = False
        twin._round = None
        twin._alone = {}
        return twin

    def compiled(self, enabled: bool = True) -> PlanningProblem:
        """This problem with :meth:`fitness` evaluating the candidates' terms
        (:meth:`population_terms`) through ``torch.compile``
        (:func:`~torchiso.core.compile.maybe_compile`; other float bits, see there): one graph
        for every round, the first included; a shallow copy sharing the surface and parameters.
        ``enabled=False``: ``self``."""
        if not enabled:
            return self
        # one eager evaluation first fills the lazy caches (the encoding's geometry): a graph
        # traced while they fill guards on their being empty, and the next call compiles again
        self.population_terms(self.bounds()[0].unsqueeze(-2))
        twin = copy.copy(self)
        twin._population_kernel = maybe_compile(self.population_terms, True)
        twin._compiled = True
        twin._round = None
        twin._alone = {}
        return twin

    @property
    def compile_stats(self) -> CompileStats | None:
        """What compiling the fitness cost so far (a :meth:`compiled` problem), else ``None``."""
        return getattr(self._population_kernel, "compile_stats", None)

    @_routed
    def representative_terms(self, representatives: Tensor, *, smooth: bool = False) -> PathTerms:
        """Single-path terms of ``representatives (*batch, U, D)``, ``(*batch, U)`` each."""
        paths, ground = self._decoded(representatives, population=False)
        return path_terms(paths, self.params, self.surface, uav_dim=-1, ground=ground, smooth=smooth)

    def representatives_fitness(self, rep_terms: PathTerms, *, others: FleetOthers | None = None) -> Tensor:
        """Each representative's co-evolution fitness, ``(*batch, U)``: :meth:`fleet_fitness` of
        the representatives as a population of one (the same numbers, from their terms alone;
        ``others``: their :func:`~torchiso.uav.cost.fleet.fleet_others`, if made already)."""
        own = type(rep_terms)(*(t.unsqueeze(-1) for t in rep_terms))
        return fleet_totals(own, rep_terms, self.params, others=others).squeeze(-1)

    def contributions(self, cost: CostBreakdown) -> dict[str, Tensor]:
        """``w_i k_i J_i`` averaged over the UAVs for each path term of ``params.terms``, and
        ``w5 J_coop``: ``name -> (*batch,)``, adding up to ``cost.total`` (without a penalty);
        see :func:`torchiso.uav.cost.fleet.contributions`."""
        return contributions(cost, self.params)

    def __repr__(self) -> str:
        return (f"PlanningProblem({self.scenario.name or 'scenario'!r}, U={self.n_uavs}, "
                f"D={self.dim}, {self.device}, {str(self.dtype).replace('torch.', '')})")


__all__ = ["TERMS", "PlanningProblem", "cost_params", "fleet_breakdown"]
