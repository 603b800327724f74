"""Row blocks: a generation's update in pieces of bounded size, under a seed contract of its own.

An update's temporaries, not the population, set a run's peak memory at large populations. So
every algorithm runs the per-coordinate part of its update over consecutive blocks of rows along
``N``, at most :func:`block_rows` rows at a time, into one output of the population's size; what
needs the whole population (leaders, partners, the spread of the flock) is computed once, whole.
Per-coordinate draws are made block by block, each block drawing what a whole-population update
of its rows draws; draws of one number per individual or fewer are drawn whole.

Key choice: the block size follows from the shape alone, ``R = max(MIN_BLOCK_ROWS, BLOCK_NUMBERS
// (prod(batch) * D))`` rows (:data:`MIN_BLOCK_ROWS`, :data:`BLOCK_NUMBERS`), never from a memory
budget, a device count or a number of threads, so the same seed gives the same run under any
``max_memory``. The seed contract, the sizes of the committed studies and why a block's moves are
the whole tensor's: docs/MODEL.md, "Optimizer core", "Row blocks".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import torch

__all__ = ["BLOCK_NUMBERS", "MIN_BLOCK_ROWS", "block_rows", "map_rows", "row_blocks"]

#: Numbers per block of the population: 2^23 (32 MiB of float32).
BLOCK_NUMBERS = 1 << 23
#: Fewest rows per block, so that a huge batch cannot turn the update into a loop over rows.
MIN_BLOCK_ROWS = 64


def block_rows(batch_shape: Sequence[int], dim: int) -> int:
    """Rows per block for populations ``(*batch_shape, N, dim)`` of any ``N``."""
    return max(MIN_BLOCK_ROWS, BLOCK_NUMBERS // max(1, math.prod(batch_shape) * dim))


def row_blocks(n: int, rows: int) -> list[slice]:
    """Consecutive slices of ``range(n)`` of at most ``rows`` rows; ``[slice(None)]`` for one block
    (whose views are the whole tensors: no copy)."""
    if rows < 1:
        raise ValueError(f"rows must be >= 1, got {rows}")
    if n <= rows:
        return [slice(None)]
    return [slice(a, min(a + rows, n)) for a in range(0, n, rows)]


Outputs = torch.Tensor | tuple[torch.Tensor, ...]


def map_rows(move: Callable[[slice], Outputs], n: int, rows: int, *, dims: Sequence[int] = (-2,)) -> Outputs:
    """``move(s)`` for the consecutive row blocks ``s`` of ``range(n)``, in order, assembled.

    ``move`` returns a tensor, or a tuple of tensors, whose row dimension is ``dims[k]`` (``-2``
    for ``(*batch, rows, D)``, ``-1`` for ``(*batch, rows)``); the blocks are copied into outputs
    of ``n`` rows, allocated after the first block. One block is returned as ``move`` made it.
    """
    blocks = row_blocks(n, rows)
    first = move(blocks[0])
    if len(blocks) == 1:
        return first
    single = isinstance(first, torch.Tensor)
    parts = (first,) if single else tuple(first)
    if len(dims) != len(parts):
        dims = tuple(dims) * len(parts) if len(dims) == 1 else tuple(dims)
    outs = []
    for part, dim in zip(parts, dims, strict=True):
        shape = list(part.shape)
        shape[dim] = n
        out = part.new_empty(shape)
        out.narrow(dim, 0, part.shape[dim]).copy_(part)
        outs.append(out)
    del first, parts
    for s in blocks[1:]:
        got = move(s)
        for out, part, dim in zip(outs, (got,) if single else got, dims, strict=True):
            out.narrow(dim, s.start, s.stop - s.start).copy_(part)
        del got
    return outs[0] if single else tuple(outs)
