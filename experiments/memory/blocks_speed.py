"""Seconds of one update in row blocks against the same update as one block, side by side.

Paper case 3's shape (6 UAVs, D = 20, float32, CPU, one thread) at 10^6 individuals per UAV, and
one run of 10^6 x 30 (the speed report's largest ISO generation); the cheap objective
``x[..., 0]``, so that the seconds are the optimizer's. For each algorithm both optimizers are
built from the same seed, and their generations alternate (blocks, one block, blocks, ...), so
that a change in the machine's load falls on both.

    python experiments/memory/blocks_speed.py [--algorithms iso gwo ...] [--repeats 3]

Prints a Markdown table (blocks seconds, one-block seconds, ratio) and appends JSON lines to
``blocks_speed.jsonl``.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import statistics
import time
from pathlib import Path

import torch

from torchiso.algorithms.registry import get_algorithm

HERE = Path(__file__).parent
ALGORITHMS = ("iso", "so", "gwo", "pso", "de", "cgwo", "cmaes", "sep-cmaes")
SHAPES = {"case 3 (6 x 10^6 x 20)": ((6,), 1_000_000, 20), "10^6 x 30": ((), 1_000_000, 30)}


def timed_generation(opt) -> float:
    start = time.perf_counter()
    opt.step(lambda x: x[..., 0])
    return time.perf_counter() - start


def compare(alg: str, batch: tuple[int, ...], n: int, d: int, repeats: int) -> dict:
    cls = get_algorithm(alg)
    lo, hi = torch.zeros(*batch, d), torch.ones(*batch, d)
    blocked = cls(lo, hi, n, iters=repeats + 2, batch_shape=batch, seed=0)
    whole = cls(lo, hi, n, iters=repeats + 2, batch_shape=batch, seed=0, block_rows=2 * n)
    for opt in (blocked, whole):  # the initial population: not an update
        opt.step(lambda x: x[..., 0])
    times: dict[str, list[float]] = {"blocks": [], "one block": []}
    for _ in range(repeats):
        times["blocks"].append(timed_generation(blocked))
        times["one block"].append(timed_generation(whole))
    rows = blocked.block_rows
    del blocked, whole
    gc.collect()
    med = {k: statistics.median(v) for k, v in times.items()}
    return {"algorithm": alg, "batch": list(batch), "n": n, "dim": d, "block_rows": rows,
            "blocks_s": round(med["blocks"], 3), "one_block_s": round(med["one block"], 3),
            "ratio": round(med["blocks"] / med["one block"], 3), "repeats": repeats,
            "load": os.getloadavg()[0]}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS))
    p.add_argument("--shapes", nargs="+", default=list(SHAPES), choices=list(SHAPES))
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    torch.set_num_threads(1)
    print("| shape | algorithm | rows per block | blocks s | one block s | ratio | load |")
    print("|---|---|---:|---:|---:|---:|---:|")
    with open(HERE / "blocks_speed.jsonl", "a") as log:
        for shape in args.shapes:
            batch, n, d = SHAPES[shape]
            for alg in args.algorithms:
                r = compare(alg, batch, n, d, args.repeats) | {"shape": shape}
                log.write(json.dumps(r) + "\n")
                print(f"| {shape} | {alg} | {r['block_rows']:,} | {r['blocks_s']:.2f} | "
                      f"{r['one_block_s']:.2f} | {r['ratio']:.2f} | {r['load']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
