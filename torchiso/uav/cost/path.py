"""The single-path terms of eq. (4): every term of one path, and its weighted single cost.

:func:`path_terms` evaluates paths ``(*batch, n+2, 3)`` (metres) of one UAV or of a fleet's UAV
axis: one pass over the samples of eq. (8) gives the threat of the cones and threat sites, the
depth below the clearance over the terrain and the depth in no-fly zones (:mod:`.samples`); then
each path term of the table is computed from that pass (:class:`~torchiso.uav.cost.table.TermInputs`)
and weighted in the table's order,

    single = w1 k1 J_fuel + w2 k2 J_angle + w3 k3 J_height + w4 k4 J_threat + penalties,

each penalty the step-and-slope :func:`~torchiso.uav.cost.penalty.collision_penalty` of its depth
(the smooth one with ``smooth=True``). ``J_coop`` couples the UAVs and is computed by
:mod:`.fleet` from each path's arrival window: eq. (11), or with vehicle envelopes the window of
the speeds each segment can be flown at ("Vehicle envelopes"). Derivations: ``docs/MODEL.md``,
"Cost, eqs. (4)-(12)".
"""

from __future__ import annotations

import torch
from torch import Tensor

from .. import fused as _fused
from ..ground.protocol import Surface
from ..vehicle import arrival_window, envelope_depth
from .coop import time_windows
from .fast import fused_terms
from .params import CostParams
from .penalty import SMOOTH_MARGIN_M, collision_penalty, smooth_collision_penalty
from .samples import _sampled, waypoint_clearance
from .table import TermInputs
from .terms import PathTerms

__all__ = ["path_terms"]


def _per_uav(t: Tensor, uav: int | None, uav_dim: int) -> Tensor:
    """Reshape a per-UAV ``(U, ...)`` tensor so its UAV axis lands on ``uav_dim`` of the
    batch shape (negative, counted from the end of the batch dims)."""
    if uav is not None:
        return t[uav]
    if uav_dim >= 0:
        raise ValueError(f"uav_dim: must be negative (counted from the right), got {uav_dim}")
    return t.reshape(t.shape[:1] + (1,) * (-uav_dim - 1) + t.shape[1:])


def path_terms(
    paths: Tensor, params: CostParams, surface: Surface, *, uav: int | None = None,
    uav_dim: int = -1, ground: Tensor | None = None, smooth: bool = False,
    fused: bool | None = None,
) -> PathTerms:
    """Single-path terms of eq. (4) (everything but ``J_coop``), one field per term of
    ``params.terms`` (:data:`~torchiso.uav.cost.terms.PathTerms` for the model's table).

    Args:
        paths: ``(*batch, n+2, 3)`` metres. With ``uav=u`` all paths belong to UAV ``u``;
            otherwise the batch axis ``uav_dim`` (negative, counted within the batch dims:
            ``-1`` for ``(*batch, U, n+2, 3)``, ``-2`` for populations
            ``(*batch, U, N, n+2, 3)``) is the UAV axis, of size ``U``.
        params: the scenario's :class:`~torchiso.uav.cost.params.CostParams` on the paths'
            device and dtype.
        surface: the terrain on the same device and dtype.
        ground: ``(*batch, n)`` terrain height under the free waypoints, if the caller has it
            (``decode(..., with_ground=True)``); else computed.
        smooth: the cost for gradients: the collision step replaced by a steep continuous
            penalty (:func:`~torchiso.uav.cost.penalty.smooth_collision_penalty`); equal to the
            shipped cost on clear paths.
        fused: the fused CPU kernel (:mod:`.fast`) for the sample pass and the path terms:
            None decides by ``TORCHISO_FUSED`` and the batch size, False keeps torch, True takes
            the kernel wherever it is eligible (:data:`torchiso.uav.fused.routes` counts which
            ran). Torch always runs for gradients, ``smooth=True`` and off the CPU.

    Returns:
        ``params.terms.path_type`` of shape ``(*batch,)``.
    """
    cp = params
    if paths.shape[-2:] != (cp.n_points, 3):
        raise ValueError(f"paths: expected (..., {cp.n_points}, 3), got shape {tuple(paths.shape)}")
    if uav is None and (paths.dim() - 2 < -uav_dim or paths.shape[uav_dim - 2] != cp.n_uavs):
        raise ValueError(
            f"paths: batch axis {uav_dim} must be the UAV axis of size {cp.n_uavs}, "
            f"got shape {tuple(paths.shape)}"
        )
    table = cp.terms
    safe = _per_uav(cp.safe_alt, uav, uav_dim)
    wk = _per_uav(cp.weighted_scale(), uav, uav_dim)  # w_i k_i
    margin = cp.clearance_m + (SMOOTH_MARGIN_M if smooth else 0.0)
    zones = None
    if cp.threat_zones is not None or cp.no_fly is not None:
        zones = (cp.threat_zones, cp.no_fly, cp.no_fly_margin_m)
    envelope_m, windows = None, None
    if cp.vehicle is not None:
        envelope_m, speeds = envelope_depth(paths, cp.vehicle.for_batch(uav, uav_dim))
        windows = arrival_window(speeds)
    fast = fused_terms(paths, cp, surface, safe, ground, margin, smooth=smooth, fused_=fused)
    if fast is None:
        _fused.use("torch")
        agl = waypoint_clearance(paths, surface, ground)
        cones = (cp.peak_h, cp.peak_xy, cp.cot_theta, cp.d_t_min)
        thr, col, no_fly = _sampled(paths, cp.samples, None, cones, surface, margin, zones)
        inputs = TermInputs(paths, agl, safe, thr, col, no_fly, margin, zones, surface, envelope_m)
    else:
        # the kernel's terms, the rest (the envelope; whether no-fly zones apply) from the same inputs
        _fused.use("fused")
        zero = torch.zeros_like(fast["fuel"])
        inputs = TermInputs(paths, zero, safe, fast["threat"], zero, fast["no_fly"], margin, zones, surface,
                            envelope_m)
    # w_i k_i J_i added in the table's order, left to right, as eq. (4) is written: for the
    # model's table the same floating-point operations as the sum written out
    values: list[Tensor] = []
    single: Tensor | None = None
    for i, value in enumerate(table.path_plan):
        raw = value(inputs) if fast is None else fast[table.path_names[i]]
        values.append(raw)
        part = wk[..., i] * raw
        single = part if single is None else single + part
    penalty = smooth_collision_penalty if smooth else collision_penalty
    for name, (value, applies) in zip(table.penalty_names, table.penalty_plan, strict=True):
        depth = fast[name] if fast is not None and name in fast else value(inputs)
        values.append(depth)
        if applies is None or applies(inputs):
            single = single + penalty(depth)
    n = len(table.path_plan)
    length = values[table.length_index]
    t_early, t_late = time_windows(length, cp.v_min, cp.v_max) if windows is None else windows
    return table.path_type(*values[:n], single, length, t_early, t_late, *values[n:])
