"""Shared update steps: Lévy sampler, partners, proposal resolution, leader rules."""

import math

import pytest
import torch

from torchiso.algorithms.operators import (
    levy,
    mantegna_sigma,
    random_partners,
    ranked_leaders,
    reference_leaders,
    resolve_last_writer,
    spiral_around,
)
from torchiso.core.rows import gather_rows


def test_mantegna_sigma_value():
    # sigma_u for beta = 1.5 (Yang & Deb's Cuckoo Search): 0.6966
    assert mantegna_sigma(1.5) == pytest.approx(0.69657, abs=1e-5)
    # beta = 1 gives sigma_u = 1 (Cauchy-like ratio of normals)
    assert mantegna_sigma(1.0) == pytest.approx(1.0, abs=1e-12)


def test_levy_scale_and_heavy_tail(device):
    g = torch.Generator(device=device).manual_seed(0)
    s = levy((400_000,), g, beta=1.5, device=device, dtype=torch.float64).cpu()
    # median |s| of u/|v|^(2/3) with sigma_u 0.6966, estimated by a large float64 reference
    ref_g = torch.Generator().manual_seed(1)
    u = 0.69657 * torch.randn(400_000, generator=ref_g, dtype=torch.float64)
    v = torch.randn(400_000, generator=ref_g, dtype=torch.float64)
    ref = (u / v.abs() ** (2 / 3)).abs()
    assert s.abs().median().item() == pytest.approx(ref.median().item(), rel=0.02)
    assert abs(s.median().item()) < 0.02  # symmetric
    # heavy tail: P(|s| > x) ~ C x^-1.5, so quadrupling x divides the tail by ~8, not by e^...
    p10 = (s.abs() > 10).double().mean().item()
    p40 = (s.abs() > 40).double().mean().item()
    assert p10 > 0.01  # a Gaussian of the same median would give ~1e-40
    assert p10 / p40 == pytest.approx(4 ** 1.5, rel=0.25)


@pytest.mark.parametrize("beta", [0.5, 1.0, 1.5])
def test_levy_is_finite_where_a_normal_is_exactly_zero(monkeypatch, beta):
    # u = v = 0 (a Box-Muller pair of radius 0), v = 0 alone, and an ordinary pair
    uv = torch.tensor([[0.0, 0.7, 0.3], [0.0, 0.0, -1.2]])
    monkeypatch.setattr("torchiso.algorithms.operators.random.randn", lambda *a, **k: uv.clone())
    s = levy((3,), torch.Generator(), beta=beta)
    assert torch.isfinite(s).all()
    assert s[0] == 0.0
    assert s[1] > 1e30  # an extreme step of the heavy tail, which the box clamp then repairs
    expected = mantegna_sigma(beta) * 0.3 / 1.2 ** (1 / beta)
    assert s[2].item() == pytest.approx(expected, rel=1e-5)


def test_random_partners_never_self_and_uniform(device):
    g = torch.Generator(device=device).manual_seed(0)
    j = random_partners((20_000,), 5, g, torch.device(device))
    i = torch.arange(5, device=device)
    assert (j != i).all()
    counts = torch.stack([(j[:, 0] == k).sum() for k in range(5)]).cpu()
    assert counts[0] == 0
    assert torch.allclose(counts[1:].double() / 20_000, torch.full((4,), 0.25, dtype=torch.float64),
                          atol=0.02)


def test_resolve_last_writer(device):
    current = torch.arange(4, dtype=torch.float32, device=device).reshape(4, 1)
    targets = torch.tensor([2, 0, 2, 3], device=device)
    proposals = torch.tensor([[10.0], [11.0], [12.0], [13.0]], device=device)
    out = resolve_last_writer(current, targets, proposals)
    assert out.squeeze(-1).tolist() == [11.0, 1.0, 12.0, 13.0]


