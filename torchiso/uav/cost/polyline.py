"""The shape of a path: segment lengths and climb/glide angles, eqs. (5)-(6).

A path ``{S = Q_0, Q_1, .., Q_{n+1} = E}``, ``(*batch, n+2, 3)`` metres, has ``n+1`` segments.
``J_fuel`` (eq. 5) is the sum of all ``n+1`` segment lengths (metres; the paper's index range
``i = 1..n-1`` is garbled, the whole polyline from ``S`` to ``E`` is summed). ``J_angle``
(eq. 6) is the sum over the segments of the climb/glide angle ``atan(|dz| / |dxy|)`` (radians; a
vertical segment gives ``pi/2``), computed with operations whose bits do not depend on a path's
place in the batch (``docs/MODEL.md``, "Eq. (6) `J_angle`").

Pure functions of the paths, batched over every leading axis, on the paths' device and dtype.
Derivations: ``docs/MODEL.md``, "Cost, eqs. (4)-(12)".
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["angle_cost", "climb_angles", "fuel_cost", "segment_lengths"]


def segment_lengths(paths: Tensor) -> Tensor:
    """``(*batch, P, 3)`` -> ``(*batch, P-1)`` Euclidean segment lengths."""
    return torch.linalg.vector_norm(paths[..., 1:, :] - paths[..., :-1, :], dim=-1)


def fuel_cost(paths: Tensor) -> Tensor:
    """Eq. (5): path length ``(*batch,)`` in metres."""
    return segment_lengths(paths).sum(-1)


def climb_angles(paths: Tensor) -> Tensor:
    """Eq. (6) ``theta_i``: ``(*batch, P, 3)`` -> ``(*batch, P-1)`` radians in ``[0, pi/2]``."""
    d = paths[..., 1:, :] - paths[..., :-1, :]
    # atan of the ratio, not atan2: on the CPU torch's atan2 rounds its vector body and its scalar
    # tail differently, so a path's angle would depend on where it sits in the batch. The floor
    # keeps a vertical segment at pi/2 (|dz| / tiny overflows to inf) and a null one at 0.
    tiny = torch.finfo(d.dtype).tiny
    return torch.atan(d[..., 2].abs().div_(torch.hypot(d[..., 0], d[..., 1]).clamp(min=tiny)))


def angle_cost(paths: Tensor) -> Tensor:
    """Eq. (6): sum of climb/glide angles ``(*batch,)``, radians."""
    return climb_angles(paths).sum(-1)


