"""The algorithm contract, checked on every registered algorithm and on the device of the run
(``--device`` / ``$TORCHISO_DEVICE``): shapes, bounds, seeds, NaN, state_dict resume, hooks, the
typed state and parameters, the published changing parameters, warm starts."""

from __future__ import annotations

import dataclasses
import io
import math

import pytest
import torch

import torchiso
from torchiso.core.contract import Params, PopulationState
from torchiso.problems.benchmarks import sphere

ALL = sorted(torchiso.ALGORITHMS)


def shifted_sphere(x: torch.Tensor) -> torch.Tensor:
    return ((x - 1.5) ** 2).sum(-1)


def make(alg: str, device: torch.device, *, pop: int = 8, batch=(2, 3), seed: int = 0,
         dtype=torch.float64, **kw):
    lower = torch.tensor([-4.0, -3.0, -2.0, -5.0], device=device, dtype=dtype)
    return torchiso.get_algorithm(alg)(lower, -lower + 1.0, pop, iters=30, batch_shape=batch,
                                       seed=seed, device=device, dtype=dtype, **kw)


def run(opt, gens: int, objective=shifted_sphere):
    for _ in range(gens):
        opt.step(objective)
    return opt


@pytest.mark.parametrize("alg", ALL)
def test_shapes_and_bounds(alg, device):
    opt = make(alg, device)
    for _ in range(4):
        x = opt.ask()
        assert x.shape[:-2] == (2, 3) and x.shape[-1] == 4 and x.device.type == device.type
        lo, hi = opt.box.lower.unsqueeze(-2), opt.box.upper.unsqueeze(-2)
        assert ((x >= lo) & (x <= hi)).all()
        opt.tell(shifted_sphere(x))
    assert opt.best_x.shape == (2, 3, 4) and opt.best_f.shape == (2, 3)
    assert opt.history.shape[1:] == (2, 3)
    assert opt.evaluations > 0


@pytest.mark.parametrize("alg", ALL)
def test_state_and_params_are_typed(alg, device):
    opt = run(make(alg, device), 2)
    assert isinstance(opt.state, PopulationState) and dataclasses.is_dataclass(opt.state)
    with pytest.raises(dataclasses.FrozenInstanceError):
        opt.state.x = opt.state.x  # type: ignore[misc]
    assert opt.state.x.shape[:-1] == opt.state.f.shape
    assert isinstance(opt.params, Params)
    assert dict(opt.params) == {**type(opt).Params.defaults(), **dict(opt.params)}
    with pytest.raises(ValueError, match=f"unknown parameter 'nope' for {alg}"):
        make(alg, device, nope=1.0)


@pytest.mark.parametrize("alg", ALL)
def test_same_seed_same_run_other_seed_differs(alg, device):
    a, b = run(make(alg, device, seed=3), 5), run(make(alg, device, seed=3), 5)
    c = run(make(alg, device, seed=4), 5)
    assert torch.equal(a.best_x, b.best_x) and torch.equal(a.history, b.history)
    assert not torch.equal(a.best_x, c.best_x)


@pytest.mark.parametrize("alg", ALL)
def test_one_block_is_the_whole_population_update(alg, device):
    # blocks of at least N rows (the default for every small population) are one block
    default, exact = run(make(alg, device), 5), run(make(alg, device, block_rows=8), 5)
    larger = run(make(alg, device, block_rows=1000), 5)
    assert exact.block_rows == 8 and default.block_rows >= 8
    for other in (exact, larger):
        assert torch.equal(default.history, other.history)
        assert torch.equal(default.state.x, other.state.x)


@pytest.mark.parametrize("alg", ALL)
def test_blocked_update_is_reproducible_sound_and_resumes(alg, device):
    # N = 8 in blocks of 3, 3 and 2 rows
    a, b = run(make(alg, device, block_rows=3), 6), run(make(alg, device, block_rows=3), 6)
    assert torch.equal(a.history, b.history) and torch.equal(a.state.x, b.state.x)
    assert not torch.equal(a.history, run(make(alg, device), 6).history)  # another stream
    lo, hi = a.box.lower.unsqueeze(-2), a.box.upper.unsqueeze(-2)
    assert ((a.state.x >= lo) & (a.state.x <= hi)).all() and torch.isfinite(a.state.x).all()
    first = a.history[0].mean()
    longer = run(make(alg, device, block_rows=3), 20)
    assert longer.history[-1].mean() < 0.5 * first  # still an optimizer
    # the block size travels with the state: a default-built optimizer resumes the blocked run
    part = run(make(alg, device, block_rows=3), 3)
    fresh = make(alg, device, seed=5)
    fresh.load_state_dict(part.state_dict())
    assert fresh.block_rows == 3
    run(fresh, 3)
    assert torch.equal(fresh.history, a.history)


