"""``torchiso.minimize``: one call that runs any registered optimizer to the end (the scipy.optimize
manner: one public function, a result object)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import torch

from ..algorithms.registry import get_algorithm
from ..core.box import Bound
from ..core.hooks import Monitor
from ..core.optimizer import GenerationHook, Optimizer
from ..monitors.progress import ProgressBar
from .distributed import evaluate

Objective = Callable[[torch.Tensor], torch.Tensor]


@dataclass
class Result:
    """Outcome of :func:`minimize`.

    ``best_x (*batch, D)``, ``best_f (*batch,)``, ``history (iters, *batch)`` the best-so-far
    fitness after each generation, ``evaluations`` objective evaluations per batch entry,
    ``seconds`` wall time of the loop.
    """

    best_x: torch.Tensor
    best_f: torch.Tensor
    history: torch.Tensor
    evaluations: int
    seconds: float
    optimizer: Optimizer


def minimize(
    objective: Objective,
    lower: Bound,
    upper: Bound,
    algorithm: str = "iso",
    pop_size: int = 30,
    iters: int = 500,
    *,
    dim: int | None = None,
    batch_shape: Sequence[int] = (),
    seed: int | None = 0,
    generator: torch.Generator | None = None,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
    callback: GenerationHook | None = None,
    monitors: Sequence[Monitor] = (),
    progress: bool = False,
    x0: torch.Tensor | None = None,
    **params: Any,
) -> Result:
    """Minimise ``objective: (*batch, N, D) -> (*batch, N)`` inside the box ``[lower, upper]``.

    ``batch_shape`` holds independent runs (and/or sub-populations); every batch entry has its own
    best. ``callback(optimizer)`` runs after every generation, and so do the ``monitors``
    (:class:`~torchiso.core.hooks.Monitor`: a Rerun recorder, a progress bar); ``progress`` shows a
    tqdm bar on stderr. ``x0 (K, D)`` or ``(*batch, K, D)`` seeds the initial population (a run is
    then never worse than its seeds). Extra keyword arguments are the algorithm's parameters.

    After :func:`torchiso.workflows.distributed.init` in a group of several ranks (torchrun), each
    rank evaluates its share of the candidates and the run is the single-process one on every rank.
    """
    cls = get_algorithm(algorithm)
    if generator is not None:
        seed = None
    opt = cls(lower, upper, pop_size, iters=iters, dim=dim, batch_shape=batch_shape, seed=seed,
              generator=generator, device=device, dtype=dtype, x0=x0, **params)
    if callback is not None:
        opt.register_generation_hook(callback)
    for monitor in monitors:
        opt.attach(monitor)
    bar = None
    if progress:
        bar = ProgressBar(opt.name, lambda o: f"best={o.best_f.min().item():.4g}")
        opt.attach(bar)
    start = time.perf_counter()
    try:
        while opt.generation < iters:
            x = opt.ask()
            opt.tell(evaluate(lambda c: _call(objective, c), x))
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - start
    return Result(opt.best_x, opt.best_f, opt.history, opt.evaluations, seconds, opt)


def _call(objective: Objective, x: torch.Tensor) -> torch.Tensor:
    f = objective(x)
    if not isinstance(f, torch.Tensor) or tuple(f.shape) != tuple(x.shape[:-1]):
        got = tuple(f.shape) if isinstance(f, torch.Tensor) else type(f).__name__
        raise ValueError(
            f"objective must return shape {tuple(x.shape[:-1])} (*batch, N) for input "
            f"{tuple(x.shape)}, got {got}"
        )
    return f
