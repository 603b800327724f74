"""The path terms of :mod:`.path` from the fused CPU kernel, where it can stand in for torch.

:func:`fused_terms` gives the raw values of the model's terms that the kernel computes (fuel, eq.
5; angle, eq. 6; height, eq. 7; threat, eqs. 8-10, with the declared threat sites; the collision
depth; the depth in declared no-fly zones) for paths ``(*batch, n+2, 3)``, or None where the torch
formulation must run: another term table, the smooth cost, a gradient, ``torch.compile`` or
``torch.func``, a device other than the CPU, a ground the kernel does not know
(``kernel_ground``), numba missing, or a batch below the threshold
(:mod:`torchiso.uav.fused`). The kernel agrees with torch to float rounding (``tests/uav/
test_fused.py``); the weighted sum of eq. (4) and the penalties are then :mod:`.path`'s own.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from .. import fused
from ..ground import Surface, wants_grad
from ..zones import ZoneSet
from .params import CostParams
from .terms import COST_TERMS

__all__ = ["FUSED_TERMS", "fused_terms"]

#: The terms the kernel computes, in its output's order.
FUSED_TERMS = ("fuel", "angle", "height", "threat", "collision", "no_fly")


def fused_terms(paths: Tensor, params: CostParams, surface: Surface, safe_alt: Tensor,
                ground: Tensor | None, margin_m: float, *, smooth: bool = False,
                fused_: bool | None = None) -> dict[str, Tensor] | None:
    """``{name: (*batch,)}`` for :data:`FUSED_TERMS` from the kernel, or None (module docstring).
    ``safe_alt`` broadcasts against ``(*batch,)``; ``ground (*batch, n)``: the heights under the
    free waypoints, if the caller has them."""
    cp = params
    if (smooth or fused_ is False or cp.terms is not COST_TERMS
            or paths.dtype not in (torch.float32, torch.float64)
            or not fused.eligible_tensor(paths, ground) or wants_grad(paths, ground)):
        return None
    spec = getattr(surface, "kernel_ground", None)
    spec = spec() if spec is not None else None
    if spec is None or getattr(surface, "dtype", None) != paths.dtype:
        return None
    lead = paths.shape[:-2]
    n_paths = lead.numel()
    if n_paths == 0 or not fused.wanted(n_paths, fused_):
        return None
    k = fused.load()
    dt = paths.dtype
    pts = paths.reshape(n_paths, *paths.shape[-2:]).contiguous()
    have = ground is not None
    g = ground.to(dt).reshape(n_paths, -1).contiguous() if have else pts.new_zeros(1, 1)
    safe = safe_alt.to(dt).expand(lead).reshape(-1).contiguous()
    frac = (torch.arange(cp.samples, dtype=dt) + 0.5) / cp.samples
    out = torch.empty(len(FUSED_TERMS), n_paths, dtype=dt)
    args = (pts.numpy(), g.numpy(), have, safe.numpy(), frac.numpy())
    zones = (_zone_arrays(cp.threat_zones, dt), _zone_arrays(cp.no_fly, dt),
             _scalar(dt, cp.no_fly_margin_m))
    if spec[0] == "analytic":
        _, coef, peaks, isotropic = spec
        coef = coef.copy()
        coef[7:10] = (margin_m, cp.cot_theta, cp.d_t_min)
        rows = torch.cat([cp.peak_h[:, None], cp.peak_xy], 1).to(dt).cpu().numpy()
        shared = bool(isotropic and rows.shape == (peaks.shape[0], 3) and (rows == peaks[:, :3]).all())
        cones = np.zeros((rows.shape[0], 4), dtype=rows.dtype)
        cones[:, :3] = rows
        if shared:
            cones[:, 3] = peaks[:, 3] ** 2
        fused.timed_first("analytic_terms", k.analytic_terms, *args, coef, peaks, cones, shared,
                          *zones, out.numpy())
    else:
        if cp.peak_h.numel() > 0:
            return None
        _, heights, geo, highest = spec
        coef = _grid_coef(dt, margin_m)
        fused.timed_first("grid_terms", k.grid_terms, *args, coef, heights, geo, highest,
                          _no_peaks(dt), *zones, out.numpy())
    out = out.reshape(len(FUSED_TERMS), *lead)
    return dict(zip(FUSED_TERMS, out, strict=True))


def _grid_coef(dtype: torch.dtype, margin_m: float) -> object:
    coef = torch.zeros(22, dtype=dtype)
    coef[7] = margin_m
    coef[13] = 1.0
    return coef.numpy()


def _no_peaks(dtype: torch.dtype) -> object:
    return torch.zeros(0, 6, dtype=dtype).numpy()


def _scalar(dtype: torch.dtype, value: float) -> object:
    return torch.tensor(value, dtype=dtype).numpy()[()]


_NO_ZONES: dict[torch.dtype, tuple] = {}


def _zone_arrays(zones: ZoneSet | None, dtype: torch.dtype) -> tuple:
    """``zones.kernel_arrays()``, or the empty set's arrays in ``dtype``."""
    if zones is not None:
        return zones.kernel_arrays()
    if dtype not in _NO_ZONES:
        f = torch.empty(0, dtype=dtype).numpy().dtype
        _NO_ZONES[dtype] = (np.zeros((0, 3), f), np.zeros((0, 0, 9), f), np.zeros((0, 3), f),
                            np.zeros(2, np.int64))
    return _NO_ZONES[dtype]
