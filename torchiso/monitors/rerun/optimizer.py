"""Rows of any optimizer in a recording: the best fitness of every batch entry (``/fitness/<prefix>``),
the changing parameters the algorithm publishes (``dynamic_params()``, under ``/params/<prefix>``),
events when the best improves, and the run's settings as recording properties."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from .stream import color, to_numpy

if TYPE_CHECKING:
    from ...core.optimizer import Optimizer
    from .recorder import RerunRecorder

ParamsFn = Callable[["Optimizer"], Mapping[str, float]]


def scalar_params(values: Mapping[str, Any]) -> dict[str, float]:
    """The published parameters as series values: numbers as they are; a tensor with one value
    per batch entry as its mean (one series per parameter)."""
    out = {}
    for k, v in values.items():
        if isinstance(v, torch.Tensor):
            v = v.double().mean().item()
        out[k] = float(v)
    return out


class OptimizerRows:
    """The rows of one optimizer in a recording: a :class:`~torchiso.core.hooks.Monitor` (what
    :meth:`RerunRecorder.attach` attaches to an optimizer)."""

    def __init__(self, recorder: RerunRecorder, prefix: str, params_fn: ParamsFn | None,
                 start: float | None = None) -> None:
        self.recorder = recorder
        self.prefix = prefix
        self.params_fn = params_fn
        self.optimizer_id: int | None = None
        self.start = time.perf_counter() if start is None else start
        self.best = math.inf

    def on_attach(self, optimizer: Optimizer) -> None:
        recorder, prefix = self.recorder, self.prefix
        self.optimizer_id = id(optimizer)
        entries = math.prod(optimizer.batch_shape)
        if entries == 1:
            names = ["best"]
        else:
            idx = np.ndindex(*optimizer.batch_shape)
            names = [f"best[{','.join(map(str, i))}]" for i in idx]
        self.fitness_entity = f"fitness/{prefix}"
        self.params_entity = f"params/{prefix}"
        recorder.style(self.fitness_entity, names, [color(i) for i in range(entries)])
        seed = optimizer.generator.initial_seed()
        recorder.set_property(f"{prefix}.run", {
            "algorithm": optimizer.name, "seed": seed, "pop_size": optimizer.pop_size,
            "dim": optimizer.dim, "iters": optimizer.iters,
            "batch_shape": str(tuple(optimizer.batch_shape)), "device": str(optimizer.device),
            "dtype": str(optimizer.dtype)})
        recorder.set_property(f"{prefix}.params", dict(optimizer.params))
        recorder.event(f"{prefix}: {optimizer!r}, seed {seed}")

    def on_generation(self, optimizer: Optimizer) -> None:
        rec = self.recorder
        if rec.closed:
            return
        g = optimizer.generation
        if not rec.should_log(g, g == optimizer.iters):
            return
        rr = rec.rr
        best = to_numpy(optimizer.best_f).reshape(-1)
        rec.set_time(g, time.perf_counter() - self.start)
        rec.stream.log(self.fitness_entity, rr.Scalars(best))
        values = scalar_params(optimizer.dynamic_params())
        if self.params_fn is not None:
            values.update({k: float(v) for k, v in self.params_fn(optimizer).items()})
        if values:
            keys = list(values)
            rec.style(self.params_entity, keys, [color(i) for i in range(len(keys))])
            rec.stream.log(self.params_entity, rr.Scalars(np.array([values[k] for k in keys])))
        k = int(np.argmin(best))
        if best[k] < self.best:
            where = f" (entry {k})" if best.size > 1 else ""
            rec.event(f"{self.prefix} generation {g}: new best {best[k]:.6g}{where}")
            self.best = float(best[k])
        if rec.sync:
            rec.stream.flush()
