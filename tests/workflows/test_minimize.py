"""minimize takes a Problem (its box and objective) as well as an objective and a box, and a stop
request ends it after the running generation with the result so far."""

import pytest
import torch

from torchiso import minimize
from torchiso.core.stop import StopFlag
from torchiso.problems import Problem


class ShiftedSphere:
    def __init__(self, dim: int = 5) -> None:
        self.centre = torch.linspace(-1.0, 1.0, dim)

    def bounds(self):
        return torch.full((5,), -4.0), torch.full((5,), 4.0)

    def objective(self, x):
        return ((x - self.centre) ** 2).sum(-1)


def test_a_problem_gives_the_box_and_the_objective():
    problem = ShiftedSphere()
    assert isinstance(problem, Problem)
    res = minimize(problem, algorithm="gwo", pop_size=20, iters=40, seed=1)
    lower, upper = problem.bounds()
    same = minimize(problem.objective, lower, upper, "gwo", 20, 40, seed=1)
    assert torch.equal(res.best_x, same.best_x) and torch.equal(res.history, same.history)
    assert res.best_f.item() < 1e-2


def test_a_problem_with_a_box_too_is_refused():
    with pytest.raises(ValueError, match="give no lower/upper"):
        minimize(ShiftedSphere(), -1.0, 1.0)
    with pytest.raises(ValueError, match="give the box, or a Problem"):
        minimize(lambda x: x.sum(-1))


@pytest.mark.parametrize("algorithm", ["iso", "so"])  # SO: two evaluation rounds a generation
def test_a_stop_request_ends_the_run_after_the_running_generation(algorithm):
    flag = StopFlag()

    def hook(opt):
        if opt.generation == 5:
            flag.request("enough")

    res = minimize(ShiftedSphere(), algorithm=algorithm, pop_size=20, iters=50, callback=hook,
                   stop=flag, polish=3)
    full = minimize(ShiftedSphere(), algorithm=algorithm, pop_size=20, iters=50)
    assert res.interrupted and res.optimizer.generation == 5 and res.polished is None
    assert torch.equal(res.history, full.history[:5])
    assert not full.interrupted
