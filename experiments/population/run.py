"""Does a larger population buy a better plan? Paper case 3, every paper algorithm, population per
UAV N in a few sizes, under three budgets:

- (a) equal generations (150 for every N);
- (b) equal evaluations per UAV (N=50 x 150 generations; larger N runs fewer generations, at
  least 1: the random initial population alone);
- (c) equal wall time: the seconds of N=500 x WALL_ITERS generations of each algorithm; every N,
  500 included, gets the generations that fit in it at its own seconds per generation, measured
  for all sizes of one algorithm back to back just before (the machine is shared: seconds
  measured minutes apart are under different loads).

    python experiments/population/run.py                     # the study (28 minutes here, 1 core)
    python experiments/population/run.py --report-only       # rebuild README tables and PNGs

Cells can run in several processes side by side, each with its own ``--results FILE``;
``--merge FILE ...`` then adds their cells to results.json (a cell already there is kept).

Writes experiments/population/results.json (after every cell, so a cut run keeps what it did),
README.md's tables (between the markers) and the PNGs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import torch

from torchiso import __version__
from torchiso.core.io import write_json_atomic
from torchiso.studies.comparison import DEFAULT_ALGORITHMS, run_comparison
from torchiso.uav import Scenario

HERE = Path(__file__).parent
RESULTS = HERE / "results.json"
BASE_N, BASE_ITERS, WALL_N = 50, 150, 500
# (c)'s wall time: that of N=500 x 30 generations. 150 (the N=500 column of (a)) was the first
# choice; on the shared 2-core machine (load 6-10) it would have taken about 13 minutes a size.
WALL_ITERS = 30


def cell(sc: Scenario, alg: str, n: int, iters: int, runs: int) -> dict[str, Any]:
    study = run_comparison(sc, [alg], runs=runs, iters=iters, pop_size=n, seed=0)
    r = study["algorithms"][alg]
    return {"alg": alg, "n": n, "iters": iters, "runs": runs, "mean": r["mean"], "std": r["std"],
            "best": r["best"], "feasible_share": r["feasible_share"], "seconds": r["seconds"],
            "seconds_per_generation": r["seconds"] / iters, "evaluations_per_uav": r["evaluations_per_uav"],
            "curve": r["curve"]}


def study(args: argparse.Namespace) -> None:
    torch.set_num_threads(1)
    sc = Scenario.paper_case(3)
    results = args.results
    data: dict[str, Any] = (json.loads(results.read_text()) if results.exists() and args.resume
                            else {"settings": {}, "cells": []})
    data["settings"] = {"case": 3, "seed": 0, "torch": torch.__version__, "torchiso": __version__,
                        "machine": platform.processor() or platform.machine(),
                        "threads": torch.get_num_threads(), "sizes": args.sizes,
                        "runs": args.runs, "runs_override": args.runs_override}
    done = {(c["budget"], c["alg"], c["n"]) for c in data["cells"]}

    def lookup(budget: str, alg: str, n: int) -> dict[str, Any] | None:
        return next((c for c in data["cells"] if (c["budget"], c["alg"], c["n"]) == (budget, alg, n)), None)

    def run(budget: str, alg: str, n: int, iters: int) -> dict[str, Any]:
        key = (budget, alg, n)
        if key in done:
            return next(c for c in data["cells"] if (c["budget"], c["alg"], c["n"]) == key)
        runs = args.runs_override.get(f"{budget}:{n}", args.runs)
        start = time.perf_counter()
        c = cell(sc, alg, n, iters, runs) | {"budget": budget, "load": os.getloadavg()[0]}
        data["cells"].append(c)
        write_json_atomic(results, data)
        print(f"{budget} {alg:>5} N={n:<6} iters={iters:<5} runs={runs:<3} mean={c['mean']:.4f} "
              f"feasible={c['feasible_share']:.0%} {time.perf_counter() - start:.1f} s "
              f"load {c['load']:.2f}", flush=True)
        return c

    def calibrate(alg: str) -> dict[int, float]:
        spg = {}
        for n in args.sizes:
            gens = max(2, min(20, round(2000 / n)))
            spg[n] = cell(sc, alg, n, gens, args.runs)["seconds_per_generation"]
        data.setdefault("calibration", {})[alg] = spg
        return spg

    for alg in args.algorithms:
        for n in args.equal_generation_sizes:
            run("a", alg, n, BASE_ITERS)
    for alg in args.algorithms:
        for n in args.sizes:
            run("b", alg, n, max(1, round(BASE_N * BASE_ITERS / n)))
    for alg in args.algorithms:
        if all(lookup("c", alg, n) for n in args.sizes):
            continue
        spg = calibrate(alg)
        for n in args.sizes:
            run("c", alg, n, max(1, round(spg[WALL_N] * WALL_ITERS / spg[n])))


def merge(paths: list[Path]) -> None:
    data = json.loads(RESULTS.read_text())
    have = {(c["budget"], c["alg"], c["n"]) for c in data["cells"]}
    for path in paths:
        for c in json.loads(path.read_text())["cells"]:
            if (c["budget"], c["alg"], c["n"]) not in have:
                data["cells"].append(c)
                have.add((c["budget"], c["alg"], c["n"]))
    write_json_atomic(RESULTS, data)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algorithms", nargs="+", default=list(DEFAULT_ALGORITHMS))
    p.add_argument("--sizes", nargs="+", type=int, default=[50, 500, 5000])
    p.add_argument("--equal-generation-sizes", nargs="+", type=int, default=[50, 500],
                   help="the sizes of (a); 5000 x 150 would take about 10 minutes an algorithm here "
                        "(10 runs, at the seconds per generation of (b))")
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--resume", action="store_true", help="keep the cells already in results.json")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--results", type=Path, default=RESULTS, help="the cells' file (default: results.json)")
    p.add_argument("--merge", nargs="+", type=Path, default=[], help="add these files' cells to results.json")
    args = p.parse_args()
    args.runs_override = {}
    if args.merge:
        merge(args.merge)
    elif not args.report_only:
        study(args)
    from report import report

    report(RESULTS, HERE)


if __name__ == "__main__":
    main()
