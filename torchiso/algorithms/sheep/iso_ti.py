"""Translation-invariant ISO (``"iso-ti"``): the paper's ISO (:mod:`.iso`) with the two moves that
depend on where the origin is made relative, and greedy acceptance.

The paper's Lévy flight (eq. 22) is ``X <- X + levy_scale * X ⊕ Levy``: its length is ``|X|``, the
distance to the origin. A flock converging at the origin takes ever shorter steps and reaches
1e-300 on a sphere; the same flock around an optimum at 4 keeps taking steps of about 0.04 and
stalls near 1e-3. The lead move (eq. 17, as in GWO) ``P - A |C P - X|`` with ``C ~ U[0, 2]`` scales
the bellwether's *position*, a second pull towards the origin. ISO-TI changes three things, each
kept as a parameter so that the ablation of ``experiments/bbob/ablation.py`` can undo it:

* ``levy_length``: what multiplies the Lévy draw. ``"spread"`` (default): the flock's standard
  deviation per coordinate, so steps shrink as the flock converges, wherever it converges (the
  scale of differential evolution's and CMA-ES's steps); ``"bellwether"``: ``X - P``, the distance
  to the bellwether (Yang and Deb's cuckoo search, whose bellwether then never flies); ``"origin"``:
  the paper's ``X``.
* ``lead``: ``"relative"`` (default) ``P - A |C (P - X)|``
  (:func:`~torchiso.algorithms.operators.encircle_relative`); ``"paper"`` eq. 17.
* ``greedy`` (default true): each sheep keeps its new position only if it is fitter (the paper
  removed greedy acceptance from SO); the flock is then each sheep's best position so far, and the
  interaction's fitness comparisons are between those.

``levy_scale`` defaults to 0.1 with the spread (a tenth of the flock's width, then Lévy's heavy
tail; 0.01 with the paper's ``|X|``). Everything else is ISO's: parameters, interaction, clamping.
The reading of the measurements is in docs/MODEL.md.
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
