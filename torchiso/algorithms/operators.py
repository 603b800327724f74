"""Update steps shared by the algorithms: each lives here once.

- :func:`encircle` — the grey-wolf encircling move, paper eqs. 16-19 (ISO's bellwether lead, and
  every GWO-family update).
- :func:`spiral_around` / :func:`spiral_from` — the logarithmic spiral of ISO's interaction, eqs. 20-21.
- :func:`levy` / :func:`mantegna_sigma` — Lévy-stable steps by Mantegna's algorithm, eqs. 23-25.
- :func:`random_partners` — a uniformly random *other* individual for each individual;
  :func:`distinct_partners` — ``k`` distinct ones, all different from ``i`` (DE's ``r1, r2, r3``).
- :func:`resolve_last_writer` / :func:`last_writers` — how several proposals for the same
  individual in one vectorized generation are merged (the one from the highest-indexed proposer
  wins, as the last write of the paper's sequential loop would).
- :func:`reference_leaders`, :func:`ranked_leaders`, :func:`population_leaders` — leader selection
  (row gathers and the best row come from :mod:`torchiso.core.rows`).

All tensors carry leading batch dimensions: populations ``(*batch, N, D)``, fitness ``(*batch, N)``.
"""

from __future__ import annotations

import math

import torch

from ..core import random
from ..core.contract import Context
from ..core.rows import gather_rows
from ..core.shapes import broadcast_shapes


def linear_schedule(start: float, end: float, t: int, total: int) -> float:
    """Value at step ``t`` of a schedule going linearly from ``start`` (t=0) to ``end`` (t=total)."""
    frac = min(max(t / max(total, 1), 0.0), 1.0)
    return start + (end - start) * frac


def decreasing_to_zero(start: float, ctx: Context) -> float:
    """GWO's ``a`` (and ISO's lead coefficient): linear from ``start`` to 0 over the horizon, the
    value for the move made after generation ``ctx.generation`` (the reference code's
    ``a = 2 - l * 2 / Max_iter`` with ``l = generation - 1``)."""
    return linear_schedule(start, 0.0, ctx.generation - 1, ctx.iters)


def encircle(
    leader: torch.Tensor, x: torch.Tensor, a: float, generator: torch.Generator
) -> torch.Tensor:
    """Move ``x (*batch, N, D)`` around ``leader (*batch, 1 or N, D)``, eqs. 16-19.

    Shapes broadcast: GWO passes its three leaders as ``(*batch, 3, 1, D)`` against
    ``(*batch, 1, N, D)`` to draw the three moves in one call.

    ``D = |C * P - X|``, ``X' = P - A * D`` with ``A = 2 a r1 - a`` and ``C = 2 r2``, where
    ``r1, r2 ~ U[0, 1]`` are drawn per individual and per coordinate.
    """
    shape = broadcast_shapes(leader.shape, x.shape)
    r = random.rand((2, *shape), generator, device=x.device, dtype=x.dtype)
    # in place on the fresh random tensor (this runs on every individual every generation), with
    # the factor 2 of C moved into A: the powers of 2 keep the result bit for bit that of the
    # formula as written, in fewer passes
    half_dist = r[1].mul_(leader).sub_(x, alpha=0.5).abs_()  # |C P - X| / 2
    return half_dist.mul_(r[0].mul_(-4.0 * a).add_(2.0 * a)).add_(leader)  # P - 2 A |C P - X| / 2


def encircle_relative(
    leader: torch.Tensor, x: torch.Tensor, a: float, generator: torch.Generator
) -> torch.Tensor:
    """The encircling move with ``C`` on the difference: ``X' = P - A |C (P - X)|``.

    Eq. 17's ``|C P - X|`` scales the leader's *position* by ``C ~ U[0, 2]``, which pulls moves
    towards the origin (the origin bias of GWO-type updates); here ``C`` scales the distance, so
    the move commutes with translations of the search space. Same draws as :func:`encircle`.
    """
    shape = broadcast_shapes(leader.shape, x.shape)
    r = random.rand((2, *shape), generator, device=x.device, dtype=x.dtype)
    half_dist = r[1].mul_(leader - x).abs_()  # |C (P - X)| / 2
    return half_dist.mul_(r[0].mul_(-4.0 * a).add_(2.0 * a)).add_(leader)


