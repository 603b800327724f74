"""Table 1 functions (D = 30, 30 runs, pop 30, 500 iterations) for the §3.3 baselines.

Usage: ``python experiments/table3/table1_extra.py [alg ...]`` (default: de igwo cgwo). Prints the mean,
std and best of the 30 final best values and the wall time per run (the 30 runs are one batch, so
this is the batch's time / 30). PSO is run as in §3.3 (``w_max = 0.96``).
"""

from __future__ import annotations

import sys

import torch

import torchiso
from torchiso.problems.benchmarks import FUNCTIONS

PARAMS = {"pso": {"w_max": 0.96}}


def main(algs: list[str]) -> None:
    torch.set_num_threads(1)
    print(f"{'alg':6s} {'fn':3s} {'mean':>11s} {'std':>11s} {'best':>11s} {'s/run':>7s} {'evals':>6s}")
    for alg in algs:
        for name, fn in FUNCTIONS.items():
            r = torchiso.minimize(fn, fn.low, fn.high, alg, 30, 500, dim=fn.dim, batch_shape=(30,),
                                  seed=0, **PARAMS.get(alg, {}))
            f = r.best_f.double()
            print(f"{alg:6s} {name:3s} {f.mean():11.4e} {f.std():11.4e} {f.min():11.4e} "
                  f"{r.seconds / 30:7.4f} {r.evaluations:6d}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or ["de", "igwo", "cgwo"])
