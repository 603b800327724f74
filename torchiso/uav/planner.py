"""Cooperative path planning for a fleet (paper §2.3, Fig. 5): :class:`Planner` and :func:`plan`.

The search is the generic co-evolution loop (:class:`~torchiso.workflows.coevolution.CoEvolution`)
over the :class:`~torchiso.uav.problem.PlanningProblem`, the UAVs being the parts: one
sub-population per UAV in one tensor ``(*runs, U, N, D)``, individual ``i`` of UAV ``u`` scored by
the fleet cost of its path flown with the other UAVs' representatives (their current best; in the
first generation each UAV's individual of lowest single-path cost). The planner adds what is the
fleet's: the fleet cost of the representatives after every generation (its history and each UAV's
own cost, evaluated when read, so that a round makes its one problem call), the decoding into
paths, the warm starts (``x0``, ``init_paths``), the gradient polish of the final plan
(:func:`polish_plan`, guarded by :func:`dense_check`) and the :class:`PlanResult`; the chunk
length follows from :data:`BYTES_PER_PATH_POINT`.

Resuming. :meth:`Planner.state_dict` is the loop's (the optimizer's state, the wall time) beside
the fleet and per-UAV histories, the fleet cost after the last generation, and what the planner was
built for (scenario, algorithm, population, runs, dtype, device), which :meth:`Planner.load_state_dict`
checks; a loaded planner continues bit for bit as the saved one would have (on the same device).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor

from ..core.compile import CompileStats
from ..core.hooks import Observable
from ..core.memory import items_per_chunk
from ..core.optimizer import Optimizer
from ..core.stop import StopFlag
from ..monitors.progress import ProgressBar
from ..workflows.coevolution import CoEvolution
from ..workflows.polish import PolishResult, polish
from . import fused
from .cost import CostBreakdown
from .feasibility import check_plan
from .problem import PlanningProblem
from .scenario import Scenario

PlanHook = Callable[["Planner"], None]


@dataclass
class PlanResult:
    """Outcome of :func:`plan`. ``*runs`` is ``()`` for a single run.

    ``best_x (*runs, U, D)`` decision vectors, ``paths (*runs, U, n+2, 3)`` metres,
    ``cost`` the fleet :class:`~torchiso.uav.cost.CostBreakdown` of those paths,
    ``history (generations, *runs)`` fleet total of the representatives after each generation,
    ``uav_history (generations, *runs, U)`` each UAV's own (single-path) cost,
    ``evaluations`` path evaluations per sub-population and run, ``seconds`` wall time,
    ``interrupted`` whether the run was stopped early (a stop request, Ctrl-C), ``problem`` what evaluated it,
    ``polished`` what the gradient polish of the final plan did (``None`` without ``polish=``).
    """

    scenario: Scenario
    algorithm: str
    seed: int | None
    best_x: Tensor
    paths: Tensor
    cost: CostBreakdown
    history: Tensor
    uav_history: Tensor
    evaluations: int
    seconds: float
    interrupted: bool = False
    optimizer: Optimizer | None = field(default=None, repr=False)
    problem: PlanningProblem | None = field(default=None, repr=False)
    polished: PolishResult | None = field(default=None, repr=False)


class Planner(Observable):
    """Ask/tell co-evolution driver over one optimizer of shape ``(*runs, U, N, D)``.

    Args:
        problem: a :class:`~torchiso.uav.problem.PlanningProblem`, or a scenario (a problem is then
            built on ``device``/``dtype``).
        algorithm, pop_size, iters: the engine, ``N`` per UAV, the generations.
        runs: independent runs as one more batch dimension (``None``: a single run).
        seed, generator: the random source.
        chunk_size, max_memory: candidates per evaluation chunk, or the memory budget (bytes)
            that sets it (default a quarter of the device's free memory). The optimizer's update
            runs in row blocks of its own (:mod:`torchiso.core.blocks`), whose size follows from
            the shape, so the budget never changes a result.
        compile: run the fitness through ``torch.compile``.
        x0: a warm start seeded into every run's initial population: decision vectors ``(U, D)``
            (one fleet plan) or ``(K, U, D)``; or ``"straight"``, the straight lines at the safe
            altitudes (:meth:`~torchiso.uav.encoding.PlaneEncoding.straight_lines`).
        init_paths: a warm start given as paths ``(U, P, 3)`` or ``(K, U, P, 3)`` metres (the last
            plan, also of a changed scenario), encoded by the encoding's ``encode``.
        polish: gradient steps on the final plan (:meth:`polish`; 0: none).
        stop: a :class:`~torchiso.core.stop.StopFlag` that ends :meth:`run` after the running
            generation (default a new one, :attr:`stop`).
        **params: the algorithm's hyper-parameters.

    ``step()`` runs one generation; hooks and monitors (:meth:`register_generation_hook`,
    :meth:`attach`) are called after each with the planner.
    """

    def __init__(
        self,
        problem: PlanningProblem | Scenario,
        algorithm: str = "iso",
        pop_size: int = 50,
        iters: int = 100,
        *,
        runs: int | None = None,
        seed: int | None = 0,
        generator: torch.Generator | None = None,
        device: torch.device | str | None = None,
        dtype: torch.dtype | None = None,
        chunk_size: int | None = None,
        max_memory: int | None = None,
        compile: bool = False,
        x0: Tensor | str | None = None,
        init_paths: Tensor | None = None,
        polish: int = 0,
        stop: StopFlag | None = None,
        **params: Any,
    ) -> None:
        if isinstance(polish, bool) or not isinstance(polish, int) or polish < 0:
            raise ValueError(f"polish must be a number of steps >= 0, got {polish!r}")
        if runs is not None and (isinstance(runs, bool) or not isinstance(runs, int) or runs < 1):
            raise ValueError(f"runs must be a positive integer, got {runs!r}")
        if isinstance(problem, PlanningProblem):
            if device is not None and torch.device(device).type != problem.device.type:
                raise ValueError(f"device {device} differs from the problem's {problem.device}")
            if dtype is not None and dtype != problem.dtype:
                raise ValueError(f"dtype {dtype} differs from the problem's {problem.dtype}")
        else:
            problem = PlanningProblem(problem, device=device,
                                      dtype=torch.float32 if dtype is None else dtype)
        runs_shape = () if runs is None else (runs,)
        if problem.fused is None and fused.wanted(pop_size * problem.n_uavs * math.prod(runs_shape)):
            # one route for the whole run, from its population: its chunks, shards and
            # representatives then take the bits the whole batch would (a smaller population
            # stays in torch call by call)
            problem = problem.routed(True)
        self.problem = problem
        self.scenario = problem.scenario
        self.encoding = problem.encoding
        chunk = resolve_chunk_size(
            chunk_size, max_memory, paths_per_individual=math.prod(runs_shape) * problem.n_uavs,
            points=self.scenario.n_points, device=problem.device, dtype=problem.dtype)
        self.coevolution = CoEvolution(
            problem.compiled(compile), algorithm, pop_size, iters, runs=runs, seed=seed,
            generator=generator, chunk_size=chunk, x0=self._seeds(x0, init_paths), stop=stop,
            **params)
        self.optimizer = self.coevolution.optimizer
        self.algorithm = self.optimizer.name
        self.seed = seed
        self.iters = iters
        self.polish_steps = polish
        self._polished: PolishResult | None = None
        self._history: list[Tensor] = []
        self._uav_history: list[Tensor] = []
        self._last: CostBreakdown | None = None
        # the representatives of the generations whose history is not evaluated yet (_settle)
        self._pending: list[Tensor] = []
        self._init_hooks()
        self.coevolution.register_generation_hook(self._after_generation)

    def _seeds(self, x0: Tensor | str | None, init_paths: Tensor | None) -> Tensor | None:
        """Fleet plans ``(U, D)`` or ``(K, U, D)`` as the optimizer's seeds ``(U, K, D)``."""
        p = self.problem
        if init_paths is not None:
            if x0 is not None:
                raise ValueError("give either x0 or init_paths, not both")
            paths = torch.as_tensor(init_paths, device=p.device, dtype=p.dtype)
            if not hasattr(p.encoding, "encode"):
                raise ValueError(f"init_paths: the {type(p.encoding).__name__} cannot encode paths")
            x0 = p.encoding.encode(paths)
        if isinstance(x0, str):
            if x0 != "straight" or not hasattr(p.encoding, "straight_lines"):
                raise ValueError(f"x0 must be decision vectors or 'straight', got {x0!r}")
            x0 = p.encoding.straight_lines(p.device, p.dtype)
        if x0 is None:
            return None
        x0 = torch.as_tensor(x0, device=p.device, dtype=p.dtype)
        if x0.dim() == 2:
            x0 = x0.unsqueeze(0)
        if x0.dim() != 3 or x0.shape[1:] != (p.n_uavs, p.dim):
            raise ValueError(f"x0 must have shape (U, D) = ({p.n_uavs}, {p.dim}) or (K, U, D), "
                             f"got {tuple(x0.shape)}")
        return x0.transpose(0, 1)

    # --- state ------------------------------------------------------------------------------
    @property
    def generation(self) -> int:
        return self.optimizer.generation

    @property
    def chunk_size(self) -> int:
        """Candidates per UAV and run in one evaluation call."""
        return self.coevolution.chunk_size

    @property
    def stop(self) -> StopFlag:
        """The flag that ends :meth:`run` after the running generation."""
        return self.coevolution.stop

    @property
    def seconds(self) -> float:
        """Wall time spent in :meth:`step` and :meth:`polish`, over every session of this run."""
        return self.coevolution.seconds

    @seconds.setter
    def seconds(self, value: float) -> None:
        self.coevolution.seconds = value

    @property
    def best_x(self) -> Tensor:
        """Representatives ``(*runs, U, D)``."""
        return self.optimizer.best_x

    def best_paths(self) -> Tensor:
        """The representatives' paths ``(*runs, U, n+2, 3)`` in metres."""
        return self.problem.decode(self.best_x)

    @property
    def cost(self) -> CostBreakdown:
        """Fleet cost of the representatives after the last generation."""
        self._settle()
        if self._last is None:
            raise RuntimeError("no generation has been evaluated yet")
        if any(t.is_inference() for t in self._last):  # as the round made it: copied on first read
            self._last = type(self._last)(*(t.clone() if t.is_inference() else t for t in self._last))
        return self._last

    @property
    def compile_stats(self) -> CompileStats | None:
        """What compiling the fitness cost so far (``compile=True``), else ``None``."""
        return self.coevolution.problem.compile_stats

    @property
    def history(self) -> Tensor:
        self._settle()
        return torch.stack(self._history)

    @property
    def uav_history(self) -> Tensor:
        self._settle()
        return torch.stack(self._uav_history)

    def contributions(self) -> dict[str, Tensor]:
        """The weighted normalized terms of eq. 4 for the representatives, ``name -> (*runs,)``;
        they add up to ``cost.total``."""
        return self.problem.contributions(self.cost)

    def dynamic_params(self) -> dict[str, float | Tensor]:
        """The engine's changing parameters (see :meth:`Optimizer.dynamic_params`)."""
        return self.optimizer.dynamic_params()

    def population(self, sample: int | None = None) -> Tensor:
        """The current population ``(*runs, U, N, D)`` (its first ``sample`` individuals)."""
        x = self.optimizer.state.x
        return x if sample is None else x[..., :sample, :]

    def population_paths(self, sample: int) -> Tensor:
        """The first ``sample`` individuals' paths of each sub-population,
        ``(*runs, U, sample, n+2, 3)``."""
        return self.problem.decode_population(self.population(sample))

    # --- loop -------------------------------------------------------------------------------
    def fitness(self, x: Tensor) -> tuple[Tensor, Tensor | None]:
        """Co-evolution fitness of candidates ``x (*runs, U, M, D)`` and a fresh score of the
        stored bests (``None`` before the first generation): :meth:`CoEvolution.fitness
        <torchiso.workflows.coevolution.CoEvolution.fitness>`, in chunks of ``chunk_size`` along
        ``M`` and across the ranks of a process group, neither of which changes a result."""
        return self.coevolution.fitness(x)

    def step(self) -> Tensor:
        """One generation; returns the fleet total of the representatives ``(*runs,)``."""
        self.coevolution.step()
        return self.cost.total

    def _after_generation(self, coevolution: CoEvolution) -> None:
        # the history is evaluated when it is read (the round made its one problem call), or when
        # the generations kept fill one evaluation, so that what is kept stays small
        self._pending.append(self.best_x.clone())
        if len(self._pending) >= self._history_batch():
            self._settle()
        self._run_generation_hooks()

    def _history_batch(self) -> int:
        """Generations whose history one evaluation takes: on the CPU as many as stay below the
        fused kernel's size rule, where one generation's does (a path's terms there do not depend
        on its place in the batch, so the rows have the bits of one evaluation a generation);
        else one."""
        opt = self.optimizer
        per_generation = math.prod(opt.batch_shape)  # the representatives' paths, runs x U
        if opt.device.type != "cpu" or fused.wanted(per_generation, self.coevolution.problem.fused):
            return 1
        return max(1, (fused.MIN_PATHS - 1) // per_generation)

    def _settle(self) -> None:
        """The history rows of the generations run since it was last read, in evaluations of
        :meth:`_history_batch` generations."""
        if not self._pending:
            return
        problem = self.coevolution.problem
        step = self._history_batch()
        pending, self._pending = self._pending, []
        for i in range(0, len(pending), step):
            # as the round makes it (the history stacks and the state clones it, `cost` copies it)
            cost = problem.representatives_breakdown(torch.stack(pending[i : i + step]), copy=False)
            self._history.extend(cost.total.unbind(0))
            self._uav_history.extend(cost.single.unbind(0))
            self._last = type(cost)(*(t[-1] for t in cost))

    def polish(self, steps: int = 200, **options: Any) -> PolishResult:
        """Polish the fleet plan of every run (:func:`polish_plan`); the representatives become the
        polished plan, each UAV scored by its fleet total."""
        self._settle()
        out = polish_plan(self.problem, self.best_x, steps, **options)
        best = out.x.squeeze(-2).reshape(self.best_x.shape)
        total = out.f.squeeze(-1)  # (*runs,)
        # every UAV's co-evolution fitness is the fleet total of the representatives
        self.optimizer.best = type(self.optimizer.best)(best, total.unsqueeze(-1).expand_as(
            self.optimizer.best.f).clone())
        self._last = self.problem.breakdown(self.best_x)
        self._polished = out
        self.seconds += out.seconds
        return out

    # --- persistence ----------------------------------------------------------------------
    def _identity(self) -> dict[str, Any]:
        """What a state must have been saved from to be loaded here."""
        opt = self.optimizer
        return {"scenario": self.scenario.to_dict(), "algorithm": self.algorithm,
                "pop_size": opt.pop_size, "iters": self.iters, "batch_shape": list(opt.batch_shape),
                "dim": opt.dim, "dtype": str(opt.dtype).replace("torch.", ""),
                "device": opt.device.type}

    @property
    def consistent(self) -> bool:
        """Whether the planner's state is whole: every completed generation of the optimizer has
        its planner rows (false only when a generation failed between the two)."""
        return len(self._history) + len(self._pending) == self.optimizer.generation

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue the run exactly (see the module docstring): plain
        Python values and tensors, so ``torch.load(weights_only=True)`` reads it."""
        self._settle()
        if not self.consistent:
            raise RuntimeError(f"the planner's state is not whole: generation {self.generation} "
                               f"has {len(self._history)} history rows")
        return {
            **self._identity(),
            **self.coevolution.state_dict(),  # "optimizer", "seconds"
            "history": [h.clone() for h in self._history],
            "uav_history": [h.clone() for h in self._uav_history],
            "last": None if self._last is None else {k: v.clone() for k, v in self._last._asdict().items()},
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict`; a state saved from another scenario, algorithm,
        population, horizon, batch, dtype or device is a one-line ``ValueError``."""
        mine = self._identity()
        for key, value in mine.items():
            theirs = state_dict.get(key)
            if theirs != value:
                what = "another scenario" if key == "scenario" else f"{key} {theirs!r}"
                shown = "" if key == "scenario" else f" (this planner: {value!r})"
                raise ValueError(f"the planner state is for {what}{shown}")
        generations = state_dict["optimizer"]["generation"]
        if not len(state_dict["history"]) == len(state_dict["uav_history"]) == generations:
            raise ValueError(f"the planner state has {len(state_dict['history'])} history rows "
                             f"for {generations} generations")
        self.coevolution.load_state_dict(state_dict)
        device = self.optimizer.device
        self._pending = []
        self._history = [h.to(device).clone() for h in state_dict["history"]]
        self._uav_history = [h.to(device).clone() for h in state_dict["uav_history"]]
        last = state_dict["last"]
        if last is not None:
            terms = self.problem.params.terms
            # a state saved before a penalty row was added lacks its depth: 0 (it was not charged)
            last = {**{name: torch.zeros_like(last["single"]) for name in terms.penalty_names}, **last}
            self._last = terms.breakdown_type(**{k: v.to(device).clone() for k, v in last.items()})
        else:
            self._last = None

    def run(self) -> PlanResult:
        """Run to ``iters`` generations (from where a loaded state left off). A request on
        :attr:`stop`, or Ctrl-C, ends it after the running generation with what was found, marked
        ``interrupted`` (and not polished)."""
        interrupted = self.coevolution.run()
        if self.polish_steps and not interrupted:
            self.polish(self.polish_steps)
        return self.result(interrupted=interrupted)

    def result(self, seconds: float | None = None, interrupted: bool = False) -> PlanResult:
        """The plan so far; ``seconds`` defaults to the wall time spent in :meth:`step`."""
        seconds = self.seconds if seconds is None else seconds
        return PlanResult(
            scenario=self.scenario, algorithm=self.algorithm, seed=self.seed,
            best_x=self.best_x, paths=self.best_paths(), cost=self.cost, history=self.history,
            uav_history=self.uav_history, evaluations=self.optimizer.evaluations,
            seconds=seconds, interrupted=interrupted, optimizer=self.optimizer, problem=self.problem,
            polished=self._polished)


def polish_plan(problem: PlanningProblem, x: Tensor, steps: int = 200, *, guard: bool = True,
                **options: Any) -> PolishResult:
    """``steps`` of projected Adam (:func:`~torchiso.workflows.polish.polish`) on fleet plans
    ``x (*runs, U, D)``: on the smooth cost (``docs/MODEL.md``, "The smooth cost"), all UAVs'
    decision vectors at once so that the coupling term has its gradient; the shipped cost decides
    what is kept, so a plan is never worse. With ``guard`` (default) a plan that passes the dense
    check (:func:`dense_check`) stays one that passes: ``polish``'s ``feasible`` criterion. Rows
    of the result are ``(*runs, 1, U * D)``."""
    u, d = problem.n_uavs, problem.dim
    lower, upper = problem.bounds()
    fleet = x.detach().reshape(*x.shape[:-2], 1, u * d)

    def unflat(v: Tensor) -> Tensor:
        return v.reshape(*v.shape[:-1], u, d)

    with torch.enable_grad():
        return polish(lambda v: problem.objective(unflat(v), smooth=True), fleet, lower.reshape(-1),
                      upper.reshape(-1), steps=steps, keep=lambda v: problem.objective(unflat(v)),
                      feasible=dense_check(problem) if guard else None, **options)


def dense_check(problem: PlanningProblem) -> Callable[[Tensor], Tensor]:
    """The dense feasibility check of a plan's report (:func:`~torchiso.uav.feasibility.check_plan`
    with its defaults) as a criterion of flat fleet plans: ``(K, U * D) -> bool (K,)``."""
    u, d = problem.n_uavs, problem.dim

    def passes(v: Tensor) -> Tensor:
        paths = problem.decode(v.reshape(-1, u, d))
        return torch.tensor([check_plan(problem.scenario, p)["feasible"] for p in paths],
                            dtype=torch.bool, device=v.device)

    return passes


# Bytes of cost-evaluation intermediates per path point (float32; float64 counts double): the
# peak memory of one fleet_fitness call divided by paths x points, measured by
# experiments/speed/run.py on paper case 3 (6 UAVs, 12 points, 6 peaks) on the CPU at 96-120 B
# from 10^4 to 10^5 individuals per UAV (float64: 165 B; experiments/speed/README.md), with a third
# of margin. The optimizer's own step (about 450-700 B per individual for ISO at D = 20) is not
# chunked and not in this model.
BYTES_PER_PATH_POINT = 160


def resolve_chunk_size(
    chunk_size: int | None, max_memory: int | None, *, paths_per_individual: int, points: int,
    device: torch.device, dtype: torch.dtype,
) -> int:
    """Individuals per evaluation chunk: ``chunk_size`` if given, else what fits in
    ``max_memory`` bytes (default: a quarter of the device's free memory) at
    :data:`BYTES_PER_PATH_POINT` per point of every path of an individual
    (:func:`~torchiso.core.memory.items_per_chunk`)."""
    scale = torch.finfo(dtype).bits / 32
    per_individual = BYTES_PER_PATH_POINT * scale * points * paths_per_individual
    return items_per_chunk(chunk_size, max_memory, bytes_per_item=per_individual, device=device)


def plan(
    scenario: Scenario | PlanningProblem,
    algorithm: str = "iso",
    pop_size: int = 50,
    iters: int = 100,
    *,
    callback: PlanHook | None = None,
    progress: bool = False,
    **options: Any,
) -> PlanResult:
    """Plan cooperative paths for the scenario's fleet.

    ``options`` are :class:`Planner`'s keywords (``runs``, ``seed``, ``device``, ``dtype``,
    ``chunk_size``, ``max_memory``, ``compile``, ``x0``, ``polish``, ``stop``) and the algorithm's
    parameters.
    ``callback(planner)`` runs after every generation; ``progress`` shows a tqdm bar (stderr).
    """
    planner = Planner(scenario, algorithm, pop_size, iters, **options)
    if callback is not None:
        planner.register_generation_hook(callback)
    bar = None
    if progress:
        bar = ProgressBar(f"plan {planner.algorithm}", lambda p: f"best={p.cost.total.min().item():.4g}")
        planner.attach(bar)
    try:
        return planner.run()
    finally:
        if bar is not None:
            bar.close()
