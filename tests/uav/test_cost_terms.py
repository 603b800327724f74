"""The table of the cost's terms: the model's rows give the 0.2 result types, and a new term is
one row plus its function (it appears in the breakdown, the contributions, the report)."""

import copy
import dataclasses
import math
import pickle

import pytest
import torch

import torchiso.uav.cost as C
from torchiso.uav import PlanningProblem, Scenario
from torchiso.uav.cost import COST_TERMS, Report, Term, TermInputs, TermTable
from torchiso.uav.planner import plan
from torchiso.uav.problem import TERMS
from torchiso.uav.report import format_plan, plan_record

TOP_M = 350.0


def _above(s: TermInputs) -> torch.Tensor:
    """A toy term: metres the free waypoints fly above TOP_M, summed."""
    return (s.paths[..., 1:-1, 2] - TOP_M).clamp(min=0.0).sum(-1)


def _low(s: TermInputs) -> torch.Tensor:
    """A toy penalty: metres the free waypoints fly below 60 m above the terrain, summed."""
    return (60.0 - s.agl_m).clamp(min=0.0).sum(-1)


ABOVE = Term("above", "a test term", "path", "m", "height above TOP_M", value=_above,
             normaliser=lambda r: 1.0 / (r.n_waypoints * r.z_max_m), weight=0.5,
             report=Report("above_m", "m above the top, summed", "m"))
LOW = Term("low", "a test penalty", "penalty", "m", "depth below 60 m above the terrain",
           value=_low, report=Report("low_m", "m below 60 m AGL, summed"))


def test_the_model_table_gives_the_fields_of_0_2_and_the_envelope():
    assert C.PathTerms._fields == ("fuel", "angle", "height", "threat", "single", "length",
                                   "t_early", "t_late", "collision", "no_fly", "envelope")
    assert C.CostBreakdown._fields == ("fuel", "angle", "height", "threat", "single", "coop",
                                       "t_lo", "t_hi", "total", "collision", "no_fly", "envelope")
    assert TERMS == ("fuel", "angle", "height", "threat")
    assert COST_TERMS.contribution_labels == ("fuel", "angle", "height", "threat", "coop")
    cost = C.CostBreakdown(*(torch.tensor(float(i)) for i in range(12)))
    again = pickle.loads(pickle.dumps(cost))
    assert type(again) is C.CostBreakdown and again._asdict().keys() == cost._asdict().keys()
    assert "``no_fly``" in C.CostBreakdown.__doc__ and "eq. (5)" in C.PathTerms.__doc__


def test_normalisation_is_each_rows_normaliser():
    sc = Scenario.paper_case(1)
    k = C.normalisation([u.start for u in sc.uavs], [u.target for u in sc.uavs], n_waypoints=10,
                        samples=10, z_max_m=500.0, cone_reach_m=2000.0)
    (sx, sy, sz), (tx, ty, tz) = sc.uavs[0].start, sc.uavs[0].target
    l0 = ((tx - sx) ** 2 + (ty - sy) ** 2 + (tz - sz) ** 2) ** 0.5
    lxy = ((tx - sx) ** 2 + (ty - sy) ** 2) ** 0.5
    assert k[0] == pytest.approx([1 / l0, 1 / (11 * math.atan2(5500.0, lxy)), 1 / 5000.0, 1 / 20000.0],
                                 rel=1e-12)
    wider = C.normalisation([sc.uavs[0].start], [sc.uavs[0].target], n_waypoints=10, samples=10,
                            z_max_m=500.0, cone_reach_m=2000.0, terms=COST_TERMS.extended(ABOVE))
    assert wider[0] == k[0] + [1 / 5000.0]


@pytest.fixture(scope="module")
def planned():
    return plan(Scenario.paper_case(1), "gwo", 10, 6, seed=0)


