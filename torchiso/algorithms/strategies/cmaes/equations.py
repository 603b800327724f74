"""One CMA-ES generation as pure functions, each the equation of Hansen's tutorial it names.

Equation numbers are those of N. Hansen, "The CMA Evolution Strategy: A Tutorial"
(arXiv:1604.00772); every function takes and returns tensors with leading batch dimensions ``*B``
and works for the full covariance ``C (*B, D, D)`` and the separable one ``C (*B, D)`` (``B`` is
``None``). Sampling (38)-(40); selection and recombination (41)-(42) with ``c_m = 1``; the
conjugate evolution path (43); cumulative step-size adaptation (44), its exponent capped at 1 as
pycma does; the ``h_sigma`` stall and the evolution path (45); the rank-one and rank-mu terms with
the active weights rescaled by ``n / |z|^2`` (46); their sum with the decay of the old ``C`` (47);
and the lazy eigendecomposition ``C = B D^2 B^T`` (Appendix B.2), whose eigenvalues are clamped to
``eps * max`` to absorb round-off. Every ``(*B,)`` factor is broadcast by :func:`per_entry`. The
order of the floating-point operations is part of the contract: a result is reproduced bit for bit.
"""

from __future__ import annotations

import torch
from torch import Tensor

from .state import pick

__all__ = [
    "covariance", "eigendecomposition", "finite", "h_sigma", "move_mean", "path_c", "path_sigma",
    "rank_mu", "rank_one", "sample_y", "select", "step_size", "weighted_mean",
]


def per_entry(t: Tensor, like: Tensor) -> Tensor:
    """The ``(*B,)`` factor ``t`` with trailing unit dimensions to broadcast against ``like``."""
    return t.reshape(tuple(t.shape) + (1,) * (like.ndim - t.ndim))


def sample_y(z: Tensor, B: Tensor | None, D: Tensor) -> Tensor:
    """Eq. (39): ``y_k = B D z_k ~ N(0, C)`` for the rows ``z (*B, L, D)``."""
    if B is None:
        return z * D[..., None, :]
    return (z * D[..., None, :]) @ B.transpose(-1, -2)  # row k: B (D * z_k)


