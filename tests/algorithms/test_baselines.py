"""DE, IGWO and CGWO: convergence, bounds, batching, reproducibility, resume, and their operators."""

from __future__ import annotations

import math

import pytest
import torch

import torchiso
from torchiso import CGWO, DE, IGWO
from torchiso.algorithms.operators import distinct_partners, population_leaders
from torchiso.algorithms.wolves import igwo
from torchiso.algorithms.wolves.cgwo import lead_coefficient
from torchiso.algorithms.wolves.chaos import MAPS, get_map, orbit
from torchiso.algorithms.wolves.gwo import hunt
from torchiso.algorithms.wolves.igwo import (
    dimension_learning,
    neighbour_picks,
    neighbourhood,
    random_neighbours,
)
from torchiso.problems.benchmarks import sphere

NEW = ["de", "igwo", "cgwo"]


@pytest.fixture(autouse=True)
def _one_thread():
    # the CPU runner has 2 cores; intra-op threading only adds overhead at these sizes
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def run(alg, steps, *, seed=0, batch=(), fn=sphere, pop=10, dim=4, iters=50, **params):
    opt = torchiso.get_algorithm(alg)(-5.0, 5.0, pop, iters=iters, dim=dim, batch_shape=batch,
                                       seed=seed, dtype=torch.float64, **params)
    for _ in range(steps):
        opt.step(fn)
    return opt


# --- registry -------------------------------------------------------------------------------
def test_registered_and_exported():
    assert torchiso.get_algorithm("de") is DE
    assert torchiso.get_algorithm("IGWO") is IGWO
    assert torchiso.get_algorithm("cgwo") is CGWO
    for name in ("DE", "IGWO", "CGWO"):
        assert name in torchiso.__all__


# --- convergence and bounds ------------------------------------------------------------------
@pytest.mark.parametrize("alg", NEW)
def test_converges_on_5d_sphere(alg):
    r = torchiso.minimize(sphere, -5.0, 5.0, alg, 30, 200, dim=5, batch_shape=(3,), seed=1)
    assert (r.best_f < 1e-3).all(), r.best_f
    # the archive is the minimum of the history and never increases
    assert (r.history[1:] <= r.history[:-1]).all()
    assert torch.equal(r.history[-1], r.best_f)


@pytest.mark.parametrize("alg", NEW)
def test_candidates_stay_in_bounds(alg):
    lower = torch.tensor([-1.0, 0.0, 2.0])
    upper = torch.tensor([1.0, 0.5, 9.0])
    # optimum outside the box pushes every algorithm against its faces
    target = torch.tensor([5.0, -3.0, 20.0])
    opt = torchiso.get_algorithm(alg)(lower, upper, 12, iters=40, batch_shape=(2,), seed=3)
    for _ in range(40):
        x = opt.ask()
        assert (x >= lower).all() and (x <= upper).all()
        opt.tell(((x - target) ** 2).sum(-1))
    assert (opt.best_x >= lower).all() and (opt.best_x <= upper).all()
    assert (opt.state.x >= lower).all() and (opt.state.x <= upper).all()


# --- shapes, batching, reproducibility -------------------------------------------------------
@pytest.mark.parametrize("alg", NEW)
def test_batched_shapes(alg):
    opt = run(alg, 3, batch=(2, 3), pop=7, dim=4)
    rows = 14 if alg == "igwo" else 7
    assert opt.ask().shape == (2, 3, rows, 4)
    assert opt.state.x.shape == (2, 3, 7, 4)
    assert opt.state.f.shape == (2, 3, 7)
    assert opt.best_x.shape == (2, 3, 4)
    assert opt.best_f.shape == (2, 3)
    assert opt.history.shape == (3, 2, 3)


