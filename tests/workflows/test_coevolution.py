"""The co-evolution loop over any cooperative problem: a toy separable problem whose parts are
blocks of coordinates converges, and neither the chunk length nor a stop changes what it computes."""

import pytest
import torch

from torchiso.core.stop import StopFlag
from torchiso.problems import CooperativeProblem
from torchiso.workflows.coevolution import CoEvolution


class BlockSphere:
    """``sum((z - c)^2)`` over ``P`` blocks of ``D`` coordinates; a candidate of block ``p`` is
    scored by the whole vector it makes with the other blocks' representatives."""

    def __init__(self, parts: int = 3, dim: int = 4) -> None:
        self.parts, self.dim = parts, dim
        self.centre = torch.linspace(-2.0, 2.0, parts * dim).reshape(parts, dim)
        self.calls: list[bool] = []  # whether each call had representatives

    @property
    def n_parts(self) -> int:
        return self.parts

    def bounds(self):
        return torch.full((self.parts, self.dim), -5.0), torch.full((self.parts, self.dim), 5.0)

    def fitness(self, x, representatives):
        self.calls.append(representatives is not None)
        own = ((x - self.centre[:, None, :]) ** 2).sum(-1)  # (*batch, P, N)
        if representatives is None:
            return own, None
        rep = ((representatives - self.centre) ** 2).sum(-1)  # (*batch, P)
        others = rep.sum(-1, keepdim=True) - rep  # the other blocks' share
        return own + others[..., None], rep.sum(-1, keepdim=True).expand_as(rep).clone()


def run(chunk_size=None, iters=60, stop=None, runs=None, **kw):
    loop = CoEvolution(BlockSphere(), "iso", 20, iters, runs=runs, seed=3, chunk_size=chunk_size,
                       stop=stop, **kw)
    stopped = loop.run()
    return loop, stopped


def test_the_toy_problem_is_a_cooperative_problem_and_converges():
    assert isinstance(BlockSphere(), CooperativeProblem)
    loop, stopped = run()
    assert not stopped and loop.generation == 60
    best = loop.representatives  # (P, D)
    total = ((best - loop.problem.centre) ** 2).sum().item()
    assert total < 1e-2  # a random start is ~ 100 on average
    # the fresh score of the stored bests is the total of the representatives, for every part
    _, fresh = loop.fitness(loop.optimizer.ask())
    torch.testing.assert_close(fresh, torch.full((3,), total))


def test_one_call_per_round_and_two_in_the_first():
    loop = CoEvolution(BlockSphere(), "gwo", 10, 3, seed=0)
    loop.run()
    assert loop.problem.calls == [False, True, True, True]


@pytest.mark.parametrize("chunk_size", [1, 3, 7])
def test_chunks_do_not_change_a_bit(chunk_size):
    whole, _ = run(iters=15, runs=2)
    chunked, _ = run(chunk_size=chunk_size, iters=15, runs=2)
    assert torch.equal(whole.optimizer.best_x, chunked.optimizer.best_x)
    assert torch.equal(whole.optimizer.history, chunked.optimizer.history)
    assert chunked.chunk_size == chunk_size and whole.chunk_size is None


def test_a_memory_budget_sets_the_chunk_length():
    loop = CoEvolution(BlockSphere(), "iso", 20, 2, max_memory=1000, bytes_per_item=300.0)
    assert loop.chunk_size == 3
    with pytest.raises(ValueError, match="max_memory needs bytes_per_item"):
        CoEvolution(BlockSphere(), "iso", 20, 2, max_memory=1000)
    with pytest.raises(ValueError, match="chunk_size must be a positive integer, got 0"):
        CoEvolution(BlockSphere(), "iso", 20, 2, chunk_size=0)


def test_a_stop_request_ends_the_run_after_the_running_generation():
    flag = StopFlag()
    loop = CoEvolution(BlockSphere(), "iso", 20, 50, seed=3, stop=flag)
    loop.register_generation_hook(lambda lp: flag.request("enough") if lp.generation == 4 else None)
    assert loop.run() is True and loop.generation == 4 and flag.reason == "enough"
    full, _ = run(iters=50)
    # what it found is the uninterrupted run's after four generations
    assert torch.equal(loop.optimizer.history, full.optimizer.history[:4])


def test_state_dict_continues_bit_for_bit():
    full, _ = run(iters=12)
    first = CoEvolution(BlockSphere(), "iso", 20, 12, seed=3)
    for _ in range(5):
        first.step()
    second = CoEvolution(BlockSphere(), "iso", 20, 12, seed=3)
    second.load_state_dict(first.state_dict())
    assert second.run() is False
    assert torch.equal(second.optimizer.best_x, full.optimizer.best_x)
    assert torch.equal(second.optimizer.history, full.optimizer.history)
