"""``torchiso.minimize``: one call that runs any registered optimizer to the end (the scipy.optimize
manner: one public function, a result object), on an objective and its box or on a
:class:`~torchiso.problems.Problem` (which carries both). A
:class:`~torchiso.core.stop.StopFlag` ends the run after the running generation."""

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
from ..core.stop import StopFlag
from ..monitors.progress import ProgressBar
from ..problems import Problem
from .distributed import evaluate
from .polish import PolishResult, polish

Objective = Callable[[torch.Tensor], torch.Tensor]


@dataclass
class Result:
    """Outcome of :func:`minimize`.

    ``best_x (*batch, D)``, ``best_f (*batch,)``, ``history (iters, *batch)`` the best-so-far
    fitness after each generation (before polishing), ``evaluations`` objective evaluations per
    batch entry, ``seconds`` wall time of the loop (polishing included), ``polished`` what the
    gradient polish did (``None`` without ``polish=``), ``interrupted`` whether a ``stop`` request
    ended the run early (it is then not polished).
    """

    best_x: torch.Tensor
    best_f: torch.Tensor
    history: torch.Tensor
    evaluations: int
    seconds: float
    optimizer: Optimizer
    polished: PolishResult | None = None
    interrupted: bool = False


def minimize(
    objective: Objective | Problem,
    lower: Bound | None = None,
    upper: Bound | None = None,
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
    polish: int = 0,
    polish_objective: Objective | None = None,
    until: Callable[[Optimizer], bool] | None = None,
    stop: StopFlag | None = None,
    **params: Any,
) -> Result:
    """Minimise ``objective: (*batch, N, D) -> (*batch, N)`` inside the box ``[lower, upper]``, or
    a :class:`~torchiso.problems.Problem` given in place of the three (``minimize(problem,
    algorithm=...)``: its ``bounds()`` and ``objective``).

    ``batch_shape`` holds independent runs (and/or sub-populations); every batch entry has its own
    best. ``callback(optimizer)`` runs after every generation, and so do the ``monitors``
    (:class:`~torchiso.core.hooks.Monitor`: a Rerun recorder, a progress bar); ``progress`` shows a
    tqdm bar on stderr. ``x0 (K, D)`` or ``(*batch, K, D)`` seeds the initial population (a run is
    then never worse than its seeds). ``polish=K`` runs ``K`` steps of projected Adam from each
    batch entry's best (:func:`~torchiso.workflows.polish.polish`, scipy's ``polish``) on
    ``polish_objective`` (a differentiable surrogate; default ``objective``), keeping a point only
    where ``objective`` scores it lower. ``until(optimizer) -> bool``, checked after every
    generation, ends an open-ended run early (``iters`` is then the horizon of the schedules and the
    most generations); so does a request on ``stop`` (a :class:`~torchiso.core.stop.StopFlag`),
    read after every generation and its hooks, which marks the result ``interrupted``. Extra
    keyword arguments are the algorithm's parameters.

    After :func:`torchiso.workflows.distributed.init` in a group of several ranks (torchrun), each
    rank evaluates its share of the candidates and the run is the single-process one on every rank.
    """
    if isinstance(objective, Problem):
        if lower is not None or upper is not None:
            raise ValueError("minimize(problem): the box is the problem's bounds(); give no "
                             "lower/upper (and the algorithm by keyword)")
        lower, upper = objective.bounds()
        objective = objective.objective
    elif lower is None or upper is None:
        raise ValueError("minimize(objective, lower, upper): give the box, or a Problem")
    if stop is not None and not isinstance(stop, StopFlag):
        raise TypeError(f"stop must be a StopFlag, got {type(stop).__name__}")
    cls = get_algorithm(algorithm)
    if isinstance(polish, bool) or not isinstance(polish, int) or polish < 0:
        raise ValueError(f"polish must be a number of steps >= 0, got {polish!r}")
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
    interrupted = False
    try:
        while opt.generation < iters:
            x = opt.ask()
            opt.tell(evaluate(lambda c: _call(objective, c), x))
            if stop is not None and stop.requested and opt.phase == 0:
                interrupted = True
                break
            if until is not None and until(opt):
                break
    finally:
        if bar is not None:
            bar.close()
    best_x, best_f, evaluations, polished = opt.best_x, opt.best_f, opt.evaluations, None
    if polish and not interrupted:
        polished = polish_best(objective, polish_objective, opt, polish)
        better = polished.f.squeeze(-1) < best_f
        best_x = torch.where(better.unsqueeze(-1), polished.x.squeeze(-2), best_x)
        best_f = torch.where(better, polished.f.squeeze(-1), best_f)
        evaluations += polish_evaluations(polish, polish_objective is not None)
    seconds = time.perf_counter() - start
    return Result(best_x, best_f, opt.history, evaluations, seconds, opt, polished, interrupted)


def polish_best(objective: Objective, surrogate: Objective | None, opt: Optimizer,
                steps: int) -> PolishResult:
    """Polish each batch entry's best of ``opt`` (``(*batch, 1, D)`` rows) in its box."""
    with torch.enable_grad():
        return polish(surrogate or objective, opt.best_x.unsqueeze(-2).detach(), opt.box.lower,
                      opt.box.upper, steps=steps, keep=objective if surrogate is not None else None)


def polish_evaluations(steps: int, surrogate: bool) -> int:
    """Objective evaluations of a polish per row: one gradient evaluation a step (two with a
    surrogate: it and the kept objective), and the final scoring."""
    return steps * (2 if surrogate else 1) + 1


def _call(objective: Objective, x: torch.Tensor) -> torch.Tensor:
    f = objective(x)
    if not isinstance(f, torch.Tensor) or tuple(f.shape) != tuple(x.shape[:-1]):
        got = tuple(f.shape) if isinstance(f, torch.Tensor) else type(f).__name__
        raise ValueError(
            f"objective must return shape {tuple(x.shape[:-1])} (*batch, N) for input "
            f"{tuple(x.shape)}, got {got}"
        )
    return f