def test_a_new_term_is_one_row_and_its_function(planned):
    table = COST_TERMS.extended(ABOVE, LOW)
    assert table.path_names == ("fuel", "angle", "height", "threat", "above")
    assert table.breakdown_type._fields == ("fuel", "angle", "height", "threat", "above", "single",
                                            "coop", "t_lo", "t_hi", "total", "collision", "no_fly",
                                            "envelope", "low")
    base = planned.problem
    sc = base.scenario
    k = C.normalisation([u.start for u in sc.uavs], [u.target for u in sc.uavs],
                        n_waypoints=sc.n_waypoints, samples=sc.samples_per_segment,
                        z_max_m=sc.space[2], cone_reach_m=1.0, terms=table)
    scale = torch.cat([base.params.scale, base.params.scale.new_tensor(k)[:, 4:]], -1)
    problem = copy.copy(base)
    problem.params = dataclasses.replace(base.params, terms=table, scale=scale)

    paths = planned.paths
    was, cost = base.evaluate(paths), problem.evaluate(paths)
    # the new term, computed by its function; the others as before, bit for bit
    above = (paths[..., 1:-1, 2] - TOP_M).clamp(min=0.0).sum(-1)
    assert torch.equal(cost.above, above) and above.sum() > 0
    for name in was._fields:
        if name not in ("single", "total"):
            assert torch.equal(getattr(cost, name), getattr(was, name)), name
    wp = paths[..., 1:-1, :]
    agl = wp[..., 2] - base.surface.height(wp[..., 0], wp[..., 1])
    assert torch.equal(cost.low, (60.0 - agl).clamp(min=0.0).sum(-1))
    # it is weighted into each UAV's single cost with its own weight and k, and the penalty added
    extra = 0.5 * scale[:, 4] * above + C.collision_penalty(cost.low)
    assert torch.allclose(cost.single, was.single + extra, rtol=1e-6, atol=1e-6)
    assert torch.allclose(cost.total, was.total + extra.mean(-1), rtol=1e-6, atol=1e-6)

    # the contributions gain it and still add up to the total, the penalties aside
    parts = problem.contributions(cost)
    assert list(parts) == ["fuel", "angle", "height", "threat", "above", "coop"]
    assert list(parts) == list(table.contribution_labels)
    assert torch.allclose(parts["above"], (0.5 * scale[:, 4] * above).mean(-1))
    penalties = sum(C.collision_penalty(getattr(cost, n)) for n in table.penalty_names
                    if n != "no_fly").mean(-1)
    assert torch.allclose(sum(parts.values()) + penalties, cost.total, rtol=1e-6, atol=1e-6)

    # and the report
    rec = plan_record(dataclasses.replace(planned, cost=cost, problem=problem), case=1)
    assert rec["cost"]["above"] == pytest.approx(above.sum().item())
    assert rec["cost"]["low"] == pytest.approx(cost.low.sum().item())
    assert rec["cost"]["units"]["above"] == "m above the top, summed"
    assert [u["cost"]["above_m"] for u in rec["uavs"]] == above.tolist()
    assert list(rec["uavs"][0]["cost"]) == ["single", "fuel_m", "angle_rad", "height_m", "threat",
                                             "above_m", "collision_m", "no_fly_m", "envelope_m", "low_m"]
    line = next(x for x in format_plan(rec, table).splitlines() if x.startswith("Cost:"))
    assert f"| threat {rec['cost']['threat']:.4g} | above {rec['cost']['above']:.4g} m | coop" in line
    assert "above" not in format_plan(rec) and "low" not in line


def test_the_model_report_keeps_its_keys(planned):
    rec = plan_record(planned, case=1)
    assert list(rec["cost"]) == ["total", "fuel", "angle", "height", "threat", "coop", "collision",
                                 "no_fly", "envelope", "units"]
    assert list(rec["uavs"][0]["cost"]) == ["single", "fuel_m", "angle_rad", "height_m", "threat",
                                             "collision_m", "no_fly_m", "envelope_m"]
    assert rec["cost"]["fuel"] == planned.cost.fuel.double().sum().item()
    assert rec["cost"]["collision"] == planned.cost.collision.sum().item()
    c = rec["cost"]
    assert (f"Cost: total {c['total']:.5g} | fuel {c['fuel'] / 1000:.4g} km | angle {c['angle']:.4g} rad"
            f" | height {c['height']:.4g} m | threat {c['threat']:.4g} | coop {c['coop']:.4g}"
            ) in format_plan(rec).splitlines()


@pytest.mark.parametrize(("rows", "message"), [
    ((ABOVE, ABOVE), "rows: names must be unique, got above twice"),
    ((dataclasses.replace(COST_TERMS.fleet[0], name="sync"),), "rows: need exactly one fleet term"),
])
def test_a_table_refuses_a_bad_set_of_rows(rows, message):
    with pytest.raises(ValueError, match=message):
        COST_TERMS.extended(*rows)


@pytest.mark.parametrize(("change", "message"), [
    ({"name": "total"}, "name: 'total' is a field of the result types"),
    ({"name": "2x"}, "name: must be an identifier"),
    ({"normaliser": None}, "above.normaliser: a path term needs normaliser"),
    ({"kind": "penalty"}, "above.normaliser: a penalty term takes no normaliser"),
    ({"kind": "sum"}, "above.kind: must be 'path', 'fleet' or 'penalty', got 'sum'"),
    ({"applies": bool}, "above.applies: only a penalty term is skipped"),
])
def test_a_row_refuses_bad_fields(change, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(ABOVE, **change)


def test_params_refuse_a_scale_of_another_table():
    params = PlanningProblem(Scenario.paper_case(1)).params
    with pytest.raises(ValueError, match=r"scale: expected shape \(3, 5\), one column per path term "
                                         r"\(fuel, angle, height, threat, above\), got \(3, 4\)"):
        dataclasses.replace(params, terms=COST_TERMS.extended(ABOVE))
    with pytest.raises(ValueError, match="length: must name a path term"):
        TermTable(COST_TERMS.rows, length="coop")
