"""Bytes per individual of every algorithm's step, and of a whole planner run, on paper case 3's
shape (6 UAVs, D = 20, float32) at several populations per UAV.

Each measurement is a fresh process (``--one``): its resident memory before the optimizer is
built is the baseline; "resident" is what the run holds after the initial generation (population,
fitness, the algorithm's state), "peak" the process's high-water mark (``ru_maxrss``) over two more
generations; both per individual (``U x N``). The step alone runs on a cheap objective
(``x[..., 0]``), so its peak is the optimizer's; the planner runs the real fitness under
``max_memory``, so its peak is the step's or the evaluation chunk's, whichever is higher.

    python experiments/memory/run.py --sizes 100000 300000          # the step, every algorithm
    python experiments/memory/run.py --planner --sizes 100000         # whole planner runs
    python experiments/memory/run.py --source /path/to/other/tree     # the same on other code
    python experiments/memory/run.py --whole --label "one block"     # the update unblocked

``--whole`` runs every update as one block of the whole population (``block_rows`` past ``N``:
the memory of an update without blocks, on the same code); the default is the shape's blocks
(:mod:`torchiso.core.blocks`).

Prints one JSON line per measurement (results.jsonl collects them).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent
ALGORITHMS = ("iso", "so", "gwo", "pso", "de", "igwo", "cgwo", "cmaes", "sep-cmaes")
U, D = 6, 20


def rss() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def one(alg: str, n: int, planner: bool, max_memory: int, whole: bool = False) -> dict:
    import torch

    torch.set_num_threads(1)
    from torchiso.algorithms.registry import get_algorithm
    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner

    sc = Scenario.paper_case(3)
    blocks = {"block_rows": 2 * n} if whole else {}
    base = rss()
    start = time.perf_counter()
    if planner:
        p = Planner(sc, alg, n, 3, seed=0, max_memory=max_memory, **blocks)
        p.step()
        resident = rss() - base
        p.step()
        p.step()
    else:
        opt = get_algorithm(alg)(torch.zeros(U, D), torch.ones(U, D), n, iters=3, batch_shape=(U,), seed=0,
                                 **blocks)
        opt.step(lambda x: x[..., 0])
        resident = rss() - base
        opt.step(lambda x: x[..., 0])
        opt.step(lambda x: x[..., 0])
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - base
    individuals = U * n
    return {"algorithm": alg, "n_per_uav": n, "what": "planner" if planner else "step",
            "max_memory": max_memory if planner else None, "resident_bytes_per_individual":
            round(resident / individuals, 1), "peak_bytes_per_individual": round(peak / individuals, 1),
            "peak_mib": round(peak / 2**20, 1), "seconds": round(time.perf_counter() - start, 1)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS))
    p.add_argument("--sizes", nargs="+", type=int, default=[100_000, 300_000])
    p.add_argument("--planner", action="store_true")
    p.add_argument("--max-memory", type=int, default=256 * 2**20)
    p.add_argument("--source", default=str(HERE.parents[1]), help="the torchiso tree to measure")
    p.add_argument("--label", default="this tree")
    p.add_argument("--whole", action="store_true", help="every update as one block")
    p.add_argument("--one", nargs=2, metavar=("ALG", "N"), help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.one:
        print(json.dumps(one(args.one[0], int(args.one[1]), args.planner, args.max_memory, args.whole)))
        return
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": args.source}
    with open(HERE / "results.jsonl", "a") as log:
        for n in args.sizes:
            for alg in args.algorithms:
                cmd = [sys.executable, __file__, "--one", alg, str(n), "--max-memory", str(args.max_memory)]
                cmd += (["--planner"] if args.planner else []) + (["--whole"] if args.whole else [])
                done = subprocess.run(cmd, env=env,
                                      capture_output=True, text=True)
                if done.returncode:
                    print(f"{alg} N={n}: failed: {done.stderr.strip().splitlines()[-1]}", flush=True)
                    continue
                record = json.loads(done.stdout) | {"code": args.label, "load": os.getloadavg()[0]}
                log.write(json.dumps(record) + "\n")
                print(json.dumps(record), flush=True)


if __name__ == "__main__":
    main()
