"""Particle swarm optimization with a linearly decreasing inertia weight (Shi & Eberhart 1998).

The PSO baseline of paper Table 2 (``c1 = c2 = 2``, ``w`` from 0.9 to 0.2) and of §3.3
(``w`` from 0.96 to 0.2: pass ``w_max=0.96``). ``v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x)``,
``x <- x + v``, with ``r1, r2 ~ U[0, 1]`` per coordinate. The paper does not say how velocities are
limited; torchiso clamps each velocity component to ``± vmax_frac * (upper - lower)``, 0.2 of the
box width by default (the common choice in the reference PSO codes of this literature), and starts
from zero velocity. Positions are then clamped to the box like every other algorithm's.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ...core.blocks import map_rows
from ...core.contract import Context, Params, PopulationState
from ...core.optimizer import Optimizer
from ..operators import linear_schedule


@dataclass(frozen=True)
class PSOParams(Params):
    """``c1``, ``c2`` (2.0, the cognitive and social weights), ``w_max`` (0.9) and ``w_min`` (0.2),
    the inertia's linear schedule, ``vmax_frac`` (0.2, the velocity limit as a fraction of the box
    width)."""

    c1: float = 2.0
    c2: float = 2.0
    w_max: float = 0.9
    w_min: float = 0.2
    vmax_frac: float = 0.2


@dataclass(frozen=True)
class SwarmState(PopulationState):
    """Positions, velocities ``v (*batch, N, D)`` and personal bests ``pbest (*batch, N, D)``,
    ``pbest_f (*batch, N)``."""

    v: torch.Tensor | None = None
    pbest: torch.Tensor | None = None
    pbest_f: torch.Tensor | None = None


def inertia(params: PSOParams, ctx: Context) -> float:
    return linear_schedule(params.w_max, params.w_min, ctx.generation - 1, ctx.iters)


def initialize(state: SwarmState, params: PSOParams, ctx: Context) -> SwarmState:
    return state.replace(v=torch.zeros_like(state.x), pbest=state.x, pbest_f=state.f)


def propose(state: SwarmState, params: PSOParams, ctx: Context) -> tuple[torch.Tensor, SwarmState]:
    p = params
    gbest = ctx.best_x.unsqueeze(-2)
    w = inertia(params, ctx)
    vmax = (p.vmax_frac * ctx.box.width).unsqueeze(-2)

    def move(s: slice) -> tuple[torch.Tensor, torch.Tensor]:
        x = state.x[..., s, :]
        r = ctx.rand(2, *x.shape)
        # w v + c1 r1 (pbest - x) + c2 r2 (gbest - x), term by term in that order, in place on the
        # fresh tensors (the products commute exactly): two temporaries fewer at the peak
        v = state.v[..., s, :] * w
        v += r[0].mul_(p.c1).mul_(state.pbest[..., s, :] - x)
        v += r[1].mul_(p.c2).mul_(gbest - x)
        del r
        v.clamp_(-vmax, vmax)
        return ctx.box.clip_(x + v), v

    # one block of rows at a time (torchiso.core.blocks)
    x, v = map_rows(move, state.x.shape[-2], ctx.rows, split=True)
    return x, state.replace(v=v)


def accept(state: SwarmState, params: PSOParams, ctx: Context, x: torch.Tensor,
           f: torch.Tensor) -> SwarmState:
    better = f < state.pbest_f
    return state.replace(x=x, f=f, pbest=torch.where(better.unsqueeze(-1), x, state.pbest),
                         pbest_f=torch.where(better, f, state.pbest_f))


def dynamic(state: SwarmState, params: PSOParams, ctx: Context) -> dict[str, float]:
    return {"w": inertia(params, ctx)}


class PSO(Optimizer):
    """Inertia-weight PSO; parameters: :class:`PSOParams`."""

    name = "pso"
    Params = PSOParams
    State = SwarmState
    initialize = staticmethod(initialize)
    propose = staticmethod(propose)
    accept = staticmethod(accept)
    dynamic = staticmethod(dynamic)


__all__ = ["PSO", "PSOParams", "SwarmState"]
