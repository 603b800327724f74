"""CMA-ES as pure functions on a batch of independent runs: ``init``, ``ask``, ``tell``.

The algorithm is the ``(mu/mu_W, lambda)``-CMA-ES of N. Hansen, "The CMA Evolution Strategy: A
Tutorial" (arXiv:1604.00772), Appendix A; equation numbers below refer to that text. Every tensor
carries leading batch dimensions ``*batch`` (independent runs, one sub-population per UAV, ...): one
call to :func:`ask` samples ``(*batch, lambda, D)`` candidates, one call to :func:`tell` updates every
entry from its own ``(*batch, lambda)`` fitness (minimised). There is no Python loop over entries or
individuals; the per-entry strategy constants (``mu_eff``, ``c_sigma``, ``c_1``, ...) are tensors
``(*batch,)`` because IPOP gives each entry its own population size.

One generation (:func:`ask` then :func:`tell`):

* sampling, eqs. (38)-(40): ``z ~ N(0, I)``, ``y = B D z ~ N(0, C)``, ``x = m + sigma y``;
* recombination, eqs. (41)-(42) with ``c_m = 1``: ``m <- m + sigma <y>_w`` over the ``mu`` best;
* cumulative step-size adaptation, eqs. (43)-(44); the exponent is capped at 1 so that one
  generation can at most multiply ``sigma`` by ``e`` (a guard for the first generations after a bad
  ``sigma0``, as pycma does);
* evolution path with the ``h_sigma`` stall, eq. (45) and the ``h_sigma`` rule below eq. (45);
* covariance update, eqs. (46)-(47): rank-one plus rank-mu with the tutorial's default weights
  (Table 1). With ``active=True`` (the default, as in the tutorial's Table 1 and in pycma) the
  ``lambda - mu`` worst samples get the *negative* weights of Table 1, rescaled by ``n / |z|^2``
  (eq. (46)) and bounded by ``alpha_posdef`` so that ``C`` stays positive definite;
  ``active=False`` is the classic positive-weights-only update.

Learning rates are those of Table 1; ``c_mu`` has the ``1/4`` offset in its numerator that pycma
uses (its ``rankmu_offset``). ``C`` is kept symmetric by averaging with its transpose after each
update. Its eigendecomposition ``C = B D^2 B^T`` (``torch.linalg.eigh``, batched) is refreshed
lazily, every ``max(1, floor(1 / (10 n (c_1 + c_mu))))`` generations of an entry (Appendix B.2), or
every ``eig_every`` generations when that is given; sampling and ``C^{-1/2} = B D^{-1} B^T`` in eq.
(43) use the last decomposition, which is what makes the laziness consistent. Eigenvalues are
clamped to ``eps * max`` (and ``C`` rebuilt from them where that bit) to absorb round-off; an entry
whose ``C`` or ``sigma`` became non-finite is stopped (and restarted under IPOP).

**Separable variant** (``separable=True``; Ros & Hansen, "A Simple Modification in CMA-ES Achieving
Linear Time and Space Complexity", PPSN 2008): ``C`` is a vector ``(*batch, D)``, ``B`` is ``None``,
``D = sqrt(C)``, and ``c_1`` and ``c_mu`` are multiplied by ``(n + 2) / 3`` as in the paper (``c_mu``
then capped at ``1 - c_1``). Memory is O(D) per entry apart from the ``(lambda, D)`` sample.

**Box bounds.** Every entry has a finite box ``lower < upper`` (``(*batch, D)``). The distribution
lives in an unbounded *genotype* space and a candidate is evaluated at ``x = T(geno)``, where ``T``
is a smooth (C^1) periodic map of every coordinate into ``[lower, upper]``, the same idea as pycma's
default ``BoundTransform`` (a linear-quadratic transformation): with a margin ``a = bound_margin *
(upper - lower)`` per coordinate, ``T`` is the identity on ``[lower + a, upper - a]``, a parabola
between ``lower - a`` and ``lower + a`` (value ``lower`` at ``lower - a``, slope 1 at ``lower +
a``), the mirror image at the upper bound, and it repeats with period ``2 (upper - lower + 2a)`` (a
reflection at ``lower - a`` and ``upper + a``). Why this and not clamping plus a penalty: every
candidate returned for evaluation is feasible; the fitness seen by CMA-ES is ``f o T``, continuous
with no penalty weight to tune (a penalty must be scaled to ``f``, which for the UAV costs varies by
orders of magnitude between scenarios); and in the interior of the box nothing changes, so the
invariance and convergence properties of CMA-ES hold for interior optima. The price: an optimum *on*
the boundary sits where ``T`` is flat (its genotype is ``lower - a``), so ``f o T`` is flatter there
than ``f`` (CMA-ES still converges, see the tests), and near the bounds ``T`` bends the landscape (a
valley that crosses the margin is folded). The margin is a fixed fraction of the width,
``bound_margin = 0.01`` by default (pycma ties it to ``|bound|`` instead, 0.025 of the width for
``[-5, 5]``), which keeps the transform covariant under shifts and scalings of the box; the small
default was measured: on a rotated ellipsoid (condition 1e6, optimum at 3 in ``[-5, 5]^5``) the
median evaluations to 1e-8 were 2592 with 0.05, 1832 with 0.025 and 1624 with 0.01 (1504 with the
bounds far away), because the valley runs through the margin and every fold costs adaptation (11
runs each).

After each update the mean is shifted by a whole number of periods into ``[lower - a, lower - a +
period)``, which leaves ``f o T`` of every future sample unchanged (``T`` is periodic) and stops the
genotype from drifting to magnitudes where float32 loses the step.

**Initial step size.** ``sigma0`` is relative to the box: the initial standard deviation of
coordinate ``i`` is ``sigma0 * (upper_i - lower_i)`` (default 0.3, a common choice with pycma, which
asks for about a quarter to a third of the search range). It is realised as ``sigma = sigma0 *
rms(width)`` and ``C = diag((width / rms(width))^2)``, so for a cube ``C`` starts at the identity.

**IPOP restarts** (Auger & Hansen, CEC 2005). After every :func:`tell` each entry is checked
against the termination criteria of Appendix B.3 / pycma, evaluated per entry: ``tol_fun`` (range of
the best fitness over the last ``10 + ceil(30 n / lambda)`` generations and of the current population
below ``tol_fun``), ``tol_x`` (``sigma * max(sqrt(C_ii), |p_c,i|)`` below ``tol_x`` times the initial
``sigma``), ``tol_up_sigma``, ``tol_condition`` (condition number of ``C``), no effect of a 0.1-sigma
step along a principal axis (cycled with the generation) or of a 0.2-sigma step in a coordinate,
flat fitness (best equals the ``ceil(0.1 + lambda / 4)``-th best for more than ``tol_flat_fitness``
generations in a row), and non-finite ``C`` / ``sigma``. An entry whose criteria fire restarts
*alone*: population size times ``ipop_factor``, ``sigma``, ``C`` and paths reset, mean back to its
initial mean (or uniform in its box when :func:`tell` is given a generator); its best-so-far is
kept. Because the sample tensor must be rectangular, :func:`ask` draws ``(*batch, L, D)`` with ``L``
the largest population among the running entries and returns an ``active`` mask ``(*batch, L)``;
rows beyond an entry's own ``lambda`` are valid points in its box but are ignored by :func:`tell`
(their fitness is never read, they are not counted as evaluations). The cost is evaluating those
padding rows when the entries' population sizes differ; the alternative, restarting all entries
together, would throw away the progress of entries that are still converging. Without IPOP,
an entry whose criteria fire is marked ``done`` and frozen. An entry is also done once its best
fitness reaches ``ftarget``, once ``evals >= max_evals`` (the last generation may overshoot by less
than one population), or when it would need more than ``max_restarts`` restarts or a population
larger than its remaining budget.

**Randomness** comes only from the generator given to :func:`ask` (and, for uniform restarts, to
:func:`tell`). Draws are made on the generator's device and moved to the state's, so a CPU generator
gives the same numbers for a CUDA run. The draw is one tensor for the whole batch, so an entry's
trajectory depends on the batch it runs in (not on the other entries' fitness, see the tests):
the entries are independent runs statistically, not stream by stream. Not implemented: pycma's
``tolstagnation`` criterion, mirrored sampling, BIPOP's small-population regime.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import NamedTuple

import torch
from torch import Tensor

from ...core.blocks import map_rows
from ...core.contract import Context, Params, PopulationState
from ...core.optimizer import Optimizer

__all__ = ["STOP_REASONS", "CMAESParams", "CMAESSample", "CMAESState", "ask", "init", "tell", "to_box"]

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


def _fail(name: str, value: object, why: str) -> None:
    raise ValueError(f"{name} must be {why}, got {value!r}")


@dataclass(frozen=True)
class CMAESParams(Params):
    """Configuration of the strategy; the defaults are the tutorial's (see the module docstring).

    ``popsize`` ``None`` means ``4 + floor(3 ln D)``; ``mu`` ``None`` means ``lambda // 2`` (a given
    ``mu`` keeps its ratio to ``lambda`` across IPOP restarts). ``sigma0`` is relative to the box
    width. ``max_evals`` is the per-entry budget of evaluations (``None``: unbounded).
    """

    popsize: int | None = None
    mu: int | None = None
    sigma0: float = 0.3
    separable: bool = False
    active: bool = True
    ipop: bool = False
    ipop_factor: float = 2.0
    max_restarts: int = 9
    max_evals: int | None = None
    ftarget: float | None = None
    eig_every: int | None = None
    bound_margin: float = 0.01
    tol_fun: float = 1e-11
    tol_x: float = 1e-11
    tol_up_sigma: float = 1e20
    tol_condition: float = 1e14
    tol_flat_fitness: int = 1

    def validate(self) -> None:
        def is_int(v: object) -> bool:
            return isinstance(v, int) and not isinstance(v, bool)

        if self.popsize is not None and not (is_int(self.popsize) and self.popsize >= 2):
            _fail("popsize", self.popsize, "None or an int >= 2")
        if self.mu is not None and not (is_int(self.mu) and self.mu >= 1):
            _fail("mu", self.mu, "None or an int >= 1")
        if self.mu is not None and self.popsize is not None and self.mu > self.popsize:
            _fail("mu", self.mu, f"<= popsize ({self.popsize})")
        if not (isinstance(self.sigma0, int | float) and math.isfinite(self.sigma0) and self.sigma0 > 0):
            _fail("sigma0", self.sigma0, "a finite float > 0")
        for name in ("separable", "active", "ipop"):
            if not isinstance(getattr(self, name), bool):
                _fail(name, getattr(self, name), "a bool")
        if not (isinstance(self.ipop_factor, int | float) and self.ipop_factor > 1):
            _fail("ipop_factor", self.ipop_factor, "a number > 1")
        if not (is_int(self.max_restarts) and self.max_restarts >= 0):
            _fail("max_restarts", self.max_restarts, "an int >= 0")
        if self.max_evals is not None and not (is_int(self.max_evals) and self.max_evals >= 1):
            _fail("max_evals", self.max_evals, "None or an int >= 1")
        if self.ftarget is not None and not (
            isinstance(self.ftarget, int | float) and not math.isnan(self.ftarget)
        ):
            _fail("ftarget", self.ftarget, "None or a float")
        if self.eig_every is not None and not (is_int(self.eig_every) and self.eig_every >= 1):
            _fail("eig_every", self.eig_every, "None or an int >= 1")
        if not (isinstance(self.bound_margin, int | float) and 0 < self.bound_margin < 0.5):
            _fail("bound_margin", self.bound_margin, "in (0, 0.5)")
        for name in ("tol_fun", "tol_x", "tol_up_sigma", "tol_condition"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v >= 0):
                _fail(name, v, "a number >= 0")
        if not (is_int(self.tol_flat_fitness) and self.tol_flat_fitness >= 0):
            _fail("tol_flat_fitness", self.tol_flat_fitness, "an int >= 0")

    def base_popsize(self, dim: int) -> int:
        """Population size of the first run of every entry: ``popsize`` or ``4 + floor(3 ln D)``."""
        return self.popsize if self.popsize is not None else 4 + int(3 * math.log(dim))


@dataclass(frozen=True)
class CMAESState:
    """Everything one generation needs, per batch entry. Shapes use ``*B`` for the batch shape.

    ``mean`` is in genotype space (see the module docstring: identical to the box point in the
    interior); ``best_x`` is a box point. ``C`` is ``(*B, D, D)``, or ``(*B, D)`` for the separable
    variant, whose ``B`` is ``None``. ``D`` holds the square roots of the eigenvalues of ``C``
    (the standard deviations along the principal axes, before ``sigma``). ``generation`` counts the
    generations since the entry's last (re)start; ``iteration`` the calls to :func:`tell`.
    """

    mean: Tensor  # (*B, D)
    sigma: Tensor  # (*B,)
    C: Tensor  # (*B, D, D) or (*B, D)
    B: Tensor | None  # (*B, D, D) or None
    D: Tensor  # (*B, D)
    p_sigma: Tensor  # (*B, D)
    p_c: Tensor  # (*B, D)
    generation: Tensor  # (*B,) int64
    lam: Tensor  # (*B,) int64, current population size
    restarts: Tensor  # (*B,) int64
    evals: Tensor  # (*B,) int64, evaluations used (active rows only)
    best_f: Tensor  # (*B,)
    best_x: Tensor  # (*B, D)
    f_hist: Tensor  # (*B, H) best fitness of the last H generations, newest first (NaN: none yet)
    flat_count: Tensor  # (*B,) int64, consecutive generations with flat fitness
    done: Tensor  # (*B,) bool
    stop_flags: Tensor  # (*B,) int64, STOP_REASONS bits of the last stop (0: never stopped)
    lower: Tensor  # (*B, D)
    upper: Tensor  # (*B, D)
    mean0: Tensor  # (*B, D) genotype of the initial mean, for restarts
    sigma_init: Tensor  # (*B,)
    scale0: Tensor  # (*B, D) initial sqrt(diag C)
    iteration: int = 0

    @property
    def batch_shape(self) -> torch.Size:
        return self.sigma.shape

    @property
    def dim(self) -> int:
        return self.mean.shape[-1]


@dataclass(frozen=True)
class CMAESSample:
    """What :func:`ask` returns: ``x`` to evaluate, and what :func:`tell` needs back."""

    x: Tensor  # (*B, L, D) candidates, inside the box
    z: Tensor  # (*B, L, D) standard normal draws
    y: Tensor  # (*B, L, D) y = B D z, so that geno = mean + sigma * y
    active: Tensor  # (*B, L) bool: rows that count (row < lambda of the entry, entry not done)


class _Strategy(NamedTuple):
    weights: Tensor  # (*B, L) by rank; positive for ranks < mu, negative (active) or 0 after
    mueff: Tensor
    cs: Tensor
    ds: Tensor
    cc: Tensor
    c1: Tensor
    cmu: Tensor
    eig_every: Tensor  # (*B,) int64


# --------------------------------------------------------------------------- box transform


def _margin(lower: Tensor, upper: Tensor, params: CMAESParams) -> Tensor:
    return params.bound_margin * (upper - lower)


def to_box(geno: Tensor, lower: Tensor, upper: Tensor, margin: Tensor) -> Tensor:
    """The periodic linear-quadratic map ``T`` of the module docstring, coordinate-wise into the box.

    All arguments broadcast together; ``margin`` is ``a`` (``0 < a < (upper - lower) / 2``).
    """
    lo_ext = lower - margin
    width = upper - lower + 2 * margin
    s = torch.remainder(geno - lo_ext, 2 * width)
    s = torch.where(s > width, 2 * width - s, s)  # reflect the second half-period
    xf = lo_ext + s  # in [lower - a, upper + a]
    left = lower + (xf - lo_ext).square() / (4 * margin)
    right = upper - (xf - (upper + margin)).square() / (4 * margin)
    x = torch.where(xf < lower + margin, left, torch.where(xf > upper - margin, right, xf))
    # exactly the identity inside, where the folding above would only add round-off
    x = torch.where((geno >= lower + margin) & (geno <= upper - margin), geno, x)
    # round-off may leave x an ulp outside; the box is a hard promise
    return torch.minimum(torch.maximum(x, lower), upper)


def _from_box(x: Tensor, lower: Tensor, upper: Tensor, margin: Tensor) -> Tensor:
    """A genotype ``g`` with ``T(g) = x`` for ``x`` in the box (the inverse on ``[lower - a, upper + a]``)."""
    left = lower - margin + 2 * torch.sqrt(margin * (x - lower).clamp_min(0))
    right = upper + margin - 2 * torch.sqrt(margin * (upper - x).clamp_min(0))
    return torch.where(x < lower + margin, left, torch.where(x > upper - margin, right, x))


def _fold_mean(mean: Tensor, lower: Tensor, upper: Tensor, margin: Tensor) -> Tensor:
    period = 2 * (upper - lower + 2 * margin)
    lo_ext = lower - margin
    return lo_ext + torch.remainder(mean - lo_ext, period)


# --------------------------------------------------------------------------- strategy constants


def _mu_of(lam: Tensor, params: CMAESParams, dim: int) -> Tensor:
    if params.mu is None:
        return lam // 2
    return torch.clamp((params.mu * lam) // params.base_popsize(dim), min=1)


def _strategy(state: CMAESState, params: CMAESParams, width: int) -> _Strategy:
    """Default parameters of Table 1 for every entry's ``lambda``, weights laid out over ``width`` ranks."""
    n = float(state.dim)
    dtype, device = state.sigma.dtype, state.sigma.device
    lam = state.lam.to(dtype)
    mu = _mu_of(state.lam, params, state.dim)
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
    return _Strategy(weights, mueff, cs, ds, cc, c1, cmu, eig_every)


