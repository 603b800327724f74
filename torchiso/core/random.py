"""Uniform and normal draws for whole populations, from one ``torch.Generator``.

Every generation of every algorithm draws a few random numbers per coordinate (``r1, r2`` of
eqs. 18-19, ``u, v`` of eq. 24). On the CPU, a large float32 or float64 draw is made from the raw
64-bit words of NumPy's SFC64 generator: one number drawn from the caller's generator seeds the
draw, and each block of :data:`BLOCK` numbers takes its own SFC64 stream, spawned from that seed
by NumPy's ``SeedSequence``; uniforms keep the low 24 or 53 bits of a word (the resolution of
``torch.rand``), normals are Box-Muller pairs of the block's uniforms. Smaller draws, other dtypes and all
draws on other devices are one plain ``torch.rand`` / ``torch.randn``. Inside a
:func:`row_window`, a process makes only the blocks that hold its rows of a draw (docs/MODEL.md,
"The update's rows across processes").

Key choice: the result depends only on the caller's generator, the shape and the dtype, never on
the number of threads, and the caller's generator advances by the one seed drawn from it, so
``Generator.get_state()`` / ``set_state()`` resume exactly. Why (PyTorch's CPU generator is slower
than the rest of a generation), the timings and the block layout: docs/MODEL.md, "Optimizer core",
"Fast draws".
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator, Sequence

import numpy as np
import torch

from .sfc64 import Stream

__all__ = ["RAND_MIN_NUMEL", "RANDN_MIN_NUMEL", "rand", "randint", "randn", "row_window"]

#: Smallest CPU draws made from SFC64 words (uniform, normal). Measured on 2 cores: seeding and
#: converting cost about 45 us a draw, which torch.rand's 3.7 ns a number overtakes past 2^15
#: (at 2^16: 0.18 ms against 0.24); the normals' Box-Muller passes pay past 2^17.
RAND_MIN_NUMEL = 1 << 16
RANDN_MIN_NUMEL = 1 << 17
#: Numbers made at a time (even: whole 64-bit words in float32, whole Box-Muller pairs).
BLOCK = 1 << 19

_UNIT_BITS = {torch.float32: 24, torch.float64: 53}

#: Set by :func:`row_window`: (rows of the whole draw, first row kept, rows kept).
_window: tuple[int, int, int] | None = None


@contextlib.contextmanager
def row_window(rows: int, start: int, count: int) -> Iterator[None]:
    """Inside, every draw is a window of a larger one: a draw of ``shape`` (``shape[-2] == count``)
    returns rows ``start .. start + count`` along ``-2`` of the draw of ``shape`` with ``rows``
    rows, and advances the generator as that whole draw does. Row blocks split across processes
    use it (:mod:`torchiso.core.blocks`): each makes only its rows of a draw, and all of them
    draw what one process draws. A large CPU draw makes only the blocks that hold kept numbers,
    each up to its last kept number, and converts only those (every block is a stream of its
    own)."""
    global _window
    outer, _window = _window, (rows, start, count)
    try:
        yield
    finally:
        _window = outer


def _widened(shape: tuple[int, ...]) -> tuple[tuple[int, ...], int, int]:
    """The whole draw's shape of a windowed ``shape``, the first kept row and the kept rows."""
    rows, start, count = _window
    if len(shape) < 2 or shape[-2] != count:
        raise RuntimeError(f"a draw of shape {shape} inside a window of {count} rows: per-row draws "
                           f"in a split row block put the rows at dimension -2")
    return (*shape[:-2], rows, shape[-1]), start, count


def _cuts(shape: Sequence[int]) -> bool:
    """Inside a :func:`row_window`: whether it keeps fewer rows than the draw of ``shape`` has (a
    window of every row is the whole draw itself, made as it is outside a window)."""
    full, _, count = _widened(tuple(shape))
    return count < full[-2]


def _kept(shape: tuple[int, ...], start: int, count: int) -> np.ndarray:
    """``(outer, 2)``: the flat ranges of a windowed draw of the whole ``shape``, in order."""
    outer, rows, inner = math.prod(shape[:-2]), shape[-2], shape[-1]
    lo = np.arange(outer, dtype=np.int64) * (rows * inner) + start * inner
    return np.stack([lo, lo + count * inner], axis=1)


