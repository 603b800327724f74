"""The original sheep optimization (SO) of Qu & Xu 2018, paper §2.1, eqs. 13-15.

A generation has two greedy phases, each one evaluation round of the flock, then the shepherd:

1. *Bellwether's lead* (eq. 13): ``x' = x + r (bellwether - x)``; kept only where it is fitter.
2. *Sheep interaction* (eqs. 14-15): each sheep ``i`` meets a random ``j``; the fitter of the two
   moves away from the other, ``B' = B + r (B - W)``, and the less fit one approaches it,
   ``W' = W + r (B - W)``; each move kept only where it is fitter. Pairs are computed from one
   snapshot; several moves of one sheep are resolved as in ISO (the last pair in loop order wins).
3. *Shepherd supervision*: when the flock's best fitness changed by less than ``eps`` since the
   previous generation, each sheep but the current best is re-initialized uniformly in the box
   with probability ``p`` (Table 2: ``p = 0.2``, ``eps = 1``). A re-initialized sheep's fitness is
   unknown until it is next evaluated; it is set to ``+inf`` so that its next move is accepted,
   which saves a third evaluation round.

``r ~ U[0, 1]`` is drawn per coordinate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ...core.blocks import map_rows, row_blocks
from ...core.contract import Context, Params, PopulationState, check_unit_interval
from ...core.optimizer import Optimizer
from ...core.rows import gather_rows
from ..operators import last_writers, random_partners


@dataclass(frozen=True)
class SOParams(Params):
    """``p`` (0.2, the shepherd's re-initialisation probability), ``eps`` (1.0, the stall
    threshold on the flock's best fitness)."""

    p: float = 0.2
    eps: float = 1.0

    def validate(self) -> None:
        check_unit_interval("p", self.p)
        if self.eps < 0:
            raise ValueError(f"eps must be >= 0, got {self.eps}")


@dataclass(frozen=True)
class SOState(PopulationState):
    """The flock and ``flock_best (*batch,)``, its best fitness at the previous shepherd's check."""

    flock_best: torch.Tensor | None = None


def initialize(state: SOState, params: SOParams, ctx: Context) -> SOState:
    return state.replace(flock_best=state.f.min(dim=-1).values)


def propose(state: SOState, params: SOParams, ctx: Context) -> tuple[torch.Tensor, SOState]:
    # each per-coordinate pass runs one block of rows at a time (torchiso.core.blocks)
    x = state.x
    n = x.shape[-2]
    if ctx.phase == 0:  # the bellwether's lead, eq. 13
        best = ctx.best_x.unsqueeze(-2)

        def lead(s: slice) -> torch.Tensor:
            xs = x[..., s, :]
            r = ctx.rand(*xs.shape)
            return ctx.box.clip_(xs + r * (best - xs))

        return map_rows(lead, n, ctx.rows, split=True), state
    # the interaction, eqs. 14-15
    batch, d = tuple(x.shape[:-2]), x.shape[-1]
    j = random_partners(batch, n, ctx.generator, x.device)
    i_fitter = (state.f <= torch.gather(state.f, -1, j)).unsqueeze(-1)
    i = torch.arange(n, device=x.device).expand_as(j)
    # proposal order follows the loop: pair i's two moves (2i: the fitter sheep's, 2i + 1: the
    # other's), then pair i+1's; where several name one sheep the last is kept (last_writers).
    # Each block's moves are written straight to the rows that keep them, through the flattened
    # rows of the batch with one spare row at the end for the moves nobody keeps: no tensor of
    # all proposals
    targets = torch.stack([torch.where(i_fitter.squeeze(-1), i, j),
                           torch.where(i_fitter.squeeze(-1), j, i)], dim=-1)  # (*batch, N, 2)
    winner = last_writers(targets.flatten(-2), n)  # (*batch, N)
    del i
    rows_total = math.prod(batch) * n
    flat = x.new_empty((rows_total + 1, d))
    flat[:rows_total].copy_(x.reshape(-1, d))  # rows nobody names keep their value
    start = (torch.arange(math.prod(batch), device=x.device) * n).view(*batch, 1, 1)
    for s in row_blocks(n, ctx.rows):
        xs, xj, fitter = x[..., s, :], gather_rows(x, j[..., s]), i_fitter[..., s, :]
        fit, unfit = torch.where(fitter, xs, xj), torch.where(fitter, xj, xs)
        del xj
        r = ctx.rand(2, *xs.shape)
        gap = fit - unfit
        # r * gap + fit is fit + r * gap exactly (addition commutes); each temporary freed once spent
        moves = xs.new_empty((*xs.shape[:-1], 2, d))
        torch.mul(r[0], gap, out=moves[..., 0, :]).add_(fit)
        del fit
        torch.mul(r[1], gap, out=moves[..., 1, :]).add_(unfit)
        del r, gap, unfit
        t = targets[..., s, :]
        proposal = 2 * torch.arange(n, device=x.device)[s].unsqueeze(-1) + torch.arange(2, device=x.device)
        kept = winner.gather(-1, t.flatten(-2)).view_as(t) == proposal
        dest = torch.where(kept, t + start, rows_total)
        flat.index_copy_(0, dest.reshape(-1), moves.reshape(-1, d))
        del moves
    return ctx.box.clip_(flat[:rows_total].view_as(x)), state


def accept(state: SOState, params: SOParams, ctx: Context, x: torch.Tensor, f: torch.Tensor) -> SOState:
    better = f < state.f
    x = torch.where(better.unsqueeze(-1), x, state.x)
    f = torch.where(better, f, state.f)
    if ctx.phase == 0:
        return state.replace(x=x, f=f)
    flock_best, best_idx = f.min(dim=-1)  # the shepherd
    stalled = (flock_best - state.flock_best).abs() < params.eps  # (*batch,)
    herd = ctx.rand(*f.shape) < params.p
    herd &= stalled.unsqueeze(-1)
    herd.scatter_(-1, best_idx.unsqueeze(-1), False)
    # the fresh sheep are drawn one block of rows at a time, into the new flock
    for s in row_blocks(x.shape[-2], ctx.rows):
        xs = x[..., s, :]
        torch.where(herd[..., s].unsqueeze(-1), ctx.box.uniform(xs.shape[-2], ctx.generator), xs, out=xs)
    f = torch.where(herd, torch.full_like(f, float("inf")), f)
    return state.replace(x=x, f=f, flock_best=flock_best)


class SO(Optimizer):
    """Sheep optimization; parameters: :class:`SOParams`."""

    name = "so"
    phases_per_generation = 2
    Params = SOParams
    State = SOState
    initialize = staticmethod(initialize)
    propose = staticmethod(propose)
    accept = staticmethod(accept)


__all__ = ["SO", "SOParams", "SOState"]
