"""The 0.1 scenario's evaluation methods, which moved to the problem built from it
(:class:`~torchiso.uav.problem.PlanningProblem`): asking a scenario for one says where it went, in
one line, instead of a bare ``AttributeError``.
"""

from __future__ import annotations

#: methods of the 0.1 Scenario now on :class:`~torchiso.uav.problem.PlanningProblem`.
_MOVED = {"encoding": "encoding attribute", "evaluate": "evaluate(paths)",
          "path_terms": "path_terms(paths)", "fleet_fitness": "fleet_fitness(x, representatives)",
          "objective": "objective(x)"}


def missing_attribute(owner: str, name: str) -> AttributeError:
    """The error for ``owner.name``: where a 0.1 method moved, or the usual one."""
    if name in _MOVED:
        return AttributeError(
            f"Scenario.{name} moved: build a PlanningProblem(scenario) "
            f"(torchiso.uav.problem) and call its {_MOVED[name]}")
    return AttributeError(f"{owner!r} object has no attribute {name!r}")