def _chi_n(n: int) -> float:
    """E|N(0, I)| in dimension n, the tutorial's approximation."""
    return math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))


def _hist_len(params: CMAESParams, dim: int) -> int:
    return 10 + math.ceil(30 * dim / params.base_popsize(dim))


# --------------------------------------------------------------------------- init / ask / tell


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
    shape = torch.broadcast_shapes(lower.shape, upper.shape, mean0.shape)
    if len(shape) == 0:
        _fail("lower/upper/mean0", tuple(shape), "of shape (*batch, D)")
    lower, upper, mean0 = (t.expand(shape).clone() for t in (lower, upper, mean0))
    if not (torch.isfinite(lower).all() and torch.isfinite(upper).all()):
        _fail("lower/upper", "non-finite", "finite")
    if not (lower < upper).all():
        _fail("lower", "not < upper", "< upper in every coordinate")
    if not ((mean0 >= lower) & (mean0 <= upper)).all():
        _fail("mean0", "outside the box", "inside [lower, upper]")
    batch, dim = shape[:-1], shape[-1]
    dtype, device = lower.dtype, lower.device

    rel = params.sigma0 if sigma0 is None else sigma0
    rel = torch.as_tensor(rel, device=device, dtype=dtype).expand(batch).clone()
    if not (torch.isfinite(rel).all() and (rel > 0).all()):
        _fail("sigma0", "non-positive or non-finite", "finite and > 0")
    width = upper - lower
    rms = width.square().mean(-1).sqrt()
    sigma_init = rel * rms
    scale0 = width / rms[..., None]
    margin = _margin(lower, upper, params)
    geno0 = _from_box(mean0, lower, upper, margin)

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
        f_hist=torch.full((*batch, _hist_len(params, dim)), math.nan, device=device, dtype=dtype),
        flat_count=torch.zeros(batch, **long),
        done=torch.zeros(batch, device=device, dtype=torch.bool),
        stop_flags=torch.zeros(batch, **long),
        lower=lower,
        upper=upper,
        mean0=geno0,
        sigma_init=sigma_init,
        scale0=scale0,
    )


