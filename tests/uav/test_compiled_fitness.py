"""The compiled co-evolution fitness gives the values of the eager one, at rounding level, and
records what compiling it cost."""

import warnings

import pytest
import torch

from torchiso.core.box import Box
from torchiso.core.compile import maybe_compile
from torchiso.uav import PlanningProblem, Scenario


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_compiled_fleet_fitness_equals_eager(dtype, device):
    sc = Scenario.paper_case(3)
    pr = PlanningProblem(sc, dtype=dtype, device=device)
    box = Box(*pr.bounds())  # one box per UAV
    g = torch.Generator(device=device).manual_seed(0)
    x = box.uniform(40, g)  # (U, 40, D)
    reps = box.uniform(1, g).squeeze(-2)  # (U, D)
    eager = pr.fleet_fitness(x, reps)
    torch._dynamo.reset()
    with warnings.catch_warnings(record=True) as caught:
        # torch's own DeprecationWarnings while compiling are not errors here (the suite may run
        # with -W error::DeprecationWarning), and a fallback to eager is seen, not compared
        warnings.simplefilter("always")
        fn = maybe_compile(pr.fleet_fitness, True, dynamic=False)
        compiled = fn(x, reps)
    if any("running eagerly" in str(w.message) for w in caught):
        pytest.skip("torch.compile has no working backend here")
    stats = fn.compile_stats  # one graph, timed; the cache may be cold or warm here
    assert stats.graphs == 1 and stats.seconds > 0
    assert stats.cache in ("cold", "warm", "partly warm", "off")
    fn(x, reps)
    assert stats.graphs == 1  # a later call with the same shapes compiles nothing
    tol = dict(rtol=1e-5, atol=1e-6) if dtype == torch.float32 else dict(rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(compiled, eager, **tol)
    torch._dynamo.reset()


def test_a_compiled_planner_compiles_one_graph_for_every_round(device):
    from torchiso.uav.planner import Planner

    torch._dynamo.reset()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        p = Planner(Scenario.paper_case(3), "gwo", 10, 3, seed=0, device=device, compile=True)
        p.run()
    if any("running eagerly" in str(w.message) for w in caught):
        pytest.skip("torch.compile has no working backend here")
    # the first round (candidates alone, then against partners) and the later ones share it
    assert p.compile_stats.graphs == 1
    x, reps = p.population(), p.best_x
    compiled, eager = p.coevolution.problem.fitness(x, reps)[0], p.problem.fitness(x, reps)[0]
    torch.testing.assert_close(compiled, eager, rtol=1e-5, atol=1e-6)
    torch._dynamo.reset()
