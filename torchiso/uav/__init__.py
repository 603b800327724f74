"""Cooperative multi-UAV path planning model of the paper (§1, §2.3, §3.2).

Modules (one concept each, lower rows first): :mod:`.geo` (the WGS 84 origin of the local frame),
:mod:`.ground` (the ground: one protocol for eqs. 1-3 and elevation grids, and the loaders of
elevation data), :mod:`.zones` (declared threat sites and no-fly zones),
:mod:`.scenario` (planning space, fleet, parameters; Tables 4, 5, 7, 9: data only),
:mod:`.encoding` (decision vectors -> paths), :mod:`.cost` (eqs. 4-12 on explicit parameters),
:mod:`.feasibility` (dense check of a final plan), :mod:`.problem` (a scenario on a device:
surface, cost parameters, encoding, the co-evolution fitness), :mod:`.planner` (co-evolution,
§2.3), :mod:`.recording` (the scene and the planner's rows in a Rerun recording), :mod:`.report`
(Tables 6/8/10 and ``result.json``), :mod:`.mission` (missions for QGroundControl, PX4, ArduPilot).
Metres, seconds and radians throughout.
"""

# registers the planner's rows with the recorder: ``RerunRecorder.attach(planner)``
from . import recording  # noqa: F401
from .cost import CostBreakdown, CostParams, PathTerms, evaluate, fleet_totals, path_terms
from .encoding import FreeEncoding, PlaneEncoding
from .feasibility import check_plan
from .ground import AnalyticSurface, Peak, Terrain
from .problem import PlanningProblem
from .scenario import UAV, Scenario, ScenarioError, default_safe_altitudes

__all__ = [
    "UAV",
    "AnalyticSurface",
    "CostBreakdown",
    "CostParams",
    "FreeEncoding",
    "PathTerms",
    "Peak",
    "PlaneEncoding",
    "PlanningProblem",
    "Scenario",
    "ScenarioError",
    "Terrain",
    "check_plan",
    "default_safe_altitudes",
    "evaluate",
    "fleet_totals",
    "path_terms",
]