def _width(state: CMAESState, params: CMAESParams) -> int:
    if not params.ipop:
        return params.base_popsize(state.dim)
    running = torch.where(state.done, 0, state.lam)
    # one host sync per generation: the sample's shape follows the largest running population
    return max(int(running.max()) if running.numel() else 0, params.base_popsize(state.dim))


def ask(state: CMAESState, params: CMAESParams, generator: torch.Generator | None,
        rows: int | None = None) -> CMAESSample:
    """Sample ``(*B, L, D)`` candidates in the box, eqs. (38)-(40) followed by the box map ``T``;
    ``rows`` rows at a time (:mod:`~torchiso.core.blocks`; all at once by default)."""
    width = _width(state, params)
    dtype, device = state.sigma.dtype, state.sigma.device
    gen_device = generator.device if generator is not None else device
    lo, hi = state.lower[..., None, :], state.upper[..., None, :]
    margin = _margin(lo, hi, params)

    def sample(s: slice) -> tuple[Tensor, Tensor, Tensor]:
        z = torch.randn(
            (*state.batch_shape, len(range(width)[s]), state.dim), generator=generator,
            device=gen_device, dtype=dtype,
        ).to(device)
        if state.B is None:
            y = z * state.D[..., None, :]
        else:
            y = (z * state.D[..., None, :]) @ state.B.transpose(-1, -2)  # row k: B (D * z_k)
        geno = state.mean[..., None, :] + state.sigma[..., None, None] * y
        return to_box(geno, lo, hi, margin), z, y

    x, z, y = map_rows(sample, width, width if rows is None else rows)
    index = torch.arange(width, device=device)
    active = (index < state.lam[..., None]) & ~state.done[..., None]
    return CMAESSample(x=x, z=z, y=y, active=active)


