"""Improved grey wolf optimizer (I-GWO), Nadimi-Shahraki, Taghian & Mirjalili 2021, Expert Syst.
Appl. 166, 113917: GWO plus dimension learning-based hunting (DLH).

Each generation builds two candidates for every wolf ``X_i`` from the same population: ``X_GWO,i``,
the GWO move (:func:`~torchiso.algorithms.wolves.gwo.hunt`, eqs. 16-19 of the sheep paper), and
``X_DLH,i`` (I-GWO eqs. 10-12), a move towards a neighbour drawn per dimension within the radius
``||X_i - X_GWO,i||``. The fitter of the two replaces ``X_i`` only if strictly fitter (eq. 13).
Leaders: the three best wolves of the population (``"population"``, the default,
:func:`~torchiso.algorithms.operators.population_leaders`), ``"reference"`` (the authors' code) or
``"ranked"``. Both candidates are clamped to the box. The ``N x N`` neighbourhoods are built one
block of rows at a time (:data:`BLOCK_BYTES`), so their memory is bounded.

Key choice: one generation is ONE ask of ``2N`` rows, ``X_GWO`` in rows ``0..N-1`` and ``X_DLH`` in
rows ``N..2N-1``, so IGWO spends ``2N`` evaluations per generation. The equations and the choices
of the reference code: docs/MODEL.md, "IGWO".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ...core.blocks import map_rows
from ...core.contract import Context
from ..operators import decreasing_to_zero
from .gwo import GWO, GWOParams, PackState, hunt, update_leaders

#: Memory of one block of neighbourhood rows, so that a generation's peak does not grow as N^2.
BLOCK_BYTES = 64 * 2**20
#: Bytes per pair (i, j) of a block at its peak: the distance (float64 at most) then the mask, its
#: int64 copy and its running count.
PAIR_BYTES = 8 + 1 + 8 + 8


@dataclass(frozen=True)
class IGWOParams(GWOParams):
    """Those of :class:`~torchiso.algorithms.wolves.gwo.GWOParams`, with ``leaders`` defaulting
    to "population" (the paper's three best wolves of the population)."""

    leaders: str = "population"


def random_neighbours(mask: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Uniform picks among the ``True`` columns of each row of ``mask``, driven by ``u``.

    ``mask (*batch, N, N)`` bool, every row with at least one ``True``; ``u (*batch, N, K)`` uniform
    in ``[0, 1)``, one per pick; returns column indices ``(*batch, N, K)``: pick ``k`` of row ``i`` is
    the ``floor(u * count_i)``-th ``True`` of the row, found by ``searchsorted`` on the row's
    running count, so no ``(N, N, K)`` score tensor is built.
    """
    counts = mask.sum(-1, keepdim=True)  # (*batch, N, 1)
    u = torch.minimum((u * counts).floor().long(), counts - 1)  # 0-based rank among neighbours
    running = mask.long().cumsum(-1)  # (*batch, N, N), non-decreasing
    return torch.searchsorted(running, u + 1)


def neighbourhood(x: torch.Tensor, x_gwo: torch.Tensor, rows: slice = slice(None)) -> torch.Tensor:
    """``N_i`` as a mask ``(*batch, N, N)``: ``[i, j]`` iff ``||X_i - X_j|| <= ||X_i - X_GWO,i||``;
    only the rows ``i`` in ``rows`` (all by default)."""
    radius = torch.linalg.vector_norm(x[..., rows, :] - x_gwo[..., rows, :], dim=-1)  # eq. 10
    # computed directly, not through a matrix product, so a row's distances are the same in any block
    dist = torch.cdist(x[..., rows, :], x, compute_mode="donot_use_mm_for_euclid_dist")
    return dist <= radius.unsqueeze(-1)  # eq. 11


def neighbour_picks(x: torch.Tensor, x_gwo: torch.Tensor, u: torch.Tensor,
                    rows: slice = slice(None)) -> torch.Tensor:
    """:func:`random_neighbours` of :func:`neighbourhood` for the rows ``rows`` (all by default),
    ``u (*batch, len(rows), K)`` -> ``(*batch, len(rows), K)``, one block of rows of at most
    :data:`BLOCK_BYTES` at a time."""
    n = x.shape[-2]
    start, stop, _ = rows.indices(n)
    step = max(1, BLOCK_BYTES // (PAIR_BYTES * n * max(1, math.prod(x.shape[:-2]))))
    return torch.cat([random_neighbours(neighbourhood(x, x_gwo, slice(i, min(i + step, stop))),
                                        u[..., i - start : i - start + step, :])
                      for i in range(start, stop, step)], dim=-2)


def dimension_learning(x: torch.Tensor, x_gwo: torch.Tensor, ctx: Context) -> torch.Tensor:
    """``X_DLH (*batch, N, D)`` from the population and its GWO candidates, eq. 12; the
    per-coordinate draws one block of rows at a time (:mod:`~torchiso.core.blocks`)."""
    n, d = x.shape[-2], x.shape[-1]
    batch = tuple(x.shape[:-2])
    neighbour = map_rows(lambda s: neighbour_picks(x, x_gwo, ctx.rand(*batch, len(range(n)[s]), d), s),
                         n, ctx.rows)
    perm = torch.argsort(ctx.rand(*batch, n), dim=-1)

    def learn(s: slice) -> torch.Tensor:
        xs = x[..., s, :]
        x_n = torch.gather(x, -2, neighbour[..., s, :])  # x_n[..., i, d] = x[..., neighbour[i, d], d]
        p = perm[..., s]
        x_r = torch.gather(x, -2, p.unsqueeze(-1).expand(*p.shape, d))
        r = ctx.rand(*xs.shape)
        return ctx.box.clip_(xs + r * (x_n - x_r))

    return map_rows(learn, n, ctx.rows)


def propose(state: PackState, params: IGWOParams, ctx: Context) -> tuple[torch.Tensor, PackState]:
    x = state.x
    x_gwo = hunt(x, state.leaders, decreasing_to_zero(params.a, ctx), ctx)
    return torch.cat([x_gwo, dimension_learning(x, x_gwo, ctx)], dim=-2), state


def accept(state: PackState, params: IGWOParams, ctx: Context, x: torch.Tensor,
           f: torch.Tensor) -> PackState:
    n = state.x.shape[-2]
    gwo_wins = (f[..., :n] < f[..., n:]).unsqueeze(-1)
    cand_x = torch.where(gwo_wins, x[..., :n, :], x[..., n:, :])
    cand_f = torch.where(gwo_wins.squeeze(-1), f[..., :n], f[..., n:])
    better = cand_f < state.f
    new_x = torch.where(better.unsqueeze(-1), cand_x, state.x)
    new_f = torch.where(better, cand_f, state.f)
    return update_leaders(state, params, new_x, new_f)


class IGWO(GWO):
    """I-GWO (GWO + dimension learning-based hunting); parameters: :class:`IGWOParams`."""

    name = "igwo"
    min_pop_size = 3
    Params = IGWOParams
    propose = staticmethod(propose)
    accept = staticmethod(accept)


__all__ = ["IGWO", "IGWOParams", "dimension_learning", "neighbour_picks", "neighbourhood",
           "random_neighbours"]