def test_resolve_last_writer_batched_and_broadcast(device):
    g = torch.Generator().manual_seed(5)
    proposals = torch.rand(3, 2, 6, 4, generator=g).to(device)  # (*batch, M, D)
    targets = torch.randint(0, 5, (3, 2, 6), generator=g).to(device)
    current = torch.rand(1, 2, 5, 4, generator=g).to(device)  # broadcast over the first axis
    out = resolve_last_writer(current, targets, proposals)
    assert out.shape == (3, 2, 5, 4)
    for a in range(3):
        for b in range(2):
            for row in range(5):
                named = (targets[a, b] == row).nonzero().flatten()
                expect = proposals[a, b, named[-1]] if len(named) else current[0, b, row]
                assert torch.equal(out[a, b, row], expect)


@pytest.mark.parametrize("shape", [(7, 3), (4, 7, 3), (2, 3, 7, 3), (2, 0, 3), (3, 1, 2)])
def test_gather_rows_equals_torch_gather(device, shape):
    g = torch.Generator().manual_seed(1)
    x = torch.rand(shape, generator=g).to(device)
    n = shape[-2]
    idx = torch.randint(0, max(n, 1), (*shape[:-2], 5), generator=g).to(device)
    if n == 0:
        idx = idx[..., :0]
    expected = torch.gather(x, -2, idx.unsqueeze(-1).expand(*idx.shape, shape[-1]))
    assert torch.equal(gather_rows(x, idx), expected)
    # a non-contiguous population gives the same rows
    xt = x.transpose(-1, -2).contiguous().transpose(-1, -2)
    assert torch.equal(gather_rows(xt, idx), expected)


@pytest.mark.parametrize("dtype", [torch.float16, torch.bfloat16])
def test_levy_is_finite_in_half_precision(monkeypatch, dtype):
    uv = torch.tensor([[0.0, 0.7], [0.0, 0.0]], dtype=dtype)
    monkeypatch.setattr("torchiso.algorithms.operators.random.randn", lambda *a, **k: uv.clone())
    assert torch.isfinite(levy((2,), torch.Generator(), beta=1.5, dtype=dtype)).all()


def test_spiral_at_l_zero_lands_on_far_side_distance():
    c = torch.tensor([[1.0, 1.0]])
    x = torch.tensor([[0.0, 3.0]])
    out = spiral_around(c, x, torch.zeros(1, 1), b=1.0)
    assert out.tolist() == [[2.0, 3.0]]  # |c - x| * e^0 * cos 0 + c


def _reference_loop(f, scores):
    """The reference MATLAB update, literally."""
    a, b, d = scores
    ia = ib = idl = None
    for k, fk in enumerate(f):
        if fk < a:
            a, ia = fk, k
        if a < fk < b:
            b, ib = fk, k
        if fk > a and fk > b and fk < d:
            d, idl = fk, k
    return (a, b, d), (ia, ib, idl)


@pytest.mark.parametrize("seed", range(20))
def test_reference_leaders_match_loop(seed):
    g = torch.Generator().manual_seed(seed)
    n = 7
    f = torch.randint(0, 6, (n,), generator=g).double()  # ties on purpose
    x = torch.arange(n, dtype=torch.float64).unsqueeze(-1)
    old = sorted(torch.randint(0, 8, (3,), generator=g).double().tolist())
    if seed % 3 == 0:
        old = [math.inf] * 3
    leaders = torch.tensor([[-1.0], [-2.0], [-3.0]], dtype=torch.float64)
    got_x, got_f = reference_leaders(x, f, leaders, torch.tensor(old, dtype=torch.float64))
    (ea, eb, ed), idx = _reference_loop(f.tolist(), old)
    assert got_f.tolist() == [ea, eb, ed]
    for r, k in enumerate(idx):
        expect = leaders[r, 0].item() if k is None else float(k)
        assert got_x[r, 0].item() == expect


def test_reference_does_not_demote_but_ranked_does():
    x = torch.tensor([[5.0]], dtype=torch.float64)
    f = torch.tensor([0.5], dtype=torch.float64)
    leaders = torch.tensor([[1.0], [2.0], [3.0]], dtype=torch.float64)
    scores = torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64)
    _, ref = reference_leaders(x, f, leaders, scores)
    rx, rk = ranked_leaders(x, f, leaders, scores)
    assert ref.tolist() == [0.5, 2.0, 3.0]  # old alpha lost
    assert rk.tolist() == [0.5, 1.0, 2.0] and rx[:, 0].tolist() == [5.0, 1.0, 2.0]
