"""Translation-invariant ISO (``"iso-ti"``): the paper's ISO (:mod:`.iso`) with the two moves that
depend on where the origin is made relative, and greedy acceptance.

The paper's Lévy flight (eq. 22) ``X <- X + levy_scale * X ⊕ Levy`` has length ``|X|``, and its
lead (eq. 17, as in GWO) ``P - A |C P - X|`` scales the bellwether's *position*: both pull towards
the origin. ISO-TI changes three things, each a parameter that ``experiments/bbob/ablation.py``
can undo: ``levy_length``, what multiplies the Lévy draw (``"spread"``, the default: the flock's
standard deviation per coordinate; ``"bellwether"``: ``X - P``; ``"origin"``: the paper's ``X``);
``lead`` (``"relative"``, the default: ``P - A |C (P - X)|``,
:func:`~torchiso.algorithms.operators.encircle_relative`; ``"paper"``: eq. 17); ``greedy``
(default true: each sheep keeps its new position only if it is fitter). Everything else is ISO's.

Key choice: Lévy steps that shrink as the flock converges, wherever it converges (``levy_scale``
0.1 with the spread, 0.01 with ``|X|``). The reasons and the measurements: docs/MODEL.md, "ISO-TI,
a translation-invariant ISO".
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ...core.contract import Context, PopulationState, check_choice
from ...core.optimizer import Optimizer
from ..operators import encircle, encircle_relative
from .iso import ISOParams, dynamic, moves, paper_levy_length


@dataclass(frozen=True)
class ISOTIParams(ISOParams):
    """:class:`~.iso.ISOParams` plus ``levy_length`` ("spread", "bellwether" or "origin"),
    ``lead`` ("relative" or "paper") and ``greedy`` (True); ``levy_scale`` 0.1."""

    levy_scale: float = 0.1
    levy_length: str = "spread"
    lead: str = "relative"
    greedy: bool = True

    def validate(self) -> None:
        super().validate()
        check_choice("levy_length", self.levy_length, tuple(LEVY_LENGTHS))
        check_choice("lead", self.lead, tuple(LEADS))
        if not isinstance(self.greedy, bool):
            raise ValueError(f"greedy must be a bool, got {self.greedy!r}")


def spread_levy_length(x: torch.Tensor, leader: torch.Tensor) -> torch.Tensor:
    """The flock's standard deviation per coordinate, ``(*batch, 1, D)``."""
    return x.std(dim=-2, keepdim=True)


def bellwether_levy_length(x: torch.Tensor, leader: torch.Tensor) -> torch.Tensor:
    """``X - P``: the distance to the bellwether."""
    return x - leader


LEVY_LENGTHS = {"spread": spread_levy_length, "bellwether": bellwether_levy_length,
                "origin": paper_levy_length}
LEADS = {"relative": encircle_relative, "paper": encircle}


def propose(state: PopulationState, params: ISOTIParams,
            ctx: Context) -> tuple[torch.Tensor, PopulationState]:
    return moves(state, params, ctx, lead=LEADS[params.lead],
                 levy_length=LEVY_LENGTHS[params.levy_length]), state


def accept(state: PopulationState, params: ISOTIParams, ctx: Context, x: torch.Tensor,
           f: torch.Tensor) -> PopulationState:
    if not params.greedy:
        return state.replace(x=x, f=f)
    better = f < state.f
    return state.replace(x=torch.where(better.unsqueeze(-1), x, state.x), f=torch.where(better, f, state.f))


class ISOTI(Optimizer):
    """Translation-invariant ISO; parameters: :class:`ISOTIParams`."""

    name = "iso-ti"
    Params = ISOTIParams
    propose = staticmethod(propose)
    accept = staticmethod(accept)
    dynamic = staticmethod(dynamic)


__all__ = ["ISOTI", "ISOTIParams", "accept", "propose"]