@pytest.mark.parametrize("alg", NEW)
def test_same_seed_identical_other_seed_differs(alg):
    a = run(alg, 8, seed=5, batch=(2,))
    b = run(alg, 8, seed=5, batch=(2,))
    c = run(alg, 8, seed=6, batch=(2,))
    assert torch.equal(a.state.x, b.state.x) and torch.equal(a.history, b.history)
    assert not torch.equal(a.state.x, c.state.x)


@pytest.mark.parametrize("alg", NEW)
def test_batch_entries_are_independent(alg):
    """An entry's trajectory depends on its own objective only: changing entry 1's objective
    leaves entry 0 bitwise unchanged, and the two entries of one run explore differently."""
    def fn_a(x):
        return sphere(x)

    def fn_b(x):
        scale = torch.tensor([1.0, 7.0], dtype=x.dtype).view(2, 1)
        return sphere(x - 1.0) * scale

    a = run(alg, 10, batch=(2,), fn=fn_a)
    b = run(alg, 10, batch=(2,), fn=lambda x: torch.stack([fn_a(x)[0], fn_b(x)[1]]))
    assert torch.equal(a.state.x[0], b.state.x[0])
    assert torch.equal(a.history[:, 0], b.history[:, 0])
    assert not torch.equal(a.state.x[1], b.state.x[1])
    assert not torch.equal(a.state.x[0], a.state.x[1])


@pytest.mark.parametrize("alg", NEW)
def test_state_dict_resume_is_exact(alg):
    full = run(alg, 12, batch=(2,), seed=9)
    part = run(alg, 5, batch=(2,), seed=9)
    part.ask()  # resume with candidates pending, too
    saved = part.state_dict()
    fresh = torchiso.get_algorithm(alg)(-5.0, 5.0, 10, iters=50, dim=4, batch_shape=(2,),
                                        seed=123, dtype=torch.float64)
    fresh.load_state_dict(saved)
    for _ in range(7):
        fresh.step(sphere)
    for key, value in full.state.tensors().items():
        other = getattr(fresh.state, key)
        assert (value is None and other is None) or torch.equal(value, other), key
    assert torch.equal(full.history, fresh.history)
    assert full.evaluations == fresh.evaluations


def test_evaluations_counted_per_candidate_row():
    assert run("de", 4, pop=10).evaluations == 40
    assert run("cgwo", 4, pop=10).evaluations == 40
    # IGWO: N for the initial population, then 2N (X_GWO and X_DLH) per generation
    assert run("igwo", 4, pop=10).evaluations == 10 + 3 * 20


# --- DE --------------------------------------------------------------------------------------
@pytest.mark.parametrize("n,k", [(4, 3), (5, 3), (9, 3), (6, 5), (2, 1)])
def test_distinct_partners_are_distinct_and_not_self(n, k):
    g = torch.Generator().manual_seed(0)
    idx = distinct_partners((50, 2), n, k, g, torch.device("cpu"))
    assert idx.shape == (50, 2, n, k)
    assert (idx >= 0).all() and (idx < n).all()
    i = torch.arange(n).view(n, 1)
    assert (idx != i).all()
    srt = idx.sort(-1).values
    assert (srt[..., 1:] != srt[..., :-1]).all()


def test_distinct_partners_uniform_over_ordered_tuples():
    g = torch.Generator().manual_seed(1)
    n, k = 5, 3
    idx = distinct_partners((20000,), n, k, g, torch.device("cpu"))[:, 0]  # individual 0
    code = (idx[:, 0] * n + idx[:, 1]) * n + idx[:, 2]
    counts = torch.bincount(code, minlength=n**3).float()
    nonzero = counts[counts > 0]
    assert nonzero.numel() == 4 * 3 * 2  # ordered triples of {1, 2, 3, 4}
    expected = 20000 / 24
    assert ((nonzero - expected).abs() < 5 * math.sqrt(expected)).all()


