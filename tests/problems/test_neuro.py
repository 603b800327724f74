"""Neuroevolution: parameter rows round-trip, the vmapped objective equals a loop, a fit and a rollout."""

import pytest
import torch
from torch import nn
from torch.func import functional_call

import torchiso
from torchiso.problems.neuro import ParameterSpace, load_best_hook, population_objective


def mlp(dtype=torch.float64, hidden: int = 8) -> nn.Module:
    torch.manual_seed(0)
    return nn.Sequential(nn.Linear(2, hidden), nn.Tanh(), nn.Linear(hidden, 1)).to(dtype)


def regression(dtype=torch.float64):
    g = torch.Generator().manual_seed(1)
    X = torch.rand(64, 2, generator=g, dtype=dtype) * 2 - 1
    Y = torch.sin(2 * X[:, :1]) * X[:, 1:]
    return X, Y


def test_flatten_unflatten_round_trip_bit_for_bit():
    net = nn.Sequential(nn.Linear(3, 4), nn.BatchNorm1d(4), nn.Linear(4, 2))
    space = ParameterSpace(net, include_buffers=True)
    names = [n for n, _ in net.named_parameters()] + ["1.running_mean", "1.running_var"]
    assert list(space.names) == names  # integer num_batches_tracked is left out
    assert space.size == sum(p.numel() for p in net.parameters()) + 8
    rows = torch.randn(2, 5, space.size)
    parts = space.unflatten(rows)
    assert parts["0.weight"].shape == (2, 5, 4, 3)
    assert torch.equal(space.flatten(parts), rows)
    state = {n: t for n, t in [*net.named_parameters(), *net.named_buffers()] if n in space.names}
    again = space.unflatten(space.flatten(state))
    assert all(torch.equal(again[n], state[n]) for n in space.names)


def test_mixed_dtypes_promote_and_come_back():
    net = nn.Sequential(nn.Linear(2, 3), nn.Linear(3, 1).double())
    space = ParameterSpace(net)
    assert space.dtype == torch.float64
    parts = space.unflatten(space.center())
    assert parts["0.weight"].dtype == torch.float32 and parts["1.weight"].dtype == torch.float64
    assert torch.equal(parts["0.weight"], net[0].weight.detach())


def test_center_box_and_load():
    net = mlp()
    space = ParameterSpace(net)
    c = space.center()
    lo, hi = space.box()
    assert lo.shape == hi.shape == (space.size,) and (lo < c).all() and (c < hi).all()
    # one half-width per tensor: the largest |w| of the tensor times spread
    half = (hi - c)[: 16]
    torch.testing.assert_close(half, net[0].weight.abs().max().detach().expand(16), rtol=0, atol=1e-15)
    lo, hi = space.box(radius=0.5)
    torch.testing.assert_close(hi - c, torch.full_like(c, 0.5))
    row = torch.arange(space.size, dtype=torch.float64)
    space.load_(net, row)
    assert torch.equal(net[0].weight.detach().reshape(-1), row[:16])
    assert torch.equal(space.center(), c)  # the centre is the weights at construction
    with pytest.raises(ValueError, match=r"row must have shape \(33,\), got \(2, 33\)"):
        space.load_(net, row.expand(2, -1))
    with pytest.raises(ValueError, match="spread must be a finite number > 0, got -1"):
        space.box(-1)


def test_vmapped_objective_equals_a_loop_of_functional_call():
    net = mlp()
    space = ParameterSpace(net)
    X, Y = regression()

    def loss(f):
        return ((f(X) - Y) ** 2).mean()

    lo, hi = space.box()
    x = lo + torch.rand(2, 3, 7, space.size, dtype=torch.float64) * (hi - lo)
    for chunk in (None, 4):
        got = population_objective(net, loss, space, chunk_size=chunk)(x)
        assert got.shape == (2, 3, 7)
        want = torch.stack([
            loss(lambda inp, r=r: functional_call(net, space.unflatten(r), (inp,)))
            for r in x.reshape(-1, space.size)
        ]).reshape(2, 3, 7)
        torch.testing.assert_close(got, want, rtol=0, atol=1e-12)


def test_objective_is_differentiable_in_the_rows():
    net = mlp()
    space = ParameterSpace(net)
    X, Y = regression()
    obj = population_objective(net, lambda f: ((f(X) - Y) ** 2).mean(), space)
    x = space.center().expand(3, -1).clone().requires_grad_(True)
    obj(x).sum().backward()
    assert x.grad is not None and torch.isfinite(x.grad).all() and x.grad.abs().sum() > 0


def regression_problem():
    """A fresh small network on the synthetic regression: ``(net, space, loss, loss of its
    current weights, box around them)``."""
    net = mlp()
    space = ParameterSpace(net)
    X, Y = regression()

    def loss(f):
        return ((f(X) - Y) ** 2).mean()

    return net, space, loss, loss(net).item(), space.box(spread=2.0)


