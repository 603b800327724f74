"""CMA-ES speed: one generation (ask, a sphere, tell) of the batched CMA-ES beside ISO and beside
EvoTorch's CMA-ES, at the UAV case-3 shape and at a large population; memory per batch entry.

    python experiments/cmaes_speed/run.py          # prints the tables of README.md, writes data.json

Shapes (batch x population x D): the case-3 planner's, ``6 x 50 x 20`` (one sub-population per
UAV) and ``1 x 10000 x 30``. Every timing is the median of ``REPEATS`` generations after warm-up,
all in this one run, so the ratios compare; absolute times depend on the machine's load. The
objective is the sphere, so the times are the algorithms' own cost.

EvoTorch's CMA-ES is one distribution per searcher (unbatched), so the ``6 x 50 x 20`` row is six
searchers stepped one after another, as a user of EvoTorch would plan six UAVs, and its time is
the sum; ``1 x 10000 x 30`` is one searcher. Both evaluate through a vectorized ``Problem``.
EvoTorch's ``limit_C_decomposition`` (the default, like ours) decomposes ``C`` lazily too.
"""

from __future__ import annotations

import json
import logging
import os
import platform
import statistics
import time
from pathlib import Path

import torch

import torchiso

HERE = Path(__file__).resolve().parent
REPEATS, WARMUP = 30, 5


def sphere(x: torch.Tensor) -> torch.Tensor:
    return ((x - 1.0) ** 2).sum(-1)


def time_ours(alg: str, batch: int, pop: int, dim: int) -> float:
    opt = torchiso.get_algorithm(alg)(-5.0, 5.0, pop, iters=10_000, dim=dim, batch_shape=(batch,), seed=0)
    times = []
    for k in range(WARMUP + REPEATS):
        t0 = time.perf_counter()
        opt.step(sphere)
        if k >= WARMUP:
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def time_evotorch(batch: int, pop: int, dim: int) -> float | None:
    try:
        from evotorch import Problem
        from evotorch.algorithms import CMAES
    except ImportError:
        return None
    logging.getLogger("evotorch").setLevel(logging.WARNING)
    searchers = []
    for b in range(batch):
        prob = Problem("min", sphere, solution_length=dim, initial_bounds=(-5.0, 5.0), vectorized=True,
                       seed=b)
        searchers.append(CMAES(prob, stdev_init=3.0, popsize=pop))
    times = []
    for k in range(WARMUP + REPEATS):
        t0 = time.perf_counter()
        for s in searchers:
            s.step()
        if k >= WARMUP:
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def state_bytes(alg: str, pop: int, dim: int, batch: int = 4) -> float:
    """Bytes of the optimizer's state (every tensor of ``state_dict``) per batch entry."""
    opt = torchiso.get_algorithm(alg)(-5.0, 5.0, pop, iters=100, dim=dim, batch_shape=(batch,), seed=0)
    for _ in range(3):
        opt.step(sphere)
    sd = opt.state_dict()
    tensors = [*sd["state"].values(), *sd["best"].values(), *sd["history"]]
    return sum(t.numel() * t.element_size() for t in tensors if isinstance(t, torch.Tensor)) / batch


def main() -> None:
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    shapes = [(6, 50, 20), (1, 10_000, 30)]
    rows = []
    for batch, pop, dim in shapes:
        row = {"shape": f"{batch} x {pop} x {dim}",
               "iso_ms": 1e3 * time_ours("iso", batch, pop, dim),
               "cmaes_ms": 1e3 * time_ours("cmaes", batch, pop, dim),
               "sep_cmaes_ms": 1e3 * time_ours("sep-cmaes", batch, pop, dim)}
        evo = time_evotorch(batch, pop, dim)
        row["evotorch_cmaes_ms"] = None if evo is None else 1e3 * evo
        rows.append(row)
        print(row, flush=True)
    memory = {alg: {f"pop {pop}": state_bytes(alg, pop, 120) for pop in (16, 50)}
              for alg in ("iso", "cmaes", "sep-cmaes")}
    out = {"torch": torch.__version__, "threads": torch.get_num_threads(), "machine": platform.machine(),
           "load_average": os.getloadavg(), "repeats": REPEATS, "rows": rows,
           "state_bytes_per_entry_D120": memory}
    (HERE / "data.json").write_text(json.dumps(out, indent=1))
    print("| shape (batch x N x D) | ISO ms | CMA-ES ms | sep-CMA-ES ms | EvoTorch CMA-ES ms | "
          "CMA-ES / ISO | EvoTorch / CMA-ES |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        evo = r["evotorch_cmaes_ms"]
        ratio = "—" if evo is None else f"{evo / r['cmaes_ms']:.1f}"
        print(f"| {r['shape']} | {r['iso_ms']:.2f} | {r['cmaes_ms']:.2f} | {r['sep_cmaes_ms']:.2f} | "
              f"{'—' if evo is None else f'{evo:.2f}'} | {r['cmaes_ms'] / r['iso_ms']:.1f} | "
              f"{ratio} |")
    print("\nstate per batch entry at D = 120 (kB):",
          {a: {k: round(v / 1024, 1) for k, v in m.items()} for a, m in memory.items()})
    print(f"load average {os.getloadavg()}")


if __name__ == "__main__":
    main()
