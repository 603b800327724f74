"""Chaotic grey wolf optimizer (CGWO), Kohli & Arora 2018, J. Comput. Des. Eng. 5(4), 458-472.

GWO (:class:`~torchiso.algorithms.wolves.gwo.GWO`, the encircling moves of eqs. 16-19 around alpha,
beta, delta) whose control parameter ``a`` is driven by a chaotic sequence: one of the ten maps of
:mod:`torchiso.algorithms.wolves.chaos` (``chaos_map``, default ``"chebyshev"``), started at
``chaos_x0`` (0.7), advanced once per generation, ``c_t = map(c_{t-1}, t)``, and mapped onto
``[0, 1]`` (:meth:`~torchiso.algorithms.wolves.chaos.ChaoticMap.unit`). ``chaos_mode="modulate"``
(default) sets ``a_t = a (1 - (t-1)/T) c_t``, ``chaos_mode="replace"`` sets ``a_t = a c_t``. The
chaotic value is optimizer state (``ChaosPackState.chaos``, one per batch entry), so
``state_dict`` / ``load_state_dict`` resume the sequence exactly. Leaders follow GWO's ``leaders``
rule (default "reference").

Key choice: the chaos scales GWO's linear decrease of ``a`` instead of replacing it, which keeps
GWO's convergence. Why this reading, and why Chebyshev: docs/MODEL.md, "CGWO".
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ...core.contract import Context, check_choice
from ..operators import decreasing_to_zero
from .chaos import MAPS, get_map
from .gwo import GWO, GWOParams, PackState, hunt
from .gwo import initialize as gwo_initialize


@dataclass(frozen=True)
class CGWOParams(GWOParams):
    """Those of :class:`~torchiso.algorithms.wolves.gwo.GWOParams` and ``chaos_map``
    ("chebyshev"), ``chaos_x0`` (0.7), ``chaos_mode`` ("modulate" or "replace")."""

    chaos_map: str = "chebyshev"
    chaos_x0: float = 0.7
    chaos_mode: str = "modulate"

    def validate(self) -> None:
        super().validate()
        if not isinstance(self.chaos_map, str) or self.chaos_map.lower() not in MAPS:
            raise ValueError(f"chaos_map must be one of {', '.join(MAPS)}, got {self.chaos_map!r}")
        m = get_map(self.chaos_map)
        if not m.low <= self.chaos_x0 <= m.high:
            raise ValueError(f"chaos_x0 must be in [{m.low}, {m.high}] for the {m.name} map, "
                             f"got {self.chaos_x0}")
        check_choice("chaos_mode", self.chaos_mode, ("modulate", "replace"))


@dataclass(frozen=True)
class ChaosPackState(PackState):
    """The pack with the chaotic value ``chaos (*batch,)`` of the last move."""

    chaos: torch.Tensor | None = None


def initialize(state: ChaosPackState, params: CGWOParams, ctx: Context) -> ChaosPackState:
    state = gwo_initialize(state, params, ctx)
    f = state.f
    chaos = torch.full(f.shape[:-1], float(params.chaos_x0), device=f.device, dtype=f.dtype)
    return state.replace(chaos=chaos)


def lead_coefficient(chaos: torch.Tensor, params: CGWOParams, ctx: Context) -> torch.Tensor:
    """``a (*batch,)`` for the next move from the chaotic value ``c_t``."""
    c = get_map(params.chaos_map).unit(chaos)
    if params.chaos_mode == "replace":
        return params.a * c
    return decreasing_to_zero(params.a, ctx) * c


def propose(state: ChaosPackState, params: CGWOParams, ctx: Context) -> tuple[torch.Tensor, ChaosPackState]:
    chaos = get_map(params.chaos_map).step(state.chaos, ctx.generation)
    x = hunt(state.x, state.leaders, lead_coefficient(chaos, params, ctx), ctx)
    return x, state.replace(chaos=chaos)


def dynamic(state: ChaosPackState, params: CGWOParams, ctx: Context) -> dict[str, torch.Tensor]:
    chaos = get_map(params.chaos_map).step(state.chaos, ctx.generation)
    return {"a": lead_coefficient(chaos, params, ctx), "chaos": chaos}


class CGWO(GWO):
    """Chaotic GWO; parameters: :class:`CGWOParams`."""

    name = "cgwo"
    Params = CGWOParams
    State = ChaosPackState
    initialize = staticmethod(initialize)
    propose = staticmethod(propose)
    dynamic = staticmethod(dynamic)


__all__ = ["CGWO", "CGWOParams", "ChaosPackState"]
