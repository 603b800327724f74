"""The batched CMA-ES as three pure functions: :func:`init`, :func:`ask`, :func:`tell`.

The ``(mu/mu_W, lambda)``-CMA-ES of N. Hansen, "The CMA Evolution Strategy: A Tutorial"
(arXiv:1604.00772), Appendix A, for a batch of independent entries (``*B``): :func:`ask` samples
``(*B, L, D)`` candidates in the box, :func:`tell` updates every entry from its own fitness
(minimised) with the steps of :mod:`.equations`, then applies the stop criteria of :mod:`.stop` and
the IPOP restarts of :mod:`.restart`. The box is a transform of the genotype space (:mod:`.box`);
the constants are Table 1's (:mod:`.constants`). Randomness comes only from the generator given to
:func:`ask` (and, for uniform restarts, to :func:`tell`); draws are made on the generator's device
and moved to the state's, so a CPU generator gives the same numbers for a CUDA run. One draw serves
the whole batch, so an entry's trajectory depends on the batch it runs in, not on the other
entries' fitness. The choices and their reasons: docs/MODEL.md, section "CMA-ES".
"""

from __future__ import annotations

import math
from dataclasses import fields, replace

import torch
from torch import Tensor

from ....core.blocks import map_rows
from ....core.shapes import broadcast_shapes
from . import equations as eq
from .box import fold_mean, from_box, margin, to_box
from .constants import chi_n, constants, hist_len
from .params import CMAESParams, fail
from .restart import ipop, sample_width
from .state import CMAESSample, CMAESState, pick
from .stop import FINAL, criteria

__all__ = ["ask", "init", "tell"]


def init(
    mean0: Tensor | None,
    sigma0: float | Tensor | None,
    params: CMAESParams,
    *,
    lower: Tensor,
    upper: Tensor,
) -> CMAESState:
    """A fresh state for every batch entry.

    ``lower``, ``upper`` (``(*B, D)`` or broadcastable to it, finite, ``lower < upper``) fix device and
    dtype; ``mean0`` is a point in the box (``None``: the box centre), broadcast to ``(*B, D)``;
    ``sigma0`` overrides ``params.sigma0`` (a float or a ``(*B,)`` tensor, relative to the box width).
    """
    lower = torch.as_tensor(lower)
    upper = torch.as_tensor(upper, device=lower.device)
    if not lower.is_floating_point():
        lower = lower.to(torch.get_default_dtype())
    upper = upper.to(lower.dtype)
    if mean0 is None:
        mean0 = (lower + upper) / 2
    mean0 = torch.as_tensor(mean0, device=lower.device, dtype=lower.dtype)
    shape = broadcast_shapes(lower.shape, upper.shape, mean0.shape)
    if len(shape) == 0:
        fail("lower/upper/mean0", tuple(shape), "of shape (*batch, D)")
    lower, upper, mean0 = (t.expand(shape).clone() for t in (lower, upper, mean0))
    if not (torch.isfinite(lower).all() and torch.isfinite(upper).all()):
        fail("lower/upper", "non-finite", "finite")
    if not (lower < upper).all():
        fail("lower", "not < upper", "< upper in every coordinate")
    if not ((mean0 >= lower) & (mean0 <= upper)).all():
        fail("mean0", "outside the box", "inside [lower, upper]")
    batch, dim = shape[:-1], shape[-1]
    dtype, device = lower.dtype, lower.device

    rel = params.sigma0 if sigma0 is None else sigma0
    rel = torch.as_tensor(rel, device=device, dtype=dtype).expand(batch).clone()
    if not (torch.isfinite(rel).all() and (rel > 0).all()):
        fail("sigma0", "non-positive or non-finite", "finite and > 0")
    # sigma0 is relative to every coordinate's width: sigma = sigma0 rms(width), C = diag(width/rms)^2
    width = upper - lower
    rms = width.square().mean(-1).sqrt()
    sigma_init = rel * rms
    scale0 = width / rms[..., None]
    geno0 = from_box(mean0, lower, upper, margin(lower, upper, params))

    lam0 = params.base_popsize(dim)
    long = dict(device=device, dtype=torch.int64)
    zeros_d = torch.zeros(shape, device=device, dtype=dtype)
    if params.separable:
        C, B = scale0.square(), None
    else:
        C = torch.diag_embed(scale0.square())
        B = torch.eye(dim, device=device, dtype=dtype).expand(*batch, dim, dim).clone()
    return CMAESState(
        mean=geno0,
        sigma=sigma_init.clone(),
        C=C,
        B=B,
        D=scale0.clone(),
        p_sigma=zeros_d,
        p_c=zeros_d.clone(),
        generation=torch.zeros(batch, **long),
        lam=torch.full(batch, lam0, **long),
        restarts=torch.zeros(batch, **long),
        evals=torch.zeros(batch, **long),
        best_f=torch.full(batch, math.inf, device=device, dtype=dtype),
        best_x=mean0.clone(),
        f_hist=torch.full((*batch, hist_len(params, dim)), math.nan, device=device, dtype=dtype),
        flat_count=torch.zeros(batch, **long),
        done=torch.zeros(batch, device=device, dtype=torch.bool),
        stop_flags=torch.zeros(batch, **long),
        lower=lower,
        upper=upper,
        mean0=geno0,
        sigma_init=sigma_init,
        scale0=scale0,
    )