def test_de_trials_use_three_distinct_other_individuals():
    """With CR = 0 and F fixed, a mutated trial differs from x_i in exactly one coordinate, where
    it equals x_r1 + F (x_r2 - x_r3), clamped to the box, for some distinct r1, r2, r3 != i."""
    opt = DE(-100.0, 100.0, 6, iters=5, dim=3, seed=2, dtype=torch.float64, cr=0.0,
             f_min=0.5, f_max=0.5, mutation_rate=1.0)
    opt.step(sphere)
    x = opt.state.x
    trial = opt.ask()
    n = x.shape[0]
    for i in range(n):
        diff = (trial[i] != x[i]).nonzero().flatten()
        assert diff.numel() == 1
        d = int(diff)
        others = [j for j in range(n) if j != i]
        hits = [
            (r1, r2, r3)
            for r1 in others for r2 in others for r3 in others
            if len({r1, r2, r3}) == 3
            and torch.isclose(trial[i, d],
                              (x[r1, d] + 0.5 * (x[r2, d] - x[r3, d])).clamp(-100, 100))
        ]
        assert hits


def test_de_mutation_rate_and_greedy_selection():
    opt = run("de", 1, pop=400, dim=3, mutation_rate=0.5)
    x0, f0 = opt.state.x.clone(), opt.state.f.clone()
    trial = opt.ask()
    mutated = opt.state.mutated
    assert 0.4 < mutated.float().mean() < 0.6
    assert torch.equal(trial[~mutated], x0[~mutated])
    assert (trial[mutated] != x0[mutated]).any(-1).all()
    opt.tell(sphere(trial))
    assert (opt.state.f <= f0).all()
    assert torch.equal(opt.state.f, torch.minimum(f0, sphere(trial)))


def test_de_rejects_bad_params():
    with pytest.raises(ValueError, match="f_min"):
        DE(-1.0, 1.0, 10, dim=2, f_min=0.7, f_max=0.6)
    with pytest.raises(ValueError, match="cr"):
        DE(-1.0, 1.0, 10, dim=2, cr=1.5)
    with pytest.raises(ValueError, match="pop_size"):
        DE(-1.0, 1.0, 3, dim=2)


# --- IGWO ------------------------------------------------------------------------------------
def test_igwo_neighbourhood_hand_example():
    x = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 3.0], [4.0, 4.0]], dtype=torch.float64)
    # radii 1.5, 0.5, 3.0, 6.0 (distance from each wolf to its GWO candidate)
    x_gwo = x + torch.tensor([[1.5, 0.0], [0.0, 0.5], [3.0, 0.0], [0.0, -6.0]],
                             dtype=torch.float64)
    # pairwise distances: |0-1| = 1, |0-2| = 3, |0-3| = 5.66, |1-2| = 3.16, |1-3| = 5, |2-3| = 4.12
    expected = torch.tensor([
        [1, 1, 0, 0],  # R = 1.5
        [0, 1, 0, 0],  # R = 0.5: itself only
        [1, 0, 1, 0],  # R = 3.0: distance exactly 3 is inside (<=)
        [1, 1, 1, 1],  # R = 6.0
    ], dtype=torch.bool)
    assert torch.equal(neighbourhood(x, x_gwo), expected)


def test_random_neighbours_picks_only_neighbours_uniformly():
    mask = torch.tensor([[1, 0, 1, 1], [0, 1, 0, 0], [1, 1, 1, 1]], dtype=torch.bool)
    g = torch.Generator().manual_seed(0)
    u = torch.rand((3, 30000), generator=g, dtype=torch.float64)
    picks = random_neighbours(mask, u)
    assert picks.shape == (3, 30000)
    for row in range(3):
        allowed = mask[row].nonzero().flatten()
        counts = torch.bincount(picks[row], minlength=4)
        assert counts[~mask[row]].sum() == 0
        expected = 30000 / allowed.numel()
        assert ((counts[allowed] - expected).abs() < 5 * math.sqrt(expected)).all()
    # the edge u -> 1 stays on the last neighbour
    edge = random_neighbours(mask, torch.full((3, 1), 1.0 - 1e-17, dtype=torch.float64))
    assert edge.flatten().tolist() == [3, 1, 3]


