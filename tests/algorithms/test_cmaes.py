"""The batched CMA-ES core: convergence, invariances, batching, dtypes, bounds, IPOP, sep-CMA."""

from __future__ import annotations

import math
import statistics
import warnings

import pytest
import torch

from torchiso.algorithms.strategies import cmaes as cm

OPT = 3.0


def rotations(runs: int, dim: int, seed: int, dtype=torch.float64) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    q, r = torch.linalg.qr(torch.randn(runs, dim, dim, generator=g, dtype=torch.float64))
    return (q * torch.sign(torch.diagonal(r, dim1=-2, dim2=-1))[..., None, :]).to(dtype)


def sphere(x: torch.Tensor, opt: float | torch.Tensor = OPT) -> torch.Tensor:
    return (x - opt).square().sum(-1)


def ellipsoid(rot: torch.Tensor | None = None, cond: float = 1e6):
    """Ellipsoid around OPT; ``rot`` (*B, D, D) rotates it per batch entry."""

    def f(x: torch.Tensor) -> torch.Tensor:
        dim = x.shape[-1]
        c = cond ** (torch.arange(dim, device=x.device, dtype=x.dtype) / (dim - 1))
        y = x - OPT
        if rot is not None:
            y = y @ rot.to(device=x.device, dtype=x.dtype)
        return (c * y.square()).sum(-1)

    return f


def rastrigin(x: torch.Tensor) -> torch.Tensor:
    y = x - 1.0
    return 10 * x.shape[-1] + (y.square() - 10 * torch.cos(2 * math.pi * y)).sum(-1)


def optimise(f, params, lower, upper, seed=0, mean0=None, max_gens=3000, restart_gen=False, check=None):
    """Run until every entry is done; returns the final state."""
    s = cm.init(mean0, None, params, lower=lower, upper=upper)
    g = torch.Generator(device=lower.device).manual_seed(seed)
    for _ in range(max_gens):
        smp = cm.ask(s, params, g)
        if check is not None:
            check(s, smp)
        s = cm.tell(s, params, smp, f(smp.x), generator=g if restart_gen else None)
        if bool(s.done.all()):
            break
    return s


def box(batch, dim, lo=-5.0, hi=5.0, device="cpu", dtype=torch.float64):
    return (
        torch.full((*batch, dim), lo, device=device, dtype=dtype),
        torch.full((*batch, dim), hi, device=device, dtype=dtype),
    )


def evals_to_target(s) -> list[float]:
    return [float(e) if float(b) <= 1e-8 else math.inf for e, b in zip(s.evals, s.best_f, strict=True)]


