"""Improved sheep optimization (ISO), paper §2.2, eqs. 16-25 and the ISO pseudo-code.

One generation moves every sheep three times and then evaluates the flock once:

1. *Bellwether's lead* (eqs. 16-19): ``X <- P - A |C P - X|`` around the bellwether ``P`` (the best
   sheep found so far), ``a`` decreasing linearly from ``a`` (2) to 0.
2. *Sheep interaction* (eqs. 20-21): in each random pair the less fit sheep moves on the log spiral
   ``|R - X| e^{b l} cos(2 pi l) + centre`` around the fitter one, ``l ~ U[-1, 1]``, constant ``b``.
3. *Lévy flight* (eqs. 22-25): ``X <- X + levy_scale * X ⊕ Levy(beta)``, Mantegna's steps.

No greedy acceptance (the paper removes it); every move is followed by the shared clamp to the box.
Key choice: ``interaction="snapshot"`` (default) computes every pair's move from the same post-lead
positions and keeps the last writer of the paper's loop
(:func:`~torchiso.algorithms.operators.resolve_last_writer`); ``"sequential"`` runs the loop
literally. The readings and the vectorisation: docs/MODEL.md, "ISO — eqs. 16-25".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from ...core.blocks import map_rows, update_rows
from ...core.contract import Context, Params, PopulationState, check_choice
from ...core.optimizer import Optimizer
from ...core.rows import gather_rows
from ..operators import (
    decreasing_to_zero,
    encircle,
    last_writers,
    levy,
    random_partners,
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
    return moves(state, params, ctx, lead=encircle, levy_length=paper_levy_length), state


def paper_levy_length(x: torch.Tensor, leader: torch.Tensor) -> torch.Tensor:
    """Eq. 22's ``X ⊕ Levy``: the step is the position itself times the Lévy draw."""
    return x


Lead = Callable[[torch.Tensor, torch.Tensor, float, torch.Generator], torch.Tensor]
LevyLength = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def moves(state: PopulationState, params: ISOParams, ctx: Context, *, lead: Lead,
          levy_length: LevyLength) -> torch.Tensor:
    """Lead, interaction and Lévy flight with the given lead move ``lead(leader, x, a, g)`` and
    Lévy step length ``levy_length(x, leader)`` (what multiplies the draw), each clamped to the box;
    the ISO variants differ only in these two.

    The lead and the flight run one block of rows at a time (:mod:`~torchiso.core.blocks`); the
    interaction, whose pairs span the flock, reads the whole post-lead flock and writes its
    result in blocks, and the flight moves that result in place."""
    box, g, n = ctx.box, ctx.generator, state.x.shape[-2]
    leader = ctx.best_x.unsqueeze(-2)
    a = decreasing_to_zero(params.a, ctx)
    x = map_rows(lambda s: box.clip_(lead(leader, state.x[..., s, :], a, g)), n, ctx.rows, split=True)
    x = box.clip_(interact(x, state.f, params, g, rows=ctx.rows))
    length = levy_length(x, leader)  # (*batch, N or 1, D)

    def fly(s: slice) -> None:
        xs = x[..., s, :]
        step = levy(tuple(xs.shape), g, beta=params.levy_beta, device=x.device, dtype=x.dtype)
        box.clip_(xs.addcmul_(length if length.shape[-2] == 1 else length[..., s, :], step,
                              value=params.levy_scale))

    update_rows(fly, x, ctx.rows, split=True)
    return x


def dynamic(state: PopulationState, params: ISOParams, ctx: Context) -> dict[str, float]:
    return {"a": decreasing_to_zero(params.a, ctx)}


def interact(x: torch.Tensor, f: torch.Tensor, params: ISOParams, g: torch.Generator, *,
             rows: int | None = None) -> torch.Tensor:
    """The sheep interaction of eqs. 20-21 on ``x (*batch, N, D)`` with fitness ``f (*batch, N)``;
    a new tensor, written ``rows`` rows at a time (all at once by default)."""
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
    i = torch.arange(n, device=x.device).expand_as(j)
    # the less fit sheep of pair (i, j) spirals around the fitter one: i around j (eq. 20)
    # if j is fitter, else j around i (eq. 21); the radius |x_j - x_i| is the same either way.
    # Where several pairs move one sheep, the last pair's move is kept (resolve_last_writer);
    # each row's winning pair is found first, so only the kept moves are computed, row block by
    # row block, from gathered rows: the same numbers as all pairs' moves gathered afterwards
    centre = torch.where(partner_fitter, j, i)
    winner = last_writers(torch.where(partner_fitter, i, j), n)  # (*batch, N), -1: not moved
    del i, partner_fitter

    def moved(s: slice) -> torch.Tensor:
        w = winner[..., s]
        pair = w.clamp(min=0)
        radius = gather_rows(x, j.gather(-1, pair)).sub_(gather_rows(x, pair)).abs_()
        spin = l.gather(-2, pair.unsqueeze(-1))
        new = spiral_from(radius, gather_rows(x, centre.gather(-1, pair)), spin, b)
        return torch.where((w >= 0).unsqueeze(-1), new, x[..., s, :], out=new)

    return map_rows(moved, n, n if rows is None else rows, split=True)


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


__all__ = ["ISO", "ISOParams", "interact", "moves", "paper_levy_length", "propose"]
