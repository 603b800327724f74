"""Sharded evaluation across processes (torchiso.workflows.distributed): two gloo ranks on this
machine give bit for bit the single-process run, and a rank that raises, dies or stops answering
stops every rank with one line within the timeout."""

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from torchiso.workflows import distributed

WORKER = Path(__file__).with_name("dist_worker.py")
ROOT = Path(__file__).parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rank_env(rank: int, world: int, port: int) -> dict[str, str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    if world > 1:
        env |= {"RANK": str(rank), "LOCAL_RANK": str(rank), "WORLD_SIZE": str(world),
                "LOCAL_WORLD_SIZE": str(world), "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port)}
    return env


def launch(mode: str, out: Path, timeout: float, *, reference: bool = False) -> list[subprocess.Popen]:
    """Two ranks of ``mode`` (and a single-process reference run beside them)."""
    port = free_port()
    procs = [subprocess.Popen([sys.executable, str(WORKER), mode, str(out), str(timeout)],
                              env=rank_env(r, 2, port)) for r in range(2)]
    if reference:
        procs.append(subprocess.Popen([sys.executable, str(WORKER), mode, str(out), str(timeout)],
                                      env=rank_env(0, 1, port)))
    return procs


def wait(procs: list[subprocess.Popen], seconds: float, *, until: int | None = None) -> None:
    """Wait for the processes (the first ``until`` of them), then kill what still runs."""
    deadline = time.monotonic() + seconds
    try:
        for p in procs[:until]:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()


def test_two_ranks_equal_one_process_bit_for_bit(tmp_path):
    wait(launch("same", tmp_path, 30.0, reference=True), 120)
    one = torch.load(tmp_path / "same.0.1.pt")
    for rank in range(2):
        two = torch.load(tmp_path / f"same.{rank}.2.pt")
        assert set(two) == set(one)
        for run, fields in one.items():
            for name, value in fields.items():
                assert torch.equal(two[run][name], value), f"rank {rank}: {run} {name} differs"


@pytest.mark.parametrize("mode", ["raise", "kill", "hang"])
def test_a_failing_rank_stops_every_rank(tmp_path, mode):
    timeout = 3.0
    procs = launch(mode, tmp_path, timeout)
    wait(procs, 60, until=1)  # a hanging rank 1 never ends by itself
    lines = (tmp_path / f"{mode}.0.txt").read_text().splitlines()
    seconds, message = float(lines[0]), lines[1]
    assert len(lines) == 2
    assert message.startswith("DistributedError: rank 0 of 2:"), message
    if mode == "raise":  # known at once through the exchange, no timeout waited
        assert "rank 1 failed" in message
        assert (tmp_path / "raise.1.txt").read_text().splitlines()[1] == (
            "ValueError: objective failed on purpose")
    else:
        assert "the fitness exchange failed" in message
    if mode == "hang":
        assert seconds >= timeout - 0.5
    assert seconds < timeout + 20


def test_shard_sizes_follow_tensor_split():
    for m in (1, 5, 13, 64):
        for p in (1, 2, 3, 7):
            assert distributed.shard_sizes(m, p) == [len(t) for t in torch.arange(m).tensor_split(p)]


def test_without_a_group_evaluate_is_the_function():
    assert not distributed.active() and distributed.is_main() and distributed.world_size() == 1
    x = torch.rand(2, 5, 3)
    assert torch.equal(distributed.evaluate(lambda c: c.sum(-1), x), x.sum(-1))
    with pytest.raises(ValueError, match="timeout"):
        distributed.init("cpu", 0)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_kernels_give_each_candidate_the_same_value_in_any_shard(dtype):
    """What sharding relies on, kernel by kernel: the planner's fitness and single-path costs and
    the Table 1 functions, on shards of odd sizes, equal the whole evaluation bit for bit."""
    from torchiso.problems.benchmarks import griewank, rastrigin, schwefel_2_22, sphere
    from torchiso.uav import Scenario
    from torchiso.uav.problem import PlanningProblem

    base = PlanningProblem(Scenario.paper_case(3), dtype=dtype)
    lo, hi = base.bounds()
    g = torch.Generator().manual_seed(0)
    x = lo.unsqueeze(-2) + (hi - lo).unsqueeze(-2) * torch.rand((2, 6, 1001, lo.shape[-1]), generator=g,
                                                                 dtype=dtype)
    reps = x[..., 0, :]
    # the planner pins one route for a run (torch, or the fused kernel from 4096 paths, which the
    # whole batch of 12,012 paths reaches and a shard of 4,004 does not): each must be shard-free
    kernels = [sphere, schwefel_2_22, rastrigin, griewank]
    for problem in (base.routed(False), base.routed(True)):
        kernels += [lambda c, p=problem: p.fleet_fitness(c, reps), problem.single_costs]
    for fn in kernels:
        whole = fn(x)
        for parts in (2, 3, 7):
            assert torch.equal(torch.cat([fn(c) for c in x.tensor_split(parts, dim=-2)], dim=-1), whole)