# ------------------------------------------------------------------------------------ params


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"popsize": 1}, "popsize"),
        ({"mu": 0}, "mu"),
        ({"popsize": 4, "mu": 5}, "mu"),
        ({"sigma0": 0.0}, "sigma0"),
        ({"sigma0": math.inf}, "sigma0"),
        ({"ipop_factor": 1.0}, "ipop_factor"),
        ({"max_evals": 0}, "max_evals"),
        ({"bound_margin": 0.5}, "bound_margin"),
        ({"tol_fun": -1.0}, "tol_fun"),
        ({"eig_every": 0}, "eig_every"),
        ({"separable": 1}, "separable"),
    ],
)
def test_params_validation(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must be .*, got "):
        cm.CMAESParams(**kwargs)


def test_default_popsize_and_state_shapes():
    p = cm.CMAESParams()
    assert p.base_popsize(10) == 4 + int(3 * math.log(10)) == 10
    lo, hi = box((3, 2), 4)
    s = cm.init(None, None, p, lower=lo, upper=hi)
    assert s.mean.shape == (3, 2, 4) and s.sigma.shape == (3, 2) and s.C.shape == (3, 2, 4, 4)
    assert torch.allclose(s.sigma, torch.tensor(3.0, dtype=torch.float64))  # 0.3 of the width
    smp = cm.ask(s, p, torch.Generator().manual_seed(0))
    assert smp.x.shape == (3, 2, p.base_popsize(4), 4) and smp.active.all()
    with pytest.raises(ValueError, match="^fitness must be of shape"):
        cm.tell(s, p, smp, torch.zeros(3, 2, 3))
    with pytest.raises(ValueError, match="^mean0 must be"):
        cm.init(torch.full((4,), 6.0, dtype=torch.float64), None, p, lower=lo, upper=hi)


def test_per_coordinate_initial_std_follows_box_width():
    lo = torch.tensor([0.0, 0.0, -10.0], dtype=torch.float64)
    hi = torch.tensor([1.0, 4.0, 10.0], dtype=torch.float64)
    s = cm.init(None, 0.25, cm.CMAESParams(), lower=lo, upper=hi)
    std = s.sigma * torch.diagonal(s.C, dim1=-2, dim2=-1).sqrt()
    torch.testing.assert_close(std, 0.25 * (hi - lo))


# ------------------------------------------------------------------------------- convergence


@pytest.mark.parametrize("dim", [5, 10])
def test_converges_sphere_and_rotated_ellipsoid(dim, device):
    p = cm.CMAESParams(ftarget=1e-8, max_evals=40_000)
    runs = 4
    lo, hi = box((runs,), dim, device=device)
    for f in (sphere, ellipsoid(rotations(runs, dim, 5))):
        s = optimise(f, p, lo, hi, seed=dim)
        assert (s.best_f <= 1e-8).all(), s.best_f
        assert torch.allclose(s.best_x, torch.full_like(s.best_x, OPT), atol=1e-3)
        assert (s.stop_flags == cm.STOP_REASONS["ftarget"]).all()


def _pycma_evals(f_np, dim, seeds, popsize):
    cma = pytest.importorskip("cma")
    import numpy as np

    out = []
    for seed in seeds:
        opts = {"popsize": popsize, "bounds": [-5, 5], "ftarget": 1e-8, "maxfevals": 40_000,
                "seed": seed, "verbose": -9}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            es = cma.CMAEvolutionStrategy(np.zeros(dim), 3.0, opts)
            while not es.stop():
                xs = es.ask()
                es.tell(xs, [float(f_np(torch.as_tensor(x))) for x in xs])
        out.append(es.countevals if es.best.f <= 1e-8 else math.inf)
    return out


@pytest.mark.parametrize("problem", ["sphere", "rot-ellipsoid"])
def test_budget_comparable_to_pycma(problem):
    """Median evaluations to 1e-8 within a factor 1.5 of pycma (same popsize, sigma0, box, D=5)."""
    pytest.importorskip("cma")
    dim, runs = 5, 7
    rot = rotations(runs, dim, 11)
    p = cm.CMAESParams(ftarget=1e-8, max_evals=40_000)
    f = sphere if problem == "sphere" else ellipsoid(rot)
    ours = evals_to_target(optimise(f, p, *box((runs,), dim), seed=3))
    theirs = []
    for k in range(runs):
        fk = sphere if problem == "sphere" else ellipsoid(rot[k])
        theirs += _pycma_evals(fk, dim, [k + 1], p.base_popsize(dim))
    assert statistics.median(ours) <= 1.5 * statistics.median(theirs), (ours, theirs)


def test_rotation_invariance():
    """Same evaluation counts (statistically) on an ellipsoid and its rotations, bounds far away."""
    dim, runs = 5, 10
    p = cm.CMAESParams(ftarget=1e-8, max_evals=40_000, sigma0=0.003)  # sigma = 3 in [-500, 500]
    lo, hi = box((runs,), dim, -500.0, 500.0)
    mean0 = torch.zeros(runs, dim, dtype=torch.float64)
    plain = evals_to_target(optimise(ellipsoid(), p, lo, hi, seed=1, mean0=mean0))
    turned = evals_to_target(optimise(ellipsoid(rotations(runs, dim, 2)), p, lo, hi, seed=1, mean0=mean0))
    assert all(map(math.isfinite, plain + turned))
    a, b = statistics.median(plain), statistics.median(turned)
    assert abs(a - b) <= 0.15 * a, (plain, turned)


def test_shift_invariance():
    """Moving problem, box and start together by the same offset gives the same run (same draws)."""
    dim, runs = 5, 6
    p = cm.CMAESParams(ftarget=1e-8, max_evals=40_000)
    lo, hi = box((runs,), dim)
    base = evals_to_target(optimise(ellipsoid(), p, lo, hi, seed=4))
    shift = 12.5
    moved = optimise(lambda x: ellipsoid()(x - shift), p, lo + shift, hi + shift, seed=4)
    assert all(map(math.isfinite, base))
    # identical up to round-off in the shifted coordinates: equal counts, or one generation apart
    lam = p.base_popsize(dim)
    assert all(abs(a - b) <= 2 * lam for a, b in zip(base, evals_to_target(moved), strict=True))


# ---------------------------------------------------------------------------------- batching


def test_batch_entries_evolve_independently():
    """(3, 2) entries with different problems and boxes each converge to their own optimum, and
    changing one entry's objective leaves every other entry's trajectory bit for bit unchanged."""
    batch, dim = (3, 2), 4
    p = cm.CMAESParams(max_evals=4000)
    lo = torch.linspace(-6, -2, 6, dtype=torch.float64).view(*batch, 1).expand(*batch, dim)
    hi = lo + torch.linspace(8, 13, 6, dtype=torch.float64).view(*batch, 1)
    opt = lo + 0.6 * (hi - lo)

    def f(x):
        return ((x - opt[..., None, :]).square() * torch.arange(1, dim + 1, dtype=x.dtype)).sum(-1)

    def g(x):  # the same but entry (0, 0) sees a different problem
        out = f(x).clone()
        out[0, 0] = sphere(x[0, 0], 0.0)
        return out

    a = optimise(f, p, lo, hi, seed=9, max_gens=150)
    b = optimise(g, p, lo, hi, seed=9, max_gens=150)
    assert a.iteration > 50 and a.done.all()
    assert torch.allclose(a.best_x, opt, atol=1e-5)
    keep = torch.ones(batch, dtype=torch.bool)
    keep[0, 0] = False
    for name in ("mean", "sigma", "C", "p_sigma", "p_c", "best_f", "best_x"):
        assert torch.equal(getattr(a, name)[keep], getattr(b, name)[keep]), name
    assert not torch.equal(a.mean[0, 0], b.mean[0, 0])


def test_same_seed_same_result_and_seeds_differ():
    p = cm.CMAESParams(max_evals=600)
    lo, hi = box((2,), 5)
    a = optimise(sphere, p, lo, hi, seed=5)
    b = optimise(sphere, p, lo, hi, seed=5)
    c = optimise(sphere, p, lo, hi, seed=6)
    assert torch.equal(a.mean, b.mean) and torch.equal(a.C, b.C)
    assert not torch.equal(a.mean, c.mean)


# ------------------------------------------------------------------------ dtypes, NaN, bounds


@pytest.mark.parametrize("dtype, target", [(torch.float32, 1e-8), (torch.float64, 1e-12)])
def test_dtypes(dtype, target, device):
    p = cm.CMAESParams(ftarget=target, max_evals=20_000)
    lo, hi = box((3,), 6, device=device, dtype=dtype)
    s = optimise(sphere, p, lo, hi, seed=2)
    assert (s.best_f <= target).all(), s.best_f
    for name in ("mean", "sigma", "C", "B", "D", "p_sigma", "p_c", "best_f", "best_x"):
        t = getattr(s, name)
        assert t.dtype == dtype and t.device.type == torch.device(device).type, name


def test_nan_fitness_is_worst():
    """NaN in half of the box (x_0 < 0) ranks below everything; the run still converges."""

    def f(x):
        return torch.where(x[..., 0] < 0, math.nan, sphere(x))

    p = cm.CMAESParams(ftarget=1e-8, max_evals=20_000)
    s = optimise(f, p, *box((3,), 5), seed=1)
    assert (s.best_f <= 1e-8).all()
    # all-NaN fitness: no crash, nothing non-finite in the state, flat fitness ends the run
    s = optimise(lambda x: torch.full(x.shape[:-1], math.nan, dtype=x.dtype), p, *box((2,), 3), max_gens=10)
    assert s.done.all() and torch.isfinite(s.mean).all() and torch.isinf(s.best_f).all()
    assert (s.stop_flags & cm.STOP_REASONS["flat_fitness"]).all()


def test_candidates_always_inside_the_box(device):
    """Optimum at the lower corner of per-entry boxes: every candidate stays inside, the corner is found."""
    dim = 4
    lo = torch.tensor([[-1.0], [2.0], [-30.0]], device=device, dtype=torch.float64).expand(3, dim)
    hi = lo + torch.tensor([[2.0], [0.5], [50.0]], device=device, dtype=torch.float64)

    def check(s, smp):
        assert ((smp.x >= lo[:, None]) & (smp.x <= hi[:, None])).all()

    p = cm.CMAESParams(max_evals=3000, sigma0=0.6)
    s = optimise(lambda x: (x - lo[:, None] + 1).sum(-1), p, lo, hi, seed=3, check=check)
    assert torch.allclose(s.best_x, lo, atol=1e-6 * (hi - lo).max())


def test_box_transform_properties():
    g = torch.Generator().manual_seed(0)
    lo = torch.tensor([-5.0, 0.0, 100.0], dtype=torch.float64)
    hi = torch.tensor([5.0, 1e-3, 101.0], dtype=torch.float64)
    a = 0.01 * (hi - lo)
    geno = 1e4 * torch.randn(1000, 3, generator=g, dtype=torch.float64)
    x = cm.to_box(geno, lo, hi, a)
    assert ((x >= lo) & (x <= hi)).all()
    inner = lo + a + (hi - lo - 2 * a) * torch.rand(1000, 3, generator=g, dtype=torch.float64)
    assert torch.equal(cm.to_box(inner, lo, hi, a), inner)  # identity inside
    period = 2 * (hi - lo + 2 * a)
    torch.testing.assert_close(cm.to_box(inner + 3 * period, lo, hi, a), inner)  # periodic
    # continuous at the joints between the pieces
    for edge in (lo - a, lo + a, hi - a, hi + a):
        eps = 1e-9 * (hi - lo)
        torch.testing.assert_close(cm.to_box(edge - eps, lo, hi, a), cm.to_box(edge + eps, lo, hi, a))


# ------------------------------------------------------------------------------------- IPOP


def test_ipop_doubles_population_after_stall_on_rastrigin():
    """Rastrigin (D=5): entries stall in local optima, restart alone with lambda doubled, within budget."""
    dim, runs, budget = 5, 4, 12_000
    p = cm.CMAESParams(ipop=True, max_evals=budget, ftarget=1e-8)
    lo, hi = box((runs,), dim)
    lam0 = p.base_popsize(dim)

    widths = []

    def check(s, smp):
        # padding rows beyond an entry's own lambda are inactive
        assert torch.equal(smp.active.sum(-1), torch.where(s.done, 0, s.lam))
        widths.append(smp.x.shape[-2])

    s = optimise(rastrigin, p, lo, hi, seed=0, restart_gen=True, check=check)
    assert (s.restarts >= 1).all(), s.restarts
    assert torch.equal(s.lam, lam0 * 2 ** s.restarts)
    assert (s.evals <= budget + s.lam).all()
    assert max(widths) > lam0
    plain = optimise(rastrigin, cm.CMAESParams(max_evals=budget, ftarget=1e-8), lo, hi, seed=0)
    assert (plain.restarts == 0).all() and (plain.lam == lam0).all()
    assert s.best_f.median() <= plain.best_f.median()


# -------------------------------------------------------------------------------- separable


def test_separable_converges_and_uses_linear_memory():
    dim, runs = 10, 3
    p = cm.CMAESParams(separable=True, ftarget=1e-8, max_evals=20_000)
    s = optimise(ellipsoid(), p, *box((runs,), dim), seed=1)
    assert (s.best_f <= 1e-8).all()
    full = optimise(ellipsoid(), cm.CMAESParams(ftarget=1e-8, max_evals=20_000), *box((runs,), dim), seed=1)
    assert s.evals.median() < full.evals.median()  # the point of sep-CMA on separable problems

    big = 3000
    s = cm.init(None, None, p, lower=torch.full((big,), -1.0), upper=torch.ones(big))
    smp = cm.ask(s, p, torch.Generator().manual_seed(0))
    s = cm.tell(s, p, smp, sphere(smp.x, 0.5))
    assert s.B is None and s.C.shape == (big,)
    tensors = [getattr(s, f) for f in s.__dataclass_fields__ if isinstance(getattr(s, f), torch.Tensor)]
    assert max(t.numel() for t in tensors) <= 2 * big


# -------------------------------------------------------------------------------- the named steps


def test_public_names_of_the_module_path():
    from torchiso.algorithms import registry
    from torchiso.algorithms.strategies.cmaes import CMAES, CMAState, SepCMAES, SepCMAESParams

    assert cm.__all__ == ["STOP_REASONS", "CMAESParams", "CMAESSample", "CMAESState", "ask", "init", "tell",
                          "to_box"]
    assert registry.ALGORITHMS["cmaes"] is CMAES and registry.ALGORITHMS["sep-cmaes"] is SepCMAES
    assert CMAES.State is CMAState and SepCMAES.Params is SepCMAESParams and SepCMAESParams().separable
    bits = list(cm.STOP_REASONS.values())
    assert len(set(bits)) == len(bits) and all(b & (b - 1) == 0 for b in bits)


def test_equations_conjugate_path_and_separable_terms():
    from torchiso.algorithms.strategies.cmaes import equations as eq

    g = torch.Generator().manual_seed(0)
    dim, lam = 4, 6
    a = torch.randn(dim, dim, generator=g, dtype=torch.float64)
    C = a @ a.T + dim * torch.eye(dim, dtype=torch.float64)
    ev, B = torch.linalg.eigh(C)
    D = ev.sqrt()
    z = torch.randn(lam, dim, generator=g, dtype=torch.float64)
    y = eq.sample_y(z, B, D)
    assert torch.allclose(y.T @ y / lam, B @ torch.diag(D) @ (z.T @ z / lam) @ torch.diag(D) @ B.T)
    # eq. (43) uses B <z>_w for C^{-1/2} <y>_w
    w = torch.tensor([0.5, 0.3, 0.2, 0.0, 0.0, 0.0], dtype=torch.float64)
    inv_sqrt = B @ torch.diag(1 / D) @ B.T
    cs, mueff = torch.tensor(0.3, dtype=torch.float64), torch.tensor(2.6, dtype=torch.float64)
    ps = eq.path_sigma(torch.zeros(dim, dtype=torch.float64), B, eq.weighted_mean(w, z), cs, mueff)
    expect = torch.sqrt(cs * (2 - cs) * mueff) * (inv_sqrt @ eq.weighted_mean(w, y))
    assert torch.allclose(ps, expect)
    # the separable rank-one and rank-mu terms are the diagonals of the full ones (eq. (46) included)
    w_act = torch.tensor([0.5, 0.3, 0.2, 0.0, -0.4, -0.6], dtype=torch.float64)
    full = eq.rank_mu(w_act, z, y, separable=False)
    assert torch.allclose(eq.rank_mu(w_act, z, y, separable=True), torch.diagonal(full))
    assert torch.allclose(full[0, 1], sum(w_act[k] * (dim / z[k].square().sum() if w_act[k] < 0 else 1)
                                          * y[k, 0] * y[k, 1] for k in range(lam)))
    p_c = torch.randn(dim, generator=g, dtype=torch.float64)
    assert torch.equal(eq.rank_one(p_c, separable=True), torch.diagonal(eq.rank_one(p_c, separable=False)))
