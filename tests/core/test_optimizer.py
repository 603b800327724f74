"""The optimizer core: convergence, bounds, batching, reproducibility, NaN, resume, errors."""

import math

import pytest
import torch

import torchiso
from torchiso.problems.benchmarks import FUNCTIONS, shift_vector, shifted

ALGS = ["iso", "so", "gwo", "pso"]


def sphere(x):
    return (x * x).sum(-1)


@pytest.mark.parametrize("alg", ALGS)
def test_converges_on_small_sphere(alg, device):
    r = torchiso.minimize(sphere, -5.0, 5.0, alg, 20, 200, dim=5, batch_shape=(4,), seed=1,
                          device=device)
    threshold = {"pso": 1e-2, "so": 1e-1}.get(alg, 1e-6)
    assert r.best_f.shape == (4,)
    assert (r.best_f < threshold).all(), r.best_f
    # the reported best is what the objective gives at best_x
    torch.testing.assert_close(sphere(r.best_x), r.best_f)


@pytest.mark.parametrize("alg", ALGS)
def test_history_is_monotone_best_so_far(alg, device):
    r = torchiso.minimize(sphere, -5.0, 5.0, alg, 10, 30, dim=3, batch_shape=(2,), seed=0,
                          device=device)
    assert r.history.shape == (30, 2)
    assert (r.history[1:] <= r.history[:-1]).all()
    assert torch.equal(r.history[-1], r.best_f)


@pytest.mark.parametrize("alg", ALGS)
def test_stays_inside_bounds(alg, device):
    lower = torch.tensor([-1.0, 0.0, 10.0], device=device)
    upper = torch.tensor([1.0, 0.5, 20.0], device=device)
    opt = torchiso.get_algorithm(alg)(lower, upper, 15, iters=40, seed=3)

    def far_away(x):  # optimum outside the box pulls everything onto its faces
        return ((x - 100.0) ** 2).sum(-1)

    for _ in range(40):
        x = opt.ask()
        assert (x >= lower).all() and (x <= upper).all()
        opt.tell(far_away(x))
    torch.testing.assert_close(opt.best_x, upper)


@pytest.mark.parametrize("alg", ALGS)
def test_batch_shapes_and_independence(alg, device):
    opt = torchiso.get_algorithm(alg)(-2.0, 2.0, 8, iters=20, dim=4, batch_shape=(2, 3), seed=0,
                                       device=device)
    x = opt.ask()
    assert x.shape == (2, 3, 8, 4)
    opt.tell(sphere(x))
    assert opt.best_x.shape == (2, 3, 4) and opt.best_f.shape == (2, 3)
    for _ in range(10):
        opt.step(sphere)
    assert opt.history.shape == (11, 2, 3)
    # independent runs explore differently
    flat = opt.best_x.reshape(6, 4)
    assert torch.unique(flat, dim=0).shape[0] == 6


def test_batch_entries_do_not_interact(device):
    """Changing one run's objective must not change another run's trajectory."""
    def run(scale):
        opt = torchiso.ISO(-2.0, 2.0, 8, iters=15, dim=3, batch_shape=(2,), seed=5, device=device)
        w = torch.tensor([1.0, scale], device=device).unsqueeze(-1)
        for _ in range(15):
            opt.step(lambda x: w * sphere(x) + (w - 1.0) * x[..., 0])
        return opt.history

    a, b = run(1.0), run(7.0)
    assert torch.equal(a[:, 0], b[:, 0])
    assert not torch.equal(a[:, 1], b[:, 1])


@pytest.mark.parametrize("alg", ALGS)
def test_same_seed_same_result_different_seed_differs(alg, device):
    def go(seed):
        return torchiso.minimize(sphere, -3.0, 3.0, alg, 10, 25, dim=4, seed=seed, device=device)

    a, b, c = go(11), go(11), go(12)
    assert torch.equal(a.best_x, b.best_x) and torch.equal(a.history, b.history)
    assert not torch.equal(a.best_x, c.best_x)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("alg", ALGS)
def test_dtype_follows_request(alg, dtype, device):
    r = torchiso.minimize(sphere, -3.0, 3.0, alg, 10, 10, dim=4, seed=0, device=device,
                          dtype=dtype)
    assert r.best_x.dtype == dtype and r.history.dtype == dtype
    assert r.best_x.device.type == device.type


