"""Population-sized draws: split into seeded streams on the CPU, independent of the thread count."""

import math
import multiprocessing as mp
import threading

import pytest
import torch

from torchiso import random as R

BIG = (2, 1_000, 1_200)  # 2.4e6 numbers: split into streams on the CPU
assert math.prod(BIG) >= R.PARALLEL_MIN_NUMEL


@pytest.fixture
def threads():
    saved = torch.get_num_threads()
    yield
    torch.set_num_threads(saved)


@pytest.mark.parametrize("draw", [R.rand, R.randn])
def test_same_numbers_whatever_the_thread_count(draw, threads):
    outs = []
    for n in (1, 2, 3):
        torch.set_num_threads(n)
        outs.append(draw(BIG, torch.Generator().manual_seed(7)))
    assert torch.equal(outs[0], outs[1]) and torch.equal(outs[0], outs[2])


def test_small_draws_are_plain_torch_draws(device):
    g1 = torch.Generator(device=device).manual_seed(3)
    g2 = torch.Generator(device=device).manual_seed(3)
    a = R.rand((50, 30), g1, device=device)
    assert torch.equal(a, torch.rand((50, 30), generator=g2, device=device))
    assert torch.equal(R.randn((40,), g1, device=device),
                       torch.randn((40,), generator=g2, device=device))


def test_generator_state_resumes_exactly():
    g = torch.Generator().manual_seed(11)
    R.rand(BIG, g)
    state = g.get_state()
    a = R.randn(BIG, g, dtype=torch.float64)
    g.set_state(state)
    assert torch.equal(a, R.randn(BIG, g, dtype=torch.float64))
    # and the generator moved on: the next draw differs
    assert not torch.equal(a, R.randn(BIG, g, dtype=torch.float64))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_split_uniform_moments_and_range(dtype):
    u = R.rand(BIG, torch.Generator().manual_seed(0), dtype=dtype).flatten().double()
    assert u.dtype == torch.float64 and 0.0 <= u.min() and u.max() < 1.0
    # n = 2.4e6: the standard error of the mean is 1.9e-4, of the variance 1.7e-4 / 12
    assert u.mean().item() == pytest.approx(0.5, abs=1.5e-3)
    assert u.var().item() == pytest.approx(1 / 12, abs=1e-3)
    # every stream looks uniform, and the streams differ from each other
    parts = u.tensor_split(R.STREAMS)
    for p in parts:
        assert p.mean().item() == pytest.approx(0.5, abs=5e-3)
    assert not torch.equal(parts[0][:100], parts[1][:100])


def test_split_normal_moments():
    z = R.randn(BIG, torch.Generator().manual_seed(1), dtype=torch.float64).flatten()
    assert z.mean().item() == pytest.approx(0.0, abs=4e-3)
    assert z.var().item() == pytest.approx(1.0, abs=5e-3)
    # tails of a standard normal: P(|z| > 3) = 0.0027
    assert (z.abs() > 3).double().mean().item() == pytest.approx(0.0027, rel=0.1)
    # neighbouring streams are uncorrelated
    a, b = z.tensor_split(R.STREAMS)[:2]
    n = min(a.numel(), b.numel())
    assert abs(torch.corrcoef(torch.stack([a[:n], b[:n]]))[0, 1].item()) < 5e-3


def _checksum() -> float:
    # summed by numpy: a forked child must not enter the OpenMP runtime its parent started
    return float(R.rand(BIG, torch.Generator().manual_seed(5)).numpy().sum(dtype="float64"))


def _child(queue):
    queue.put(_checksum())


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="no fork on this platform")
def test_works_in_a_forked_child(threads):
    torch.set_num_threads(2)
    torch.rand(100_000).sum()  # the OpenMP runtime is running
    expected = _checksum()  # and so is the pool, whose object the child inherits, not its threads
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_child, args=(queue,))
    proc.start()
    proc.join(timeout=60)
    assert proc.exitcode == 0, "the forked child hung or failed"
    assert queue.get(timeout=5) == expected


def test_concurrent_callers_get_their_own_numbers(threads):
    torch.set_num_threads(2)
    expected = [R.randn(BIG, torch.Generator().manual_seed(s)) for s in (1, 2, 3)]
    results: dict[int, torch.Tensor] = {}

    def draw(s: int) -> None:
        results[s] = R.randn(BIG, torch.Generator().manual_seed(s))

    callers = [threading.Thread(target=draw, args=(s,)) for s in (1, 2, 3)]
    for t in callers:
        t.start()
    for t in callers:
        t.join()
    assert all(torch.equal(results[s], e) for s, e in zip((1, 2, 3), expected, strict=True))
