"""The optimizer core: an ask/tell loop over an explicit, typed state, batched over ``(*batch, N, D)``.

An algorithm is the four pure functions of :mod:`torchiso.core.contract` (``init``, ``propose``,
``accept``, ``dynamic``) over its own state type and parameter type. :class:`Optimizer` wraps them
in the ``torch.optim`` manner: it keeps the defaults and validation, owns the state, the random
generator, the best-so-far archive, the per-generation history and the hooks, and offers ``ask``,
``tell``, ``step`` and ``state_dict`` / ``load_state_dict``. It knows no algorithm and no problem.

A *generation* is one evaluation of the random initial population (generation 1), or one pass of
the algorithm's update, which for most algorithms is one evaluation round of ``N`` candidates and
for some (SO: lead, then interaction) several rounds, ``phases_per_generation``. ``iters`` counts
generations, the initial one included, as the loop of the reference GWO code does.

Fitness is minimised. NaN fitness is treated as ``+inf``: such a candidate is never the best.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar

import torch

from .blocks import block_rows as default_block_rows
from .box import Bound, Box
from .contract import Best, Context, Params, PopulationState
from .hooks import Observable
from .rows import best_of

State = PopulationState
GenerationHook = Callable[["Optimizer"], None]


def make_generator(
    seed: int | None, generator: torch.Generator | None, device: torch.device
) -> torch.Generator:
    """The random source of a run: the caller's generator, or a new one seeded with ``seed``."""
    if generator is not None:
        if seed is not None:
            raise ValueError("give either seed or generator, not both")
        if torch.device(generator.device).type != device.type:
            raise ValueError(
                f"generator is on {generator.device} but the population is on {device}"
            )
        return generator
    if seed is None:
        seed = 0
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    g = torch.Generator(device=device)
    g.manual_seed(seed)
    return g


def _init_population(state: PopulationState, params: Params, ctx: Context) -> PopulationState:
    return state


def _no_dynamic(state: PopulationState, params: Params, ctx: Context) -> dict[str, Any]:
    return {}


def _keep_all(state: PopulationState, params: Params, ctx: Context, x: torch.Tensor,
              f: torch.Tensor) -> PopulationState:
    return state.replace(x=x, f=f)


