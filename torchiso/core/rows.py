"""Row selection on population tensors: gather rows by index, and the best row of each batch entry.

Populations are ``(*batch, N, D)`` and fitness ``(*batch, N)``; every function here keeps the
leading batch dimensions.
"""

from __future__ import annotations

import math

import torch

#: Up to this many numbers gathered, one ``gather`` (three operations) beats the flattened
#: ``index_select`` (eight): 3.7 against 9.6 us for one row of each of six UAVs on the 2-core CPU;
#: the two meet near 6000 numbers, and at 10,800 index_select is 1.5x faster (the same copies).
GATHER_MAX_NUMBERS = 4096


def gather_rows(x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """``x (*batch, N, D)``, ``idx (*batch, M)`` with entries in ``[0, N)`` -> rows ``(*batch, M, D)``.

    (Unchecked, as the indices come from the algorithms: on the flattened fast path an index out
    of range reads a row of another batch entry.)"""
    batch, n, d = idx.shape[:-1], x.shape[-2], x.shape[-1]
    if batch != x.shape[:-2] or x.numel() == 0 or idx.numel() * d <= GATHER_MAX_NUMBERS:
        return torch.gather(x, -2, idx.unsqueeze(-1).expand(*idx.shape, d))
    # whole rows of the flattened batch: index_select copies rows, where gather with an index
    # expanded over D reads one element at a time (3x faster at 30 x 6 x 50 x 20 on the CPU)
    flat = idx
    if batch:
        starts = torch.arange(math.prod(batch), device=idx.device) * n
        flat = idx + starts.view(*batch, 1)
    return x.reshape(-1, d).index_select(0, flat.reshape(-1)).view(*idx.shape, d)


def best_of(x: torch.Tensor, f: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Best row and fitness: ``x (*batch, N, D)``, ``f (*batch, N)`` -> ``(*batch, D)``, ``(*batch,)``."""
    fbest, idx = f.min(dim=-1)
    return gather_rows(x, idx.unsqueeze(-1)).squeeze(-2), fbest