def test_block_rows_is_checked(device):
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="block_rows must be a positive integer"):
            make("gwo", device, block_rows=bad)


@pytest.mark.parametrize("alg", ALL)
def test_nan_fitness_is_never_best(alg, device):
    opt = make(alg, device)

    def poisoned(x):
        f = shifted_sphere(x)
        return torch.where(x[..., 0] > 0, torch.full_like(f, math.nan), f)

    run(opt, 5, poisoned)
    assert torch.isfinite(opt.best_f).all()
    assert (opt.best_x[..., 0] <= 0).all()


@pytest.mark.parametrize("alg", ALL)
def test_state_dict_resume_is_exact(alg, device):
    full = run(make(alg, device), 9)
    part = run(make(alg, device), 4)
    part.ask()  # with candidates pending, too
    buf = io.BytesIO()
    torch.save(part.state_dict(), buf)
    buf.seek(0)
    saved = torch.load(buf, weights_only=True)  # plain tensors and Python values only
    fresh = make(alg, device, seed=99)
    fresh.load_state_dict(saved)
    run(fresh, 5)
    assert torch.equal(full.best_x, fresh.best_x)
    assert torch.equal(full.history, fresh.history)
    theirs = fresh.state.tensors()
    for name, value in full.state.tensors().items():
        other = theirs[name]
        if value is None:
            assert other is None, name
        else:  # bit for bit, NaN where NaN (CMA-ES keeps NaN for "no history yet")
            torch.testing.assert_close(value, other, rtol=0, atol=0, equal_nan=True, msg=name)
    assert full.evaluations == fresh.evaluations


@pytest.mark.parametrize("alg", ALL)
def test_hooks_and_monitors(alg, device):
    opt = make(alg, device)
    seen: list[int] = []
    handle = opt.register_generation_hook(lambda o: seen.append(o.generation))

    class Counter:
        attached = 0
        generations = 0

        def on_attach(self, run):
            self.attached += 1

        def on_generation(self, run):
            self.generations += 1

    counter = Counter()
    mon = opt.attach(counter)
    run(opt, 3)
    handle.remove()
    mon.remove()
    run(opt, 2)
    assert seen == [1, 2, 3] and counter.attached == 1 and counter.generations == 3


@pytest.mark.parametrize("alg", ALL)
def test_dynamic_params_are_numbers_or_per_entry_tensors(alg, device):
    opt = make(alg, device)
    assert opt.dynamic_params() == {}
    run(opt, 3)
    for name, value in opt.dynamic_params().items():
        assert isinstance(name, str)
        if isinstance(value, torch.Tensor):
            assert value.shape == opt.batch_shape and torch.isfinite(value).all()
        else:
            assert math.isfinite(value)


@pytest.mark.parametrize("alg", ALL)
def test_warm_start_is_never_worse_than_its_seed(alg, device):
    seed = torch.full((1, 4), 1.5, device=device, dtype=torch.float64)  # the optimum
    opt = run(make(alg, device, x0=seed), 3)
    assert (opt.best_f == 0).all()
    bad = torch.zeros((1, 5), device=device)
    with pytest.raises(ValueError, match="x0 must have shape"):
        make(alg, device, x0=bad)


@pytest.mark.parametrize("alg", ALL)
def test_minimize_runs_every_algorithm(alg, device):
    r = torchiso.minimize(sphere, -2.0, 2.0, alg, 10, 15, dim=3, batch_shape=(2,), seed=1,
                          device=device)
    assert r.best_f.shape == (2,) and r.history.shape == (15, 2)
    assert (r.history[1:] <= r.history[:-1]).all()  # the best so far never gets worse
