"""Shape arithmetic without tensors: :func:`broadcast_shapes`.

``torch.broadcast_shapes`` imports torch's symbolic-shape machinery (and sympy with it) on its
first call, about 0.3 s, which is half the work of a small plan. Plain integer shapes need none of
it: NumPy's rule, trailing dimensions equal or 1, is a few lines of Python.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch


def broadcast_shapes(*shapes: Sequence[int] | int) -> torch.Size:
    """The shape that ``shapes`` broadcast to (an ``int`` is a shape of one dimension), as
    ``torch.broadcast_shapes`` gives it; ``RuntimeError`` naming the shapes where they do not."""
    dims = [(s,) if isinstance(s, int) else tuple(s) for s in shapes]
    out = [1] * max((len(d) for d in dims), default=0)
    for d in dims:
        for i, size in enumerate(d, start=len(out) - len(d)):
            if size < 0:
                raise RuntimeError(f"shapes {dims}: negative size {size}")
            if size != 1:
                if out[i] not in (1, size):
                    raise RuntimeError(f"shapes {dims} do not broadcast")
                out[i] = size
    return torch.Size(out)


__all__ = ["broadcast_shapes"]
