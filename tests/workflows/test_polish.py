"""polish: never worse under keep, improves smooth problems, stays in the box, any batch/dtype, NaN rows;
the feasibility guard keeps a passing row passing."""

import math

import pytest
import torch

from torchiso.workflows.polish import CHECKPOINTS, PolishResult, _checkpoints, polish


def sphere(shift: float = 0.3):
    return lambda x: ((x - shift) ** 2).sum(-1)


def starts(*shape: int, dtype=torch.float64, device="cpu", seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(*shape, generator=g, dtype=dtype) * 4 - 2).to(device)


def test_improves_a_smooth_convex_problem(device):
    x = starts(8, 5, device=device)
    r = polish(sphere(), x, -2.0, 2.0, steps=300, lr=0.02)
    assert isinstance(r, PolishResult)
    assert r.x.shape == x.shape and r.f.shape == (8,) and r.improved.shape == (8,)
    assert r.improved.all()
    assert (r.f < 1e-6).all(), r.f
    assert r.steps == 300 and r.seconds >= 0


def test_never_worse_under_keep_and_input_rows_kept_bit_for_bit():
    # the surrogate pulls towards +1, the true objective towards -1: no step helps under keep
    x = torch.full((3, 4, 2), -1.0, dtype=torch.float64) + 0.01 * starts(3, 4, 2)
    keep = sphere(-1.0)
    r = polish(sphere(1.0), x, -2.0, 2.0, steps=50, keep=keep)
    before = keep(x)
    assert (r.f <= before).all()
    assert torch.equal(r.f, keep(r.x))
    same = ~r.improved
    assert torch.equal(r.x[same], x[same])


def test_keep_chooses_among_visited_points():
    x = starts(16, 3, seed=1)
    r = polish(sphere(0.5), x, -2.0, 2.0, steps=100, keep=lambda z: (z - 0.5).abs().sum(-1))
    assert (r.f <= (x - 0.5).abs().sum(-1)).all()
    assert r.improved.any()


def test_projection_respected_with_the_optimum_outside():
    lower = torch.tensor([-1.0, 0.0, 0.5], dtype=torch.float64)
    upper = torch.tensor([1.0, 2.0, 0.75], dtype=torch.float64)
    x = lower + torch.rand(10, 3, dtype=torch.float64) * (upper - lower)
    r = polish(sphere(3.0), x, lower, upper, steps=200, lr=0.05)
    assert ((r.x >= lower) & (r.x <= upper)).all()
    torch.testing.assert_close(r.x, upper.expand(10, 3), atol=1e-6, rtol=0)


@pytest.mark.parametrize("batch", [(), (2,), (2, 3)])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_batch_shapes_and_dtypes(batch, dtype, device):
    x = starts(*batch, 4, 3, dtype=dtype, device=device)
    # one box per batch entry
    upper = torch.full((*batch, 3), 2.0, dtype=dtype, device=device)
    r = polish(sphere(), x, -2.0, upper, steps=200, lr=0.02)
    assert r.x.shape == x.shape and r.x.dtype == dtype and r.x.device == x.device
    assert r.f.shape == (*batch, 4) and r.f.dtype == dtype
    assert (r.f <= sphere()(x)).all()
    assert (r.f < 1e-2).all()


def test_nan_rows_do_not_move():
    x = starts(6, 2)

    def objective(z):
        f = ((z - 0.3) ** 2).sum(-1)
        # rows 0 and 3 are NaN from the start; NaN here also poisons their gradient
        bad = torch.zeros(z.shape[:-1], dtype=torch.bool)
        bad[[0, 3]] = True
        return torch.where(bad, torch.full_like(f, math.nan), f)

    r = polish(objective, x, -2.0, 2.0, steps=50)
    assert torch.equal(r.x[[0, 3]], x[[0, 3]])
    assert not r.improved[[0, 3]].any()
    assert r.improved[[1, 2, 4, 5]].all()


