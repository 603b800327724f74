"""The box transform of the batched CMA-ES: a smooth periodic map of the genotype into the box.

The distribution lives in an unbounded genotype space; a candidate is evaluated at ``x = T(geno)``,
with ``T`` the periodic linear-quadratic map of pycma's ``BoundTransform``: with a margin ``a =
bound_margin * (upper - lower)``, the identity on ``[lower + a, upper - a]``, a parabola between
``lower - a`` and ``lower + a`` (value ``lower`` at ``lower - a``, slope 1 at ``lower + a``), its
mirror image at the upper bound, and periodic with period ``2 (upper - lower + 2a)``. Every
candidate is feasible and ``f o T`` is C^1 with no penalty weight to tune; interior optima keep the
invariances of CMA-ES. :func:`from_box` inverts ``T`` on ``[lower - a, upper + a]``;
:func:`fold_mean` shifts the mean by whole periods so that it never drifts to magnitudes where
float32 loses the step. Why this transform and this margin (with the measurement): docs/MODEL.md,
section "CMA-ES".
"""

from __future__ import annotations

import torch
from torch import Tensor

from .params import CMAESParams

__all__ = ["fold_mean", "from_box", "margin", "to_box"]


def margin(lower: Tensor, upper: Tensor, params: CMAESParams) -> Tensor:
    """``a``: the width of the bend at each bound."""
    return params.bound_margin * (upper - lower)


def to_box(geno: Tensor, lower: Tensor, upper: Tensor, margin: Tensor) -> Tensor:
    """The periodic linear-quadratic map ``T`` of the module docstring, coordinate-wise into the box.

    All arguments broadcast together; ``margin`` is ``a`` (``0 < a < (upper - lower) / 2``).
    """
    lo_ext = lower - margin
    width = upper - lower + 2 * margin
    s = torch.remainder(geno - lo_ext, 2 * width)
    s = torch.where(s > width, 2 * width - s, s)  # reflect the second half-period
    xf = lo_ext + s  # in [lower - a, upper + a]
    left = lower + (xf - lo_ext).square() / (4 * margin)
    right = upper - (xf - (upper + margin)).square() / (4 * margin)
    x = torch.where(xf < lower + margin, left, torch.where(xf > upper - margin, right, xf))
    # exactly the identity inside, where the folding above would only add round-off
    x = torch.where((geno >= lower + margin) & (geno <= upper - margin), geno, x)
    # round-off may leave x an ulp outside; the box is a hard promise
    return torch.minimum(torch.maximum(x, lower), upper)


def from_box(x: Tensor, lower: Tensor, upper: Tensor, margin: Tensor) -> Tensor:
    """A genotype ``g`` with ``T(g) = x`` for ``x`` in the box (the inverse on ``[lower - a, upper + a]``)."""
    left = lower - margin + 2 * torch.sqrt(margin * (x - lower).clamp_min(0))
    right = upper + margin - 2 * torch.sqrt(margin * (upper - x).clamp_min(0))
    return torch.where(x < lower + margin, left, torch.where(x > upper - margin, right, x))


def fold_mean(mean: Tensor, lower: Tensor, upper: Tensor, margin: Tensor) -> Tensor:
    """``mean`` shifted by whole periods into ``[lower - a, lower - a + period)``: ``f o T`` unchanged."""
    period = 2 * (upper - lower + 2 * margin)
    lo_ext = lower - margin
    return lo_ext + torch.remainder(mean - lo_ext, period)