@pytest.mark.parametrize("alg", ALGS)
def test_nan_fitness_is_never_best(alg, device):
    def nan_left(x):  # NaN on the half x0 < 0 whose values would otherwise be best
        f = sphere(x - torch.tensor([-1.0, 0.0], device=x.device))
        return torch.where(x[..., 0] < 0, torch.full_like(f, math.nan), f)

    r = torchiso.minimize(nan_left, -3.0, 3.0, alg, 12, 30, dim=2, batch_shape=(3,), seed=0,
                          device=device)
    assert torch.isfinite(r.best_f).all()
    assert (r.best_x[..., 0] >= 0).all()


@pytest.mark.parametrize("alg", ALGS)
def test_state_dict_resume_equals_uninterrupted(alg, device):
    kw = dict(iters=30, dim=3, batch_shape=(2,), seed=9, device=device)
    ref = torchiso.get_algorithm(alg)(-4.0, 4.0, 10, **kw)
    for _ in range(30):
        ref.step(sphere)

    first = torchiso.get_algorithm(alg)(-4.0, 4.0, 10, **kw)
    for _ in range(12):
        first.step(sphere)
    first.ask()  # resume from between ask and tell too
    saved = first.state_dict()
    second = torchiso.get_algorithm(alg)(-4.0, 4.0, 10, **{**kw, "seed": 123})
    second.load_state_dict(saved)
    while second.generation < 30:
        second.step(sphere)
    assert torch.equal(second.history, ref.history)
    assert torch.equal(second.best_x, ref.best_x)
    assert second.evaluations == ref.evaluations


def test_state_dict_survives_torch_save(tmp_path, device):
    opt = torchiso.ISO(-1.0, 1.0, 6, iters=10, dim=2, seed=0, device=device)
    opt.step(sphere)
    torch.save(opt.state_dict(), tmp_path / "s.pt")
    new = torchiso.ISO(-1.0, 1.0, 6, iters=10, dim=2, seed=1, device=device)
    new.load_state_dict(torch.load(tmp_path / "s.pt", weights_only=False))
    assert torch.equal(new.step(sphere), opt.step(sphere))


def test_hook_called_once_per_generation_and_removable(device):
    seen = []
    opt = torchiso.SO(-1.0, 1.0, 6, iters=10, dim=2, seed=0, device=device)
    handle = opt.register_generation_hook(lambda o: seen.append(o.generation))
    for _ in range(4):
        opt.step(sphere)
    handle.remove()
    opt.step(sphere)
    assert seen == [1, 2, 3, 4]
    # SO spends two evaluation rounds per generation after the initial one
    assert opt.evaluations == 6 + 2 * 6 * 4


def test_ask_is_idempotent_and_tell_needs_ask(device):
    opt = torchiso.GWO(-1.0, 1.0, 6, iters=10, dim=2, seed=0, device=device)
    with pytest.raises(RuntimeError, match="before ask"):
        opt.tell(torch.zeros(6))
    assert torch.equal(opt.ask(), opt.ask())


def test_best_fitness_refresh_for_changing_objectives(device):
    opt = torchiso.ISO(-1.0, 1.0, 6, iters=10, dim=2, seed=0, device=device)
    opt.step(sphere)
    old = opt.best_f.clone()
    x = opt.ask()
    # the objective moved: the stored best is now worth 1e9 and anything new beats it
    opt.rescore_best(torch.tensor(1e9, device=device).expand_as(old))
    opt.tell(sphere(x) + 5.0)
    assert opt.best_f.item() == pytest.approx((sphere(x) + 5.0).min().item())


def test_tell_best_fitness_keyword_still_works_with_a_warning(device):
    opt = torchiso.ISO(-1.0, 1.0, 6, iters=10, dim=2, seed=0, device=device)
    opt.step(sphere)
    x = opt.ask()
    with pytest.warns(DeprecationWarning, match="rescore_best"):
        opt.tell(sphere(x) + 5.0, best_fitness=torch.tensor(1e9, device=device).expand_as(opt.best_f))
    assert opt.best_f.item() == pytest.approx((sphere(x) + 5.0).min().item())