def test_row_that_walks_into_nan_reverts_to_its_best():
    # NaN beyond z > 0.5: the descent towards 1 crosses it; the returned point is finite and better
    def objective(z):
        f = ((z - 1.0) ** 2).sum(-1)
        return torch.where((z > 0.5).any(-1), torch.full_like(f, math.nan), f)

    x = torch.zeros(4, 2, dtype=torch.float64)
    r = polish(objective, x, -2.0, 2.0, steps=200, lr=0.05)
    assert torch.isfinite(r.f).all() and r.improved.all()
    assert (r.x <= 0.5).all() and (r.f < objective(x)).all()


def test_nan_gradient_only_freezes_its_row():
    def objective(z):
        # sqrt(|z|) has an infinite derivative at 0: the row starting at 0 is not moved
        return ((z - 0.3) ** 2).sum(-1) + z[..., 0].abs().sqrt()

    x = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64)
    r = polish(objective, x, -2.0, 2.0, steps=50)
    assert torch.equal(r.x[0], x[0])
    assert r.improved[1]


def test_steps_zero_scores_the_input():
    x = starts(3, 2)
    r = polish(sphere(), x, -2.0, 2.0, steps=0)
    assert torch.equal(r.x, x) and torch.equal(r.f, sphere()(x)) and not r.improved.any()
    assert r.steps == 0


@pytest.mark.parametrize("decay", ["cosine", "exponential", "constant"])
def test_every_schedule_improves(decay):
    x = starts(4, 3)
    r = polish(sphere(), x, -2.0, 2.0, steps=100, lr_decay=decay)
    assert r.improved.all()


# the guard's toy: the objective pulls every row to 0.3, the criterion asks x_0 <= 0.1
def below(p: torch.Tensor) -> torch.Tensor:
    return p[:, 0] <= 0.1


GUARD_X = torch.tensor([[-1.0, 0.0], [0.5, 0.0], [-0.5, 0.2]], dtype=torch.float64)


def test_guard_truncates_a_row_that_polished_past_its_criterion():
    plain = polish(sphere(), GUARD_X, -2.0, 2.0, steps=200, lr=0.005)
    # without the guard, rows 0 and 2 start feasible and end infeasible
    assert below(GUARD_X).tolist() == [True, False, True]
    assert below(plain.x).tolist() == [False, False, False]
    calls = []

    def counted(p):
        calls.append(p.shape[0])
        return below(p)

    r = polish(sphere(), GUARD_X, -2.0, 2.0, steps=200, lr=0.005, feasible=counted)
    # the three ends, the three inputs (every end failed), then rows 0 and 2's candidates
    assert calls[:2] == [3, 3] and len(calls) == 3 and 2 <= calls[2] <= 2 * (CHECKPOINTS - 1) * 2
    assert r.truncated.tolist() == [True, False, True] and not r.refused.any()
    assert r.feasible.tolist() == [True, False, True] and below(r.x).tolist() == [True, False, True]
    assert r.improved.all() and (r.f < sphere()(GUARD_X)).all()
    assert torch.equal(r.f, sphere()(r.x))
    # the truncated rows stop within one checkpoint's travel of the boundary at 0.1
    assert (r.x[[0, 2], 0] > -0.1).all(), r.x
    # a row that started infeasible is polished as without the guard
    assert torch.equal(r.x[1], plain.x[1]) and torch.equal(r.f[1], plain.f[1])


def test_guard_refuses_when_no_visited_point_passes():
    start = GUARD_X.clone()

    def only_the_start(p):
        return (p == start[:1]).all(-1) | (p == start[2:]).all(-1)

    r = polish(sphere(), GUARD_X, -2.0, 2.0, steps=50, feasible=only_the_start)
    assert r.refused.tolist() == [True, False, True] and not r.truncated.any()
    assert torch.equal(r.x[[0, 2]], GUARD_X[[0, 2]])
    assert torch.equal(r.f[[0, 2]], sphere()(GUARD_X)[[0, 2]])
    assert r.improved.tolist() == [False, True, False]
    assert r.feasible.tolist() == [True, False, True]


def test_guard_that_every_point_passes_changes_no_bit_and_calls_once():
    x = starts(2, 5, 3)
    plain = polish(sphere(), x, -2.0, 2.0, steps=100)
    calls = []

    def anything(p):
        calls.append(p.shape)
        return torch.ones(p.shape[0], dtype=torch.bool)

    r = polish(sphere(), x, -2.0, 2.0, steps=100, feasible=anything)
    assert torch.equal(r.x, plain.x) and torch.equal(r.f, plain.f)
    assert torch.equal(r.improved, plain.improved)
    # one call: the 10 ends, nothing else
    assert calls == [(10, 3)]
    assert r.feasible.all()
    assert not r.truncated.any() and not r.refused.any()


