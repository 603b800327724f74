"""Uniform and normal draws for whole populations, from one ``torch.Generator``.

Every generation of every algorithm draws a few random numbers per coordinate (``r1, r2`` of
eqs. 18-19, ``u, v`` of eq. 24); at ``10^4 x 30`` that is over a million numbers, and PyTorch's
CPU generator (one Mersenne twister behind a lock) produces them on one core, more slowly than
the rest of the generation runs on all of them.

On the CPU, a large draw is therefore split into :data:`STREAMS` equal parts of the flattened
tensor, each filled by its own Mersenne twister seeded from the caller's generator, and the parts
are filled by up to ``torch.get_num_threads()`` threads (PyTorch releases the GIL while it fills).
The result depends only on the caller's generator, the shape and the dtype: never on the number
of threads or cores, so the same seed gives the same numbers on every CPU. The caller's
generator advances by the :data:`STREAMS` seeds drawn from it, which is all the state there is:
``Generator.get_state()`` / ``set_state()`` still resume exactly.

Draws below :data:`PARALLEL_MIN_NUMEL` numbers, and all draws on other devices (CUDA's Philox
generator is parallel already), are one plain ``torch.rand`` / ``torch.randn``.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor

import torch

__all__ = ["STREAMS", "PARALLEL_MIN_NUMEL", "rand", "randn"]

#: Parts a large CPU draw is split into. Fixed, so that results do not depend on the machine.
STREAMS = 8
#: Smallest draw that is split. Measured on ISO generations on 2 cores: splitting made
#: 10^4 x 30 (6e5 numbers a draw) slower, 8.6 ms against 7.6 (between two operations PyTorch's
#: OpenMP worker keeps spinning on the other core, and a filling thread competes with it), and
#: 3 x 10^4 x 30 (1.8e6) and larger faster (10^5 x 30: 59 ms against 75). Draws of the paper's
#: protocols (30 runs of 50, or 50 of 30) stay far below it.
PARALLEL_MIN_NUMEL = 1 << 21

_local = threading.local()
_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def _after_fork_in_child() -> None:
    # a forked child inherits the pool object but not its threads: a part handed to it would
    # never be filled
    global _pool, _pool_lock
    _pool, _pool_lock = None, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def _stream_generator() -> torch.Generator:
    """This thread's own generator for the parts (reseeded for every part)."""
    g = getattr(_local, "generator", None)
    if g is None:
        g = _local.generator = torch.Generator()
    return g


def _executor() -> ThreadPoolExecutor:
    # threads start only as the submitted parts need them, so one pool serves every thread count
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(STREAMS - 1, "torchiso-random")
        return _pool


def _fill(parts: Sequence[torch.Tensor], seeds: Sequence[int], normal: bool) -> None:
    g = _stream_generator()
    for part, seed in zip(parts, seeds, strict=True):
        g.manual_seed(seed)
        if normal:
            part.normal_(generator=g)
        else:
            part.uniform_(generator=g)


def _draw(
    shape: Sequence[int], generator: torch.Generator | None, device: torch.device | str | None,
    dtype: torch.dtype | None, normal: bool,
) -> torch.Tensor:
    shape = tuple(shape)
    dev = torch.device(device) if device is not None else (
        generator.device if generator is not None else torch.device("cpu"))
    numel = 1
    for s in shape:
        numel *= s
    if dev.type != "cpu" or numel < PARALLEL_MIN_NUMEL:
        fn = torch.randn if normal else torch.rand
        return fn(shape, generator=generator, device=dev, dtype=dtype)
    out = torch.empty(shape, device=dev, dtype=dtype)
    # 32-bit seeds: the Mersenne twister is seeded from the low 32 bits in any case
    seeds = torch.randint(0, 1 << 32, (STREAMS,), generator=generator, dtype=torch.int64).tolist()
    parts = out.view(-1).tensor_split(STREAMS)
    workers = max(1, min(STREAMS, torch.get_num_threads()))
    if workers == 1:
        _fill(parts, seeds, normal)
        return out
    # contiguous groups of parts, one per worker; the caller fills the first group itself
    bounds = [STREAMS * w // workers for w in range(workers + 1)]
    pool = _executor()
    futures: list[Future] = [
        pool.submit(_fill, parts[lo:hi], seeds[lo:hi], normal)
        for lo, hi in zip(bounds[1:-1], bounds[2:], strict=True)
    ]
    try:
        _fill(parts[: bounds[1]], seeds[: bounds[1]], normal)
    finally:
        for f in futures:
            f.result()
    return out


def rand(
    shape: Sequence[int],
    generator: torch.Generator | None = None,
    *,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """``U[0, 1)`` numbers of ``shape``, like ``torch.rand(shape, generator=generator)``."""
    return _draw(shape, generator, device, dtype, normal=False)


def randn(
    shape: Sequence[int],
    generator: torch.Generator | None = None,
    *,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """Standard normal numbers of ``shape``, like ``torch.randn(shape, generator=generator)``."""
    return _draw(shape, generator, device, dtype, normal=True)