def spiral_around(
    center: torch.Tensor, x: torch.Tensor, l: torch.Tensor, b: float  # noqa: E741
) -> torch.Tensor:
    """Logarithmic spiral of ``x`` around ``center``, eqs. 20-21.

    ``|center - x| * exp(b l) * cos(2 pi l) + center``; ``l (*batch, N, 1)`` in ``[-1, 1]``.
    """
    return spiral_from((center - x).abs_(), center, l, b)


def spiral_from(radius: torch.Tensor, center: torch.Tensor, l: torch.Tensor, b: float) -> torch.Tensor:  # noqa: E741
    """:func:`spiral_around` from the radius ``|center - x|`` (overwritten with the result)."""
    return radius.mul_(torch.exp(b * l).mul_(torch.cos(2.0 * math.pi * l))).add_(center)


def mantegna_sigma(beta: float) -> float:
    """Standard deviation of the numerator in Mantegna's algorithm, eq. 25 (``sigma_v = 1``)."""
    num = math.gamma(1.0 + beta) * math.sin(math.pi * beta / 2.0)
    den = math.gamma((1.0 + beta) / 2.0) * beta * 2.0 ** ((beta - 1.0) / 2.0)
    return (num / den) ** (1.0 / beta)


def levy(
    shape: tuple[int, ...],
    generator: torch.Generator,
    *,
    beta: float = 1.5,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """Lévy-stable steps ``s = u / |v|^(1/beta)``, eq. 24.

    ``u ~ N(0, sigma_u^2)`` with ``sigma_u`` from eq. 25, ``v ~ N(0, 1)``; the tail of ``s`` decays
    as ``|s|^-(1+beta)`` (eq. 23 with ``lambda = 1 + beta``).
    """
    if not 0.0 < beta <= 2.0:
        raise ValueError(f"beta must be in (0, 2], got {beta}")
    uv = random.randn((2, *shape), generator, device=device, dtype=dtype)
    # |v|^(-1/beta) as exp(-log|v| / beta): several times faster than pow on the CPU. The
    # exponent is capped (at 80, or where sigma_u |u| e^cap would overflow the dtype): a float
    # normal can be exactly 0 (Box-Muller gives both numbers of a pair 0 when its radius is, and
    # small draws take u and v from one pair), and v = 0 would make the step inf, or 0 * inf =
    # NaN, which no clamp to the box repairs; the cap only touches |v| < e^(-cap beta)
    cap = min(80.0, math.log(torch.finfo(uv.dtype).max / 16.0))
    inv = uv[1].abs_().log_().mul_(-1.0 / beta).clamp_(max=cap).exp_()
    return uv[0].mul_(mantegna_sigma(beta)).mul_(inv)


def random_partners(
    batch_shape: tuple[int, ...], n: int, generator: torch.Generator, device: torch.device
) -> torch.Tensor:
    """For each individual ``i`` a uniformly random ``j != i``, ``(*batch, N)`` int64."""
    if n < 2:
        raise ValueError(f"a partner needs a population of at least 2, got {n}")
    offset = torch.randint(1, n, (*batch_shape, n), generator=generator, device=device)
    return (torch.arange(n, device=device) + offset) % n


def distinct_partners(
    batch_shape: tuple[int, ...], n: int, k: int, generator: torch.Generator, device: torch.device
) -> torch.Tensor:
    """For each individual ``i``, ``k`` distinct random indices all ``!= i``: ``(*batch, N, k)`` int64.

    Every ordered ``k``-tuple of distinct indices other than ``i`` is equally likely. Sampling
    without replacement is done on the offsets ``1 .. N-1`` from ``i``: the ``j``-th draw is uniform
    over the ``N-1-j`` offsets not yet taken, found by skipping the taken ones in increasing order.
    The cost is ``O(N k^2)``, with no ``N x N`` score matrix.
    """
    if n < k + 1:
        raise ValueError(f"{k} distinct partners need a population of at least {k + 1}, got {n}")
    picks: list[torch.Tensor] = []
    for j in range(k):
        v = torch.randint(0, n - 1 - j, (*batch_shape, n), generator=generator, device=device)
        if picks:
            taken = torch.sort(torch.stack(picks, dim=-1), dim=-1).values
            for s in taken.unbind(-1):
                v = v + (v >= s).long()
        picks.append(v)
    offset = torch.stack(picks, dim=-1) + 1
    return (torch.arange(n, device=device).unsqueeze(-1) + offset) % n


def last_writers(targets: torch.Tensor, n: int) -> torch.Tensor:
    """For each of the ``n`` rows, the highest index ``m`` with ``targets[..., m] == row``, or -1
    where no proposal names the row: ``targets (*batch, M)`` -> ``(*batch, n)`` int64.

    ``scatter`` with duplicate indices is nondeterministic on CUDA, so the winner is found with a
    deterministic ``amax`` reduction.
    """
    m = targets.shape[-1]
    order = torch.arange(m, device=targets.device).expand_as(targets)
    winner = torch.full((*targets.shape[:-1], n), -1, dtype=torch.long, device=targets.device)
    return winner.scatter_reduce(-1, targets, order, reduce="amax", include_self=True)


def resolve_last_writer(
    current: torch.Tensor, targets: torch.Tensor, proposals: torch.Tensor
) -> torch.Tensor:
    """Apply ``proposals (*batch, M, D)`` to rows ``targets (*batch, M)`` of ``current (*batch, N, D)``.

    Where several proposals name the same row, the one with the highest proposal index wins
    (:func:`last_writers`); rows that nobody names keep their value.
    """
    winner = last_writers(targets, current.shape[-2])
    moved = (winner >= 0).unsqueeze(-1)
    picked = gather_rows(proposals, winner.clamp(min=0))
    # into the fresh rows where the shapes allow: one population-sized allocation less (a
    # selection from [proposals; current] by index measured faster alone, slower in a generation)
    shape = broadcast_shapes(picked.shape, current.shape)
    return torch.where(moved, picked, current, out=picked if picked.shape == shape else None)


def ranked_leaders(
    x: torch.Tensor, f: torch.Tensor, leaders: torch.Tensor, scores: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``k`` best of (current leaders ∪ population): a new best demotes the old ones.

    ``leaders (*batch, k, D)``, ``scores (*batch, k)``; returns the same shapes, best first.
    """
    k = leaders.shape[-2]
    pool_x = torch.cat([leaders, x], dim=-2)
    pool_f = torch.cat([scores, f], dim=-1)
    top_f, idx = torch.topk(pool_f, k, dim=-1, largest=False, sorted=True)
    return gather_rows(pool_x, idx), top_f


def reference_leaders(
    x: torch.Tensor, f: torch.Tensor, leaders: torch.Tensor, scores: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Alpha, beta, delta as the reference GWO code updates them: no demotion.

    The reference loops over wolves with three independent tests
    ``f < alpha``; ``alpha < f < beta``; ``alpha < f``, ``beta < f < delta``, each against the
    *running* scores. A wolf that beats alpha replaces alpha only, so the old alpha is lost instead
    of becoming beta. The loop is reproduced exactly without a loop: the running alpha score is a
    cumulative minimum, and a wolf qualifies for beta iff it is above the running alpha; the running
    beta is a cumulative minimum over qualifiers, and so on. Among equal candidates the first wins,
    as the strict ``<`` of the loop does.
    """
    ranks = leaders.shape[-2]
    best_f, best_i = [], []
    cand, inf = f, None  # every wolf qualifies for alpha
    for r in range(ranks):
        # best qualifier of this rank (the first of equals)
        fmin, idx = cand.min(dim=-1)
        best_f.append(fmin)
        best_i.append(idx)
        if r + 1 < ranks:  # who qualifies for the next rank: above this rank's running score
            running = torch.minimum(torch.cummin(cand, dim=-1).values, scores[..., r, None])  # (*batch, N)
            inf = torch.full_like(f, math.inf) if inf is None else inf
            cand = torch.where(f > running, cand, inf)
    # each rank's qualifier against its old leader (the old one wins ties: strict <), all at once
    fmin = torch.stack(best_f, dim=-1)  # (*batch, ranks)
    take = fmin < scores
    new_x = gather_rows(x, torch.stack(best_i, dim=-1))  # (*batch, ranks, D)
    return torch.where(take.unsqueeze(-1), new_x, leaders), torch.where(take, fmin, scores)


def population_leaders(
    x: torch.Tensor, f: torch.Tensor, leaders: torch.Tensor, scores: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``k`` best of the current population only, best first; previous leaders are ignored.

    For algorithms whose population is an archive of personal bests (greedy replacement, as in
    IGWO), this is "the three best wolves of the population". The previous leaders enter only with
    score ``+inf``, to fill the ranks when ``N < k``.
    """
    return ranked_leaders(x, f, leaders, torch.full_like(scores, math.inf))
