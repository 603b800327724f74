"""What one CMA-ES generation carries: the per-entry :class:`CMAESState` and the :class:`CMAESSample`.

Every tensor has leading batch dimensions ``*B`` (independent runs, one sub-population per UAV,
...); one generation updates every entry from its own fitness, with no Python loop over entries.
The field names and their order are the checkpoint format (``strategy.<field>`` in the optimizer's
state dict), so they do not change. :func:`pick` is the per-entry select that every update step uses
to leave some entries untouched (retired ones, ones whose decomposition is not due).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

__all__ = ["CMAESSample", "CMAESState", "pick"]


@dataclass(frozen=True)
class CMAESState:
    """Everything one generation needs, per batch entry. Shapes use ``*B`` for the batch shape.

    ``mean`` is in genotype space (see :mod:`.box`: identical to the box point in the interior);
    ``best_x`` is a box point. ``C`` is ``(*B, D, D)``, or ``(*B, D)`` for the separable variant,
    whose ``B`` is ``None``. ``D`` holds the square roots of the eigenvalues of ``C`` (the standard
    deviations along the principal axes, before ``sigma``). ``generation`` counts the generations
    since the entry's last (re)start; ``iteration`` the calls to :func:`~.ask_tell.tell`.
    """

    mean: Tensor  # (*B, D)
    sigma: Tensor  # (*B,)
    C: Tensor  # (*B, D, D) or (*B, D)
    B: Tensor | None  # (*B, D, D) or None
    D: Tensor  # (*B, D)
    p_sigma: Tensor  # (*B, D)
    p_c: Tensor  # (*B, D)
    generation: Tensor  # (*B,) int64
    lam: Tensor  # (*B,) int64, current population size
    restarts: Tensor  # (*B,) int64
    evals: Tensor  # (*B,) int64, evaluations used (active rows only)
    best_f: Tensor  # (*B,)
    best_x: Tensor  # (*B, D)
    f_hist: Tensor  # (*B, H) best fitness of the last H generations, newest first (NaN: none yet)
    flat_count: Tensor  # (*B,) int64, consecutive generations with flat fitness
    done: Tensor  # (*B,) bool
    stop_flags: Tensor  # (*B,) int64, STOP_REASONS bits of the last stop (0: never stopped)
    lower: Tensor  # (*B, D)
    upper: Tensor  # (*B, D)
    mean0: Tensor  # (*B, D) genotype of the initial mean, for restarts
    sigma_init: Tensor  # (*B,)
    scale0: Tensor  # (*B, D) initial sqrt(diag C)
    iteration: int = 0

    @property
    def batch_shape(self) -> torch.Size:
        return self.sigma.shape

    @property
    def dim(self) -> int:
        return self.mean.shape[-1]


@dataclass(frozen=True)
class CMAESSample:
    """What :func:`~.ask_tell.ask` returns: ``x`` to evaluate, and what ``tell`` needs back."""

    x: Tensor  # (*B, L, D) candidates, inside the box
    z: Tensor  # (*B, L, D) standard normal draws
    y: Tensor  # (*B, L, D) y = B D z, so that geno = mean + sigma * y
    active: Tensor  # (*B, L) bool: rows that count (row < lambda of the entry, entry not done)


def pick(mask: Tensor, new: Tensor, old: Tensor) -> Tensor:
    """``new`` where the ``(*B,)`` mask holds, ``old`` elsewhere (trailing dims broadcast)."""
    return torch.where(mask.reshape(tuple(mask.shape) + (1,) * (new.ndim - mask.ndim)), new, old)