def ask(state: CMAESState, params: CMAESParams, generator: torch.Generator | None,
        rows: int | None = None) -> CMAESSample:
    """Sample ``(*B, L, D)`` candidates in the box, eqs. (38)-(40) followed by the box map ``T``;
    ``rows`` rows at a time (:mod:`~torchiso.core.blocks`; all at once by default)."""
    width = sample_width(state, params)
    dtype, device = state.sigma.dtype, state.sigma.device
    gen_device = generator.device if generator is not None else device
    lo, hi = state.lower[..., None, :], state.upper[..., None, :]
    a = margin(lo, hi, params)

    def sample(s: slice) -> tuple[Tensor, Tensor, Tensor]:
        z = torch.randn(  # eq. (38)
            (*state.batch_shape, len(range(width)[s]), state.dim), generator=generator,
            device=gen_device, dtype=dtype,
        ).to(device)
        y = eq.sample_y(z, state.B, state.D)  # eq. (39)
        geno = state.mean[..., None, :] + state.sigma[..., None, None] * y  # eq. (40)
        return to_box(geno, lo, hi, a), z, y

    x, z, y = map_rows(sample, width, width if rows is None else rows)
    index = torch.arange(width, device=device)
    active = (index < state.lam[..., None]) & ~state.done[..., None]
    return CMAESSample(x=x, z=z, y=y, active=active)


def tell(
    state: CMAESState,
    params: CMAESParams,
    sample: CMAESSample,
    fitness: Tensor,
    generator: torch.Generator | None = None,
) -> CMAESState:
    """Update every running entry from the fitness ``(*B, L)`` of ``sample`` (minimised; NaN = +inf).

    Then checks the stop criteria and restarts (IPOP) or retires the entries where they fire. With
    a ``generator``, restarted entries start from a uniform point in their box, else from ``mean0``.
    """
    n, batch, width = state.dim, state.batch_shape, sample.x.shape[-2]
    if fitness.shape != (*batch, width):
        fail("fitness", tuple(fitness.shape), f"of shape {(*batch, width)}")
    f = fitness.to(device=state.sigma.device, dtype=state.sigma.dtype)
    run = ~state.done
    k = constants(state, params, width)
    sep = state.B is None
    chi = chi_n(n)

    order, f_sorted, z_s, y_s = eq.select(f, sample.active, sample.z, sample.y)  # eq. (41)
    w_pos = k.weights.clamp_min(0)
    y_w, z_w = eq.weighted_mean(w_pos, y_s), eq.weighted_mean(w_pos, z_s)  # eq. (41)
    mean = eq.move_mean(state.mean, state.sigma, y_w)  # eq. (42)
    p_sigma = eq.path_sigma(state.p_sigma, state.B, z_w, k.cs, k.mueff)  # eq. (43)
    ps_norm = p_sigma.norm(dim=-1)
    sigma = eq.step_size(state.sigma, ps_norm, k.cs, k.ds, chi)  # eq. (44)
    h = eq.h_sigma(ps_norm, k.cs, state.generation, n, chi)  # below eq. (45)
    p_c = eq.path_c(state.p_c, y_w, h, k.cc, k.mueff)  # eq. (45)
    one = eq.rank_one(p_c, sep)  # eq. (47)
    mu = eq.rank_mu(k.weights, z_s, y_s, sep)  # eqs. (46)-(47)
    C = eq.covariance(state.C, one, mu, k.weights, h, k.cc, k.c1, k.cmu, sep)  # eq. (47)
    generation = state.generation + 1
    ok = eq.finite(sigma, mean, C)
    due = run & ok & (generation % k.eig_every == 0)
    C, B, D = eq.eigendecomposition(C, (state.C, state.B, state.D), due, ok)  # Appendix B.2
    mean = fold_mean(mean, state.lower, state.upper, margin(state.lower, state.upper, params))

    best_now = f_sorted[..., 0]
    best_x_now = sample.x.gather(-2, order[..., :1, None].expand(*batch, 1, n)).squeeze(-2)
    better = best_now < state.best_f
    new = replace(
        state,
        mean=mean, sigma=sigma, C=C, B=B, D=D, p_sigma=p_sigma, p_c=p_c, generation=generation,
        evals=state.evals + state.lam,
        best_f=torch.where(better, best_now, state.best_f),
        best_x=pick(better, best_x_now, state.best_x),
        f_hist=torch.cat([best_now[..., None], state.f_hist[..., :-1]], dim=-1),
        iteration=state.iteration + 1,
    )

    flags, flat_count = criteria(new, params, f_sorted, ok)
    stopped = run & (flags != 0)
    new = replace(new, flat_count=flat_count, stop_flags=torch.where(stopped, flags, state.stop_flags))
    new = _keep_retired(new, state, run)
    return ipop(new, params, stopped, (flags & FINAL) != 0, generator)


def _keep_retired(new: CMAESState, old: CMAESState, run: Tensor) -> CMAESState:
    """``new`` for the running entries, ``old`` exactly for the retired ones (their last stop's
    ``stop_flags`` aside)."""
    merged = {}
    for fld in fields(CMAESState):
        a, b = getattr(new, fld.name), getattr(old, fld.name)
        if isinstance(a, Tensor) and fld.name != "stop_flags":
            merged[fld.name] = pick(run, a, b)
    return replace(new, **merged)