def _pick(mask: Tensor, new: Tensor, old: Tensor) -> Tensor:
    """``new`` where the ``(*B,)`` mask holds, ``old`` elsewhere (trailing dims broadcast)."""
    return torch.where(mask.reshape(tuple(mask.shape) + (1,) * (new.ndim - mask.ndim)), new, old)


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
    n = state.dim
    batch = state.batch_shape
    width = sample.x.shape[-2]
    if fitness.shape != (*batch, width):
        _fail("fitness", tuple(fitness.shape), f"of shape {(*batch, width)}")
    dtype, device = state.sigma.dtype, state.sigma.device
    run = ~state.done
    sp = _strategy(state, params, width)

    f = fitness.to(device=device, dtype=dtype)
    f = torch.where(torch.isnan(f) | ~sample.active, math.inf, f)
    # stable: among equal fitness (inf) the active rows, which come first, keep the low ranks
    order = torch.argsort(f, dim=-1, stable=True)
    f_sorted = f.gather(-1, order)
    idx = order[..., None].expand(*batch, width, n)
    z_s = sample.z.gather(-2, idx)
    y_s = sample.y.gather(-2, idx)

    w = sp.weights
    w_pos = w.clamp_min(0)
    y_w = (w_pos[..., None] * y_s).sum(-2)  # eq. (41)
    z_w = (w_pos[..., None] * z_s).sum(-2)
    mean = state.mean + state.sigma[..., None] * y_w  # eq. (42), c_m = 1

    # eq. (43): C^{-1/2} <y>_w = B D^{-1} B^T B D <z>_w = B <z>_w
    cinv_y = z_w if state.B is None else (state.B @ z_w[..., None]).squeeze(-1)
    cs, cc, c1, cmu, mueff = sp.cs, sp.cc, sp.c1, sp.cmu, sp.mueff
    p_sigma = (1 - cs)[..., None] * state.p_sigma + torch.sqrt(cs * (2 - cs) * mueff)[..., None] * cinv_y
    chi = _chi_n(n)
    ps_norm = p_sigma.norm(dim=-1)
    # eq. (44); exponent capped at 1 (see the module docstring)
    sigma = state.sigma * torch.exp(torch.clamp(cs / sp.ds * (ps_norm / chi - 1), max=1.0))

    g1 = (state.generation + 1).to(dtype)
    h_sigma = ps_norm / torch.sqrt(1 - (1 - cs) ** (2 * g1)) < (1.4 + 2 / (n + 1)) * chi
    h = h_sigma.to(dtype)
    p_c = (1 - cc)[..., None] * state.p_c + (h * torch.sqrt(cc * (2 - cc) * mueff))[..., None] * y_w  # (45)
    delta_h = (1 - h) * cc * (2 - cc)

    # eq. (46): negative weights act on y rescaled to length sqrt(n) in the C^{-1/2} metric
    z_sq = z_s.square().sum(-1).clamp_min(torch.finfo(dtype).tiny)
    w_circ = torch.where(w < 0, w * n / z_sq, w)
    decay = 1 + c1 * delta_h - c1 - cmu * w.sum(-1)  # eq. (47)
    if state.B is None:
        C = (
            decay[..., None] * state.C
            + c1[..., None] * p_c.square()
            + cmu[..., None] * (w_circ[..., None] * y_s.square()).sum(-2)
        )
    else:
        rank_mu = torch.einsum("...k,...ki,...kj->...ij", w_circ, y_s, y_s)
        C = (
            decay[..., None, None] * state.C
            + c1[..., None, None] * (p_c[..., :, None] * p_c[..., None, :])
            + cmu[..., None, None] * rank_mu
        )
        C = (C + C.transpose(-1, -2)) / 2

    generation = state.generation + 1
    finite = torch.isfinite(sigma) & (sigma > 0) & torch.isfinite(mean).all(-1)
    finite = finite & torch.isfinite(C).flatten(state.mean.ndim - 1).all(-1)
    eps = torch.finfo(dtype).eps
    if state.B is None:
        C_safe = torch.where(finite[..., None], C, state.C)
        C = torch.maximum(C_safe, eps * C_safe.amax(-1, keepdim=True))
        B, Dm = None, C.sqrt()
        ev_max, ev_min = C.amax(-1), C.amin(-1)
    else:
        B, Dm = state.B, state.D
        eye = torch.eye(n, device=device, dtype=dtype)
        need = run & finite & (generation % sp.eig_every == 0)
        if bool(need.any()):
            C_safe = torch.where(need[..., None, None], C, eye)  # eigh never sees NaN
            ev, vecs = torch.linalg.eigh(C_safe)
            floor = eps * ev.amax(-1, keepdim=True).clamp_min(0)
            clamped = (ev < floor).any(-1)
            ev = torch.maximum(ev, floor).clamp_min(torch.finfo(dtype).tiny)
            rebuilt = (vecs * ev[..., None, :]) @ vecs.transpose(-1, -2)
            C = torch.where((need & clamped)[..., None, None], rebuilt, C)
            B = _pick(need, vecs, B)
            Dm = _pick(need, ev.sqrt(), Dm)
        C = torch.where(finite[..., None, None], C, state.C)
        ev_max, ev_min = Dm.amax(-1).square(), Dm.amin(-1).square()

    lo, hi = state.lower, state.upper
    margin = _margin(lo, hi, params)
    mean = _fold_mean(mean, lo, hi, margin)

    # best so far, bookkeeping
    best_now = f_sorted[..., 0]
    best_x_now = sample.x.gather(-2, order[..., :1, None].expand(*batch, 1, n)).squeeze(-2)
    better = best_now < state.best_f
    best_f = torch.where(better, best_now, state.best_f)
    best_x = _pick(better, best_x_now, state.best_x)
    evals = state.evals + state.lam
    f_hist = torch.cat([best_now[..., None], state.f_hist[..., :-1]], dim=-1)

    # stop criteria (Appendix B.3 / pycma's defaults), per entry
    lam = state.lam
    hist_w = 10 + torch.ceil(30 * n / lam.to(dtype)).to(torch.int64)
    slots = torch.arange(f_hist.shape[-1], device=device)
    in_win = slots < torch.minimum(hist_w, torch.full_like(hist_w, f_hist.shape[-1]))[..., None]
    h_max = torch.where(in_win, f_hist, -math.inf).amax(-1)
    h_min = torch.where(in_win, f_hist, math.inf).amin(-1)
    f_worst = f_sorted.gather(-1, (lam - 1).clamp(max=width - 1)[..., None]).squeeze(-1)
    full_hist = generation >= torch.clamp(hist_w, max=f_hist.shape[-1])
    stop_fun = full_hist & (h_max - h_min < params.tol_fun) & (f_worst - best_now < params.tol_fun)

    if B is None:
        sd = C.sqrt()
    else:
        sd = torch.diagonal(C, dim1=-2, dim2=-1).clamp_min(0).sqrt()
    stop_x = (sigma[..., None] * torch.maximum(sd, p_c.abs())).amax(-1) < params.tol_x * state.sigma_init
    stop_up = sigma / state.sigma_init > params.tol_up_sigma * ev_max.sqrt()
    stop_cond = ev_max > params.tol_condition * ev_min
    axis = (generation - 1) % n
    d_axis = Dm.gather(-1, axis[..., None]).squeeze(-1)
    if B is None:
        m_axis = mean.gather(-1, axis[..., None]).squeeze(-1)
        stop_axis = m_axis + 0.1 * sigma * d_axis == m_axis
    else:
        b_axis = B.gather(-1, axis[..., None, None].expand(*batch, n, 1)).squeeze(-1)
        stop_axis = (mean + (0.1 * sigma * d_axis)[..., None] * b_axis == mean).all(-1)
    stop_coord = (mean + 0.2 * sigma[..., None] * sd == mean).any(-1)
    flat_k = torch.ceil(0.1 + lam.to(dtype) / 4).to(torch.int64) - 1
    flat = f_sorted.gather(-1, flat_k.clamp(max=width - 1)[..., None]).squeeze(-1) == best_now
    flat_count = torch.where(flat, state.flat_count + 1, 0)
    stop_flat = flat_count > params.tol_flat_fitness

    r = STOP_REASONS
    flags = (
        stop_fun * r["tol_fun"]
        + stop_x * r["tol_x"]
        + stop_up * r["tol_up_sigma"]
        + stop_cond * r["tol_condition"]
        + stop_axis * r["no_effect_axis"]
        + stop_coord * r["no_effect_coord"]
        + stop_flat * r["flat_fitness"]
        + (~finite) * r["non_finite"]
    ).to(torch.int64)
    hit = torch.zeros_like(run) if params.ftarget is None else best_f <= params.ftarget
    spent = torch.zeros_like(run) if params.max_evals is None else evals >= params.max_evals
    flags = flags + hit * r["ftarget"] + spent * r["max_evals"]
    stopped = run & (flags != 0)

    new = replace(
        state,
        mean=mean,
        sigma=sigma,
        C=C,
        B=B,
        D=Dm,
        p_sigma=p_sigma,
        p_c=p_c,
        generation=generation,
        evals=evals,
        best_f=best_f,
        best_x=best_x,
        f_hist=f_hist,
        flat_count=flat_count,
        stop_flags=torch.where(stopped, flags, state.stop_flags),
        iteration=state.iteration + 1,
    )
    # retired entries keep their state exactly
    merged = {}
    for fld in fields(CMAESState):
        a, b = getattr(new, fld.name), getattr(state, fld.name)
        if isinstance(a, Tensor) and fld.name not in ("stop_flags",):
            merged[fld.name] = _pick(run, a, b)
    new = replace(new, **merged)

    # IPOP: restart where the criteria fired but neither the target nor the budget did
    final = hit | spent
    next_lam = torch.floor(lam.to(torch.float64) * params.ipop_factor).to(torch.int64)
    can = stopped & ~final & torch.tensor(params.ipop, device=device)
    can = can & (state.restarts < params.max_restarts)
    if params.max_evals is not None:
        can = can & (evals + next_lam <= params.max_evals)
    done = state.done | (stopped & ~can)
    new = replace(new, done=done)
    if bool(can.any()):
        new = _restart(new, params, can, next_lam, generator)
    return new


