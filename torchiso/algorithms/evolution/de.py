"""Differential evolution, DE/rand/1/bin (Storn & Price 1997), with the settings of paper §3.3.

One generation, for each individual ``x_i``: mutation ``v_i = x_r1 + F_i (x_r2 - x_r3)`` with
``r1, r2, r3`` distinct and ``!= i`` (:func:`~torchiso.algorithms.operators.distinct_partners`) and
``F_i ~ U[f_min, f_max] = U[0.2, 0.6]`` (``scale_per="individual"``, or one ``F`` per coordinate
with ``"coordinate"``); binomial crossover, ``u_i,d = v_i,d`` with probability ``CR = 0.6`` and at
one coordinate ``d_rand``; with probability ``mutation_rate = 0.5`` an individual takes part in
these two steps, otherwise it enters unchanged (``u_i = x_i``); greedy selection ``x_i <- u_i``
where ``f(u_i) <= f(x_i)``. The population size is the caller's ``pop_size``; trial vectors are
clamped to the box like every other algorithm's candidates.

Key choice: §3.3's "mutation rate 0.5" is read, in the GA vocabulary of its sentence, as the
probability that an individual is mutated at all (``mutation_rate=1.0`` is textbook DE); every
individual is still evaluated, so a generation costs ``N`` evaluations. The reading of §3.3's
sentence: docs/MODEL.md, "DE".
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ...core import random
from ...core.blocks import map_rows
from ...core.contract import Context, Params, PopulationState, check_choice, check_unit_interval
from ...core.optimizer import Optimizer
from ...core.rows import gather_rows
from ..operators import distinct_partners


@dataclass(frozen=True)
class DEParams(Params):
    """``f_min`` (0.2), ``f_max`` (0.6): the range of the scaling factor; ``cr`` (0.6) the
    crossover probability; ``mutation_rate`` (0.5); ``scale_per`` ("individual" or "coordinate")."""

    f_min: float = 0.2
    f_max: float = 0.6
    cr: float = 0.6
    mutation_rate: float = 0.5
    scale_per: str = "individual"

    def validate(self) -> None:
        if not 0.0 <= self.f_min <= self.f_max:
            raise ValueError(f"need 0 <= f_min <= f_max, got f_min={self.f_min}, f_max={self.f_max}")
        check_unit_interval("cr", self.cr)
        check_unit_interval("mutation_rate", self.mutation_rate)
        check_choice("scale_per", self.scale_per, ("individual", "coordinate"))


@dataclass(frozen=True)
class DEState(PopulationState):
    """The population and ``mutated (*batch, N)``: which rows of the pending trial were mutated."""

    mutated: torch.Tensor | None = None


def propose(state: DEState, params: DEParams, ctx: Context) -> tuple[torch.Tensor, DEState]:
    p = params
    x = state.x
    batch, n, d = tuple(x.shape[:-2]), x.shape[-2], x.shape[-1]
    r = distinct_partners(batch, n, 3, ctx.generator, x.device)  # (*batch, N, 3)

    def trial(s: slice) -> tuple[torch.Tensor, torch.Tensor]:
        rs, xs = r[..., s, :], x[..., s, :]
        k = xs.shape[-2]
        scale = ctx.rand(*batch, k, d if p.scale_per == "coordinate" else 1)
        scale = p.f_min + (p.f_max - p.f_min) * scale
        # x1 + F (x2 - x3) in place on the gathered rows, each freed once spent (sums and products
        # commute exactly): one temporary of the block at a time beside the difference
        mutant = gather_rows(x, rs[..., 1]).sub_(gather_rows(x, rs[..., 2])).mul_(scale)
        mutant.add_(gather_rows(x, rs[..., 0]))
        cross = ctx.rand(*batch, k, d) < p.cr
        d_rand = random.randint(0, d, (*batch, k, 1), ctx.generator, device=x.device)
        cross = cross | (torch.arange(d, device=x.device) == d_rand)
        # drawn as (k, 1): the same numbers as (k,), with the rows at -2 as a split block wants
        mutated = ctx.rand(*batch, k, 1)[..., 0] < p.mutation_rate
        cross = cross & mutated.unsqueeze(-1)
        return ctx.box.clip_(torch.where(cross, mutant, xs, out=mutant)), mutated

    # the partners are drawn whole, the rest one block of rows at a time (torchiso.core.blocks)
    trials, mutated = map_rows(trial, n, ctx.rows, dims=(-2, -1), split=True)
    return trials, state.replace(mutated=mutated)


def accept(state: DEState, params: DEParams, ctx: Context, x: torch.Tensor, f: torch.Tensor) -> DEState:
    # unmutated rows are the old individuals re-evaluated: their fresh fitness is kept
    keep_new = (f <= state.f) | ~state.mutated
    return state.replace(x=torch.where(keep_new.unsqueeze(-1), x, state.x),
                         f=torch.where(keep_new, f, state.f))


class DE(Optimizer):
    """DE/rand/1/bin; parameters: :class:`DEParams`."""

    name = "de"
    min_pop_size = 4
    Params = DEParams
    State = DEState
    propose = staticmethod(propose)
    accept = staticmethod(accept)


__all__ = ["DE", "DEParams", "DEState"]