def test_iso_sequential_interaction_is_available_and_converges(device):
    r = torchiso.minimize(sphere, -5.0, 5.0, "iso", 10, 60, dim=3, seed=0, device=device,
                          interaction="sequential")
    assert r.best_f.item() < 1e-3


def test_per_batch_bounds(device):
    lower = torch.tensor([[0.0, 0.0], [10.0, 10.0]], device=device)
    upper = lower + 1.0
    r = torchiso.minimize(sphere, lower, upper, "gwo", 10, 30, seed=0, device=device)
    assert r.best_x.shape == (2, 2)
    torch.testing.assert_close(r.best_x, lower, atol=1e-3, rtol=0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(algorithm="nope"), "unknown algorithm 'nope'"),
        (dict(pop_size=1), "pop_size must be >= 2"),
        (dict(iters=0), "iters must be a positive integer"),
        (dict(lower=1.0, upper=1.0), "lower must be < upper"),
        (dict(lower=float("nan")), "must be finite"),
        (dict(levy_scale=-1.0), "levy_scale must be >= 0"),
        (dict(bogus=3), "unknown parameter 'bogus'"),
        (dict(seed=-1), "seed must be a non-negative integer"),
        (dict(batch_shape=(0,)), "batch_shape"),
    ],
)
def test_bad_input_names_the_field(kwargs, message):
    args = dict(objective=sphere, lower=-1.0, upper=1.0, algorithm="iso", pop_size=5, iters=3,
                dim=2)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        torchiso.minimize(**args)


def test_misshaped_objective_output_is_named():
    with pytest.raises(ValueError, match=r"objective must return shape \(5,\)"):
        torchiso.minimize(lambda x: x.sum(), -1.0, 1.0, "iso", 5, 3, dim=2)


@pytest.mark.parametrize("name", ["f1", "f2", "f3", "f4"])
def test_benchmarks_at_known_points(name, device):
    fn = FUNCTIONS[name]
    zero = torch.zeros(1, 30, device=device, dtype=torch.float64)
    assert fn(zero).item() == pytest.approx(0.0, abs=1e-12)
    ones = torch.ones(1, 30, device=device, dtype=torch.float64)
    expected = {"f1": 30.0, "f2": 31.0, "f3": 30.0,
                "f4": 30 / 4000 + 1 - math.prod(math.cos(1 / math.sqrt(i)) for i in range(1, 31))}
    assert fn(ones).item() == pytest.approx(expected[name], rel=1e-12)


def test_benchmarks_batched_shapes(device):
    x = torch.randn(2, 3, 5, 30, device=device)
    for fn in FUNCTIONS.values():
        assert fn(x).shape == (2, 3, 5)


@pytest.mark.parametrize("name", ["f1", "f2", "f3", "f4"])
def test_shifted_minimum_moves(name, device):
    fn = FUNCTIONS[name]
    o = shift_vector(fn, 30, seed=4, device=device, dtype=torch.float64)
    assert (o > fn.low).all() and (o < fn.high).all()
    assert o.abs().max() > 0.05 * (fn.high - fn.low)
    g = shifted(fn, o)
    assert g(o.unsqueeze(0)).item() == pytest.approx(0.0, abs=1e-10)
    assert g(torch.zeros(1, 30, device=device, dtype=torch.float64)).item() > 0.1
    torch.testing.assert_close(shift_vector(fn, 30, seed=4, device=device, dtype=torch.float64), o)


def test_box_clip_in_place_equals_clip_and_sees_edited_bounds(device):
    from torchiso.core.box import Box

    g = torch.Generator().manual_seed(2)
    x = (torch.rand(3, 40, 5, generator=g) * 8 - 4).to(device)
    for box in (Box(-1.0, 1.0, dim=5, device=device),  # the same numbers in every coordinate
                Box(torch.tensor([-1.0, -2, -1, -1, -1]), 1.0, device=device)):
        assert torch.equal(box.clip_(x.clone()), box.clip(x))
    box = Box(-1.0, 1.0, dim=5, device=device)
    box.clip_(x.clone())
    box.upper.fill_(0.5)  # an in-place edit of the bounds is not hidden by the cached numbers
    assert box.clip_(x.clone()).max().item() == 0.5
    box.upper[..., 0] = 0.25  # nor is one that makes the coordinates differ
    assert torch.equal(box.clip_(x.clone()), box.clip(x))
