"""Improved sheep optimization (ISO), paper §2.2, eqs. 16-25 and the ISO pseudo-code.

One generation moves every sheep three times and then evaluates the flock once:

1. *Bellwether's lead* (eqs. 16-19): ``X <- P - A |C P - X|`` around the bellwether ``P`` (the best
   sheep found so far), ``a`` decreasing linearly from ``a`` (2) to 0.
2. *Sheep interaction* (eqs. 20-21): each sheep ``i`` meets a random other sheep ``j``. If ``j`` is
   fitter, ``i`` spirals towards ``j`` (eq. 20); otherwise ``j`` spirals towards ``i`` (eq. 21). In
   both cases the *less fit* sheep of the pair moves, on the log spiral
   ``|R - X| e^{b l} cos(2 pi l) + centre`` with ``l ~ U[-1, 1]`` and constant ``b``.
   Fitness is the one of the last evaluation (the pseudo-code evaluates only at its line 21).
3. *Lévy flight* (eqs. 22-25): ``X <- X + levy_scale * X ⊕ Levy(beta)``, Mantegna's steps.

No greedy acceptance (the paper removes it); the bellwether is replaced when a better sheep
appears. Every move is followed by the shared clamp to the box.

Vectorizing step 2: the paper's loop updates sheep one at a time, so a sheep can be moved several
times in one generation (in its own turn and as the partner of others), each move starting from the
previous one. ``interaction="snapshot"`` (the default) computes every pair's move from the same
post-lead positions and, where several pairs move the same sheep, keeps the move of the pair that
comes last in the loop's order (:func:`~torchiso.algorithms.operators.resolve_last_writer`).
``interaction="sequential"`` runs the paper's loop literally (a Python loop over sheep, vectorized
over the batch only) as the reference the default is measured against
(``experiments/iso_interaction/run.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ...core.contract import Context, Params, PopulationState, check_choice
from ...core.optimizer import Optimizer
from ...core.rows import gather_rows
from ..operators import (
    decreasing_to_zero,
    encircle,
    levy,
    random_partners,
    resolve_last_writer,
    spiral_around,
    spiral_from,
)


@dataclass(frozen=True)
class ISOParams(Params):
    """``a`` (2.0, start of the lead coefficient, Table 2), ``spiral_b`` (1.0, the spiral constant
    ``b`` of eqs. 20-21), ``levy_beta`` (1.5, eq. 24), ``levy_scale`` (0.01, the step size
    multiplying ``X ⊕ Levy`` in eq. 22, which the paper leaves implicit; 0.01 is the convention of
    Yang's Lévy-flight codes), ``interaction`` ("snapshot" or "sequential")."""

    a: float = 2.0
    spiral_b: float = 1.0
    levy_beta: float = 1.5
    levy_scale: float = 0.01
    interaction: str = "snapshot"

    def validate(self) -> None:
        check_choice("interaction", self.interaction, ("snapshot", "sequential"))
        if not 0.0 < self.levy_beta <= 2.0:
            raise ValueError(f"levy_beta must be in (0, 2], got {self.levy_beta}")
        if self.levy_scale < 0:
            raise ValueError(f"levy_scale must be >= 0, got {self.levy_scale}")


def propose(state: PopulationState, params: ISOParams, ctx: Context) -> tuple[torch.Tensor, PopulationState]:
    """The three moves of one generation (lead, interaction, Lévy flight), each clamped to the box."""
    box, g = ctx.box, ctx.generator
    x = box.clip_(encircle(ctx.best_x.unsqueeze(-2), state.x, decreasing_to_zero(params.a, ctx), g))
    x = box.clip_(interact(x, state.f, params, g))
    step = levy(tuple(x.shape), g, beta=params.levy_beta, device=x.device, dtype=x.dtype)
    x = box.clip_(x.addcmul_(x, step, value=params.levy_scale))
    return x, state


def dynamic(state: PopulationState, params: ISOParams, ctx: Context) -> dict[str, float]:
    return {"a": decreasing_to_zero(params.a, ctx)}


def interact(x: torch.Tensor, f: torch.Tensor, params: ISOParams, g: torch.Generator) -> torch.Tensor:
    """The sheep interaction of eqs. 20-21 on ``x (*batch, N, D)`` with fitness ``f (*batch, N)``."""
    n = x.shape[-2]
    batch = tuple(x.shape[:-2])
    j = random_partners(batch, n, g, x.device)  # (*batch, N)
    l = 2.0 * torch.rand(  # noqa: E741
        (*batch, n, 1), generator=g, device=x.device, dtype=x.dtype
    ) - 1.0
    partner_fitter = torch.gather(f, -1, j) < f  # (*batch, N)
    b = params.spiral_b
    if params.interaction == "sequential":
        return _interact_sequential(x, j, l, partner_fitter, b)
    r = gather_rows(x, j)
    i = torch.arange(n, device=x.device).expand_as(j)
    # the less fit sheep of pair (i, j) spirals around the fitter one: i around j (eq. 20)
    # if j is fitter, else j around i (eq. 21); the radius |r - x| is the same either way.
    # The centres are rows of x, selected by index (a where over (N, D) is slower), and a
    # temporary: freed before the merge below needs its room
    centre_rows = torch.where(partner_fitter, j, i)
    proposals = spiral_from(r.sub_(x).abs_(), gather_rows(x, centre_rows), l, b)
    targets = torch.where(partner_fitter, i, j)
    return resolve_last_writer(x, targets, proposals)


def _interact_sequential(
    x: torch.Tensor, j: torch.Tensor, l: torch.Tensor, partner_fitter: torch.Tensor, b: float  # noqa: E741
) -> torch.Tensor:
    """The paper's loop (lines 9-17), one sheep after another; reference only."""
    x = x.clone()
    n = x.shape[-2]
    for i in range(n):
        ji = j[..., i]  # (*batch,)
        xi = x[..., i, :]
        rj = gather_rows(x, ji.unsqueeze(-1)).squeeze(-2)
        li = l[..., i, :]
        fitter = partner_fitter[..., i].unsqueeze(-1)
        new_i = torch.where(fitter, spiral_around(rj, xi, li, b), xi)
        new_j = torch.where(fitter, rj, spiral_around(xi, rj, li, b))
        x[..., i, :] = new_i
        x.scatter_(-2, ji.unsqueeze(-1).unsqueeze(-1).expand(*ji.shape, 1, x.shape[-1]),
                   new_j.unsqueeze(-2))
    return x


class ISO(Optimizer):
    """Improved sheep optimization; parameters: :class:`ISOParams`."""

    name = "iso"
    Params = ISOParams
    propose = staticmethod(propose)
    dynamic = staticmethod(dynamic)


__all__ = ["ISO", "ISOParams", "interact", "propose"]