def _restart(
    state: CMAESState, params: CMAESParams, mask: Tensor, lam: Tensor, generator: torch.Generator | None
) -> CMAESState:
    """Reset the distribution of the entries in ``mask`` with population sizes ``lam``."""
    dtype, device = state.sigma.dtype, state.sigma.device
    lo, hi = state.lower, state.upper
    margin = _margin(lo, hi, params)
    if generator is not None:
        u = torch.rand(state.mean.shape, generator=generator, device=generator.device, dtype=dtype).to(device)
        mean0 = _from_box(lo + u * (hi - lo), lo, hi, margin)
    else:
        mean0 = state.mean0
    n = state.dim
    if state.B is None:
        C0, B0 = state.scale0.square(), None
    else:
        C0 = torch.diag_embed(state.scale0.square())
        B0 = _pick(mask, torch.eye(n, device=device, dtype=dtype).expand_as(state.B), state.B)
    zero = torch.zeros_like(state.mean)
    return replace(
        state,
        mean=_pick(mask, mean0, state.mean),
        sigma=torch.where(mask, state.sigma_init, state.sigma),
        C=_pick(mask, C0, state.C),
        B=B0,
        D=_pick(mask, state.scale0, state.D),
        p_sigma=_pick(mask, zero, state.p_sigma),
        p_c=_pick(mask, zero, state.p_c),
        generation=torch.where(mask, 0, state.generation),
        lam=torch.where(mask, lam, state.lam),
        restarts=state.restarts + mask.to(torch.int64),
        f_hist=_pick(mask, torch.full_like(state.f_hist, math.nan), state.f_hist),
        flat_count=torch.where(mask, 0, state.flat_count),
    )


