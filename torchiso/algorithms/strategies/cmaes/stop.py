"""The stop criteria of the batched CMA-ES, evaluated per entry after every update.

Hansen's tutorial (arXiv:1604.00772), Appendix B.3, with pycma's defaults: ``tol_fun`` (range of
the best fitness over the last ``10 + ceil(30 n / lambda)`` generations and of the current
population), ``tol_x`` (``sigma max(sqrt(C_ii), |p_c,i|)`` against the initial ``sigma``),
``tol_up_sigma``, ``tol_condition`` (condition number of ``C``), no effect of a 0.1-sigma step along
a principal axis (cycled with the generation) or of a 0.2-sigma step in a coordinate, flat fitness
(the best equals the ``ceil(0.1 + lambda / 4)``-th best for more than ``tol_flat_fitness``
generations in a row), and a non-finite ``C`` or ``sigma``. Two more end an entry for good: its
best reaching ``ftarget``, its evaluations reaching ``max_evals``. Each criterion is one function of
the updated state returning a ``(*B,)`` bool; :func:`criteria` packs them into the bits of
:data:`STOP_REASONS`. What happens then (retire or restart) is :mod:`.restart`'s.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from .params import CMAESParams
from .state import CMAESState

__all__ = ["FINAL", "STOP_REASONS", "criteria"]

#: Bits of :attr:`CMAESState.stop_flags`: the criteria that fired at an entry's last stop.
STOP_REASONS: dict[str, int] = {
    "tol_fun": 1,
    "tol_x": 2,
    "tol_up_sigma": 4,
    "tol_condition": 8,
    "no_effect_axis": 16,
    "no_effect_coord": 32,
    "flat_fitness": 64,
    "non_finite": 128,
    "ftarget": 256,
    "max_evals": 512,
}

#: The bits after which an entry is not restarted: the target is reached or the budget spent.
FINAL: int = STOP_REASONS["ftarget"] | STOP_REASONS["max_evals"]


def tol_fun(s: CMAESState, f_sorted: Tensor, tol: float) -> Tensor:
    """The best fitness of the window of generations and the current population both span < ``tol``."""
    dtype, width, depth = s.sigma.dtype, f_sorted.shape[-1], s.f_hist.shape[-1]
    hist_w = 10 + torch.ceil(30 * s.dim / s.lam.to(dtype)).to(torch.int64)
    slots = torch.arange(depth, device=s.sigma.device)
    in_win = slots < torch.minimum(hist_w, torch.full_like(hist_w, depth))[..., None]
    h_max = torch.where(in_win, s.f_hist, -math.inf).amax(-1)
    h_min = torch.where(in_win, s.f_hist, math.inf).amin(-1)
    f_worst = f_sorted.gather(-1, (s.lam - 1).clamp(max=width - 1)[..., None]).squeeze(-1)
    full_hist = s.generation >= torch.clamp(hist_w, max=depth)
    return full_hist & (h_max - h_min < tol) & (f_worst - f_sorted[..., 0] < tol)


def coordinate_sd(s: CMAESState) -> Tensor:
    """``sqrt(C_ii)`` ``(*B, D)``: the standard deviation of every coordinate, before ``sigma``."""
    if s.B is None:
        return s.C.sqrt()
    return torch.diagonal(s.C, dim1=-2, dim2=-1).clamp_min(0).sqrt()


def eigen_range(s: CMAESState) -> tuple[Tensor, Tensor]:
    """The largest and the smallest eigenvalue of ``C``, ``(*B,)`` each."""
    if s.B is None:
        return s.C.amax(-1), s.C.amin(-1)
    return s.D.amax(-1).square(), s.D.amin(-1).square()


def tol_x(s: CMAESState, sd: Tensor, tol: float) -> Tensor:
    """Every coordinate's step, ``sigma max(sqrt(C_ii), |p_c,i|)``, below ``tol`` times the initial sigma."""
    return (s.sigma[..., None] * torch.maximum(sd, s.p_c.abs())).amax(-1) < tol * s.sigma_init


def tol_up_sigma(s: CMAESState, ev_max: Tensor, tol: float) -> Tensor:
    """``sigma`` grew by more than ``tol`` times the largest principal standard deviation."""
    return s.sigma / s.sigma_init > tol * ev_max.sqrt()


def tol_condition(ev_max: Tensor, ev_min: Tensor, tol: float) -> Tensor:
    """The condition number of ``C`` above ``tol``."""
    return ev_max > tol * ev_min


def no_effect_axis(s: CMAESState) -> Tensor:
    """A 0.1-sigma step along principal axis ``(g - 1) mod n`` leaves the mean unchanged."""
    axis = (s.generation - 1) % s.dim
    d_axis = s.D.gather(-1, axis[..., None]).squeeze(-1)
    if s.B is None:
        m_axis = s.mean.gather(-1, axis[..., None]).squeeze(-1)
        return m_axis + 0.1 * s.sigma * d_axis == m_axis
    b_axis = s.B.gather(-1, axis[..., None, None].expand(*s.batch_shape, s.dim, 1)).squeeze(-1)
    return (s.mean + (0.1 * s.sigma * d_axis)[..., None] * b_axis == s.mean).all(-1)


def no_effect_coord(s: CMAESState, sd: Tensor) -> Tensor:
    """A 0.2-sigma step in some coordinate leaves the mean unchanged."""
    return (s.mean + 0.2 * s.sigma[..., None] * sd == s.mean).any(-1)


def flat_fitness(s: CMAESState, f_sorted: Tensor) -> Tensor:
    """Consecutive generations (``(*B,)`` int64) whose best equals the ``ceil(0.1 + lambda / 4)``-th best."""
    flat_k = torch.ceil(0.1 + s.lam.to(s.sigma.dtype) / 4).to(torch.int64) - 1
    kth = f_sorted.gather(-1, flat_k.clamp(max=f_sorted.shape[-1] - 1)[..., None]).squeeze(-1)
    return torch.where(kth == f_sorted[..., 0], s.flat_count + 1, 0)


def criteria(s: CMAESState, params: CMAESParams, f_sorted: Tensor, finite: Tensor) -> tuple[Tensor, Tensor]:
    """``(flags, flat_count)``: the :data:`STOP_REASONS` bits that fire for the updated state ``s``
    (``(*B,)`` int64, 0 where none does) and the new count of flat generations.

    ``f_sorted`` is this generation's fitness, best first; ``finite`` the entries whose update stayed
    finite (:func:`~.equations.finite`).
    """
    sd = coordinate_sd(s)
    ev_max, ev_min = eigen_range(s)
    flat_count = flat_fitness(s, f_sorted)
    r = STOP_REASONS
    flags = (
        tol_fun(s, f_sorted, params.tol_fun) * r["tol_fun"]
        + tol_x(s, sd, params.tol_x) * r["tol_x"]
        + tol_up_sigma(s, ev_max, params.tol_up_sigma) * r["tol_up_sigma"]
        + tol_condition(ev_max, ev_min, params.tol_condition) * r["tol_condition"]
        + no_effect_axis(s) * r["no_effect_axis"]
        + no_effect_coord(s, sd) * r["no_effect_coord"]
        + (flat_count > params.tol_flat_fitness) * r["flat_fitness"]
        + (~finite) * r["non_finite"]
    ).to(torch.int64)
    if params.ftarget is not None:
        flags = flags + (s.best_f <= params.ftarget) * r["ftarget"]
    if params.max_evals is not None:
        flags = flags + (s.evals >= params.max_evals) * r["max_evals"]
    return flags, flat_count