def test_igwo_neighbour_picks_in_blocks_of_rows_equal_the_whole_mask(monkeypatch):
    g = torch.Generator().manual_seed(3)
    x, x_gwo, u = (torch.rand((2, 37, 4), generator=g) for _ in range(3))
    whole = random_neighbours(neighbourhood(x, x_gwo), u)
    monkeypatch.setattr(igwo, "BLOCK_BYTES", 5 * igwo.PAIR_BYTES * 37 * 2)  # blocks of 5 rows
    assert torch.equal(neighbour_picks(x, x_gwo, u), whole)


def test_igwo_dlh_with_isolated_wolves():
    """With a radius too small to reach any other wolf, each wolf's only neighbour is itself, so
    X_DLH,i = X_i + r (X_i - X_r(i)) with r in [0, 1]^D and r(.) a random permutation."""
    opt = IGWO(-100.0, 100.0, 6, dim=40, seed=4, dtype=torch.float64)
    g = torch.Generator().manual_seed(7)
    x = torch.rand((6, 40), generator=g, dtype=torch.float64) * 10
    x_dlh = dimension_learning(x, x + 1e-9, opt.context())
    step = x_dlh - x
    partner = []
    for i in range(6):
        if (step[i] == 0).all():  # X_r(i) = X_i
            partner.append(i)
            continue
        fits = [
            j for j in range(6)
            if j != i and bool(((step[i] / (x[i] - x[j])).clamp(-1, 2) - 0.5).abs().max() <= 0.5)
        ]
        assert len(fits) == 1, fits
        partner += fits
    assert sorted(partner) == list(range(6))


def test_igwo_selection_is_greedy_between_both_candidates():
    opt = run("igwo", 2, pop=8, dim=3)
    x0, f0 = opt.state.x.clone(), opt.state.f.clone()
    cand = opt.ask()
    fc = sphere(cand)
    opt.tell(fc)
    best_cand = torch.minimum(fc[:8], fc[8:])
    assert torch.equal(opt.state.f, torch.minimum(f0, best_cand))
    kept = opt.state.f == f0
    assert torch.equal(opt.state.x[kept], x0[kept])
    # leaders are the population's three best
    top = torch.topk(opt.state.f, 3, largest=False).values
    assert torch.equal(opt.state.scores, top)


def test_population_leaders_ignores_old_leaders():
    x = torch.arange(8.0).view(4, 2)
    f = torch.tensor([3.0, 1.0, 4.0, 2.0])
    old = torch.zeros(3, 2)
    leaders, scores = population_leaders(x, f, old, torch.tensor([0.0, 0.5, 0.7]))
    assert scores.tolist() == [1.0, 2.0, 3.0]
    assert torch.equal(leaders, x[[1, 3, 0]])


# --- CGWO and chaotic maps -------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(MAPS))
def test_chaotic_maps_stay_in_range(name):
    m = get_map(name)
    g = torch.Generator().manual_seed(0)
    x0 = m.low + (m.high - m.low) * torch.rand(64, generator=g, dtype=torch.float64)
    x0 = torch.cat([x0, torch.tensor([0.7, m.low, m.high, 0.0, 0.5], dtype=torch.float64)])
    for dtype in (torch.float64, torch.float32):
        xs = orbit(name, x0.to(dtype), 500)
        assert xs.shape == (500, x0.numel())
        assert torch.isfinite(xs).all()
        assert (xs >= m.low).all() and (xs <= m.high).all()
        u = m.unit(xs)
        assert (u >= 0).all() and (u <= 1).all()


@pytest.mark.parametrize("name", sorted(set(MAPS) - {"gauss", "tent"}))
def test_chaotic_maps_from_paper_start_do_not_settle(name):
    xs = orbit(name, torch.tensor(0.7, dtype=torch.float64), 300)
    tail = xs[-100:]
    assert tail.unique().numel() > 50
    assert tail.std() > 0.05


