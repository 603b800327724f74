"""Uniform and normal draws for whole populations, from one ``torch.Generator``.

Every generation of every algorithm draws a few random numbers per coordinate (``r1, r2`` of
eqs. 18-19, ``u, v`` of eq. 24). On the CPU, a large float32 or float64 draw is made from the raw
64-bit words of NumPy's SFC64 generator, seeded by one number drawn from the caller's generator:
uniforms keep the low 24 or 53 bits of a word (the resolution of ``torch.rand``), normals are
Box-Muller pairs, made in blocks of :data:`BLOCK` numbers. Smaller draws, other dtypes and all
draws on other devices are one plain ``torch.rand`` / ``torch.randn``.

Key choice: the result depends only on the caller's generator, the shape and the dtype, never on
the number of threads, and the caller's generator advances by the one seed drawn from it, so
``Generator.get_state()`` / ``set_state()`` resume exactly. Why (PyTorch's CPU generator is slower
than the rest of a generation), the timings and the block layout: docs/MODEL.md, "Optimizer core",
"Fast draws".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import torch

__all__ = ["RAND_MIN_NUMEL", "RANDN_MIN_NUMEL", "rand", "randn"]

#: Smallest CPU draws made from SFC64 words (uniform, normal). Measured on 2 cores: seeding and
#: converting cost about 45 us a draw, which torch.rand's 3.7 ns a number overtakes past 2^15
#: (at 2^16: 0.18 ms against 0.24); the normals' Box-Muller passes pay past 2^17.
RAND_MIN_NUMEL = 1 << 16
RANDN_MIN_NUMEL = 1 << 17
#: Numbers made at a time (even: whole 64-bit words in float32, whole Box-Muller pairs).
BLOCK = 1 << 19

_UNIT_BITS = {torch.float32: 24, torch.float64: 53}


def _seeded(generator: torch.Generator | None) -> np.random.SFC64:
    # device given: under torch.set_default_device the draw must still come from the CPU generator
    seed = torch.randint(0, 2**63 - 1, (1,), generator=generator, device="cpu")
    return np.random.SFC64(int(seed.item()))


def _fill_unit(words: np.random.SFC64, out: torch.Tensor) -> None:
    """Fill the contiguous 1-d float32/float64 ``out`` with ``U[0, 1)`` from the next words."""
    bits = _UNIT_BITS[out.dtype]
    n = out.numel()
    raw = words.random_raw(n if bits > 32 else -(-n // 2))
    w = raw.view(np.int64) if bits > 32 else raw.view(np.int32)[:n]
    # an int of at most `bits` bits converts exactly (copy_ converts in one pass, where a mixed
    # int-float product makes a converted copy first), and the power of 2 scales it exactly
    out.copy_(torch.from_numpy(w).bitwise_and_((1 << bits) - 1)).mul_(2.0**-bits)


def _blocks(out: torch.Tensor) -> tuple[torch.Tensor, ...]:
    return out.view(-1).split(BLOCK)


def _start(
    shape: Sequence[int], generator: torch.Generator | None, device: torch.device | str | None,
    dtype: torch.dtype | None, minimum: int, plain: Callable[..., torch.Tensor],
) -> tuple[torch.Tensor, np.random.SFC64 | None]:
    """``(plain PyTorch draw, None)`` for small, non-CPU or other-dtype draws, else
    ``(empty output, seeded SFC64)``."""
    shape = tuple(shape)
    dev = torch.device(device) if device is not None else (
        generator.device if generator is not None else torch.device("cpu"))
    dtype = dtype if dtype is not None else torch.get_default_dtype()
    if dev.type != "cpu" or dtype not in _UNIT_BITS or math.prod(shape) < minimum:
        return plain(shape, generator=generator, device=dev, dtype=dtype), None
    return torch.empty(shape, dtype=dtype, device=dev), _seeded(generator)


def rand(
    shape: Sequence[int],
    generator: torch.Generator | None = None,
    *,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """``U[0, 1)`` numbers of ``shape``, like ``torch.rand(shape, generator=generator)``."""
    out, words = _start(shape, generator, device, dtype, RAND_MIN_NUMEL, torch.rand)
    if words is not None:
        for part in _blocks(out):
            _fill_unit(words, part)  # successive blocks continue one stream
    return out


def randn(
    shape: Sequence[int],
    generator: torch.Generator | None = None,
    *,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """Standard normal numbers of ``shape``, like ``torch.randn(shape, generator=generator)``."""
    out, words = _start(shape, generator, device, dtype, RANDN_MIN_NUMEL, torch.randn)
    if words is None:
        return out
    blocks = _blocks(out)
    u = torch.empty(blocks[0].numel() + 1, dtype=out.dtype, device=out.device)
    for part in blocks:
        k = part.numel()
        half = (k + 1) // 2
        u1, u2 = u[: 2 * half].view(2, half)
        _fill_unit(words, u[: 2 * half])
        # 1 - u1 is exact and in (0, 1]: no log(0), and log of it is as accurate as log1p(-u1)
        # (which the CPU computes 2x slower)
        radius = u1.neg_().add_(1.0).log_().mul_(-2.0).sqrt_()
        angle = u2.mul_(2.0 * math.pi)
        torch.cos(angle, out=part[:half]).mul_(radius)
        torch.sin(angle[: k - half], out=part[half:]).mul_(radius[: k - half])
    return out
