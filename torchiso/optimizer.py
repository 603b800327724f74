"""The optimizer core: an ask/tell loop over an explicit state, batched over ``(*batch, N, D)``.

An algorithm is three pure functions of an explicit state (a ``dict`` of tensors):

- ``_initialize(x, f) -> state`` after the random initial population has been evaluated;
- ``_propose(state, phase) -> (candidates, state)`` the next candidates to evaluate;
- ``_accept(state, phase, candidates, fitness) -> state`` what to keep of them.

:class:`Optimizer` wraps them in the ``torch.optim`` manner: it owns the state, the random
generator, the best-so-far archive, the per-generation history and hooks, and offers ``ask``,
``tell``, ``step`` and ``state_dict`` / ``load_state_dict``.

A *generation* is one evaluation of the random initial population (generation 1), or one pass of
the algorithm's update, which for most algorithms is one evaluation round of ``N`` candidates and
for some (SO: lead, then interaction) several rounds, ``phases_per_generation``. ``iters`` counts
generations, the initial one included, as the loop of the reference GWO code does.

Fitness is minimised. NaN fitness is treated as ``+inf``: such a candidate is never the best.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Any

import torch
from torch.utils.hooks import RemovableHandle

from . import random
from .bounds import Bound, Box, check_finite_number
from .operators import best_of

State = dict[str, torch.Tensor]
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


class Optimizer:
    """Base class of all population optimizers.

    Args:
        lower, upper: box bounds broadcastable to ``(*batch_shape, D)``.
        pop_size: ``N``, individuals per batch entry.
        iters: generations the run is planned for (schedules such as GWO's ``a`` use it).
        dim: ``D`` when both bounds are scalars.
        batch_shape: leading dimensions of independent runs and/or sub-populations.
        seed, generator: the random source (default ``seed=0``); the same seed gives the same run
            on the same device.
        device, dtype: default to those of the bounds when they are tensors, else CPU and the
            default dtype.
    """

    name: str = "optimizer"
    phases_per_generation: int = 1
    min_pop_size: int = 2
    defaults: dict[str, Any] = {}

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
        unknown = set(params) - set(self.defaults)
        if unknown:
            name = sorted(unknown)[0]
            known = ", ".join(sorted(self.defaults)) or "none"
            raise ValueError(f"unknown parameter {name!r} for {self.name} (known: {known})")
        self.params: dict[str, Any] = {**self.defaults, **params}
        self._validate_params(self.params)
        self.box = Box(lower, upper, dim=dim, batch_shape=batch_shape, device=device, dtype=dtype)
        self.pop_size = pop_size
        self.iters = iters
        self.generator = make_generator(seed, generator, self.box.lower.device)
        self.state: State = {}
        self.best: State = {}
        self.generation = 0
        self.phase = 0
        self.evaluations = 0
        self._pending: torch.Tensor | None = None
        self._history: list[torch.Tensor] = []
        self._hooks: OrderedDict[int, GenerationHook] = OrderedDict()

    # --- algorithm interface -------------------------------------------------------------
    def _validate_params(self, params: dict[str, Any]) -> None:
        """Raise ``ValueError`` naming a bad hyper-parameter."""
        for key, value in params.items():
            if isinstance(self.defaults.get(key), float):
                check_finite_number(key, value)

    def _initialize(self, x: torch.Tensor, f: torch.Tensor) -> State:
        return {"x": x, "f": f}

    def _propose(self, state: State, phase: int) -> tuple[torch.Tensor, State]:
        raise NotImplementedError

    def _accept(self, state: State, phase: int, x: torch.Tensor, f: torch.Tensor) -> State:
        return {**state, "x": x, "f": f}

    # --- conveniences for algorithms -----------------------------------------------------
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

    def rand(self, *shape: int) -> torch.Tensor:
        return random.rand(shape, self.generator, device=self.device, dtype=self.dtype)

    @property
    def best_x(self) -> torch.Tensor:
        """Best position found so far, ``(*batch, D)``."""
        if not self.best:
            raise RuntimeError("no generation has been evaluated yet")
        return self.best["x"]

    @property
    def best_f(self) -> torch.Tensor:
        """Best fitness found so far, ``(*batch,)``."""
        if not self.best:
            raise RuntimeError("no generation has been evaluated yet")
        return self.best["f"]

    @property
    def history(self) -> torch.Tensor:
        """Best-so-far fitness after each completed generation, ``(generations, *batch)``."""
        if not self._history:
            return torch.empty((0, *self.batch_shape), device=self.device, dtype=self.dtype)
        return torch.stack(self._history)

    # --- ask / tell -----------------------------------------------------------------------
    def ask(self) -> torch.Tensor:
        """Candidates to evaluate next, ``(*batch, M, D)`` (``M = N`` for every algorithm here).

        Asking twice without telling returns the same candidates.
        """
        if self._pending is None:
            if self.generation == 0:
                x = self.box.uniform(self.pop_size, self.generator)
            else:
                x, self.state = self._propose(self.state, self.phase)
            self._pending = x
        return self._pending

    def tell(self, fitness: torch.Tensor, *, best_fitness: torch.Tensor | None = None) -> None:
        """Report the fitness ``(*batch, M)`` of the last asked candidates.

        ``best_fitness (*batch,)``, if given, is a fresh evaluation of :attr:`best_x` under an
        objective that changes over time (the co-evolution planner's representatives move); it
        replaces the stored best score before the comparison, so a stale score cannot keep an
        outdated best.
        """
        x = self._pending
        if x is None:
            raise RuntimeError("tell() called before ask()")
        f = self._check_fitness("fitness", fitness, x.shape[:-1])
        if best_fitness is not None:
            if not self.best:
                raise RuntimeError("best_fitness given before any generation was evaluated")
            self.best = {**self.best, "f": self._check_fitness(
                "best_fitness", best_fitness, self.batch_shape)}
        self._update_best(x, f)
        if self.generation == 0:
            self.state = self._initialize(x, f)
        else:
            self.state = self._accept(self.state, self.phase, x, f)
        self._pending = None
        self.evaluations += x.shape[-2]
        if self.generation == 0 or self.phase + 1 >= self.phases_per_generation:
            self.phase = 0
            self.generation += 1
            self._history.append(self.best["f"].clone())
            for hook in list(self._hooks.values()):
                hook(self)
        else:
            self.phase += 1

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
        if not self.best:
            self.best = {"x": cand_x, "f": cand_f}
            return
        better = cand_f < self.best["f"]
        self.best = {
            "x": torch.where(better.unsqueeze(-1), cand_x, self.best["x"]),
            "f": torch.where(better, cand_f, self.best["f"]),
        }

    # --- hooks ----------------------------------------------------------------------------
    def register_generation_hook(self, hook: GenerationHook) -> RemovableHandle:
        """Call ``hook(optimizer)`` after every completed generation (recorders, progress bars).

        Returns a handle whose ``remove()`` detaches the hook.
        """
        handle = RemovableHandle(self._hooks)
        self._hooks[handle.id] = hook
        return handle

    # --- persistence ----------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue the run exactly: state, best, history, RNG, counters."""
        def clone(d: State) -> State:
            return {k: v.clone() for k, v in d.items()}

        return {
            "algorithm": self.name,
            "params": dict(self.params),
            "pop_size": self.pop_size,
            "iters": self.iters,
            "lower": self.box.lower.clone(),
            "upper": self.box.upper.clone(),
            "generation": self.generation,
            "phase": self.phase,
            "evaluations": self.evaluations,
            "state": clone(self.state),
            "best": clone(self.best),
            "history": [h.clone() for h in self._history],
            "pending": None if self._pending is None else self._pending.clone(),
            "generator": self.generator.get_state(),
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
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

        def load(d: State) -> State:
            return {k: v.to(device=self.device).clone() for k, v in d.items()}

        self.params = dict(state_dict["params"])
        self.iters = state_dict["iters"]
        self.box = Box(state_dict["lower"].to(self.device), state_dict["upper"].to(self.device))
        self.generation = state_dict["generation"]
        self.phase = state_dict["phase"]
        self.evaluations = state_dict["evaluations"]
        self.state = load(state_dict["state"])
        self.best = load(state_dict["best"])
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
