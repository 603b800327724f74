"""Grey wolf optimizer (Mirjalili, Mirjalili & Lewis 2014), the GWO baseline of paper Tables 2-3.

Each wolf moves to the mean of three encircling moves (eqs. 16-19 of the paper, the same operator
as ISO's bellwether lead) around the leaders alpha, beta and delta, ``a`` decreasing linearly from
2 to 0. Leader bookkeeping follows the reference MATLAB code by default
(``leaders="reference"``): a wolf that beats alpha replaces alpha without demoting it to beta (see
:func:`~torchiso.algorithms.operators.reference_leaders`). ``leaders="ranked"`` keeps the true three best
ever seen instead, ``leaders="population"`` the three best of the current population.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ...core.blocks import map_rows
from ...core.contract import Context, Params, PopulationState, check_choice
from ...core.optimizer import Optimizer
from ..operators import (
    decreasing_to_zero,
    encircle,
    population_leaders,
    ranked_leaders,
    reference_leaders,
)

LEADER_RULES = {
    "reference": reference_leaders,
    "ranked": ranked_leaders,
    "population": population_leaders,
}


@dataclass(frozen=True)
class GWOParams(Params):
    """``a`` (2.0, start of the linear decrease), ``leaders`` ("reference", "ranked" or
    "population")."""

    a: float = 2.0
    leaders: str = "reference"

    def validate(self) -> None:
        check_choice("leaders", self.leaders, tuple(sorted(LEADER_RULES)))


@dataclass(frozen=True)
class PackState(PopulationState):
    """The pack and its leaders alpha, beta, delta: ``leaders (*batch, 3, D)``, ``scores (*batch, 3)``."""

    leaders: torch.Tensor | None = None
    scores: torch.Tensor | None = None


def update_leaders(state: PackState, params: GWOParams, x: torch.Tensor, f: torch.Tensor) -> PackState:
    leaders, scores = LEADER_RULES[params.leaders](x, f, state.leaders, state.scores)
    return state.replace(x=x, f=f, leaders=leaders, scores=scores)


def initialize(state: PackState, params: GWOParams, ctx: Context) -> PackState:
    x, f = state.x, state.f
    leaders = torch.zeros((*x.shape[:-2], 3, x.shape[-1]), device=x.device, dtype=x.dtype)
    scores = torch.full((*f.shape[:-1], 3), float("inf"), device=f.device, dtype=f.dtype)
    return update_leaders(state.replace(leaders=leaders, scores=scores), params, x, f)


def accept(state: PackState, params: GWOParams, ctx: Context, x: torch.Tensor,
           f: torch.Tensor) -> PackState:
    return update_leaders(state, params, x, f)


def propose(state: PackState, params: GWOParams, ctx: Context) -> tuple[torch.Tensor, PackState]:
    return hunt(state.x, state.leaders, decreasing_to_zero(params.a, ctx), ctx), state


def dynamic(state: PackState, params: GWOParams, ctx: Context) -> dict[str, float]:
    return {"a": decreasing_to_zero(params.a, ctx)}


def hunt(x: torch.Tensor, leaders: torch.Tensor, a: float | torch.Tensor, ctx: Context) -> torch.Tensor:
    """GWO position update: mean of the encircling moves around ``leaders (*batch, 3, D)``,
    clamped to the box, one block of rows at a time (:mod:`~torchiso.core.blocks`). ``a`` is a
    number, or a tensor ``(*batch,)`` with one coefficient per batch entry."""
    if isinstance(a, torch.Tensor):
        a = a[..., None, None, None]
    around = leaders.unsqueeze(-2)

    def move(rows: slice) -> torch.Tensor:
        moves = encircle(around, x[..., rows, :].unsqueeze(-3), a, ctx.generator)
        return ctx.box.clip_(moves.mean(dim=-3))

    return map_rows(move, x.shape[-2], ctx.rows, split=True)


class GWO(Optimizer):
    """Grey wolf optimizer; parameters: :class:`GWOParams`."""

    name = "gwo"
    Params = GWOParams
    State = PackState
    initialize = staticmethod(initialize)
    propose = staticmethod(propose)
    accept = staticmethod(accept)
    dynamic = staticmethod(dynamic)


__all__ = ["GWO", "GWOParams", "LEADER_RULES", "PackState", "hunt", "update_leaders"]
