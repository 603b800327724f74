"""Gradients through the planning cost: autograd-safe kernels when a gradient is asked for, the
in-place path otherwise; the smooth cost for polishing; the polish of a final plan."""

from __future__ import annotations

import pytest
import torch
from torch.func import grad, vmap

from torchiso.uav import PlanningProblem, Scenario
from torchiso.uav.planner import Planner


@pytest.fixture(scope="module")
def problem() -> PlanningProblem:
    return PlanningProblem(Scenario.paper_case(1), dtype=torch.float64)


def interior(problem: PlanningProblem, *shape: int, seed: int = 0) -> torch.Tensor:
    lo, hi = problem.bounds()
    g = torch.Generator().manual_seed(seed)
    u = torch.rand((*shape, *lo.shape), generator=g, dtype=torch.float64)
    return lo + (hi - lo) * (0.2 + 0.6 * u)


def test_gradcheck_objective(problem):
    x = interior(problem).requires_grad_(True)
    assert torch.autograd.gradcheck(problem.objective, (x,), eps=1e-4, atol=1e-6, rtol=1e-4)


def test_gradcheck_fleet_fitness(problem):
    x = interior(problem, 2, seed=1).transpose(0, 1).contiguous().requires_grad_(True)  # (U, 2, D)
    reps = interior(problem, seed=2)
    assert torch.autograd.gradcheck(lambda v: problem.fleet_fitness(v, reps), (x,), eps=1e-4,
                                    atol=1e-6, rtol=1e-4)


def test_func_grad_and_vmap_agree_with_autograd(problem):
    xs = interior(problem, 3, seed=3)
    expected = []
    for x in xs:
        x = x.clone().requires_grad_(True)
        problem.objective(x).backward()
        expected.append(x.grad)
    one = grad(problem.objective)(xs[0])
    many = vmap(grad(problem.objective))(xs)
    torch.testing.assert_close(one, expected[0], rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(many, torch.stack(expected), rtol=1e-10, atol=1e-12)


def test_both_paths_give_the_same_values(problem):
    x = interior(problem, 5, seed=4)
    with torch.no_grad():
        fast = problem.evaluate(problem.decode(x))
    slow = problem.evaluate(problem.decode(x.clone().requires_grad_(True)))
    for name in ("total", "fuel", "angle", "height", "threat", "collision"):
        torch.testing.assert_close(getattr(slow, name).detach(), getattr(fast, name),
                                   rtol=1e-12, atol=1e-9, msg=name)


def test_smooth_cost_equals_the_shipped_one_on_clear_paths_and_is_continuous(problem):
    x = interior(problem, 8, seed=5)
    with torch.no_grad():
        shipped = problem.evaluate(problem.decode(x))
        smooth = problem.evaluate(problem.decode(x), smooth=True)
    # clear of the smooth cost's margin (1 cm above the shipped one): the two costs agree exactly
    clear = smooth.collision.sum(-1) == 0
    assert clear.any() and (shipped.collision.sum(-1)[clear] == 0).all()
    torch.testing.assert_close(smooth.total[clear], shipped.total[clear], rtol=0, atol=0)
    # one waypoint of a clear fleet 1 mm under and 11 mm over the clearance: the shipped cost
    # steps by the collision step (averaged over the UAVs), the smooth one moves by millimetres
    k = int(clear.nonzero()[0])
    paths = problem.decode(x[k])
    wp = paths[0, 5]
    floor = problem.surface.height(wp[0], wp[1]) + problem.params.clearance_m
    under, over = paths.clone(), paths.clone()
    under[0, 5, 2] = floor - 1e-3
    over[0, 5, 2] = floor + 11e-3
    with torch.no_grad():
        step = problem.evaluate(under).total - problem.evaluate(over).total
        soft = (problem.evaluate(under, smooth=True).total
                - problem.evaluate(over, smooth=True).total)
    assert step.item() >= 1.0 / problem.n_uavs
    assert 0.0 < soft.item() < 1e-2


def test_polish_never_worse_and_improves_a_plan():
    sc = Scenario.paper_case(1)
    base = Planner(sc, "iso", 20, 30, runs=3, seed=0, dtype=torch.float64)
    before = base.run().cost.total.clone()
    polished = Planner(sc, "iso", 20, 30, runs=3, seed=0, dtype=torch.float64, polish=60)
    result = polished.run()
    assert torch.equal(result.history, base.history)  # the search itself is the same
    assert (result.cost.total <= before).all()
    assert (result.cost.total < before).any()
    assert result.polished is not None and result.polished.improved.any()
    # the representatives are the polished plan, scored by the shipped cost
    torch.testing.assert_close(result.problem.objective(result.best_x), result.cost.total)


def test_polish_argument_is_checked():
    with pytest.raises(ValueError, match="polish must be a number of steps >= 0, got -1"):
        Planner(Scenario.paper_case(1), "iso", 10, 5, polish=-1)
