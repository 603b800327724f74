"""IPOP restarts of the batched CMA-ES (Auger & Hansen, CEC 2005), entry by entry.

An entry whose stop criteria (:mod:`.stop`) fire restarts *alone*: its population size is
multiplied by ``ipop_factor``, ``sigma``, ``C`` and the paths are reset, its mean goes back to its
initial mean (or to a uniform point of its box when a generator is given), its best-so-far is kept.
It is retired (``done``) instead when IPOP is off, when the target is reached or the budget spent,
when it would need more than ``max_restarts`` restarts, or when the larger population would not fit
in its remaining budget. Entries then run with different population sizes: the sample is
``(*B, L, D)`` with ``L`` the largest running population (:func:`sample_width`), and rows past an
entry's own ``lambda`` are padding that the update ignores. Why per entry and not all together:
docs/MODEL.md, section "CMA-ES".
"""

from __future__ import annotations

import math
from dataclasses import replace

import torch
from torch import Tensor

from .box import from_box, margin
from .params import CMAESParams
from .state import CMAESState, pick

__all__ = ["ipop", "reset", "sample_width"]


def sample_width(state: CMAESState, params: CMAESParams) -> int:
    """``L``, the rows of the next sample: the largest population among the running entries."""
    if not params.ipop:
        return params.base_popsize(state.dim)
    running = torch.where(state.done, 0, state.lam)
    # one host sync per generation: the sample's shape follows the largest running population
    return max(int(running.max()) if running.numel() else 0, params.base_popsize(state.dim))


def ipop(state: CMAESState, params: CMAESParams, stopped: Tensor, final: Tensor,
         generator: torch.Generator | None) -> CMAESState:
    """Restart the ``stopped`` entries that may (not ``final``, restarts and budget left); retire the
    others."""
    device = state.sigma.device
    next_lam = torch.floor(state.lam.to(torch.float64) * params.ipop_factor).to(torch.int64)
    can = stopped & ~final & torch.tensor(params.ipop, device=device)
    can = can & (state.restarts < params.max_restarts)
    if params.max_evals is not None:
        can = can & (state.evals + next_lam <= params.max_evals)
    state = replace(state, done=state.done | (stopped & ~can))
    if bool(can.any()):
        state = reset(state, params, can, next_lam, generator)
    return state


def reset(
    state: CMAESState, params: CMAESParams, mask: Tensor, lam: Tensor, generator: torch.Generator | None
) -> CMAESState:
    """Reset the distribution of the entries in ``mask`` with population sizes ``lam``."""
    dtype, device = state.sigma.dtype, state.sigma.device
    lo, hi = state.lower, state.upper
    if generator is not None:
        u = torch.rand(state.mean.shape, generator=generator, device=generator.device, dtype=dtype).to(device)
        mean0 = from_box(lo + u * (hi - lo), lo, hi, margin(lo, hi, params))
    else:
        mean0 = state.mean0
    n = state.dim
    if state.B is None:
        C0, B0 = state.scale0.square(), None
    else:
        C0 = torch.diag_embed(state.scale0.square())
        B0 = pick(mask, torch.eye(n, device=device, dtype=dtype).expand_as(state.B), state.B)
    zero = torch.zeros_like(state.mean)
    return replace(
        state,
        mean=pick(mask, mean0, state.mean),
        sigma=torch.where(mask, state.sigma_init, state.sigma),
        C=pick(mask, C0, state.C),
        B=B0,
        D=pick(mask, state.scale0, state.D),
        p_sigma=pick(mask, zero, state.p_sigma),
        p_c=pick(mask, zero, state.p_c),
        generation=torch.where(mask, 0, state.generation),
        lam=torch.where(mask, lam, state.lam),
        restarts=state.restarts + mask.to(torch.int64),
        f_hist=pick(mask, torch.full_like(state.f_hist, math.nan), state.f_hist),
        flat_count=torch.where(mask, 0, state.flat_count),
    )
