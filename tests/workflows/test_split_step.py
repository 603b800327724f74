"""Updates split across processes (torchiso.core.blocks.map_rows with split=True, exchanged by
torchiso.workflows.distributed): two gloo ranks on this machine make, generation after
generation, the candidates of one process bit for bit, in float32 and float64, at odd row counts
and block sizes, with the CPU's vector code and with its scalar default code; and the windowed
draws are the whole draws' rows."""

import os

import pytest
import torch
from test_distributed import free_port, rank_env, wait

from torchiso.core import blocks, random

WORKER = os.path.join(os.path.dirname(__file__), "split_worker.py")
SPLIT = ("gwo", "iso", "pso", "de", "so", "cgwo", "iso-ti")  # the algorithms whose moves are split


@pytest.mark.parametrize("capability", [None, "default"])
def test_two_ranks_split_the_update_and_equal_one_process(tmp_path, capability):
    import subprocess
    import sys

    port = free_port()
    procs = []
    for r in range(2):
        env = rank_env(r, 2, port)
        if capability is not None:
            env["ATEN_CPU_CAPABILITY"] = capability
        procs.append(subprocess.Popen([sys.executable, WORKER, str(tmp_path)], env=env))
    wait(procs, 600)
    assert [p.returncode for p in procs] == [0, 0]
    for rank in range(2):
        results = torch.load(tmp_path / f"split.{rank}.pt")
        assert len(results) == 8 * 2 * 2 + 3 * 2
        for case, r in results.items():
            assert r["same"], f"rank {rank}: {case} differs from one process"
            alg = case.split()[0]
            if alg in SPLIT:
                assert r["exchanges"] >= 4, f"{case}: the update was not split ({r['exchanges']})"
            else:
                assert r["exchanges"] == 0, f"{case}: split although its update is not row-separable"


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("draw", [random.rand, random.randn])
@pytest.mark.parametrize("shape", [(2, 3, 1001, 7), (3, 40001, 5), (2, 2, 30001, 3), (5, 9), (2, 1200001, 1)])
def test_a_windowed_draw_is_the_whole_draws_rows(shape, draw, dtype):
    rows = shape[-2]
    for start, count in ((0, rows), (0, rows // 3), (rows // 3, rows - rows // 3 - 1), (rows - 1, 1),
                         (rows // 2, 0), (0, min(10, rows))):
        g1, g2 = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
        whole = draw(shape, g1, dtype=dtype)
        with random.row_window(rows, start, count):
            part = draw((*shape[:-2], count, shape[-1]), g2, dtype=dtype)
        assert torch.equal(part, whole.narrow(-2, start, count)), (start, count)
        # the generator moved on as the whole draw moves it
        assert torch.equal(torch.rand(3, generator=g1), torch.rand(3, generator=g2))


def test_a_windowed_draw_wants_the_rows_at_minus_two():
    with random.row_window(10, 0, 4), pytest.raises(RuntimeError, match="dimension -2"):
        random.rand((4,), torch.Generator())
    with random.row_window(4, 0, 4), pytest.raises(RuntimeError, match="dimension -2"):
        random.rand((4,), torch.Generator())


@pytest.mark.parametrize("draw", [random.rand, random.randn])
def test_a_window_of_every_row_is_drawn_as_the_whole_draw(draw, monkeypatch):
    """A process's whole block of a split update draws it as one process does, without cutting
    it into kept pieces."""
    shape = (3, 40001, 5)
    want = draw(shape, torch.Generator().manual_seed(3))

    def cut(*args, **kwargs):
        raise AssertionError("a window of every row was cut into pieces")

    monkeypatch.setattr(random, "_windowed", cut)
    with random.row_window(shape[-2], 0, shape[-2]):
        got = draw(shape, torch.Generator().manual_seed(3))
    assert torch.equal(got, want)


@pytest.mark.parametrize("n,rows,parts", [(100_000, 69_905, 2), (3001, 3001, 2), (1999, 700, 3),
                                          (1000, 64, 4), (513, 1 << 20, 2)])
def test_split_bounds_cover_the_rows_evenly_on_aligned_rows(n, rows, parts):
    bounds = blocks.split_bounds(n, rows, parts)
    assert bounds[0] == 0 and bounds[-1] == n and bounds == sorted(bounds)
    for b in bounds[1:-1]:
        start = (b // rows) * rows
        assert (b - start) % blocks.SPLIT_ALIGN == 0 or b == min(start + rows, n)
        assert abs(b - bounds.index(b) * n / parts) <= blocks.SPLIT_ALIGN / 2 + 1


ELEMENTWISE = {  # the element-wise kernels of the split moves and of the windowed draws
    "exp": torch.exp, "cos": torch.cos, "sin": torch.sin, "log": lambda t: t.abs().add_(1e-3).log_(),
    "sqrt": lambda t: t.abs().sqrt_(),
    "spiral": lambda t: torch.exp(0.7 * t).mul_(torch.cos(2 * 3.14159 * t)),
    "addcmul": lambda t: t.clone().addcmul_(t, t * 0.37, value=0.01),
    "sub_alpha": lambda t: t.clone().sub_(t * 0.3, alpha=0.5).abs_(),
    "affine": lambda t: t.clone().mul_(-4.0 * 0.3).add_(2.0 * 0.3), "clamp": lambda t: t.clamp(-3.0, 2.5),
    "mean_of_3": lambda t: torch.stack([t, t * 1.1, t * 0.9]).mean(0),
}


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("name", sorted(ELEMENTWISE))
def test_the_moves_kernels_give_an_element_the_same_bits_at_any_offset(name, dtype):
    # a rank's tensors are pieces of the whole ones at other offsets and lengths: its vector
    # loops' remainders fall on other elements (pow, which the moves avoid, fails this)
    op = ELEMENTWISE[name]
    x = torch.rand(4099, generator=torch.Generator().manual_seed(1), dtype=dtype) * 20 - 10
    whole = op(x)
    for off in range(0, 67, 3):
        for k in (1, 5, 17, 31, 33, 100, 1001):
            assert torch.equal(op(x[off : off + k].clone()), whole[off : off + k]), (off, k)
