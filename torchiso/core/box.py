"""Box bounds of the search space and the one rule that repairs coordinates outside them.

Every algorithm in torchiso moves individuals with unbounded arithmetic (GWO encircling, spirals,
Lévy flights, velocities) and then calls :meth:`Box.clip`. The repair rule is *clamping*: a
coordinate that leaves ``[lower, upper]`` is set to the bound it crossed. This is what the reference
MATLAB codes of GWO/WOA do and keeps the repaired point on the face of the box that the move was
heading for, which is where the optimum of a bound-constrained problem often lies.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from . import random
from .shapes import broadcast_shapes

Bound = float | int | Sequence[float] | torch.Tensor


class Box:
    """Axis-aligned box ``lower <= x <= upper``.

    ``lower`` and ``upper`` broadcast to ``(*batch, D)``: one box for all runs, or one per batch entry
    (a per-UAV box in the planner, a per-function box in a study).
    """

    def __init__(
        self,
        lower: Bound,
        upper: Bound,
        *,
        dim: int | None = None,
        batch_shape: Sequence[int] = (),
        device: torch.device | str | None = None,
        dtype: torch.dtype | None = None,
    ) -> None:
        lo = torch.as_tensor(lower)
        hi = torch.as_tensor(upper)
        if device is None:
            device = lo.device if isinstance(lower, torch.Tensor) else (
                hi.device if isinstance(upper, torch.Tensor) else torch.device("cpu")
            )
        if dtype is None:
            dtype = lo.dtype if lo.is_floating_point() else (
                hi.dtype if hi.is_floating_point() else torch.get_default_dtype()
            )
        if not dtype.is_floating_point:
            raise ValueError(f"dtype must be a floating-point dtype, got {dtype}")
        lo = lo.to(device=device, dtype=dtype)
        hi = hi.to(device=device, dtype=dtype)
        if dim is None:
            if lo.ndim == 0 and hi.ndim == 0:
                raise ValueError("dim must be given when lower and upper are both scalars")
            dim = max(lo.shape[-1] if lo.ndim else 1, hi.shape[-1] if hi.ndim else 1)
        if dim < 1:
            raise ValueError(f"dim must be >= 1, got {dim}")
        try:
            shape = broadcast_shapes(
                lo.shape if lo.ndim else (1,), hi.shape if hi.ndim else (1,),
                (*tuple(batch_shape), dim),
            )
            if shape[-1] != dim:
                raise RuntimeError
            lo = torch.broadcast_to(lo, shape).clone()
            hi = torch.broadcast_to(hi, shape).clone()
        except RuntimeError:
            shape = (*tuple(batch_shape), dim)
            raise ValueError(
                f"lower {tuple(torch.as_tensor(lower).shape)} and upper "
                f"{tuple(torch.as_tensor(upper).shape)} do not broadcast to (*batch, D) = {shape}"
            ) from None
        if not (torch.isfinite(lo).all() and torch.isfinite(hi).all()):
            raise ValueError("lower and upper must be finite")
        bad = ~(lo < hi)
        if bad.any():
            i = int(bad.reshape(-1).nonzero()[0])
            raise ValueError(
                f"lower must be < upper in every coordinate: lower={lo.reshape(-1)[i].item():g} "
                f">= upper={hi.reshape(-1)[i].item():g} at flat index {i}"
            )
        self.lower = lo  # (*batch, D)
        self.upper = hi  # (*batch, D)

    @property
    def dim(self) -> int:
        return self.lower.shape[-1]

    @property
    def batch_shape(self) -> torch.Size:
        return self.lower.shape[:-1]

    @property
    def width(self) -> torch.Tensor:
        """``upper - lower``, ``(*batch, D)``."""
        return self.upper - self.lower

    def _same_bounds(self) -> tuple[float, float] | None:
        """``(lower, upper)`` as numbers if every coordinate has the same ones, else None."""
        # the tensors' versions count in-place edits, so an edited bound is seen
        key = (self.lower.data_ptr(), self.lower._version, self.upper.data_ptr(),
               self.upper._version)
        hit = getattr(self, "_scalars", None)
        if hit is None or hit[0] != key:
            lo, hi = self.lower.reshape(-1), self.upper.reshape(-1)
            same = bool((lo == lo[0]).all() and (hi == hi[0]).all())
            hit = self._scalars = (key, (lo[0].item(), hi[0].item()) if same else None)
        return hit[1]

    def clip(self, x: torch.Tensor) -> torch.Tensor:
        """Clamp ``x (*batch, N, D)`` into the box (the shared repair rule)."""
        return torch.clamp(x, self.lower.unsqueeze(-2), self.upper.unsqueeze(-2))

    def clip_(self, x: torch.Tensor) -> torch.Tensor:
        """:meth:`clip` in place (for fresh tensors: saves an allocation per move); returns ``x``."""
        same = self._same_bounds()
        if same is not None:
            # the same bounds as numbers: the CPU clamps about 4x faster than against tensors
            return x.clamp_(*same)
        return x.clamp_(self.lower.unsqueeze(-2), self.upper.unsqueeze(-2))

    def uniform(self, n: int, generator: torch.Generator) -> torch.Tensor:
        """``n`` points drawn uniformly in the box, ``(*batch, n, D)``."""
        shape = (*self.batch_shape, n, self.dim)
        u = random.rand(shape, generator, device=self.lower.device, dtype=self.lower.dtype)
        return self.lower.unsqueeze(-2) + u * self.width.unsqueeze(-2)

    def to(self, device=None, dtype=None) -> Box:
        out = Box.__new__(Box)
        out.lower = self.lower.to(device=device, dtype=dtype)
        out.upper = self.upper.to(device=device, dtype=dtype)
        return out

    def __repr__(self) -> str:
        return f"Box(batch_shape={tuple(self.batch_shape)}, dim={self.dim})"
