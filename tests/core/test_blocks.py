"""Row blocks of an update (torchiso.core.blocks): the block size, the assembly, and the two facts
the seed contract rests on: element-wise kernels give an element the same bits wherever it sits,
and a block draws what a whole-population update of its rows draws."""

from __future__ import annotations

import pytest
import torch

from torchiso.algorithms.operators import encircle, levy
from torchiso.algorithms.sheep.iso import ISOParams, interact, moves
from torchiso.algorithms.wolves.gwo import hunt
from torchiso.core.blocks import (
    BLOCK_NUMBERS,
    CPU_BLOCK_NUMBERS,
    MIN_BLOCK_ROWS,
    block_rows,
    map_rows,
    row_blocks,
)
from torchiso.core.box import Box
from torchiso.core.contract import Context, PopulationState


def test_block_rows_follows_the_shape_and_the_device_kind_only():
    assert block_rows((6,), 20) == CPU_BLOCK_NUMBERS // 120 == 2184
    assert block_rows((6,), 20, "cpu") == block_rows((6,), 20, torch.device("cpu")) == 2184
    assert block_rows((6,), 20, "cuda") == BLOCK_NUMBERS // 120 == 69905  # no device is needed
    assert block_rows((), 30) == CPU_BLOCK_NUMBERS // 30
    assert block_rows((30, 6), 20) == 72  # the comparison study's 50 rows are one block
    assert block_rows((10**6,), 100) == MIN_BLOCK_ROWS


def test_row_blocks():
    assert row_blocks(8, 8) == [slice(None)] == row_blocks(8, 100)
    assert row_blocks(8, 3) == [slice(0, 3), slice(3, 6), slice(6, 8)]
    with pytest.raises(ValueError, match="rows must be >= 1"):
        row_blocks(8, 0)


def test_map_rows_assembles_blocks_in_order():
    x = torch.arange(2 * 7 * 3.0).view(2, 7, 3)
    seen = []

    def move(s):
        seen.append(s)
        return x[..., s, :] * 2, x[..., s, 0] + 1

    y, z = map_rows(move, 7, 3, dims=(-2, -1))
    assert torch.equal(y, x * 2) and torch.equal(z, x[..., 0] + 1)
    assert seen == [slice(0, 3), slice(3, 6), slice(6, 7)]
    one = map_rows(lambda s: x[..., s, :], 7, 7)
    assert one.data_ptr() == x.data_ptr()  # one block: no copy


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_elementwise_kernels_do_not_depend_on_the_position(dtype):
    # a block's elements sit at other offsets (and in other vector tails) than in the whole tensor
    g = torch.Generator().manual_seed(0)
    x = torch.randn(4099, generator=g, dtype=dtype) * 4
    y = torch.rand(4099, generator=g, dtype=dtype) + 0.5
    ops = {
        "exp": lambda a, b: torch.exp(a), "cos": lambda a, b: torch.cos(a),
        "sin": lambda a, b: torch.sin(a), "log": lambda a, b: torch.log(b),
        "sqrt": lambda a, b: torch.sqrt(b), "abs_mul": lambda a, b: (a - b).abs_().mul_(b),
        "addcmul": lambda a, b: a.clone().addcmul_(a, b, value=0.01),
        "clamp": lambda a, b: a.clamp(-1.0, 1.0), "where": lambda a, b: torch.where(a > 0, a, b),
    }
    for name, op in ops.items():
        whole = op(x, y)
        for start, stop in [(1, 40), (3, 4099), (17, 2050), (4090, 4099)]:
            assert torch.equal(op(x[start:stop], y[start:stop]), whole[start:stop]), (name, start)


def context(rows: int, generator: torch.Generator, box: Box, best: torch.Tensor) -> Context:
    return Context(box, generator, 3, 30, 0, best, None, rows)


def test_a_block_draws_what_an_update_of_its_rows_draws():
    g = torch.Generator().manual_seed(1)
    box = Box(-5.0, 5.0, dim=4, batch_shape=(2,))
    x = box.uniform(10, g)
    leaders = box.uniform(3, g)
    blocked = hunt(x, leaders, 1.2, context(4, torch.Generator().manual_seed(7), box, None))
    g2 = torch.Generator().manual_seed(7)
    whole = context(10**9, g2, box, None)
    parts = [hunt(x[..., s, :], leaders, 1.2, whole) for s in (slice(0, 4), slice(4, 8), slice(8, 10))]
    assert torch.equal(blocked, torch.cat(parts, dim=-2))
    # and one block is the unblocked update
    one = hunt(x, leaders, 1.2, context(10, torch.Generator().manual_seed(7), box, None))
    moves_ = encircle(leaders.unsqueeze(-2), x.unsqueeze(-3), 1.2, torch.Generator().manual_seed(7))
    assert torch.equal(one, box.clip_(moves_.mean(dim=-3)))


def test_iso_interaction_in_blocks_is_the_whole_interaction():
    # the interaction draws only per-individual numbers, whole: its blocks change nothing
    g = torch.Generator().manual_seed(2)
    box = Box(-5.0, 5.0, dim=3, batch_shape=(2, 2))
    x, f = box.uniform(11, g), torch.rand(2, 2, 11, generator=g)
    params = ISOParams()
    whole = interact(x, f, params, torch.Generator().manual_seed(3))
    for rows in (1, 4, 11):
        assert torch.equal(interact(x, f, params, torch.Generator().manual_seed(3), rows=rows), whole)


def test_iso_moves_draw_block_by_block():
    # lead blocks, then the interaction's whole draws, then the flight's blocks: replayed by hand
    g = torch.Generator().manual_seed(4)
    box = Box(-5.0, 5.0, dim=3, batch_shape=(2,))
    x, f = box.uniform(9, g), torch.rand(2, 9, generator=g)
    best = x[:, 0]
    params = ISOParams()
    state = PopulationState(x=x, f=f)
    got = moves(state, params, context(4, torch.Generator().manual_seed(5), box, best),
                lead=encircle, levy_length=lambda y, leader: y)
    r = torch.Generator().manual_seed(5)
    blocks = (slice(0, 4), slice(4, 8), slice(8, 9))
    lead = torch.cat([box.clip_(encircle(best.unsqueeze(-2), x[..., s, :], 2.0 * (1 - 2 / 30), r))
                      for s in blocks], dim=-2)
    y = box.clip_(interact(lead, f, params, r))
    for s in blocks:
        ys = y[..., s, :]
        box.clip_(ys.addcmul_(ys, levy(tuple(ys.shape), r, beta=1.5, dtype=ys.dtype), value=0.01))
    assert torch.equal(got, y)