class Optimizer(Observable):
    """Base class of all population optimizers.

    Args:
        lower, upper: box bounds broadcastable to ``(*batch_shape, D)``.
        pop_size: ``N``, individuals per batch entry.
        iters: generations the run is planned for (the horizon of schedules such as GWO's ``a``).
        dim: ``D`` when both bounds are scalars.
        batch_shape: leading dimensions of independent runs and/or sub-populations.
        seed, generator: the random source (default ``seed=0``); the same seed gives the same run
            on the same device.
        device, dtype: default to those of the bounds when they are tensors, else CPU and the
            default dtype.
        x0: solutions seeded into the initial population, ``(K, D)`` or ``(*batch, K, D)`` with
            ``K <= pop_size``: they replace the first ``K`` random individuals (clamped to the
            box), so a run is never worse than its seeds.
        block_rows: rows per block of the update (:mod:`torchiso.core.blocks`); the default
            follows from the shape. The random numbers follow the blocks: the same seed and
            block give the same run.
        **params: the algorithm's hyper-parameters (fields of its ``Params``).

    Subclasses set ``name``, ``Params``, ``State`` and the functions ``initialize``, ``propose``,
    ``accept`` and ``dynamic`` (plain functions of the contract, stored as static methods).
    """

    name: ClassVar[str] = "optimizer"
    phases_per_generation: ClassVar[int] = 1
    min_pop_size: ClassVar[int] = 2
    Params: ClassVar[type[Params]] = Params
    State: ClassVar[type[PopulationState]] = PopulationState
    initialize: ClassVar[Callable[..., PopulationState]] = staticmethod(_init_population)
    propose: ClassVar[Callable[..., tuple[torch.Tensor, PopulationState]]]
    accept: ClassVar[Callable[..., PopulationState]] = staticmethod(_keep_all)
    dynamic: ClassVar[Callable[..., dict[str, Any]]] = staticmethod(_no_dynamic)

    def __init__(
        self,
        lower: Bound,
        upper: Bound,
        pop_size: int = 30,
        *,
        iters: int = 500,
        dim: int | None = None,
        batch_shape: Sequence[int] = (),
        seed: int | None = None,
        generator: torch.Generator | None = None,
        device: torch.device | str | None = None,
        dtype: torch.dtype | None = None,
        x0: torch.Tensor | None = None,
        block_rows: int | None = None,
        **params: Any,
    ) -> None:
        if isinstance(pop_size, bool) or not isinstance(pop_size, int):
            raise ValueError(f"pop_size must be an integer, got {pop_size!r}")
        if pop_size < self.min_pop_size:
            raise ValueError(
                f"pop_size must be >= {self.min_pop_size} for {self.name}, got {pop_size}"
            )
        if isinstance(iters, bool) or not isinstance(iters, int) or iters < 1:
            raise ValueError(f"iters must be a positive integer, got {iters!r}")
        batch_shape = tuple(batch_shape)
        if any((not isinstance(b, int)) or b < 1 for b in batch_shape):
            raise ValueError(f"batch_shape must hold positive integers, got {batch_shape}")
        self.params: Params = type(self).Params.build(self.name, params)
        self.box = Box(lower, upper, dim=dim, batch_shape=batch_shape, device=device, dtype=dtype)
        self.pop_size = pop_size
        self.iters = iters
        self.generator = make_generator(seed, generator, self.box.lower.device)
        self.x0 = None if x0 is None else self._check_seeds(x0)
        if block_rows is None:
            block_rows = default_block_rows(self.batch_shape, self.dim, self.box.lower.device)
        elif isinstance(block_rows, bool) or not isinstance(block_rows, int) or block_rows < 1:
            raise ValueError(f"block_rows must be a positive integer, got {block_rows!r}")
        self.block_rows = block_rows
        self.state: PopulationState | None = None
        self.best: Best | None = None
        self.generation = 0
        self.phase = 0
        self.evaluations = 0
        self._pending: torch.Tensor | None = None
        self._history: list[torch.Tensor] = []
        self._init_hooks()

    def _check_seeds(self, x0: Any) -> torch.Tensor:
        x0 = torch.as_tensor(x0, device=self.device, dtype=self.dtype)
        if x0.dim() < 2 or x0.shape[-1] != self.dim:
            raise ValueError(f"x0 must have shape (K, {self.dim}) or (*batch, K, {self.dim}), "
                             f"got {tuple(x0.shape)}")
        k = x0.shape[-2]
        if not 1 <= k <= self.pop_size:
            raise ValueError(f"x0 holds {k} solutions; give 1 to pop_size={self.pop_size}")
        try:
            x0 = torch.broadcast_to(x0, (*self.batch_shape, k, self.dim))
        except RuntimeError:
            raise ValueError(f"x0 of shape {tuple(x0.shape)} does not broadcast to (*batch, K, D) = "
                             f"{(*self.batch_shape, k, self.dim)}") from None
        if not torch.isfinite(x0).all():
            raise ValueError("x0 must be finite")
        return self.box.clip(x0)

    # --- conveniences ---------------------------------------------------------------------
    @property
    def batch_shape(self) -> torch.Size:
        return self.box.batch_shape

    @property
    def dim(self) -> int:
        return self.box.dim

    @property
    def device(self) -> torch.device:
        return self.box.lower.device

    @property
    def dtype(self) -> torch.dtype:
        return self.box.lower.dtype

    def context(self) -> Context:
        """The :class:`Context` the next update reads."""
        best = self.best
        return Context(self.box, self.generator, self.generation, self.iters, self.phase,
                       None if best is None else best.x, None if best is None else best.f,
                       self.block_rows)

    def dynamic_params(self) -> dict[str, float | torch.Tensor]:
        """The parameters that change during the run, as the next move uses them (``a``,
        ``w``, ``chaos``, ...): numbers, or tensors ``(*batch,)`` where each entry has its own."""
        if self.state is None:
            return {}
        return type(self).dynamic(self.state, self.params, self.context())

    @property
    def best_x(self) -> torch.Tensor:
        """Best position found so far, ``(*batch, D)``."""
        if self.best is None:
            raise RuntimeError("no generation has been evaluated yet")
        return self.best.x

    @property
    def best_f(self) -> torch.Tensor:
        """Best fitness found so far, ``(*batch,)``."""
        if self.best is None:
            raise RuntimeError("no generation has been evaluated yet")
        return self.best.f

    @property
    def history(self) -> torch.Tensor:
        """Best-so-far fitness after each completed generation, ``(generations, *batch)``."""
        if not self._history:
            return torch.empty((0, *self.batch_shape), device=self.device, dtype=self.dtype)
        return torch.stack(self._history)

    # --- ask / tell -----------------------------------------------------------------------
    def ask(self) -> torch.Tensor:
        """Candidates to evaluate next, ``(*batch, M, D)`` (``M = N`` for most algorithms).

        Asking twice without telling returns the same candidates.
        """
        if self._pending is None:
            if self.generation == 0:
                x = self.box.uniform(self.pop_size, self.generator)
                if self.x0 is not None:
                    x[..., : self.x0.shape[-2], :] = self.x0
            else:
                x, self.state = type(self).propose(self.state, self.params, self.context())
            self._pending = x
        return self._pending

    def tell(self, fitness: torch.Tensor, *, best_fitness: torch.Tensor | None = None) -> None:
        """Report the fitness ``(*batch, M)`` of the last asked candidates."""
        x = self._pending
        if x is None:
            raise RuntimeError("tell() called before ask()")
        f = self._check_fitness("fitness", fitness, x.shape[:-1])
        if best_fitness is not None:
            warnings.warn("tell(best_fitness=...) is deprecated; call rescore_best() before tell()",
                          DeprecationWarning, stacklevel=2)
            self.rescore_best(best_fitness)
        self._update_best(x, f)
        if self.generation == 0:
            self.state = type(self).initialize(self.State(x=x, f=f), self.params, self.context())
        else:
            self.state = type(self).accept(self.state, self.params, self.context(), x, f)
        self._pending = None
        self.evaluations += x.shape[-2]
        if self.generation == 0 or self.phase + 1 >= self.phases_per_generation:
            self.phase = 0
            self.generation += 1
            self._history.append(self.best.f.clone())
            self._run_generation_hooks()
        else:
            self.phase += 1

    def rescore_best(self, fitness: torch.Tensor) -> None:
        """Replace the stored best score by a fresh evaluation of :attr:`best_x`, ``(*batch,)``.

        For objectives that change over time (the co-evolution planner's partners move; a
        minibatch loss): call it before :meth:`tell`, so that a stale score cannot keep an
        outdated best."""
        if self.best is None:
            raise RuntimeError("rescore_best() before any generation was evaluated")
        self.best = Best(self.best.x, self._check_fitness("best fitness", fitness, self.batch_shape))

    def step(self, objective: Callable[[torch.Tensor], torch.Tensor]) -> torch.Tensor:
        """Run one whole generation with ``objective: (*batch, M, D) -> (*batch, M)``.

        Returns the best-so-far fitness ``(*batch,)``.
        """
        target = self.generation + 1
        while self.generation < target:
            x = self.ask()
            self.tell(objective(x))
        return self.best_f

    def _check_fitness(self, name: str, f: torch.Tensor, shape: Sequence[int]) -> torch.Tensor:
        if not isinstance(f, torch.Tensor):
            f = torch.as_tensor(f)
        if tuple(f.shape) != tuple(shape):
            raise ValueError(
                f"{name} must have shape {tuple(shape)} (*batch, N), got {tuple(f.shape)}"
            )
        f = f.to(device=self.device, dtype=self.dtype)
        return torch.where(torch.isnan(f), torch.full_like(f, math.inf), f)

    def _update_best(self, x: torch.Tensor, f: torch.Tensor) -> None:
        cand_x, cand_f = best_of(x, f)
        if self.best is None:
            self.best = Best(cand_x, cand_f)
            return
        better = cand_f < self.best.f
        self.best = Best(torch.where(better.unsqueeze(-1), cand_x, self.best.x),
                         torch.where(better, cand_f, self.best.f))

    # --- persistence ----------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue the run exactly: state, best, history, RNG, counters.

        Plain Python values and tensors only, so ``torch.load(weights_only=True)`` reads it."""
        def clone(d: Mapping[str, torch.Tensor | None]) -> dict[str, torch.Tensor | None]:
            return {k: None if v is None else v.clone() for k, v in d.items()}

        return {
            "algorithm": self.name,
            "params": dict(self.params),
            "pop_size": self.pop_size,
            "block_rows": self.block_rows,
            "iters": self.iters,
            "lower": self.box.lower.clone(),
            "upper": self.box.upper.clone(),
            "generation": self.generation,
            "phase": self.phase,
            "evaluations": self.evaluations,
            "state": {} if self.state is None else clone(self.state.tensors()),
            "best": {} if self.best is None else {"x": self.best.x.clone(), "f": self.best.f.clone()},
            "history": [h.clone() for h in self._history],
            "pending": None if self._pending is None else self._pending.clone(),
            "generator": self.generator.get_state(),
        }

    def load_state_dict(self, state_dict: Mapping[str, Any]) -> None:
        """Restore a :meth:`state_dict`; the run then continues as the saved one would have."""
        if state_dict.get("algorithm") != self.name:
            raise ValueError(
                f"state_dict is for algorithm {state_dict.get('algorithm')!r}, not {self.name!r}"
            )
        lower = state_dict["lower"]
        if tuple(lower.shape) != tuple(self.box.lower.shape):
            raise ValueError(
                f"state_dict has bounds of shape {tuple(lower.shape)}, this optimizer "
                f"{tuple(self.box.lower.shape)}"
            )
        if state_dict["pop_size"] != self.pop_size:
            raise ValueError(
                f"state_dict has pop_size {state_dict['pop_size']}, this optimizer {self.pop_size}"
            )

        def load(d: Mapping[str, torch.Tensor | None]) -> dict[str, torch.Tensor | None]:
            return {k: None if v is None else v.to(device=self.device).clone() for k, v in d.items()}

        self.params = type(self).Params.build(self.name, state_dict["params"])
        self.iters = state_dict["iters"]
        # part of what the seed means; a checkpoint without it keeps this optimizer's
        self.block_rows = state_dict.get("block_rows", self.block_rows)
        self.box = Box(state_dict["lower"].to(self.device), state_dict["upper"].to(self.device))
        self.generation = state_dict["generation"]
        self.phase = state_dict["phase"]
        self.evaluations = state_dict["evaluations"]
        self.state = self.State.from_tensors(load(state_dict["state"])) if state_dict["state"] else None
        best = load(state_dict["best"])
        self.best = Best(best["x"], best["f"]) if best else None
        self._history = [h.to(self.device).clone() for h in state_dict["history"]]
        pending = state_dict["pending"]
        self._pending = None if pending is None else pending.to(self.device).clone()
        self.generator.set_state(state_dict["generator"])

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return (
            f"{type(self).__name__}(pop_size={self.pop_size}, dim={self.dim}, "
            f"batch_shape={tuple(self.batch_shape)}, iters={self.iters}, {params})"
        )
