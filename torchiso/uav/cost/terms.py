"""The terms of the fleet cost, eq. (4), one row each: :data:`COST_TERMS`.

Path terms (``w_i k_i J_i`` per UAV): fuel, eq. (5); angle, eq. (6); height, eq. (7), the free
waypoints' height above the terrain against ``safth``; threat, eqs. (8)-(10), the cones and the
declared threat sites at the ``m`` samples per segment. The fleet term: coop, eqs. (11)-(12).
The penalties (constraints, not in eq. 4): collision with the terrain (§1.2), the no-fly zones and
the vehicle envelope (``docs/MODEL.md``, "Vehicle envelopes").
The normalisers are the ``k_i`` of eq. (4), "by the range of their values" (``docs/MODEL.md``,
"Cost, eqs. (4)-(12)": the reference each stands for, and why the threat's is per segment).

:data:`PathTerms` and :data:`CostBreakdown` are the table's result types, named here so that
they pickle. A new term: a row here and its function (``README.md`` of this folder).
"""

from __future__ import annotations

import math

from torch import Tensor

from .polyline import angle_cost, fuel_cost
from .table import Reference, Report, Term, TermInputs, TermTable

__all__ = ["COST_TERMS", "CostBreakdown", "PathTerms"]


def _fuel(s: TermInputs) -> Tensor:
    return fuel_cost(s.paths)


def _angle(s: TermInputs) -> Tensor:
    return angle_cost(s.paths)


def _height(s: TermInputs) -> Tensor:
    return (s.agl_m - s.safe_alt_m.unsqueeze(-1)).abs().sum(-1)


def _threat(s: TermInputs) -> Tensor:
    return s.threat


def _collision(s: TermInputs) -> Tensor:
    # the samples are section centres, so the waypoints themselves are checked here
    return s.underground_m + (s.margin_m - s.agl_m).clamp(min=0.0).sum(-1)


def _no_fly(s: TermInputs) -> Tensor:
    return s.no_fly_m


def _has_no_fly(s: TermInputs) -> bool:
    return s.zones is not None and s.zones[1] is not None


def _envelope(s: TermInputs) -> Tensor:
    return s.paths.new_zeros(s.paths.shape[:-2]) if s.envelope_m is None else s.envelope_m


def _has_envelope(s: TermInputs) -> bool:
    return s.envelope_m is not None


def _k_fuel(r: Reference) -> float:
    # fuel >= L0, so k1 J_fuel >= 1
    return 1.0 / r.l0_m


def _k_angle(r: Reference) -> float:
    # every segment climbing the full space height over its nominal length
    n = r.n_waypoints
    return 1.0 / ((n + 1) * math.atan2(r.z_max_m * (n + 1), r.lxy_m))


def _k_height(r: Reference) -> float:
    # every waypoint a full space height off safth
    return 1.0 / (r.n_waypoints * r.z_max_m)


def _k_threat(r: Reference) -> float:
    # the m samples of one segment on the axis of the widest threat, at its base
    return 1.0 / (r.samples * max(r.cone_reach_m, 1.0))


#: The model's terms, in the order of the result types' fields.
COST_TERMS = TermTable((
    Term("fuel", "eq. (5)", "path", "m", "path length", value=_fuel, normaliser=_k_fuel,
         weight_index=0, report=Report("fuel_m", "m, summed over UAVs", "km", 1000.0)),
    Term("angle", "eq. (6)", "path", "rad", "sum of the climb/glide angles", value=_angle,
         normaliser=_k_angle, weight_index=1, report=Report("angle_rad", "rad, summed", "rad")),
    Term("height", "eq. (7)", "path", "m", "sum of |height above terrain - safth| over the free "
         "waypoints", value=_height, normaliser=_k_height, weight_index=2,
         report=Report("height_m", "m, summed", "m")),
    Term("threat", "eqs. (8)-(10)", "path", "m", "threat of the cones and threat sites at the "
         "samples", value=_threat, normaliser=_k_threat, weight_index=3,
         report=Report("threat", "m, summed", "")),
    Term("coop", "eqs. (11)-(12)", "fleet", "", "cooperation in time, in [0, 1]", weight_index=4,
         report=Report(None, "eq. 12, in [0, 1]", "")),
    Term("collision", "a constraint, §1.2", "penalty", "m", "depth below the clearance over the "
         "terrain, summed over the samples and the free waypoints (0 for a clear path)",
         value=_collision, report=Report("collision_m", "m below the clearance, summed over the "
                                                         "samples and waypoints")),
    Term("no_fly", "a constraint", "penalty", "m", "depth inside no-fly zones plus their margin, "
         "summed likewise", value=_no_fly, applies=_has_no_fly,
         report=Report("no_fly_m", "m inside no-fly zones plus the margin, summed likewise")),
    Term("envelope", "a constraint, the vehicle envelope", "penalty", "m", "height climbed or "
         "descended beyond the envelope's limits plus the turns' lead shortfall (0 for a flyable "
         "path, or without an envelope)", value=_envelope, applies=_has_envelope,
         report=Report("envelope_m", "m beyond the vehicle envelope: height past the climb and "
                                     "descent limits plus turn lead shortfall, summed")),
))

PathTerms = COST_TERMS.path_type
CostBreakdown = COST_TERMS.breakdown_type
PathTerms.__module__ = CostBreakdown.__module__ = __name__
