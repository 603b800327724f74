"""Planner.state_dict / load_state_dict: a resumed planner continues bit for bit."""

import io

import pytest
import torch

from torchiso.uav import Scenario
from torchiso.uav.planner import Planner


def reloaded(state: dict) -> dict:
    buffer = io.BytesIO()
    torch.save(state, buffer)
    buffer.seek(0)
    return torch.load(buffer, weights_only=True)


@pytest.mark.parametrize("algorithm", ["iso", "so", "pso", "de", "gwo", "igwo", "cgwo"])
def test_saved_and_loaded_planner_continues_bit_for_bit(algorithm):
    sc = Scenario.paper_case(1)
    whole = Planner(sc, algorithm, 8, 12, runs=2, seed=3).run()
    first = Planner(sc, algorithm, 8, 12, runs=2, seed=3)
    for _ in range(5):
        first.step()
    second = Planner(sc, algorithm, 8, 12, runs=2, seed=3)
    second.load_state_dict(reloaded(first.state_dict()))
    resumed = second.run()
    for name in ("best_x", "paths", "history", "uav_history"):
        assert torch.equal(getattr(resumed, name), getattr(whole, name)), name
    assert all(torch.equal(a, b) for a, b in zip(resumed.cost, whole.cost, strict=True))
    assert resumed.evaluations == whole.evaluations


def test_a_state_saved_before_the_envelope_penalty_resumes_bit_for_bit():
    sc = Scenario.paper_case(1)
    whole = Planner(sc, "gwo", 8, 12, seed=3).run()
    first = Planner(sc, "gwo", 8, 12, seed=3)
    for _ in range(5):
        first.step()
    state = reloaded(first.state_dict())
    del state["last"]["envelope"]  # as a checkpoint of 0.2 holds it
    second = Planner(sc, "gwo", 8, 12, seed=3)
    second.load_state_dict(state)
    assert torch.equal(second.cost.envelope, torch.zeros_like(second.cost.single))
    resumed = second.run()
    assert torch.equal(resumed.paths, whole.paths) and torch.equal(resumed.history, whole.history)


@pytest.mark.parametrize(("other", "needle"), [
    (dict(problem=Scenario.paper_case(2)), "another scenario"),
    (dict(algorithm="gwo"), "algorithm 'iso'"),
    (dict(pop_size=9), "pop_size 8"),
    (dict(iters=13), "iters 12"),
    (dict(runs=3), "batch_shape"),
    (dict(dtype=torch.float64), "dtype 'float32'"),
])
def test_a_state_of_another_run_is_a_one_line_error(other, needle):
    settings = dict(problem=Scenario.paper_case(1), algorithm="iso", pop_size=8, iters=12, runs=2)
    saved = Planner(**settings, seed=0)
    saved.step()
    target = Planner(**{**settings, **other}, seed=0)
    with pytest.raises(ValueError, match=needle):
        target.load_state_dict(saved.state_dict())
