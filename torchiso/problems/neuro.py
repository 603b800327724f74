"""Neuroevolution: the parameters of an ``nn.Module`` as a population ``(*batch, N, P)``.

- :class:`ParameterSpace` flattens a module's parameters (optionally its floating buffers) into one
  row of ``P`` numbers and back, gives the module's current weights as a centre and a search box
  around them, and writes a row back into the module.
- :func:`population_objective` turns a loss of one network into a population objective
  ``(*batch, N, P) -> (*batch, N)``: every row is scored by ``torch.func.functional_call`` under
  ``torch.func.vmap``, so the population is one batched computation, not a loop over individuals.
  The loss receives a *call*, ``call(*args) = module(*args)`` with that row's weights, so a
  supervised loss (``lambda f: mse(f(X), Y)``) and an environment rollout (a loop over time steps
  that calls ``f(observation)``) are written the same way. The objective is differentiable in the
  rows, so :func:`torchiso.workflows.polish.polish` can train the population by gradient too.
- :func:`load_best_hook` is a generation hook that keeps the module holding the best row so far.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import torch
from torch import nn
from torch.func import functional_call, vmap

Objective = Callable[[torch.Tensor], torch.Tensor]
#: ``loss_fn(call) -> scalar``: ``call(*args, **kwargs)`` runs the module with one row's weights
LossFn = Callable[[Callable[..., Any]], torch.Tensor]


class ParameterSpace:
    """The flat coordinates of a module's parameters: names, shapes and dtypes, in a fixed order.

    Order is ``module.named_parameters()`` (shared parameters once), then, with
    ``include_buffers=True``, the floating-point ``named_buffers()`` (integer buffers such as
    BatchNorm's ``num_batches_tracked`` cannot be searched and stay the module's own). Rows use the
    promoted floating dtype of those tensors and the module's device at construction.
    """

    def __init__(self, module: nn.Module, *, include_buffers: bool = False) -> None:
        if not isinstance(module, nn.Module):
            raise ValueError(f"module must be a torch.nn.Module, got {type(module).__name__}")
        tensors = list(module.named_parameters())
        if include_buffers:
            tensors += [(n, b) for n, b in module.named_buffers() if b.is_floating_point()]
        tensors = [(n, t) for n, t in tensors if t.is_floating_point()]
        if not tensors:
            raise ValueError("module has no floating-point parameters to search")
        self.names: tuple[str, ...] = tuple(n for n, _ in tensors)
        self.shapes: tuple[torch.Size, ...] = tuple(t.shape for _, t in tensors)
        self.dtypes: tuple[torch.dtype, ...] = tuple(t.dtype for _, t in tensors)
        self.numels: tuple[int, ...] = tuple(t.numel() for _, t in tensors)
        self.include_buffers = include_buffers
        dtype = self.dtypes[0]
        for d in self.dtypes[1:]:
            dtype = torch.promote_types(dtype, d)
        self.dtype: torch.dtype = dtype
        self.device: torch.device = tensors[0][1].device
        self._center = self.flatten({n: t.detach() for n, t in tensors})

    @property
    def size(self) -> int:
        """``P``, the number of coordinates of a row."""
        return sum(self.numels)

    def flatten(self, tensors: dict[str, torch.Tensor]) -> torch.Tensor:
        """``{name: (*lead, *shape)}`` to rows ``(*lead, P)`` (every name of the space must be there)."""
        missing = [n for n in self.names if n not in tensors]
        if missing:
            raise ValueError(f"tensors lack {missing[0]!r} of the parameter space")
        first = tensors[self.names[0]]
        lead = first.shape[: first.ndim - len(self.shapes[0])]
        parts = []
        for name, shape in zip(self.names, self.shapes, strict=True):
            t = tensors[name]
            if tuple(t.shape) != (*lead, *shape):
                raise ValueError(f"{name} has shape {tuple(t.shape)}, expected {(*lead, *shape)}")
            parts.append(t.reshape(*lead, -1).to(self.dtype))
        return torch.cat(parts, dim=-1)

    def unflatten(self, rows: torch.Tensor) -> dict[str, torch.Tensor]:
        """Rows ``(*lead, P)`` to ``{name: (*lead, *shape)}``, each in its tensor's own dtype."""
        self._check_rows("rows", rows)
        lead = rows.shape[:-1]
        out = {}
        for name, shape, dtype, part in zip(
            self.names, self.shapes, self.dtypes, rows.split(self.numels, dim=-1), strict=True
        ):
            out[name] = part.reshape(*lead, *shape).to(dtype)
        return out

    def center(self) -> torch.Tensor:
        """The module's weights when the space was made, ``(P,)`` (a copy)."""
        return self._center.clone()

    def box(
        self, spread: float = 1.0, *, floor: float = 0.1, radius: float | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """A search box ``(lower, upper)``, each ``(P,)``, around :meth:`center`.

        Default: centre ± ``spread * max(s, floor)`` where ``s`` is the largest ``|w|`` *of each
        tensor* (one half-width per tensor, not per weight: a per-weight scale would freeze the
        weights that happen to start near zero, and every zero-initialised bias). With PyTorch's
        default initialisation ``s`` is the layer's init bound ``1/sqrt(fan_in)``, so ``spread=1``
        lets each weight reach twice that bound. ``floor`` gives all-zero tensors a width.
        ``radius`` instead gives one fixed half-width for every coordinate.
        """
        if radius is not None:
            _positive("radius", radius)
            half = torch.full_like(self._center, float(radius))
        else:
            _positive("spread", spread)
            _positive("floor", floor)
            scales = [max(p.abs().max().item(), float(floor)) * float(spread)
                      for p in self._center.split(self.numels)]
            half = torch.repeat_interleave(
                torch.tensor(scales, dtype=self.dtype, device=self.device),
                torch.tensor(self.numels, device=self.device),
            )
        return self._center - half, self._center + half

    def load_(self, module: nn.Module, row: torch.Tensor) -> nn.Module:
        """Write ``row (P,)`` into ``module``'s parameters (and buffers) in place; returns it."""
        if not (isinstance(row, torch.Tensor) and row.shape == (self.size,)):
            got = tuple(row.shape) if isinstance(row, torch.Tensor) else type(row).__name__
            raise ValueError(f"row must have shape ({self.size},), got {got}")
        values = self.unflatten(row)
        own = dict(module.named_parameters())
        if self.include_buffers:
            own.update(module.named_buffers())
        with torch.no_grad():
            for name, value in values.items():
                if name not in own or own[name].shape != value.shape:
                    raise ValueError(f"module has no tensor {name!r} of shape {tuple(value.shape)}")
                own[name].copy_(value)
        return module

    def _check_rows(self, name: str, rows: object) -> None:
        if not isinstance(rows, torch.Tensor) or rows.ndim < 1 or rows.shape[-1] != self.size:
            got = tuple(rows.shape) if isinstance(rows, torch.Tensor) else type(rows).__name__
            raise ValueError(f"{name} must have shape (*batch, N, {self.size}), got {got}")

    def __repr__(self) -> str:
        return f"ParameterSpace(P={self.size}, tensors={len(self.names)}, dtype={self.dtype})"


def population_objective(
    module: nn.Module,
    loss_fn: LossFn,
    space: ParameterSpace,
    *,
    chunk_size: int | None = None,
    maximize: bool = False,
    randomness: str = "error",
) -> Objective:
    """The objective ``x (*batch, N, P) -> (*batch, N)`` that scores each row by ``loss_fn``.

    ``loss_fn(call)`` gets ``call``, the module with one row's weights (``call(*args, **kwargs)``
    is ``module(*args, **kwargs)``), and returns a scalar. It runs under ``vmap``, so it is written
    for one network and must avoid data-dependent Python control flow (use ``torch.where`` masks,
    not ``if``/``break`` on tensor values). ``chunk_size`` bounds how many rows run at once (memory);
    ``maximize=True`` returns ``-loss_fn`` (for returns/rewards); ``randomness`` is vmap's
    (``"error"``, ``"different"`` or ``"same"``) for losses that draw random numbers.
    Tensors of the module outside the space (buffers, unless included) are shared by all rows.
    """
    if not isinstance(module, nn.Module):
        raise ValueError(f"module must be a torch.nn.Module, got {type(module).__name__}")
    if not callable(loss_fn):
        raise ValueError(f"loss_fn must be callable, got {type(loss_fn).__name__}")
    if not isinstance(space, ParameterSpace):
        raise ValueError(f"space must be a ParameterSpace, got {type(space).__name__}")
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(chunk_size, int)
                                   or chunk_size < 1):
        raise ValueError(f"chunk_size must be a positive integer or None, got {chunk_size!r}")
    if randomness not in ("error", "different", "same"):
        raise ValueError(f"randomness must be 'error', 'different' or 'same', got {randomness!r}")
    sign = -1.0 if maximize else 1.0

    def one(params: dict[str, torch.Tensor]) -> torch.Tensor:
        def call(*args: Any, **kwargs: Any) -> Any:
            return functional_call(module, params, args, kwargs)

        value = loss_fn(call)
        if not isinstance(value, torch.Tensor) or value.numel() != 1:
            got = tuple(value.shape) if isinstance(value, torch.Tensor) else type(value).__name__
            raise ValueError(f"loss_fn must return a scalar tensor per network, got {got}")
        return value.reshape(())

    batched = vmap(one, chunk_size=chunk_size, randomness=randomness)

    def objective(x: torch.Tensor) -> torch.Tensor:
        space._check_rows("x", x)
        if x.ndim < 2:
            raise ValueError(f"x must have shape (*batch, N, {space.size}), got {tuple(x.shape)}")
        if x.device != space.device:
            raise ValueError(f"x is on {x.device} but the module is on {space.device}")
        lead = x.shape[:-1]
        flat = x.reshape(-1, space.size)
        values = batched(space.unflatten(flat))
        return (sign * values).reshape(lead).to(x.dtype)

    return objective


def load_best_hook(module: nn.Module, space: ParameterSpace) -> Callable[[Any], None]:
    """A generation hook that loads the optimizer's best-so-far row into ``module``.

    Use with ``optimizer.register_generation_hook`` or ``minimize(callback=...)``. With a batch of
    runs (``best_x (*batch, P)``) it loads the best entry over the whole batch. The module then
    always holds the best weights found, also when the loop is stopped early by an exception.
    """

    def hook(optimizer: Any) -> None:
        best_x = optimizer.best_x.reshape(-1, space.size)
        best_f = optimizer.best_f.reshape(-1)
        key = torch.nan_to_num(best_f, nan=math.inf)
        space.load_(module, best_x[int(torch.argmin(key))].to(space.device))

    return hook


def _positive(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) \
            or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