def test_supervised_fit_reduces_the_loss_and_loads_the_best():
    net, space, loss, start, (lo, hi) = regression_problem()
    obj = population_objective(net, loss, space)
    r = torchiso.minimize(obj, lo, hi, "gwo", 20, 60, seed=0, callback=load_best_hook(net, space))
    assert r.best_f.item() < 0.5 * start
    # the hook left the best row in the module
    assert loss(net).item() == pytest.approx(r.best_f.item(), rel=1e-12)


def cartpole_return(policy, horizon: int = 100) -> torch.Tensor:
    """Steps balanced by ``policy`` from four fixed starts (no early exit: a mask, as vmap needs)."""
    starts = torch.tensor([[0.0, 0.0, 0.05, 0.0], [0.0, 0.0, -0.05, 0.0],
                           [0.1, 0.0, 0.02, 0.0], [-0.1, 0.0, -0.02, 0.0]], dtype=torch.float64)
    s, alive, total = starts, torch.ones(4, dtype=torch.float64), torch.zeros((), dtype=torch.float64)
    for _ in range(horizon):
        force = 10.0 * torch.tanh(policy(s)).squeeze(-1)
        x, v, th, w = s.unbind(-1)
        cos, sin = torch.cos(th), torch.sin(th)
        temp = (force + 0.05 * w ** 2 * sin) / 1.1
        acc_th = (9.8 * sin - cos * temp) / (0.5 * (4 / 3 - 0.1 * cos ** 2 / 1.1))
        acc_x = temp - 0.05 * acc_th * cos / 1.1
        s = torch.stack([x + 0.02 * v, v + 0.02 * acc_x, th + 0.02 * w, w + 0.02 * acc_th], -1)
        alive = alive * ((s[:, 0].abs() < 2.4) & (s[:, 2].abs() < 0.21)).to(s.dtype)
        total = total + alive.mean()
    return total


def test_maximize_negates_and_a_rollout_runs_under_vmap():
    torch.manual_seed(0)
    policy = nn.Linear(4, 1).double()
    space = ParameterSpace(policy)
    x = space.box(radius=1.0)[0] + torch.rand(6, space.size, dtype=torch.float64) * 2
    up = population_objective(policy, cartpole_return, space)(x)
    down = population_objective(policy, cartpole_return, space, maximize=True)(x)
    assert torch.equal(down, -up)
    want = torch.stack([cartpole_return(lambda s, r=r: functional_call(policy, space.unflatten(r), (s,)))
                        for r in x])
    torch.testing.assert_close(up, want, rtol=0, atol=1e-12)


def test_open_ended_stop_ask_tell_and_exception_from_a_callback():
    torch.manual_seed(0)
    policy = nn.Linear(4, 1).double()
    space = ParameterSpace(policy)
    obj = population_objective(policy, cartpole_return, space, maximize=True)
    lo, hi = space.box(radius=2.0)
    # ask/tell: no fixed end, stop when the policy balances every start for the whole horizon
    opt = torchiso.PSO(lo, hi, 16, iters=10_000, seed=0)
    while opt.generation < 200 and not (opt.generation and opt.best_f.item() <= -100):
        opt.tell(obj(opt.ask()))
    assert opt.best_f.item() == -100 and opt.generation < 200

    # minimize: a callback raises to stop; the hook before it already loaded the best into the module
    class Solved(Exception):
        pass

    def stop(o):
        if o.best_f.item() <= -100:
            raise Solved

    loader = load_best_hook(policy, space)
    with pytest.raises(Solved):
        torchiso.minimize(obj, lo, hi, "pso", 16, 10_000, seed=0,
                          callback=lambda o: (loader(o), stop(o)))
    assert cartpole_return(policy).item() == 100


def test_bad_arguments():
    net = mlp()
    space = ParameterSpace(net)
    with pytest.raises(ValueError, match="module must be a torch.nn.Module"):
        ParameterSpace(3)
    with pytest.raises(ValueError, match="no floating-point parameters"):
        ParameterSpace(nn.ReLU())
    with pytest.raises(ValueError, match="chunk_size must be a positive integer or None, got 0"):
        population_objective(net, lambda f: f, space, chunk_size=0)
    obj = population_objective(net, lambda f: f(torch.zeros(5, 2, dtype=torch.float64)), space)
    with pytest.raises(ValueError, match="loss_fn must return a scalar tensor per network"):
        obj(space.center().expand(2, -1))
    with pytest.raises(ValueError, match=r"x must have shape \(\*batch, N, 33\), got \(2, 5\)"):
        obj(torch.zeros(2, 5, dtype=torch.float64))


@pytest.mark.parametrize("alg", sorted(torchiso.ALGORITHMS))
def test_every_algorithm_fits_a_small_network(alg):
    net, space, loss, start, (lo, hi) = regression_problem()
    r = torchiso.minimize(population_objective(net, loss, space), lo, hi, alg, 16, 30, seed=0,
                          x0=space.center()[None])
    # seeded with the current weights, a run ends below them (never worse, and here better)
    assert r.best_f.item() < start
