"""One rank of the sharding tests (tests/workflows/test_distributed.py), started with torchrun's
environment variables: ``python dist_worker.py MODE OUT_DIR TIMEOUT``.

``same``: minimize with several algorithms and the planner on case 3, results saved per rank.
``raise`` / ``kill`` / ``hang``: rank 1's objective raises, kills its process, or stops answering
at the third generation; each surviving rank writes the one line it stopped with.
"""

import os
import signal
import sys
import time
from pathlib import Path

import torch

from torchiso import minimize
from torchiso.uav import Scenario
from torchiso.uav.planner import Planner
from torchiso.workflows import distributed

ALGORITHMS = ("iso", "so", "de", "pso", "cmaes")


def objective(x: torch.Tensor) -> torch.Tensor:
    return (x * x).sum(-1) + torch.cos(3.0 * x).sum(-1)


def same(out: Path) -> None:
    results = {}
    for alg in ALGORITHMS:
        r = minimize(objective, -5.0, 5.0, alg, pop_size=13, iters=6, dim=4, batch_shape=(2,), seed=3)
        results[alg] = {"best_x": r.best_x, "best_f": r.best_f, "history": r.history,
                        "state": r.optimizer.state.x}
    planner = Planner(Scenario.paper_case(3), "iso", 9, 4, runs=2, seed=1, chunk_size=4)
    res = planner.run()
    results["planner"] = {"best_x": res.best_x, "history": res.history, "total": res.cost.total,
                          "state": planner.population()}
    torch.save(results, out / f"same.{distributed.rank()}.{distributed.world_size()}.pt")


def faulty(mode: str) -> None:
    def f(x: torch.Tensor) -> torch.Tensor:
        if distributed.rank() == 1 and opt_generation[0] >= 3:
            if mode == "raise":
                raise ValueError("objective failed on purpose")
            if mode == "kill":
                os.kill(os.getpid(), signal.SIGKILL)
            time.sleep(3600)
        return objective(x)

    opt_generation = [0]

    def count(opt) -> None:
        opt_generation[0] = opt.generation

    minimize(f, -5.0, 5.0, "iso", pop_size=10, iters=50, dim=3, callback=count)


def main() -> None:
    mode, out, timeout = sys.argv[1], Path(sys.argv[2]), float(sys.argv[3])
    torch.set_num_threads(1)
    distributed.init("cpu", timeout)
    start = time.perf_counter()
    try:
        same(out) if mode == "same" else faulty(mode)
        line = "finished"
    except Exception as exc:
        line = f"{type(exc).__name__}: {exc}"
    (out / f"{mode}.{distributed.rank()}.txt").write_text(f"{time.perf_counter() - start:.2f}\n{line}")
    distributed.shutdown()


if __name__ == "__main__":
    main()
