"""When the ground's and the cost's in-place kernels must run out of place.

The heights are evaluated at every threat sample of every path, so the kernels run in place on
their temporaries; autograd cannot differentiate through that, so where a gradient is asked for
the same formulas run out of place instead, to rounding the same values (``docs/MODEL.md``,
"Gradients and the smooth cost").
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["wants_grad"]


def wants_grad(*tensors: Tensor | None) -> bool:
    """Whether autograd will differentiate through an evaluation of ``tensors``: grad mode is on
    and one of them requires grad (the kernels then run out of place)."""
    return torch.is_grad_enabled() and any(
        isinstance(t, Tensor) and t.requires_grad for t in tensors)
