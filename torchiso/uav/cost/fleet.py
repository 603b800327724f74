"""The fleet cost of eq. (4), the co-evolution fitness of §2.3 and the weighted contributions.

Each UAV's eq. (4) is its single cost (:mod:`.path`) plus the shared ``w5 J_coop`` of eqs.
(11)-(12); the fleet total is their mean, ``total = mean_u single_u + w5 J_coop``, on the scale
of one UAV's eq. (4) whatever the fleet size. :func:`contributions` splits it back into the
weighted terms of the table, ``w_i k_i J_i`` averaged over the UAVs and ``w5 J_coop``, which add
up to the total on a path clear of the penalties.

Speed. Only ``J_coop`` couples the UAVs and it needs only their arrival windows, so the co-evolution
fitness (:func:`fleet_totals`) evaluates each individual's path once and the representatives'
once, and combines sums and window extrema over the other UAVs (``O(U^2)`` per batch element, no
``U x N x U`` path tensor; ``docs/MODEL.md``, "Cost, eqs. (4)-(12)", "Co-evolution fitness").
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import torch
from torch import Tensor

from ..ground.protocol import Surface
from .coop import coop_from_windows
from .params import CostParams
from .path import path_terms
from .terms import CostBreakdown, PathTerms

__all__ = ["FleetOthers", "contributions", "evaluate", "fleet_breakdown", "fleet_others", "fleet_totals"]


def evaluate(paths: Tensor, params: CostParams, surface: Surface, *,
             smooth: bool = False) -> CostBreakdown:
    """Fleet cost of eq. (4) for ``paths (*batch, U, n+2, 3)`` (metres), one field per term of
    ``params.terms`` (:data:`~torchiso.uav.cost.terms.CostBreakdown` for the model's table);
    ``smooth``: see :func:`~torchiso.uav.cost.path.path_terms`."""
    return fleet_breakdown(path_terms(paths, params, surface, uav_dim=-1, smooth=smooth), params)


def fleet_breakdown(terms: PathTerms, params: CostParams) -> CostBreakdown:
    """The fleet cost of eq. (4) of one fleet from its single-path terms ``(*batch, U)``
    (:func:`~torchiso.uav.cost.path.path_terms` over the UAVs): what :func:`evaluate` returns,
    for a caller that has the terms already."""
    table = params.terms
    t_lo, t_hi = terms.t_early.amax(-1), terms.t_late.amin(-1)
    coop = coop_from_windows(t_lo, t_hi, _narrowest(terms.length.amin(-1), terms, -1, params))
    total = terms.single.mean(-1) + table.weight(table.fleet[0], params.weights) * coop
    n = len(table.path)
    # PathTerms is (path terms, single, length, t_early, t_late, penalties)
    return table.breakdown_type(*terms[:n + 1], coop, t_lo, t_hi, total, *terms[n + 4:])

def _narrowest(shortest_m: Tensor, terms: PathTerms, dim: int | None, params: CostParams,
               others: Tensor | None = None) -> Tensor:
    """``T_min`` of eq. (12), the narrowest window: without envelopes the shortest length
    ``shortest_m`` over ``(1 / v_min - 1 / v_max)`` as the paper writes it; with them the
    narrowest of the windows ``terms`` (over ``dim``, or against ``others``, the narrowest of
    the other UAVs')."""
    if params.vehicle is None:
        return shortest_m * (1.0 / params.v_min - 1.0 / params.v_max)
    width = terms.t_late - terms.t_early
    return width.amin(dim) if others is None else torch.minimum(others, width)


def contributions(cost: CostBreakdown, params: CostParams) -> dict[str, Tensor]:
    """``w_i k_i J_i`` averaged over the UAVs for each path term of ``params.terms``, and
    ``w J`` of the fleet term: ``name -> (*batch,)``, in the table's order, adding up to
    ``cost.total`` (without the penalties)."""
    table = params.terms
    w, scale = params.weights, params.scale.to(cost.total)
    out = {row.name: (table.weight(row, w) * scale[:, i] * getattr(cost, row.name)).mean(-1)
           for i, row in enumerate(table.path)}
    for row in table.fleet:
        out[row.name] = table.weight(row, w) * getattr(cost, row.name)
    return out


@functools.cache
def _eye(u: int, device: torch.device) -> Tensor:
    """The ``(u, u)`` boolean identity, made once per size and device (outside inference mode, so
    that autograd may save it)."""
    with torch.inference_mode(False):
        return torch.eye(u, dtype=torch.bool, device=device)


def _others(values: Tensor, reduce: str) -> Tensor:
    """For ``values (*batch, U)``: the sum / max / min over the *other* UAVs, ``(*batch, U)``.

    With ``U = 1`` the result is the identity of the reduction (0, -inf, +inf)."""
    u = values.shape[-1]
    eye = _eye(u, values.device)
    mat = values.unsqueeze(-2).expand(values.shape[:-1] + (u, u))
    if reduce == "sum":
        return mat.masked_fill(eye, 0.0).sum(-1)
    if reduce == "max":
        return mat.masked_fill(eye, -math.inf).amax(-1)
    return mat.masked_fill(eye, math.inf).amin(-1)


class FleetOthers(NamedTuple):
    """What the representatives of the other UAVs bring to a candidate's fleet total, each
    ``(*batch, U, 1)`` (UAV ``u``: over the others): the sum of their single-path costs, the
    latest of their earliest arrivals, the earliest of their latest ones, and the shortest of
    their lengths (without envelopes) or the narrowest of their windows (with them)."""

    single_sum: Tensor
    t_early_max: Tensor
    t_late_min: Tensor
    narrowest: Tensor


def fleet_others(rep: PathTerms, params: CostParams) -> FleetOthers:
    """:class:`FleetOthers` of the representatives' terms ``rep (*batch, U)``: computed once for
    every call of a round that scores candidates against the same representatives."""
    narrow = rep.length if params.vehicle is None else rep.t_late - rep.t_early
    return FleetOthers(_others(rep.single, "sum").unsqueeze(-1), _others(rep.t_early, "max").unsqueeze(-1),
                       _others(rep.t_late, "min").unsqueeze(-1), _others(narrow, "min").unsqueeze(-1))


def fleet_totals(own: PathTerms, rep: PathTerms, params: CostParams, *,
                 others: FleetOthers | None = None) -> Tensor:
    """Co-evolution fitness (§2.3, Fig. 5) from single-path terms: individual ``i`` of UAV ``u``
    (``own``, ``(*batch, U, N)``) scored by the fleet ``total`` of that individual flown with the
    representatives of the other UAVs (``rep``, ``(*batch, U)``); ``(*batch, U, N)``, equal to
    :func:`evaluate` of each assembled fleet (the table's path terms are in ``single``; its
    fleet term is eq. 12's). ``others``: :func:`fleet_others` of ``rep``, if made already."""
    cp = params
    u = cp.n_uavs
    o = fleet_others(rep, cp) if others is None else others
    single = (own.single + o.single_sum) / u
    t_lo = torch.maximum(o.t_early_max, own.t_early)
    t_hi = torch.minimum(o.t_late_min, own.t_late)
    if cp.vehicle is None:
        t_min = _narrowest(torch.minimum(o.narrowest, own.length), own, None, cp)
    else:
        t_min = _narrowest(own.length, own, None, cp, o.narrowest)
    w_coop = cp.terms.weight(cp.terms.fleet[0], cp.weights)
    return single + w_coop * coop_from_windows(t_lo, t_hi, t_min)
