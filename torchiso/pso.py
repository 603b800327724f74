"""Particle swarm optimization with a linearly decreasing inertia weight (Shi & Eberhart 1998).

The PSO baseline of paper Table 2 (``c1 = c2 = 2``, ``w`` from 0.9 to 0.2) and of §3.3
(``w`` from 0.96 to 0.2: pass ``w_max=0.96``). ``v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x)``,
``x <- x + v``, with ``r1, r2 ~ U[0, 1]`` per coordinate. The paper does not say how velocities are
limited; torchiso clamps each velocity component to ``± vmax_frac * (upper - lower)``, 0.2 of the
box width by default (the common choice in the reference PSO codes of this literature), and starts
from zero velocity. Positions are then clamped to the box like every other algorithm's.
"""

from __future__ import annotations

import torch

from .operators import linear_schedule
from .optimizer import Optimizer, State


class PSO(Optimizer):
    """Inertia-weight PSO. Parameters: ``c1``, ``c2`` (2.0), ``w_max`` (0.9), ``w_min`` (0.2),
    ``vmax_frac`` (0.2)."""

    name = "pso"
    defaults = {"c1": 2.0, "c2": 2.0, "w_max": 0.9, "w_min": 0.2, "vmax_frac": 0.2}

    def inertia(self) -> float:
        return linear_schedule(self.params["w_max"], self.params["w_min"], self.generation - 1,
                               self.iters)

    def _initialize(self, x: torch.Tensor, f: torch.Tensor) -> State:
        return {"x": x, "f": f, "v": torch.zeros_like(x), "pbest": x, "pbest_f": f}

    def _propose(self, state: State, phase: int) -> tuple[torch.Tensor, State]:
        p = self.params
        x = state["x"]
        r = self.rand(2, *x.shape)
        gbest = self.best_x.unsqueeze(-2)
        v = (self.inertia() * state["v"] + p["c1"] * r[0] * (state["pbest"] - x)
             + p["c2"] * r[1] * (gbest - x))
        vmax = (p["vmax_frac"] * self.box.width).unsqueeze(-2)
        v = torch.clamp(v, -vmax, vmax)
        return self.box.clip_(x + v), {**state, "v": v}

    def _accept(self, state: State, phase: int, x: torch.Tensor, f: torch.Tensor) -> State:
        better = f < state["pbest_f"]
        return {
            **state,
            "x": x,
            "f": f,
            "pbest": torch.where(better.unsqueeze(-1), x, state["pbest"]),
            "pbest_f": torch.where(better, f, state["pbest_f"]),
        }
