"""Row blocks: a generation's update in pieces of bounded size, under a seed contract of its own.

An update's temporaries, not the population, set a run's peak memory at large populations. So
every algorithm runs the per-coordinate part of its update over consecutive blocks of rows along
``N``, at most :func:`block_rows` rows at a time, into one output of the population's size; what
needs the whole population (leaders, partners, the spread of the flock) is computed once, whole.
Per-coordinate draws are made block by block, each block drawing what a whole-population update
of its rows draws; draws of one number per individual or fewer are drawn whole.

Key choice: the block size follows from the shape and the device kind alone, ``R =
max(MIN_BLOCK_ROWS, numbers // (prod(batch) * D))`` rows (:data:`MIN_BLOCK_ROWS`;
:data:`CPU_BLOCK_NUMBERS` on the CPU, where a block's passes then run in the cache,
:data:`BLOCK_NUMBERS` elsewhere), never from a memory budget, a device count or a number of
threads, so the same seed gives the same run under any ``max_memory``. Across processes
(:func:`set_row_exchange`), a row-separable update (``split=True``) is split inside the same
blocks, each process drawing its rows of each block's draws
(:func:`torchiso.core.random.row_window`). The seed contract and why a block's moves are the whole
tensor's: docs/MODEL.md, "Optimizer core", "Row blocks", and "One run across processes".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from typing import Protocol

import torch

from . import random

__all__ = ["BLOCK_NUMBERS", "CPU_BLOCK_NUMBERS", "MIN_BLOCK_ROWS", "MIN_SPLIT_ROWS", "SPLIT_ALIGN",
           "RowExchange", "block_rows", "map_rows", "row_blocks", "row_exchange", "set_row_exchange",
           "split_bounds", "update_rows"]

#: Numbers per block of the population on a GPU (or another device): 2^23 (32 MiB of float32),
#: where each block is a round of kernel launches.
BLOCK_NUMBERS = 1 << 23
#: Numbers per block on the CPU: 2^18 (1 MiB of float32), so that a block's temporaries stay in
#: the cache between the update's passes: GWO's update at 10^5 per UAV of case 3 ran 1.4x faster
#: than in blocks of 2^23, and a split update's processes each draw whole blocks
#: (docs/MODEL.md, "Row blocks").
CPU_BLOCK_NUMBERS = 1 << 18
#: Fewest rows per block, so that a huge batch cannot turn the update into a loop over rows.
MIN_BLOCK_ROWS = 64


def block_rows(batch_shape: Sequence[int], dim: int, device: torch.device | str | None = None) -> int:
    """Rows per block for populations ``(*batch_shape, N, dim)`` of any ``N``."""
    numbers = CPU_BLOCK_NUMBERS if device is None or torch.device(device).type == "cpu" else BLOCK_NUMBERS
    return max(MIN_BLOCK_ROWS, numbers // max(1, math.prod(batch_shape) * dim))


def row_blocks(n: int, rows: int) -> list[slice]:
    """Consecutive slices of ``range(n)`` of at most ``rows`` rows; ``[slice(None)]`` for one block
    (whose views are the whole tensors: no copy)."""
    if rows < 1:
        raise ValueError(f"rows must be >= 1, got {rows}")
    if n <= rows:
        return [slice(None)]
    return [slice(a, min(a + rows, n)) for a in range(0, n, rows)]


Outputs = torch.Tensor | tuple[torch.Tensor, ...]

#: Fewest rows per process for a split update: below, the exchange (a barrier, and a copy of every
#: row) costs about what the split saves.
MIN_SPLIT_ROWS = 4096
#: A process's share of a block starts a multiple of this many rows after the block's start, so
#: that its element-wise passes meet the vector loops' boundaries where a whole block's do.
SPLIT_ALIGN = 64


class RowExchange(Protocol):
    """How the processes of one run share the rows each computed (see :func:`set_row_exchange`)."""

    parts: int
    rank: int

    def share(self, outs: Sequence[torch.Tensor], dims: Sequence[int], bounds: Sequence[int]) -> None:
        """Every process holds, in each of ``outs``, its rows ``bounds[rank] .. bounds[rank + 1]``
        along ``dims[k]``; afterwards every process holds all rows."""


_exchange: RowExchange | None = None


def set_row_exchange(exchange: RowExchange | None) -> None:
    """Split the updates of :func:`map_rows` / :func:`update_rows` called with ``split=True``
    across the processes of ``exchange`` (``None``: every process computes every row)."""
    global _exchange
    _exchange = exchange


def row_exchange() -> RowExchange | None:
    """The exchange of :func:`set_row_exchange`, or ``None``."""
    return _exchange


def split_bounds(n: int, rows: int, parts: int) -> list[int]:
    """``parts + 1`` row bounds of the processes' shares of ``range(n)``: as even as
    :data:`SPLIT_ALIGN` allows, each inner bound a multiple of it after the start of its block."""
    bounds = [0]
    for r in range(1, parts):
        at = r * n // parts
        start = (at // rows) * rows
        stop = min(start + rows, n)
        at = min(start + round((at - start) / SPLIT_ALIGN) * SPLIT_ALIGN, stop)
        bounds.append(max(at, bounds[-1]))
    return [*bounds, n]


def _split(n: int) -> RowExchange | None:
    ex = _exchange
    return ex if ex is not None and ex.parts > 1 and n >= ex.parts * MIN_SPLIT_ROWS else None


def _local_moves(move: Callable[[slice], Outputs], n: int, rows: int, lo: int,
                 hi: int) -> Iterator[tuple[Outputs, int, int]]:
    """``move`` on this process's rows ``lo .. hi`` of each block, inside a :func:`random.row_window`
    of the block, so that it draws what the whole block draws; a block without rows here is moved
    over no rows, for its draws. Yields each block's result and its rows ``a .. b``, one block at
    a time, so that its outputs can be placed while they are in the cache."""
    for s in row_blocks(n, rows):
        b0, b1 = (0, n) if s.start is None else (s.start, s.stop)
        a = min(max(b0, lo), b1)
        b = max(min(b1, hi), a)
        with random.row_window(b1 - b0, a - b0, b - a):
            got = move(slice(a, b))
        yield got, a, b


def _rows_like(part: torch.Tensor, dim: int, n: int) -> torch.Tensor:
    """An empty tensor shaped as ``part`` with ``n`` rows along ``dim``."""
    shape = list(part.shape)
    shape[dim] = n
    return part.new_empty(shape)


def map_rows(move: Callable[[slice], Outputs], n: int, rows: int, *, dims: Sequence[int] = (-2,),
             split: bool = False) -> Outputs:
    """``move(s)`` for the consecutive row blocks ``s`` of ``range(n)``, in order, assembled.

    ``move`` returns a tensor, or a tuple of tensors, whose row dimension is ``dims[k]`` (``-2``
    for ``(*batch, rows, D)``, ``-1`` for ``(*batch, rows)``); the blocks are copied into outputs
    of ``n`` rows, allocated after the first block. One block is returned as ``move`` made it.

    ``split``: ``move`` is row-separable (a row's result depends on the shared inputs and on its
    own draws alone, and its per-row draws put the rows at dimension -2). With a
    :func:`set_row_exchange`, each process then moves its share of the rows
    (:func:`split_bounds`) and the shares are exchanged: the outputs every process gets are those
    of one process, bit for bit.
    """
    ex = _split(n) if split else None
    if ex is not None:
        return _map_rows_split(move, n, rows, dims, ex)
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


def _dims(dims: Sequence[int], k: int) -> tuple[int, ...]:
    return tuple(dims) * k if len(dims) == 1 else tuple(dims)


def _map_rows_split(move: Callable[[slice], Outputs], n: int, rows: int, dims: Sequence[int],
                    ex: RowExchange) -> Outputs:
    bounds = split_bounds(n, rows, ex.parts)
    outs: list[torch.Tensor] = []
    single, empty = True, None
    for got, a, b in _local_moves(move, n, rows, bounds[ex.rank], bounds[ex.rank + 1]):
        single = isinstance(got, torch.Tensor)
        parts = (got,) if single else tuple(got)
        if b == a:  # a block's draws only; its shapes serve a process without rows
            empty = parts
            continue
        if not outs:
            dims = _dims(dims, len(parts))
            outs = [_rows_like(p, d, n) for p, d in zip(parts, dims, strict=True)]
        for out, p, dim in zip(outs, parts, dims, strict=True):
            out.narrow(dim, a, b - a).copy_(p)  # while the block is in the cache
        del got, parts
    if not outs and empty is not None:  # no rows here: the others' come through the exchange
        dims = _dims(dims, len(empty))
        outs = [_rows_like(p, d, n) for p, d in zip(empty, dims, strict=True)]
    ex.share(outs, dims, bounds)
    return outs[0] if single else tuple(outs)


def update_rows(move: Callable[[slice], object], x: torch.Tensor, rows: int, *, split: bool = False) -> None:
    """``move(s)`` for the consecutive row blocks ``s`` of ``x (*batch, N, D)``, in order, each
    updating ``x[..., s, :]`` in place. ``split`` as in :func:`map_rows`: each process moves its
    share, and the shares are exchanged into ``x``."""
    n = x.shape[-2]
    ex = _split(n) if split else None
    if ex is None:
        for s in row_blocks(n, rows):
            move(s)
        return
    bounds = split_bounds(n, rows, ex.parts)
    for _ in _local_moves(move, n, rows, bounds[ex.rank], bounds[ex.rank + 1]):
        pass
    ex.share([x], (-2,), bounds)