def test_chaotic_map_formulas():
    x = torch.tensor([0.2, 0.45, 0.55, 0.8], dtype=torch.float64)
    assert torch.allclose(get_map("logistic").step(x, 1), 4 * x * (1 - x))
    assert torch.allclose(get_map("piecewise").step(x, 1),
                          torch.tensor([0.5, 0.5, 0.5, 0.5], dtype=torch.float64))
    assert torch.allclose(get_map("tent").step(x, 1),
                          torch.tensor([0.2 / 0.7, 0.45 / 0.7, 0.55 / 0.7, 2 / 3],
                                       dtype=torch.float64))
    assert torch.allclose(get_map("gauss").step(torch.tensor([0.3, 0.0]), 1),
                          torch.tensor([1 / 0.3 - 3, 1.0]))
    # Chebyshev: cos(k arccos x), the k-th Chebyshev polynomial
    assert torch.allclose(get_map("chebyshev").step(x, 2), 2 * x * x - 1)
    assert torch.allclose(get_map("chebyshev").step(x, 1), x)


def test_cgwo_chaos_drives_a_and_is_resumable():
    opt = run("cgwo", 1, iters=20)
    m = get_map("chebyshev")
    c = torch.tensor(0.7, dtype=torch.float64)
    for t in range(1, 6):
        opt.ask()
        c = m.step(c, t)
        assert torch.allclose(opt.state.chaos, c)
        a = lead_coefficient(opt.state.chaos, opt.params, opt.context())
        assert torch.allclose(a, 2.0 * (1 - (t - 1) / 20) * m.unit(c))
        opt.tell(sphere(opt.ask()))
        # after a generation, what the optimizer publishes is the value of the next move
        nxt = opt.dynamic_params()
        assert torch.allclose(nxt["chaos"], m.step(c, t + 1))
        assert torch.allclose(nxt["a"], 2.0 * (1 - t / 20) * m.unit(m.step(c, t + 1)))
    rep = run("cgwo", 3, iters=20, chaos_mode="replace", chaos_map="logistic", chaos_x0=0.3)
    assert torch.allclose(lead_coefficient(rep.state.chaos, rep.params, rep.context()),
                          2.0 * rep.state.chaos)


def test_cgwo_per_batch_coefficient_reaches_the_hunt():
    """A different chaotic value per batch entry gives that entry's own a (broadcast check)."""
    opt = run("cgwo", 2, batch=(2,), chaos_mode="replace", chaos_map="logistic")
    state = opt.state.replace(chaos=torch.tensor([0.0, 0.0], dtype=torch.float64))
    # a = 0: every move lands exactly on the mean of the three leaders
    ctx = opt.context()
    x = hunt(state.x, state.leaders, lead_coefficient(state.chaos, opt.params, ctx), ctx)
    mean = opt.box.clip(state.leaders.mean(-2, keepdim=True).expand_as(x))
    assert torch.allclose(x, mean)


@pytest.mark.parametrize("mode", ["modulate", "replace"])
@pytest.mark.parametrize("name", sorted(MAPS))
def test_cgwo_runs_with_every_map(name, mode):
    x0 = 0.3 if name == "tent" else 0.7
    opt = run("cgwo", 30, chaos_map=name, chaos_mode=mode, chaos_x0=x0, iters=30)
    assert torch.isfinite(opt.best_f).all()
    assert (opt.best_f < opt.history[0]).all()


def test_cgwo_rejects_bad_params():
    with pytest.raises(ValueError, match="chaos_map"):
        CGWO(-1.0, 1.0, 5, dim=2, chaos_map="henon")
    with pytest.raises(ValueError, match="chaos_x0"):
        CGWO(-1.0, 1.0, 5, dim=2, chaos_map="logistic", chaos_x0=-0.5)
    with pytest.raises(ValueError, match="chaos_mode"):
        CGWO(-1.0, 1.0, 5, dim=2, chaos_mode="both")