# --------------------------------------------------------------------------- the optimizer
@dataclass(frozen=True)
class CMAState(PopulationState):
    """The last sample ``x (*batch, L, D)`` with its fitness, the strategy, and the pending
    sample's ``z``, ``y`` and ``active`` rows (what :func:`tell` needs back)."""

    strategy: CMAESState | None = None
    z: Tensor | None = None
    y: Tensor | None = None
    active: Tensor | None = None

    def tensors(self) -> dict[str, Tensor | None]:
        out = {name: getattr(self, name) for name in ("x", "f", "z", "y", "active")}
        if self.strategy is not None:
            for f in fields(self.strategy):
                v = getattr(self.strategy, f.name)
                out[f"strategy.{f.name}"] = torch.tensor(v) if f.name == "iteration" else v
        return out

    @classmethod
    def from_tensors(cls, tensors):  # noqa: ANN001, ANN206 - the base's signature
        t = dict(tensors)
        strat = {k.split(".", 1)[1]: t.pop(k) for k in list(t) if k.startswith("strategy.")}
        if strat:
            strat["iteration"] = int(strat["iteration"])
            t["strategy"] = CMAESState(**strat)
        return super().from_tensors(t)


def _initialize(state: CMAState, params: CMAESParams, ctx: Context) -> CMAState:
    # the mean starts at the best point of the initial uniform population (which holds the
    # caller's seeds, x0, when there are any); sigma0 is relative to the box width
    best = state.x.gather(-2, state.f.argmin(-1)[..., None, None].expand(
        *state.x.shape[:-2], 1, state.x.shape[-1])).squeeze(-2)
    return state.replace(strategy=init(best, None, params, lower=ctx.box.lower, upper=ctx.box.upper))