def select(f: Tensor, active: Tensor, z: Tensor, y: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """The ranking of eq. (41): ``(order, f sorted, z sorted, y sorted)``, best first; NaN and
    inactive rows rank last."""
    f = torch.where(torch.isnan(f) | ~active, torch.inf, f)
    # stable: among equal fitness (inf) the active rows, which come first, keep the low ranks
    order = torch.argsort(f, dim=-1, stable=True)
    idx = order[..., None].expand(*order.shape, z.shape[-1])
    return order, f.gather(-1, order), z.gather(-2, idx), y.gather(-2, idx)


def weighted_mean(w_pos: Tensor, v_sorted: Tensor) -> Tensor:
    """Eq. (41): ``<v>_w = sum_i w_i v_i:lambda`` over the positive weights ``(*B, L)``."""
    return (w_pos[..., None] * v_sorted).sum(-2)


def move_mean(mean: Tensor, sigma: Tensor, y_w: Tensor) -> Tensor:
    """Eq. (42) with ``c_m = 1``: ``m <- m + sigma <y>_w``."""
    return mean + sigma[..., None] * y_w


def path_sigma(p_sigma: Tensor, B: Tensor | None, z_w: Tensor, cs: Tensor, mueff: Tensor) -> Tensor:
    """Eq. (43): ``p_sigma <- (1 - c_sigma) p_sigma + sqrt(c_sigma (2 - c_sigma) mu_eff) C^{-1/2} <y>_w``,
    with ``C^{-1/2} <y>_w = B D^{-1} B^T B D <z>_w = B <z>_w``."""
    cinv_y = z_w if B is None else (B @ z_w[..., None]).squeeze(-1)
    return (1 - cs)[..., None] * p_sigma + torch.sqrt(cs * (2 - cs) * mueff)[..., None] * cinv_y


def step_size(sigma: Tensor, ps_norm: Tensor, cs: Tensor, ds: Tensor, chi: float) -> Tensor:
    """Eq. (44): ``sigma <- sigma exp(c_sigma / d_sigma (|p_sigma| / E|N(0, I)| - 1))``, the exponent
    capped at 1 so that one generation at most multiplies ``sigma`` by ``e``."""
    return sigma * torch.exp(torch.clamp(cs / ds * (ps_norm / chi - 1), max=1.0))


def h_sigma(ps_norm: Tensor, cs: Tensor, generation: Tensor, n: int, chi: float) -> Tensor:
    """The stall rule below eq. (45): 1 where ``|p_sigma| / sqrt(1 - (1 - c_sigma)^(2 (g + 1)))`` is
    below ``(1.4 + 2 / (n + 1)) E|N(0, I)|``, else 0 (in the dtype of ``ps_norm``)."""
    g1 = (generation + 1).to(ps_norm.dtype)
    return (ps_norm / torch.sqrt(1 - (1 - cs) ** (2 * g1)) < (1.4 + 2 / (n + 1)) * chi).to(ps_norm.dtype)


def path_c(p_c: Tensor, y_w: Tensor, h: Tensor, cc: Tensor, mueff: Tensor) -> Tensor:
    """Eq. (45): ``p_c <- (1 - c_c) p_c + h_sigma sqrt(c_c (2 - c_c) mu_eff) <y>_w``."""
    return (1 - cc)[..., None] * p_c + (h * torch.sqrt(cc * (2 - cc) * mueff))[..., None] * y_w


def rank_one(p_c: Tensor, separable: bool) -> Tensor:
    """The rank-one term of eq. (47): ``p_c p_c^T`` (its diagonal when separable)."""
    return p_c.square() if separable else p_c[..., :, None] * p_c[..., None, :]


def rank_mu(weights: Tensor, z_sorted: Tensor, y_sorted: Tensor, separable: bool) -> Tensor:
    """The rank-mu term of eq. (47), ``sum_i w°_i y_i y_i^T`` (its diagonal when separable), with
    eq. (46): a negative weight acts on ``y`` rescaled to length ``sqrt(n)`` in the ``C^{-1/2}``
    metric, ``w°_i = w_i n / |z_i|^2``."""
    n = z_sorted.shape[-1]
    z_sq = z_sorted.square().sum(-1).clamp_min(torch.finfo(z_sorted.dtype).tiny)
    w_circ = torch.where(weights < 0, weights * n / z_sq, weights)
    if separable:
        return (w_circ[..., None] * y_sorted.square()).sum(-2)
    return torch.einsum("...k,...ki,...kj->...ij", w_circ, y_sorted, y_sorted)


def covariance(C: Tensor, one: Tensor, mu: Tensor, weights: Tensor, h: Tensor, cc: Tensor,
               c1: Tensor, cmu: Tensor, separable: bool) -> Tensor:
    """Eq. (47): ``C <- (1 + c_1 delta(h_sigma) - c_1 - c_mu sum w_j) C + c_1 p_c p_c^T + c_mu
    rank-mu`` with ``delta(h_sigma) = (1 - h_sigma) c_c (2 - c_c)``; a full ``C`` is then made exactly
    symmetric by averaging it with its transpose."""
    delta_h = (1 - h) * cc * (2 - cc)
    decay = 1 + c1 * delta_h - c1 - cmu * weights.sum(-1)
    C = per_entry(decay, C) * C + per_entry(c1, C) * one + per_entry(cmu, C) * mu
    return C if separable else (C + C.transpose(-1, -2)) / 2


def finite(sigma: Tensor, mean: Tensor, C: Tensor) -> Tensor:
    """``(*B,)``: the entries whose step size is finite and positive and whose mean and ``C`` are finite."""
    ok = torch.isfinite(sigma) & (sigma > 0) & torch.isfinite(mean).all(-1)
    return ok & torch.isfinite(C).flatten(mean.ndim - 1).all(-1)


def eigendecomposition(C: Tensor, old: tuple[Tensor, Tensor | None, Tensor], refresh: Tensor,
                       ok: Tensor) -> tuple[Tensor, Tensor | None, Tensor]:
    """``(C, B, D)`` after the update: ``C = B D^2 B^T`` (Appendix B.2) where ``refresh`` holds, the last
    decomposition elsewhere, the previous ``(C, B, D)`` of ``old`` where ``C`` is not ``ok`` (finite).

    Eigenvalues below ``eps * max`` are raised to it, and ``C`` rebuilt from them where that bit.
    The separable ``C`` is its own eigenvalues (``B`` is ``None``) and refreshed every generation.
    """
    C_old, B_old, D_old = old
    eps = torch.finfo(C.dtype).eps
    if B_old is None:
        C_safe = torch.where(ok[..., None], C, C_old)
        C = torch.maximum(C_safe, eps * C_safe.amax(-1, keepdim=True))
        return C, None, C.sqrt()
    B, D = B_old, D_old
    if bool(refresh.any()):
        eye = torch.eye(C.shape[-1], device=C.device, dtype=C.dtype)
        C_safe = torch.where(refresh[..., None, None], C, eye)  # eigh never sees NaN
        ev, vecs = torch.linalg.eigh(C_safe)
        floor = eps * ev.amax(-1, keepdim=True).clamp_min(0)
        clamped = (ev < floor).any(-1)
        ev = torch.maximum(ev, floor).clamp_min(torch.finfo(C.dtype).tiny)
        rebuilt = (vecs * ev[..., None, :]) @ vecs.transpose(-1, -2)
        C = torch.where((refresh & clamped)[..., None, None], rebuilt, C)
        B = pick(refresh, vecs, B)
        D = pick(refresh, ev.sqrt(), D)
    return torch.where(ok[..., None, None], C, C_old), B, D
