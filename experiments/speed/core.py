"""Speed of the optimizer core on this machine.

    python experiments/speed/core.py [--threads 1,2] [--skip-protocol]

Prints, for each torch thread count: one generation of each algorithm at N = 10,000, D = 30
(median of repeated steps), and the wall time of the whole Table 3 protocol (4 algorithms x 4
functions x 30 runs x 500 generations, D = 30).
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

import torchiso
from torchiso.problems.benchmarks import FUNCTIONS
from torchiso.studies.table3 import run_study


def generation_ms(alg: str, n: int, d: int, repeats: int = 30) -> float:
    fn = FUNCTIONS["f1"]
    opt = torchiso.get_algorithm(alg)(fn.low, fn.high, n, iters=500, dim=d, seed=0)
    for _ in range(3):
        opt.step(fn)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        opt.step(fn)
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--skip-protocol", action="store_true")
    args = ap.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads available")
    for threads in [int(t) for t in args.threads.split(",")]:
        torch.set_num_threads(threads)
        row = {a: generation_ms(a, 10_000, 30) for a in ("iso", "so", "gwo", "pso")}
        cells = ", ".join(f"{a} {ms:.2f} ms" for a, ms in row.items())
        print(f"[{threads} thread(s)] one generation at N=10,000 D=30 (f1 included): {cells}")
        if not args.skip_protocol:
            t = time.perf_counter()
            run_study()
            print(f"[{threads} thread(s)] Table 3 protocol (4 x 4 x 30 runs x 500 gens): "
                  f"{time.perf_counter() - t:.2f} s")


if __name__ == "__main__":
    main()