def _propose(state: CMAState, params: CMAESParams, ctx: Context) -> tuple[Tensor, CMAState]:
    sample = ask(state.strategy, params, ctx.generator, ctx.rows)
    return sample.x, state.replace(z=sample.z, y=sample.y, active=sample.active)


def _accept(state: CMAState, params: CMAESParams, ctx: Context, x: Tensor, f: Tensor) -> CMAState:
    sample = CMAESSample(x=x, z=state.z, y=state.y, active=state.active)
    strategy = tell(state.strategy, params, sample, f, ctx.generator)
    return state.replace(x=x, f=f, strategy=strategy, z=None, y=None, active=None)


def _dynamic(state: CMAState, params: CMAESParams, ctx: Context) -> dict[str, Tensor]:
    s = state.strategy
    return {"sigma": s.sigma, "lambda": s.lam.to(s.sigma.dtype), "restarts": s.restarts.to(s.sigma.dtype)}


class CMAES(Optimizer):
    """CMA-ES in the ask/tell API (``"cmaes"``): one strategy per batch entry.

    ``pop_size`` is ``lambda`` (the initial one under IPOP); generation 1 evaluates a uniform
    population of that size in the box, whose best point (the caller's ``x0`` among them) is the
    initial mean. Parameters: :class:`CMAESParams` (``popsize`` follows ``pop_size``). With
    ``ipop=True`` the candidates of a generation are ``(*batch, L, D)`` with ``L`` the largest
    running population; rows past an entry's ``lambda`` are valid points that the update ignores
    (``evaluations`` counts them; ``state.strategy.evals`` counts the ones that served).
    """

    name = "cmaes"
    Params = CMAESParams
    State = CMAState
    initialize = staticmethod(_initialize)
    propose = staticmethod(_propose)
    accept = staticmethod(_accept)
    dynamic = staticmethod(_dynamic)

    def __init__(self, lower, upper, pop_size: int = 30, **kwargs) -> None:  # noqa: ANN001
        popsize = kwargs.get("popsize")
        if popsize is not None and popsize != pop_size:
            raise ValueError(f"popsize={popsize} differs from pop_size={pop_size}; give pop_size only")
        kwargs["popsize"] = pop_size
        super().__init__(lower, upper, pop_size, **kwargs)


@dataclass(frozen=True)
class SepCMAESParams(CMAESParams):
    """:class:`CMAESParams` with ``separable=True``: a diagonal covariance, O(D) per entry."""

    separable: bool = True


class SepCMAES(CMAES):
    """The separable CMA-ES (``"sep-cmaes"``, Ros & Hansen 2008): diagonal covariance."""

    name = "sep-cmaes"
    Params = SepCMAESParams
