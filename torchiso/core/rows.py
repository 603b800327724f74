"""Row selection on population tensors: gather rows by index, and the best row of each batch entry.

Populations are ``(*batch, N, D)`` and fitness ``(*batch, N)``; every function here keeps the
leading batch dimensions.
"""

from __future__ import annotations

import math

import torch


def gather_rows(x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """``x (*batch, N, D)``, ``idx (*batch, M)`` with entries in ``[0, N)`` -> rows ``(*batch, M, D)``.

    (Unchecked, as the indices come from the algorithms: on the flattened fast path an index out
    of range reads a row of another batch entry.)"""
    batch, n, d = idx.shape[:-1], x.shape[-2], x.shape[-1]
    if batch != x.shape[:-2] or x.numel() == 0:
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
