"""Grey wolf optimizer (Mirjalili, Mirjalili & Lewis 2014), the GWO baseline of paper Tables 2-3.

Each wolf moves to the mean of three encircling moves (eqs. 16-19 of the paper, the same operator
as ISO's bellwether lead) around the leaders alpha, beta and delta, ``a`` decreasing linearly from
2 to 0. Leader bookkeeping follows the reference MATLAB code by default
(``leaders="reference"``): a wolf that beats alpha replaces alpha without demoting it to beta (see
:func:`~torchiso.operators.reference_leaders`). ``leaders="ranked"`` keeps the true three best
ever seen instead, ``leaders="population"`` the three best of the current population.
"""

from __future__ import annotations

from typing import Any

import torch

from .operators import (
    encircle,
    linear_schedule,
    population_leaders,
    ranked_leaders,
    reference_leaders,
)
from .optimizer import Optimizer, State

LEADER_RULES = {
    "reference": reference_leaders,
    "ranked": ranked_leaders,
    "population": population_leaders,
}


class GWO(Optimizer):
    """Grey wolf optimizer. Parameters: ``a`` (2.0), ``leaders`` ("reference", "ranked" or
    "population")."""

    name = "gwo"
    defaults = {"a": 2.0, "leaders": "reference"}

    def _validate_params(self, params: dict[str, Any]) -> None:
        super()._validate_params(params)
        if params["leaders"] not in LEADER_RULES:
            raise ValueError(
                f"leaders must be one of {sorted(LEADER_RULES)}, got {params['leaders']!r}"
            )

    def lead_coefficient(self) -> float:
        return linear_schedule(self.params["a"], 0.0, self.generation - 1, self.iters)

    def _update_leaders(self, state: State, x: torch.Tensor, f: torch.Tensor) -> State:
        rule = LEADER_RULES[self.params["leaders"]]
        leaders, scores = rule(x, f, state["leaders"], state["scores"])
        return {**state, "x": x, "f": f, "leaders": leaders, "scores": scores}

    def _initialize(self, x: torch.Tensor, f: torch.Tensor) -> State:
        leaders = torch.zeros((*x.shape[:-2], 3, x.shape[-1]), device=x.device, dtype=x.dtype)
        scores = torch.full((*f.shape[:-1], 3), float("inf"), device=f.device, dtype=f.dtype)
        return self._update_leaders({"leaders": leaders, "scores": scores}, x, f)

    def _accept(self, state: State, phase: int, x: torch.Tensor, f: torch.Tensor) -> State:
        return self._update_leaders(state, x, f)

    def _propose(self, state: State, phase: int) -> tuple[torch.Tensor, State]:
        return self.hunt(state["x"], state["leaders"], self.lead_coefficient()), state

    def hunt(self, x: torch.Tensor, leaders: torch.Tensor, a: float | torch.Tensor) -> torch.Tensor:
        """GWO position update: mean of the encircling moves around ``leaders (*batch, 3, D)``.

        ``a`` is a number, or a tensor ``(*batch,)`` with one coefficient per batch entry.
        """
        if isinstance(a, torch.Tensor):
            a = a[..., None, None, None]
        moves = encircle(leaders.unsqueeze(-2), x.unsqueeze(-3), a, self.generator)
        return self.box.clip_(moves.mean(dim=-3))