def test_checkpoints_split_the_schedule_evenly():
    cosine = sorted(_checkpoints("cosine", 200))
    constant = sorted(_checkpoints("constant", 200))
    assert len(cosine) == len(constant) == CHECKPOINTS - 1
    assert constant == [25, 50, 75, 100, 125, 150, 175]
    # a decaying step moves furthest early, so the checkpoints crowd there
    assert cosine[0] < constant[0] and cosine[-1] < constant[-1]
    assert _checkpoints("cosine", 1) == set()


def test_bad_criterion():
    with pytest.raises(ValueError, match="feasible must be callable or None, got int"):
        polish(sphere(), starts(2, 2), -2.0, 2.0, feasible=3)
    with pytest.raises(ValueError, match=r"feasible must return shape \(2,\)"):
        polish(sphere(), starts(2, 2), -2.0, 2.0, steps=5, feasible=lambda p: p.sum())


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"steps": -1}, "steps must be a non-negative integer, got -1"),
        ({"steps": 2.5}, "steps must be"),
        ({"lr": 0.0}, "lr must be a finite number > 0, got 0.0"),
        ({"lr": math.nan}, "lr must be"),
        ({"lr_decay": "linear"}, "lr_decay must be one of cosine, exponential, constant, got 'linear'"),
        ({"keep": 3}, "keep must be callable"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        polish(sphere(), starts(2, 2), -2.0, 2.0, **kwargs)


def test_bad_inputs():
    with pytest.raises(ValueError, match="objective must be callable"):
        polish(None, starts(2, 2), -2.0, 2.0)
    with pytest.raises(ValueError, match=r"x must have shape \(\*batch, M, D\)"):
        polish(sphere(), torch.zeros(3), -2.0, 2.0)
    with pytest.raises(ValueError, match="x must be floating point"):
        polish(sphere(), torch.zeros(2, 2, dtype=torch.int64), -2.0, 2.0)
    with pytest.raises(ValueError, match=r"x must lie in \[lower, upper\]: x=3"):
        polish(sphere(), torch.full((2, 2), 3.0), -2.0, 2.0)
    with pytest.raises(ValueError, match="objective must return shape"):
        polish(lambda z: z.sum(), starts(2, 2), -2.0, 2.0)
    with pytest.raises(ValueError, match="objective is not differentiable"):
        polish(lambda z: sphere()(z.detach()), starts(2, 2), -2.0, 2.0)
    with pytest.raises(ValueError, match="batch shape"):
        polish(sphere(), starts(2, 2), torch.full((3, 2), -2.0), 2.0)


def test_minimize_polish_is_never_worse_and_improves():
    import torchiso

    def f(x):
        return ((x - 0.3) ** 2).sum(-1)

    plain = torchiso.minimize(f, -1.0, 1.0, "gwo", 8, 10, dim=5, batch_shape=(4,), seed=0,
                              dtype=torch.float64)
    polished = torchiso.minimize(f, -1.0, 1.0, "gwo", 8, 10, dim=5, batch_shape=(4,), seed=0,
                                 dtype=torch.float64, polish=100)
    assert torch.equal(plain.history, polished.history)
    assert (polished.best_f <= 1e-2 * plain.best_f).all()
    assert polished.evaluations == plain.evaluations + 101
    with pytest.raises(ValueError, match="polish must be a number of steps"):
        torchiso.minimize(f, -1.0, 1.0, "gwo", 8, 10, dim=5, polish=-3)


def test_minimize_until_ends_an_open_ended_run():
    import torchiso

    def f(x):
        return (x * x).sum(-1)

    r = torchiso.minimize(f, -1.0, 1.0, "pso", 10, 10_000, dim=3, seed=0,
                          until=lambda o: o.best_f.max().item() < 1e-4)
    assert r.history.shape[0] < 10_000 and r.best_f.item() < 1e-4
    assert r.history[-2].item() >= 1e-4  # it stopped at the first generation that met the goal
