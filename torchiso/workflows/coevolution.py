"""Cooperative co-evolution of a :class:`~torchiso.problems.cooperative.CooperativeProblem`
(Potter and De Jong's scheme; paper §2.3, Fig. 5): :class:`CoEvolution`.

One optimizer of shape ``(*runs, P, N, D)``: the ``P`` parts are one more batch axis, so every
sub-population evolves on its own with its own best, and the parts meet only in the fitness. The
representatives are the optimizer's best per part; before the first round has a best, each part's
best-alone individual (the problem's ``fitness(x, None)``). Because the representatives move, the
stored bests are re-scored against them in every round
(:meth:`~torchiso.core.optimizer.Optimizer.rescore_best` before ``tell``): a best found under old
partners cannot persist on a stale score. Candidates are evaluated in chunks along ``N``
(:func:`~torchiso.core.memory.items_per_chunk`) and across the ranks of a process group
(:func:`~torchiso.workflows.distributed.evaluate`); neither changes a result. A
:class:`~torchiso.core.stop.StopFlag` ends :meth:`CoEvolution.run` after the running generation.
:meth:`CoEvolution.state_dict` is the optimizer's state and the wall time spent. Choices:
``docs/MODEL.md``, "Co-evolution of a cooperative problem".
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import torch
from torch import Tensor

from ..algorithms.registry import get_algorithm
from ..core.hooks import Observable
from ..core.memory import items_per_chunk
from ..core.optimizer import Optimizer
from ..core.rows import gather_rows
from ..core.stop import StopFlag
from ..problems.cooperative import CooperativeProblem
from .distributed import evaluate


class CoEvolution(Observable):
    """The co-evolution loop over ``problem`` (see the module docstring).

    Args:
        problem: a :class:`~torchiso.problems.cooperative.CooperativeProblem` (``P`` parts).
        algorithm, pop_size, iters: the engine (any registered optimizer), ``N`` per part, the
            generations.
        runs: independent runs as one more leading batch dimension (``None``: a single run).
        seed, generator: the random source.
        chunk_size: candidates per evaluation call; default what fits in ``max_memory`` bytes
            (default a quarter of the device's free memory) at ``bytes_per_item`` bytes per
            candidate index (all runs and parts together); without either, the whole population.
        x0: seeds of the optimizer, ``(P, K, D)`` or ``(*runs, P, K, D)``.
        stop: the flag that ends :meth:`run` (default a new one, :attr:`stop`).
        **params: the algorithm's hyper-parameters.

    ``step()`` runs one generation; hooks and monitors are called after each with this loop.
    """

    def __init__(
        self,
        problem: CooperativeProblem,
        algorithm: str = "iso",
        pop_size: int = 50,
        iters: int = 100,
        *,
        runs: int | None = None,
        seed: int | None = 0,
        generator: torch.Generator | None = None,
        chunk_size: int | None = None,
        max_memory: int | None = None,
        bytes_per_item: float | None = None,
        x0: Tensor | None = None,
        stop: StopFlag | None = None,
        **params: Any,
    ) -> None:
        if runs is not None and (isinstance(runs, bool) or not isinstance(runs, int) or runs < 1):
            raise ValueError(f"runs must be a positive integer, got {runs!r}")
        if stop is not None and not isinstance(stop, StopFlag):
            raise TypeError(f"stop must be a StopFlag, got {type(stop).__name__}")
        self.problem = problem
        lower, upper = problem.bounds()  # (P, D)
        batch_shape = (*(() if runs is None else (runs,)), problem.n_parts)
        self.optimizer: Optimizer = get_algorithm(algorithm)(
            lower, upper, pop_size, iters=iters, batch_shape=batch_shape, seed=seed,
            generator=generator if seed is None else None, x0=x0, **params)
        self.chunk_size: int | None = None  # None: the whole population in one call
        if chunk_size is not None or bytes_per_item is not None:
            self.chunk_size = items_per_chunk(chunk_size, max_memory, bytes_per_item=bytes_per_item or 0.0,
                                              device=self.optimizer.device)
        elif max_memory is not None:
            raise ValueError("max_memory needs bytes_per_item, what one candidate costs in bytes")
        self.iters = iters
        self.stop = StopFlag() if stop is None else stop
        self.seconds = 0.0  # wall time spent in step(), over every session of this run
        self._init_hooks()
        self.optimizer.register_generation_hook(lambda _: self._run_generation_hooks())

    @property
    def generation(self) -> int:
        return self.optimizer.generation

    @property
    def representatives(self) -> Tensor:
        """The optimizer's best per part, ``(*runs, P, D)``."""
        return self.optimizer.best_x

    def fitness(self, x: Tensor) -> tuple[Tensor, Tensor | None]:
        """The co-evolution fitness of candidates ``x (*runs, P, M, D)`` and a fresh score of the
        stored bests (``None`` before the first generation), chunked and sharded."""
        p = self.problem
        if self.optimizer.generation == 0:
            alone = self._chunked(lambda c: p.fitness(c, None)[0], x)
            reps = gather_rows(x, alone.argmin(dim=-1, keepdim=True)).squeeze(-2)
            return self._chunked(lambda c: p.fitness(c, reps)[0], x), None
        reps = self.optimizer.best_x
        fresh: list[Tensor] = []

        def round_(c: Tensor) -> Tensor:
            f, f_reps = p.fitness(c, reps)
            fresh.append(f_reps)
            return f

        f = self._chunked(round_, x)
        if not fresh:  # this rank's share was empty: the representatives' score all the same
            fresh.append(p.fitness(x[..., :1, :], reps)[1])
        return f, fresh[-1]

    def _chunked(self, fn: Callable[[Tensor], Tensor], x: Tensor) -> Tensor:
        return evaluate(lambda share: self._in_chunks(fn, share), x)

    def _in_chunks(self, fn: Callable[[Tensor], Tensor], x: Tensor) -> Tensor:
        m = x.shape[-2]
        if self.chunk_size is None or self.chunk_size >= m:
            return fn(x)
        return torch.cat([fn(x[..., i : i + self.chunk_size, :])
                          for i in range(0, m, self.chunk_size)], dim=-1)

    def step(self) -> None:
        """One generation (its evaluation rounds); the hooks run at its end."""
        opt = self.optimizer
        start = time.perf_counter()
        target = opt.generation + 1
        try:
            while opt.generation < target:
                x = opt.ask()
                f, fresh = self.fitness(x)
                if fresh is not None:
                    opt.rescore_best(fresh)
                opt.tell(f)
        finally:
            self.seconds += time.perf_counter() - start

    def run(self) -> bool:
        """Generations up to ``iters`` (from where a loaded state left off); returns whether the
        run stopped early: the :attr:`stop` flag read after a generation, or a
        ``KeyboardInterrupt`` after the first (one during the first propagates)."""
        try:
            while self.optimizer.generation < self.iters:
                self.step()
                if self.stop.requested:
                    return True
        except KeyboardInterrupt:
            if self.optimizer.generation == 0:
                raise
            return True
        return False

    def state_dict(self) -> dict[str, Any]:
        """The optimizer's ``state_dict`` and the wall time spent."""
        return {"optimizer": self.optimizer.state_dict(), "seconds": self.seconds}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.optimizer.load_state_dict(state_dict["optimizer"])
        self.seconds = float(state_dict["seconds"])

    def __repr__(self) -> str:
        shape = (*self.optimizer.batch_shape, self.optimizer.pop_size, self.optimizer.dim)
        return (f"CoEvolution({self.optimizer.name}, parts={self.problem.n_parts}, "
                f"shape={shape}, chunk_size={self.chunk_size})")


__all__ = ["CoEvolution"]
