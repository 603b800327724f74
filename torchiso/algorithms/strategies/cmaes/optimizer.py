"""CMA-ES in the optimizer contract: ``"cmaes"`` and ``"sep-cmaes"`` for :func:`~torchiso.minimize`.

Generation 1 evaluates the uniform initial population that every algorithm starts from (so the
caller's seeds, ``x0``, and common random numbers work alike); its best point is the initial mean.
Each later generation is one :func:`~.ask_tell.ask` and one :func:`~.ask_tell.tell` on a state per
batch entry. :class:`CMAState` carries the strategy and the pending sample through the optimizer's
state dict as ``strategy.<field>`` tensors, so a checkpoint holds only tensors and plain values.
Under IPOP the candidates are ``(*batch, L, D)`` with ``L`` the largest running population; the
padding rows are valid points that the update ignores.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch
from torch import Tensor

from ....core.contract import Context, PopulationState
from ....core.optimizer import Optimizer
from .ask_tell import ask, init, tell
from .params import CMAESParams, SepCMAESParams
from .state import CMAESSample, CMAESState

__all__ = ["CMAES", "CMAState", "SepCMAES"]


@dataclass(frozen=True)
class CMAState(PopulationState):
    """The last sample ``x (*batch, L, D)`` with its fitness, the strategy, and the pending
    sample's ``z``, ``y`` and ``active`` rows (what :func:`tell` needs back)."""

    strategy: CMAESState | None = None
    z: Tensor | None = None
    y: Tensor | None = None
    active: Tensor | None = None

    def tensors(self) -> dict[str, Tensor | None]:
        out = {name: getattr(self, name) for name in ("x", "f", "z", "y", "active")}
        if self.strategy is not None:
            for f in fields(self.strategy):
                v = getattr(self.strategy, f.name)
                out[f"strategy.{f.name}"] = torch.tensor(v) if f.name == "iteration" else v
        return out

    @classmethod
    def from_tensors(cls, tensors):  # noqa: ANN001, ANN206 - the base's signature
        t = dict(tensors)
        strat = {k.split(".", 1)[1]: t.pop(k) for k in list(t) if k.startswith("strategy.")}
        if strat:
            strat["iteration"] = int(strat["iteration"])
            t["strategy"] = CMAESState(**strat)
        return super().from_tensors(t)


def _initialize(state: CMAState, params: CMAESParams, ctx: Context) -> CMAState:
    # the mean starts at the best point of the initial uniform population (which holds the
    # caller's seeds, x0, when there are any); sigma0 is relative to the box width
    best = state.x.gather(-2, state.f.argmin(-1)[..., None, None].expand(
        *state.x.shape[:-2], 1, state.x.shape[-1])).squeeze(-2)
    return state.replace(strategy=init(best, None, params, lower=ctx.box.lower, upper=ctx.box.upper))


def _propose(state: CMAState, params: CMAESParams, ctx: Context) -> tuple[Tensor, CMAState]:
    sample = ask(state.strategy, params, ctx.generator, ctx.rows)
    return sample.x, state.replace(z=sample.z, y=sample.y, active=sample.active)


def _accept(state: CMAState, params: CMAESParams, ctx: Context, x: Tensor, f: Tensor) -> CMAState:
    sample = CMAESSample(x=x, z=state.z, y=state.y, active=state.active)
    strategy = tell(state.strategy, params, sample, f, ctx.generator)
    return state.replace(x=x, f=f, strategy=strategy, z=None, y=None, active=None)


def _dynamic(state: CMAState, params: CMAESParams, ctx: Context) -> dict[str, Tensor]:
    s = state.strategy
    return {"sigma": s.sigma, "lambda": s.lam.to(s.sigma.dtype), "restarts": s.restarts.to(s.sigma.dtype)}


class CMAES(Optimizer):
    """CMA-ES in the ask/tell API (``"cmaes"``): one strategy per batch entry.

    ``pop_size`` is ``lambda`` (the initial one under IPOP); generation 1 evaluates a uniform
    population of that size in the box, whose best point (the caller's ``x0`` among them) is the
    initial mean. Parameters: :class:`CMAESParams` (``popsize`` follows ``pop_size``). With
    ``ipop=True`` the candidates of a generation are ``(*batch, L, D)`` with ``L`` the largest
    running population; rows past an entry's ``lambda`` are valid points that the update ignores
    (``evaluations`` counts them; ``state.strategy.evals`` counts the ones that served).
    """

    name = "cmaes"
    Params = CMAESParams
    State = CMAState
    initialize = staticmethod(_initialize)
    propose = staticmethod(_propose)
    accept = staticmethod(_accept)
    dynamic = staticmethod(_dynamic)

    def __init__(self, lower, upper, pop_size: int = 30, **kwargs) -> None:  # noqa: ANN001
        popsize = kwargs.get("popsize")
        if popsize is not None and popsize != pop_size:
            raise ValueError(f"popsize={popsize} differs from pop_size={pop_size}; give pop_size only")
        kwargs["popsize"] = pop_size
        super().__init__(lower, upper, pop_size, **kwargs)


class SepCMAES(CMAES):
    """The separable CMA-ES (``"sep-cmaes"``, Ros & Hansen 2008): diagonal covariance."""

    name = "sep-cmaes"
    Params = SepCMAESParams
