"""The scenario-level parameters of eq. (4) on one device and dtype, and the normalisation ``k_i``.

:class:`CostParams` holds what the cost functions read besides the paths and the terrain: per UAV
the safe altitude and the normalisation (one column per path term of its table), the weights, the
threat cones of eqs. (8)-(10), the speed range of eqs. (11)-(12), the clearance and the declared
zones, and the :class:`~torchiso.uav.cost.table.TermTable` of the terms. None of the cost functions
takes a scenario: :func:`~torchiso.uav.problem.cost_params` builds these from one.

:func:`normalisation` computes each path term's ``k_i`` per UAV with the term's normaliser, from
the reference geometry of that UAV (:class:`~torchiso.uav.cost.table.Reference`); what each
reference stands for: ``docs/MODEL.md``, "Cost, eqs. (4)-(12)", "Normalisation".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor

from ..vehicle import VehicleParams
from ..zones import ZoneSet
from .penalty import NO_FLY_MARGIN_M
from .table import Reference, TermTable
from .terms import COST_TERMS

__all__ = ["CostParams", "normalisation"]


@dataclass(frozen=True)
class CostParams:
    """The scenario-level parameters of eq. (4) on one device/dtype. Per UAV: ``safe_alt (U,)``
    (``safth``, m above terrain), ``scale (U, P)`` the ``k_i`` of the ``P`` path terms of ``terms``
    (``(k1, k2, k3, k4)`` for the model's); the threat cones: ``peak_h (K,)`` summits and
    ``peak_xy (K, 2)`` axes (m), ``cot_theta``, ``d_t_min`` (m); ``samples`` (``m`` of eq. 8),
    ``v_min``/``v_max`` (m/s), ``weights`` ``w1..w5``, ``clearance_m`` (the collision margin),
    ``n_points`` (points per path, ``n + 2``); the declared zones: ``threat_zones`` and ``no_fly``
    (:class:`~torchiso.uav.zones.ZoneSet` on the same device, or None) and ``no_fly_margin_m``;
    ``terms`` the table of the terms (default :data:`~torchiso.uav.cost.terms.COST_TERMS`);
    ``vehicle`` the fleet's envelopes (:class:`~torchiso.uav.vehicle.VehicleParams`, one row per
    UAV) or None when no UAV has one: then the windows of eqs. (11)-(12) are the paper's."""

    safe_alt: Tensor
    scale: Tensor
    weights: tuple[float, float, float, float, float]
    peak_h: Tensor
    peak_xy: Tensor
    cot_theta: float
    d_t_min: float
    samples: int
    v_min: float
    v_max: float
    clearance_m: float
    n_points: int
    threat_zones: ZoneSet | None = None
    no_fly: ZoneSet | None = None
    no_fly_margin_m: float = NO_FLY_MARGIN_M
    terms: TermTable = COST_TERMS
    vehicle: VehicleParams | None = None

    def __post_init__(self) -> None:
        names = self.terms.path_names
        if tuple(self.scale.shape) != (self.n_uavs, len(names)):
            raise ValueError(f"scale: expected shape ({self.n_uavs}, {len(names)}), one column per "
                             f"path term ({', '.join(names)}), got {tuple(self.scale.shape)}")
        for row in self.terms.rows:
            if row.weight_index is not None and not 0 <= row.weight_index < len(self.weights):
                raise ValueError(f"weights: term {row.name!r} reads weight {row.weight_index}, "
                                 f"got {len(self.weights)} weights")
        if self.vehicle is not None and self.vehicle.n_uavs != self.n_uavs:
            raise ValueError(f"vehicle: expected {self.n_uavs} rows, one per UAV, got {self.vehicle.n_uavs}")

    @property
    def n_uavs(self) -> int:
        return self.safe_alt.shape[0]

    def weighted_scale(self) -> Tensor:
        """``w_i k_i`` of every path term, ``(U, P)``: ``scale`` times each term's weight (the
        same products as one weight times one column). Made once and kept while ``scale`` keeps
        its values; made anew where it takes a gradient or a graph is being compiled."""
        if torch.compiler.is_compiling() or self.scale.requires_grad or self.scale.is_inference():
            return self._weighted_scale()
        key = (self.scale.data_ptr(), self.scale._version, self.scale.device, self.scale.dtype)
        kept = self.__dict__.get("_weighted_scale_kept")
        if kept is None or kept[0] != key:
            with torch.inference_mode(False):
                kept = (key, self._weighted_scale())
            object.__setattr__(self, "_weighted_scale_kept", kept)  # a cache, not a field
        return kept[1]

    def _weighted_scale(self) -> Tensor:
        weights = [TermTable.weight(row, self.weights) for row in self.terms.path]
        return self.scale * self.scale.new_tensor(weights)


def normalisation(
    starts_m: Sequence[Sequence[float]], targets_m: Sequence[Sequence[float]], *, n_waypoints: int,
    samples: int, z_max_m: float, cone_reach_m: float, terms: TermTable = COST_TERMS,
) -> list[list[float]]:
    """The ``k_i`` of eq. (4) per UAV, one per path term of ``terms`` in its order (``(k1, k2, k3,
    k4)`` for the model's): ``cone_reach_m`` is ``max_k H(k) / tan(theta) + d_Tmin``, the widest
    cone's reach at its base (or the widest threat site's, if larger)."""
    out = []
    for start, target in zip(starts_m, targets_m, strict=True):
        d = [b - a for a, b in zip(start, target, strict=True)]
        ref = Reference(math.sqrt(sum(v * v for v in d)), math.hypot(d[0], d[1]), n_waypoints,
                        samples, z_max_m, cone_reach_m)
        out.append([row.normaliser(ref) for row in terms.path])  # type: ignore[misc]
    return out
