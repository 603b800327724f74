"""The path cost of eqs. (4)-(12), batched over everything: one table of terms, and their kernels.

From the top: :mod:`.fleet` (the fleet total of eq. 4, the co-evolution fitness of §2.3, the
weighted contributions), :mod:`.path` (every term of one path and its weighted single cost),
:mod:`.params` (:class:`CostParams`, the normalisation ``k_i``), :mod:`.terms` (the model's rows,
:data:`COST_TERMS`, and its result types :data:`PathTerms`, :data:`CostBreakdown`), :mod:`.table`
(what a row says and what derives from a table), then the kernels: :mod:`.polyline` (eqs. 5-6),
:mod:`.samples` (eqs. 7-10, the collision and the zones at the samples), :mod:`.coop`
(eqs. 11-12) and :mod:`.penalty` (the constraints by penalty).

Every function takes its parameters explicitly (numbers, tensors, the terrain surface,
:class:`CostParams`); none takes a scenario. How to add a term: ``README.md`` of this folder.
"""

from .coop import coop_cost, coop_from_windows, time_windows
from .fleet import FleetOthers, contributions, evaluate, fleet_breakdown, fleet_others, fleet_totals
from .params import CostParams, normalisation
from .path import path_terms
from .penalty import (
    COLLISION_SCALE_M,
    COLLISION_STEP,
    NO_FLY_MARGIN_M,
    SMOOTH_MARGIN_M,
    SMOOTH_SCALE_M,
    collision_penalty,
    smooth_collision_penalty,
)
from .polyline import angle_cost, climb_angles, fuel_cost, segment_lengths
from .samples import (
    Surface,
    collision_cost,
    height_cost,
    sample_points,
    threat_and_collision,
    threat_cost,
    waypoint_clearance,
)
from .table import Reference, Report, Term, TermInputs, TermTable
from .terms import COST_TERMS, CostBreakdown, PathTerms

__all__ = [
    "COLLISION_SCALE_M",
    "COLLISION_STEP",
    "COST_TERMS",
    "NO_FLY_MARGIN_M",
    "SMOOTH_MARGIN_M",
    "SMOOTH_SCALE_M",
    "CostBreakdown",
    "CostParams",
    "FleetOthers",
    "PathTerms",
    "Reference",
    "Report",
    "Surface",
    "Term",
    "TermInputs",
    "TermTable",
    "angle_cost",
    "climb_angles",
    "collision_cost",
    "collision_penalty",
    "contributions",
    "coop_cost",
    "coop_from_windows",
    "evaluate",
    "fleet_breakdown",
    "fleet_others",
    "fleet_totals",
    "fuel_cost",
    "height_cost",
    "normalisation",
    "path_terms",
    "sample_points",
    "segment_lengths",
    "smooth_collision_penalty",
    "threat_and_collision",
    "threat_cost",
    "time_windows",
    "waypoint_clearance",
]
