"""Population-sized draws: SFC64 words on the CPU, independent of the thread count."""

import math
import threading

import numpy as np
import pytest
import torch

from torchiso.core import random as R

# several blocks and an odd tail: float32 takes two numbers from a word, Box-Muller two uniforms
BIG = (3, R.BLOCK + 7)
assert math.prod(BIG) >= max(R.RAND_MIN_NUMEL, R.RANDN_MIN_NUMEL)


@pytest.fixture
def threads():
    saved = torch.get_num_threads()
    yield
    torch.set_num_threads(saved)


def _block_uniforms(seed: int, block: int, n: int, dtype: torch.dtype) -> np.ndarray:
    """The documented construction, in NumPy: block ``block``'s own SFC64 stream, spawned from the
    draw's seed by ``SeedSequence``, its first words and their low 24 / 53 bits."""
    bits = 24 if dtype == torch.float32 else 53
    stream = np.random.SFC64(np.random.SeedSequence(seed, spawn_key=(block,)))
    raw = stream.random_raw(-(-n // 2) if bits == 24 else n)
    words = raw.view(np.uint32)[:n] if bits == 24 else raw
    return (words & np.uint64((1 << bits) - 1)).astype(np.float64) * 2.0**-bits


def _seed(seed_generator: torch.Generator) -> int:
    return int(torch.randint(0, 2**63 - 1, (1,), generator=seed_generator).item())


def _expected_uniform(seed_generator: torch.Generator, n: int, dtype: torch.dtype) -> np.ndarray:
    seed = _seed(seed_generator)
    return np.concatenate([_block_uniforms(seed, b, min(R.BLOCK, n - lo), dtype)
                           for b, lo in enumerate(range(0, n, R.BLOCK))])


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_uniform_is_the_documented_construction(dtype):
    n = 2 * R.BLOCK + 3  # every block a stream of its own
    u = R.rand((n,), torch.Generator().manual_seed(4), dtype=dtype)
    expected = _expected_uniform(torch.Generator().manual_seed(4), n, dtype)
    assert u.dtype == dtype
    assert np.array_equal(u.double().numpy(), expected)


def test_blocks_are_independent_streams():
    """No block repeats another's words (a stream continued across blocks, or one seed for all,
    would show as shared runs of words)."""
    u = R.rand((3 * R.BLOCK,), torch.Generator().manual_seed(4), dtype=torch.float64).view(3, -1)
    firsts = u[:, :64]
    assert len({tuple(row.tolist()) for row in firsts}) == 3
    assert not np.isin(u[1].numpy(), u[0].numpy()).mean() > 1e-3


@pytest.mark.parametrize("dtype, tol", [(torch.float64, 1e-12), (torch.float32, 5e-6)])
def test_normal_is_box_muller_of_the_uniforms_block_by_block(dtype, tol):
    n = R.BLOCK + 5  # one whole block, then a block of 5
    z = R.randn((n,), torch.Generator().manual_seed(9), dtype=dtype).double().numpy()
    seed = _seed(torch.Generator().manual_seed(9))
    expected = []
    for b, k in enumerate((R.BLOCK, 5)):
        half = (k + 1) // 2
        block = _block_uniforms(seed, b, 2 * half, dtype)
        radius, angle = np.sqrt(-2.0 * np.log1p(-block[:half])), 2.0 * np.pi * block[half:]
        expected += [radius * np.cos(angle), (radius * np.sin(angle))[: k - half]]
    assert np.allclose(z, np.concatenate(expected), rtol=tol, atol=tol)


@pytest.mark.parametrize("draw", [R.rand, R.randn])
def test_same_numbers_whatever_the_thread_count(draw, threads):
    outs = []
    for n in (1, 2, 3):
        torch.set_num_threads(n)
        outs.append(draw(BIG, torch.Generator().manual_seed(7)))
    assert torch.equal(outs[0], outs[1]) and torch.equal(outs[0], outs[2])


def test_small_draws_and_other_dtypes_are_plain_torch_draws(device):
    g1 = torch.Generator(device=device).manual_seed(3)
    g2 = torch.Generator(device=device).manual_seed(3)
    a = R.rand((50, 30), g1, device=device)
    assert torch.equal(a, torch.rand((50, 30), generator=g2, device=device))
    assert torch.equal(R.randn((40,), g1, device=device),
                       torch.randn((40,), generator=g2, device=device))
    big = (R.RANDN_MIN_NUMEL,)
    assert torch.equal(R.randn(big, g1, device=device, dtype=torch.bfloat16),
                       torch.randn(big, generator=g2, device=device, dtype=torch.bfloat16))


def test_generator_state_resumes_exactly():
    g = torch.Generator().manual_seed(11)
    R.rand(BIG, g)
    state = g.get_state()
    a = R.randn(BIG, g, dtype=torch.float64)
    g.set_state(state)
    assert torch.equal(a, R.randn(BIG, g, dtype=torch.float64))
    # and the generator moved on: the next draw differs
    assert not torch.equal(a, R.randn(BIG, g, dtype=torch.float64))


def test_the_extreme_words_give_numbers_in_range(monkeypatch):
    class Constant:
        def __init__(self, word: int) -> None:
            self.word = word

        def raw(self, n: int) -> np.ndarray:
            return np.full(n, self.word, dtype=np.uint64)

        def unit(self, out: torch.Tensor) -> bool:
            return False  # the conversion of R

    for word, top in ((0, 0.0), (2**64 - 1, 1.0 - 2.0**-24)):
        monkeypatch.setattr(R, "Stream", lambda seed, block, word=word: Constant(word))
        u = R.rand(BIG, torch.Generator().manual_seed(0))
        assert torch.all(u == top)  # never 1.0
        z = R.randn(BIG, torch.Generator().manual_seed(0))
        # u1 = 0 gives radius 0; the largest u1 gives the largest radius, sqrt(48 ln 2)
        assert torch.isfinite(z).all() and z.abs().max() <= math.sqrt(48 * math.log(2)) + 1e-5


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_uniform_moments_and_range(dtype):
    u = R.rand(BIG, torch.Generator().manual_seed(0), dtype=dtype).flatten().double()
    assert 0.0 <= u.min() and u.max() < 1.0
    # n = 1.6e6: the standard error of the mean is 2.3e-4, of the variance 2e-4 / 12
    assert u.mean().item() == pytest.approx(0.5, abs=1.5e-3)
    assert u.var().item() == pytest.approx(1 / 12, abs=1e-3)
    # neighbouring numbers (the two halves of a word in float32) are uncorrelated
    assert abs(torch.corrcoef(torch.stack([u[0:-1:2], u[1::2]]))[0, 1].item()) < 5e-3


def test_normal_moments_tails_and_halves():
    z = R.randn(BIG, torch.Generator().manual_seed(1), dtype=torch.float64).flatten()
    assert z.mean().item() == pytest.approx(0.0, abs=4e-3)
    assert z.var().item() == pytest.approx(1.0, abs=5e-3)
    # tails of a standard normal: P(|z| > 3) = 0.0027
    assert (z.abs() > 3).double().mean().item() == pytest.approx(0.0027, rel=0.1)
    # the cosine and the sine of one Box-Muller pair are uncorrelated
    half = R.BLOCK // 2
    cos, sin = z[:half], z[half : 2 * half]
    assert abs(torch.corrcoef(torch.stack([cos, sin]))[0, 1].item()) < 1e-2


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


def test_cpu_draws_under_another_default_device():
    # the fast path must not follow torch.set_default_device / a device context
    with torch.device("meta"):
        for draw, n in ((R.rand, R.RAND_MIN_NUMEL), (R.randn, R.RANDN_MIN_NUMEL)):
            out = draw((n,), torch.Generator(device="cpu").manual_seed(0), device="cpu")
            assert out.device.type == "cpu" and torch.isfinite(out).all()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_numbas_words_are_numpys_whole_and_in_row_windows(dtype, monkeypatch):
    pytest.importorskip("numba")
    from torchiso.core import sfc64

    assert sfc64.fast() is not None
    shape = (3, 4001, 37)  # several blocks, odd rows and columns

    def draws():
        g = torch.Generator().manual_seed(9)
        out = [R.rand(shape, g, dtype=dtype), R.randn(shape, g, dtype=dtype)]
        for start, count in ((0, 1500), (1500, 2000), (3500, 501)):  # the rows of three ranks
            with R.row_window(shape[-2], start, count):
                out += [R.rand((3, count, 37), g, dtype=dtype), R.randn((3, count, 37), g, dtype=dtype)]
        return out

    fast = draws()
    monkeypatch.setitem(sfc64._state, "kernels", None)  # NumPy's random_raw
    for a, b in zip(fast, draws(), strict=True):
        assert torch.equal(a, b)


def test_a_window_makes_only_the_blocks_that_hold_its_rows(monkeypatch):
    """Every block is a stream of its own, so a process's rows of a split draw cost only the
    blocks that hold them (SFC64 cannot jump ahead within a stream)."""
    made = []
    real = R.Stream

    def recording(seed, block):
        made.append(block)
        return real(seed, block)

    monkeypatch.setattr(R, "Stream", recording)
    rows, dim = 4 * R.BLOCK // 64, 64  # four blocks, 2^13 rows of each
    whole = R.rand((1, rows, dim), torch.Generator().manual_seed(3), dtype=torch.float64)
    assert made == [0, 1, 2, 3]
    made.clear()
    with R.row_window(rows, rows // 4, rows // 4):  # the second block's rows alone
        part = R.rand((1, rows // 4, dim), torch.Generator().manual_seed(3), dtype=torch.float64)
    assert made == [1]
    assert torch.equal(part, whole[:, rows // 4 : rows // 2])
