"""The strategy constants of the batched CMA-ES: weights and learning rates of Table 1.

Hansen's tutorial (arXiv:1604.00772), Table 1: recombination weights ``w_i`` from ``w'_i = ln((lambda
+ 1) / 2) - ln i``, the variance-effective selection mass ``mu_eff``, and the learning rates
``c_sigma``, ``d_sigma``, ``c_c``, ``c_1``, ``c_mu``. They are tensors ``(*B,)`` because IPOP gives
each entry its own ``lambda``; the weights are laid out over the ``L`` rows of the sample (zero past
an entry's ``lambda``). ``c_mu`` has the ``1/4`` offset of pycma (its ``rankmu_offset``). The
separable variant multiplies ``c_1`` and ``c_mu`` by ``(n + 2) / 3`` (Ros & Hansen, PPSN 2008). With
``active=True`` the ``lambda - mu`` worst ranks get the negative weights of Table 1, bounded by
``alpha_mu``, ``alpha_mueff`` and ``alpha_posdef``. Also here: the period of the lazy
eigendecomposition (Appendix B.2), ``E|N(0, I)|`` and the length of the fitness history.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import Tensor

from .params import CMAESParams
from .state import CMAESState

__all__ = ["Constants", "chi_n", "constants", "hist_len"]


class Constants(NamedTuple):
    """Table 1 for every entry; ``weights`` by rank, positive for ranks < mu, negative (active) or 0 after."""

    weights: Tensor  # (*B, L)
    mueff: Tensor
    cs: Tensor
    ds: Tensor
    cc: Tensor
    c1: Tensor
    cmu: Tensor
    eig_every: Tensor  # (*B,) int64


def mu_of(lam: Tensor, params: CMAESParams, dim: int) -> Tensor:
    """``mu`` for every entry's ``lambda``: half, or the given ``mu``'s ratio to the base ``lambda``."""
    if params.mu is None:
        return lam // 2
    return torch.clamp((params.mu * lam) // params.base_popsize(dim), min=1)


def constants(state: CMAESState, params: CMAESParams, width: int) -> Constants:
    """Default parameters of Table 1 for every entry's ``lambda``, weights laid out over ``width`` ranks."""
    n = float(state.dim)
    dtype, device = state.sigma.dtype, state.sigma.device
    lam = state.lam.to(dtype)
    mu = mu_of(state.lam, params, state.dim)
    rank = torch.arange(1, width + 1, device=device, dtype=dtype)
    w_raw = torch.log((lam[..., None] + 1) / 2) - torch.log(rank)  # w'_i, Table 1
    pos = rank <= mu[..., None].to(dtype)
    neg = (rank <= lam[..., None]) & ~pos & (w_raw < 0)
    wp = torch.where(pos, w_raw, 0)
    wn = torch.where(neg, w_raw, 0)
    sum_p = wp.sum(-1)
    mueff = sum_p.square() / wp.square().sum(-1)  # Table 1
    sum_n = wn.sum(-1)  # <= 0
    mueff_neg = sum_n.square() / wn.square().sum(-1).clamp_min(torch.finfo(dtype).tiny)

    cs = (mueff + 2) / (n + mueff + 5)  # Table 1 throughout
    ds = 1 + 2 * torch.clamp(torch.sqrt((mueff - 1) / (n + 1)) - 1, min=0) + cs
    cc = (4 + mueff / n) / (n + 4 + 2 * mueff / n)
    alpha_cov = 2.0
    c1 = alpha_cov / ((n + 1.3) ** 2 + mueff)
    cmu = alpha_cov * (0.25 + mueff + 1 / mueff - 2) / ((n + 2) ** 2 + alpha_cov * mueff / 2)
    if params.separable:
        # Ros & Hansen 2008: a diagonal C has n, not n^2/2, free parameters: learn (n+2)/3 faster
        c1 = c1 * (n + 2) / 3
        cmu = cmu * (n + 2) / 3
    c1 = torch.clamp(c1, max=1.0)
    cmu = torch.minimum(cmu, 1 - c1)

    weights = wp / sum_p[..., None]
    if params.active:
        # Table 1: scale the negative weights so that their sum is bounded by the three alphas;
        # alpha_posdef keeps C positive definite for any z (with the n/|z|^2 rescaling of eq. (46))
        tiny = torch.finfo(dtype).tiny
        alpha_mu = 1 + c1 / cmu.clamp_min(tiny)
        alpha_mueff = 1 + 2 * mueff_neg / (mueff + 2)
        alpha_posdef = (1 - c1 - cmu) / (n * cmu).clamp_min(tiny)
        scale = torch.minimum(torch.minimum(alpha_mu, alpha_mueff), alpha_posdef)
        weights = weights + scale[..., None] * wn / (-sum_n).clamp_min(tiny)[..., None]

    if params.eig_every is not None:
        eig_every = torch.full_like(state.lam, params.eig_every)
    else:
        # Appendix B.2: an O(n^3) decomposition every 1/(10 n (c1 + cmu)) generations keeps its
        # cost per generation at O(n^2) without changing the behaviour measurably
        eig_every = torch.clamp(torch.floor(1 / (10 * n * (c1 + cmu))), min=1).to(torch.int64)
    return Constants(weights, mueff, cs, ds, cc, c1, cmu, eig_every)


def chi_n(n: int) -> float:
    """E|N(0, I)| in dimension n, the tutorial's approximation."""
    return math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))


def hist_len(params: CMAESParams, dim: int) -> int:
    """Generations of best fitness kept for ``tol_fun``: ``10 + ceil(30 n / lambda)`` of the first run."""
    return 10 + math.ceil(30 * dim / params.base_popsize(dim))