def _pieces(kept: np.ndarray, a: int, b: int) -> Iterator[tuple[int, int]]:
    """The kept ranges inside the flat range ``[a, b)``, relative to ``a``."""
    first = int(np.searchsorted(kept[:, 1], a, side="right"))
    for lo, hi in kept[first:]:
        if lo >= b:
            break
        lo, hi = max(int(lo), a), min(int(hi), b)
        if hi > lo:
            yield lo - a, hi - a


def _seeded(generator: torch.Generator | None) -> int:
    # device given: under torch.set_default_device the draw must still come from the CPU generator
    return int(torch.randint(0, 2**63 - 1, (1,), generator=generator, device="cpu").item())


def _word_count(n: int, dtype: torch.dtype) -> int:
    """The words that ``n`` float32/float64 numbers take."""
    return n if _UNIT_BITS[dtype] > 32 else -(-n // 2)


def _words(words: Stream, n: int, dtype: torch.dtype) -> np.ndarray:
    """The next raw words as ``n`` integers, one per float32/float64 number."""
    raw = words.raw(_word_count(n, dtype))
    return raw.view(np.int64) if _UNIT_BITS[dtype] > 32 else raw.view(np.int32)[:n]


def _to_unit(w: np.ndarray, out: torch.Tensor) -> torch.Tensor:
    """``out`` (1-d, contiguous) filled with the ``U[0, 1)`` numbers of the words ``w``."""
    bits = _UNIT_BITS[out.dtype]
    # an int of at most `bits` bits converts exactly (copy_ converts in one pass, where a mixed
    # int-float product makes a converted copy first), and the power of 2 scales it exactly
    return out.copy_(torch.from_numpy(w).bitwise_and_((1 << bits) - 1)).mul_(2.0**-bits)


def _fill_unit(words: Stream, out: torch.Tensor) -> None:
    """Fill the contiguous 1-d float32/float64 ``out`` with ``U[0, 1)`` from the next words."""
    if not words.unit(out):
        _to_unit(_words(words, out.numel(), out.dtype), out)


def _blocks(out: torch.Tensor) -> tuple[torch.Tensor, ...]:
    return out.view(-1).split(BLOCK)


def _start(
    shape: Sequence[int], generator: torch.Generator | None, device: torch.device | str | None,
    dtype: torch.dtype | None, minimum: int, plain: Callable[..., torch.Tensor], *, empty: bool = True,
) -> tuple[torch.Tensor | None, int | None]:
    """``(plain PyTorch draw, None)`` for small, non-CPU or other-dtype draws, else
    ``(empty output, the draw's seed)`` (``(None, seed)`` without ``empty``)."""
    shape = tuple(shape)
    dev = torch.device(device) if device is not None else (
        generator.device if generator is not None else torch.device("cpu"))
    dtype = dtype if dtype is not None else torch.get_default_dtype()
    if dev.type != "cpu" or dtype not in _UNIT_BITS or math.prod(shape) < minimum:
        return plain(shape, generator=generator, device=dev, dtype=dtype), None
    return (torch.empty(shape, dtype=dtype, device=dev) if empty else None), _seeded(generator)


def rand(
    shape: Sequence[int],
    generator: torch.Generator | None = None,
    *,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """``U[0, 1)`` numbers of ``shape``, like ``torch.rand(shape, generator=generator)``."""
    if _window is not None and _cuts(shape):
        return _windowed(tuple(shape), generator, device, dtype, RAND_MIN_NUMEL, torch.rand, _unit_pieces)
    out, seed = _start(shape, generator, device, dtype, RAND_MIN_NUMEL, torch.rand)
    if seed is not None:
        for block, part in enumerate(_blocks(out)):
            _fill_unit(Stream(seed, block), part)
    return out


def randn(
    shape: Sequence[int],
    generator: torch.Generator | None = None,
    *,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """Standard normal numbers of ``shape``, like ``torch.randn(shape, generator=generator)``."""
    if _window is not None and _cuts(shape):
        return _windowed(tuple(shape), generator, device, dtype, RANDN_MIN_NUMEL, torch.randn,
                         _normal_pieces)
    out, seed = _start(shape, generator, device, dtype, RANDN_MIN_NUMEL, torch.randn)
    if seed is None:
        return out
    blocks = _blocks(out)
    u = torch.empty(blocks[0].numel() + 1, dtype=out.dtype, device=out.device)
    for block, part in enumerate(blocks):
        k = part.numel()
        half = (k + 1) // 2
        u1, u2 = u[: 2 * half].view(2, half)
        _fill_unit(Stream(seed, block), u[: 2 * half])
        radius, angle = _polar(u1, u2)
        torch.cos(angle, out=part[:half]).mul_(radius)
        torch.sin(angle[: k - half], out=part[half:]).mul_(radius[: k - half])
    return out


def _polar(u1: torch.Tensor, u2: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Box-Muller's radius and angle of the uniforms ``u1, u2`` (overwritten with them)."""
    # 1 - u1 is exact and in (0, 1]: no log(0), and log of it is as accurate as log1p(-u1)
    # (which the CPU computes 2x slower)
    return u1.neg_().add_(1.0).log_().mul_(-2.0).sqrt_(), u2.mul_(2.0 * math.pi)


def randint(
    low: int, high: int, shape: Sequence[int], generator: torch.Generator | None = None, *,
    device: torch.device | str | None = None,
) -> torch.Tensor:
    """``torch.randint(low, high, shape, generator=generator)``, windowed by :func:`row_window`."""
    if _window is None or not _cuts(shape):
        return torch.randint(low, high, tuple(shape), generator=generator, device=device)
    full, start, count = _widened(tuple(shape))
    return torch.randint(low, high, full, generator=generator, device=device).narrow(-2, start, count)


Pieces = Callable[[int, np.ndarray, int, torch.Tensor], None]


def _windowed(shape: tuple[int, ...], generator: torch.Generator | None, device: torch.device | str | None,
              dtype: torch.dtype | None, minimum: int, plain: Callable[..., torch.Tensor],
              pieces: Pieces) -> torch.Tensor:
    """The kept rows of the draw of the whole window (see :func:`row_window`)."""
    full, start, count = _widened(shape)
    whole, seed = _start(full, generator, device, dtype, minimum, plain, empty=False)
    if seed is None:
        return whole.narrow(-2, start, count)
    dtype = dtype if dtype is not None else torch.get_default_dtype()
    out = torch.empty(shape, dtype=dtype, device="cpu" if device is None else device)
    if out.numel():
        pieces(seed, _kept(full, start, count), math.prod(full), out.view(-1))
    return out


def _unit_pieces(seed: int, kept: np.ndarray, total: int, out: torch.Tensor) -> None:
    at = 0
    for a in range(0, min(total, int(kept[-1, 1])), BLOCK):
        pieces = list(_pieces(kept, a, min(a + BLOCK, total)))
        if not pieces:  # a block of other rows: its stream is never made
            continue
        words = Stream(seed, a // BLOCK)
        size = sum(hi - lo for lo, hi in pieces)
        end = pieces[-1][1]  # the block's words past its last kept number are not needed
        if words.unit_ranges(end, pieces, out[at : at + size]):
            at += size
            continue
        w = _words(words, end, out.dtype)
        for lo, hi in pieces:
            _to_unit(w[lo:hi], out[at : at + hi - lo])
            at += hi - lo


def _normal_pieces(seed: int, kept: np.ndarray, total: int, out: torch.Tensor) -> None:
    # number i < half of a block is the cosine of pair i (uniforms i and half + i), number half + i
    # its sine: a kept range is a range of pairs for each, whose uniforms are two ranges of words
    at = 0
    for a in range(0, min(total, int(kept[-1, 1])), BLOCK):
        b = min(a + BLOCK, total)
        half = (b - a + 1) // 2
        pieces = list(_pieces(kept, a, b))
        if not pieces:
            continue
        w = _words(Stream(seed, a // BLOCK), 2 * half, out.dtype)
        for lo, hi in pieces:
            for first, last, wave in ((lo, min(hi, half), torch.cos),
                                      (max(lo, half) - half, hi - half, torch.sin)):
                k = last - first
                if k <= 0:
                    continue
                u = torch.empty(2 * k, dtype=out.dtype)
                _to_unit(w[first:last], u[:k])
                _to_unit(w[half + first : half + last], u[k:])
                radius, angle = _polar(*u.view(2, k))
                wave(angle, out=out[at : at + k]).mul_(radius)
                at += k
