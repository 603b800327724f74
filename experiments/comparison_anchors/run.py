"""The §3.3 comparison with the anchors: every registered algorithm (the paper's seven, iso-ti,
CMA-ES and its separable variant) on the paper's three cases, at the paper's budget and at equal
evaluations.

    python experiments/comparison_anchors/run.py                 # 30 runs on every case
    python experiments/comparison_anchors/run.py --runs 10 --cases 1,2

Two budgets, both with 50 individuals per UAV unless said:

* *paper*: 150 generations for every algorithm (``torchiso compare --algorithms all``). IGWO and SO
  then spend 2N evaluations per generation, twice the others (14 950 against 7 500 per UAV).
* *equal evaluations*: about 7 500 per UAV for all. IGWO and SO get 75 generations (7 450); CMA-ES
  and sep-CMA-ES keep their default population ``4 + floor(3 ln D)`` (12 at D = 20) for
  ``7500 / 12 = 625`` generations, the way CMA-ES is meant to run; the others are as in *paper*.

Writes ``data/case<k>.json`` (both budgets) and prints the tables of README.md.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from torchiso.algorithms.registry import ALGORITHMS
from torchiso.studies.comparison import run_comparison
from torchiso.studies.stats import mann_whitney_u
from torchiso.uav import Scenario
from torchiso.uav.problem import PlanningProblem

HERE = Path(__file__).resolve().parent
ITERS, POP = 150, 50
DOUBLE = ("igwo", "so")  # two evaluation rounds a generation
STRATEGIES = ("cmaes", "sep-cmaes")


def equal_evaluations(sc: Scenario, paper: dict, runs: int) -> dict:
    """The equal-evaluation study: the single-round algorithms' paper runs reused, the others rerun."""
    algs = dict(paper["algorithms"])
    half = run_comparison(sc, DOUBLE, runs=runs, iters=ITERS // 2, pop_size=POP)
    algs.update(half["algorithms"])
    dim = PlanningProblem(sc).dim
    lam = 4 + int(3 * math.log(dim))
    cma = run_comparison(sc, STRATEGIES, runs=runs, iters=ITERS * POP // lam, pop_size=lam)
    algs.update(cma["algorithms"])
    return {"scenario": sc.name, "dim_per_uav": dim, "cma_popsize": lam, "algorithms": algs}


def tables(study: dict) -> str:
    algs = study["algorithms"]
    best = min(algs, key=lambda a: algs[a]["mean"])
    lines = [f"| rank | algorithm | mean | std | best | worst | feasible | evals/UAV | s | "
             f"p vs ISO | p vs {best.upper()} |", "|---" * 11 + "|"]
    ranked = sorted(algs, key=lambda a: algs[a]["mean"])
    for k, a in enumerate(ranked, 1):
        r = algs[a]
        p_iso = "—" if a == "iso" else f"{mann_whitney_u(r['finals'], algs['iso']['finals'])[1]:.2g}"
        p_best = "—" if a == best else f"{mann_whitney_u(r['finals'], algs[best]['finals'])[1]:.2g}"
        lines.append(f"| {k} | {a} | {r['mean']:.4f} | {r['std']:.4f} | {r['best']:.4f} | "
                     f"{r['worst']:.4f} | {100 * r['feasible_share']:.0f}% | {r['evaluations_per_uav']} | "
                     f"{r['seconds']:.1f} | {p_iso} | {p_best} |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--cases", default="3,1,2")
    p.add_argument("--runs", type=int, default=30)
    args = p.parse_args()
    (HERE / "data").mkdir(exist_ok=True)
    for case in map(int, args.cases.split(",")):
        sc = Scenario.paper_case(case)
        t0 = time.perf_counter()
        paper = run_comparison(sc, list(ALGORITHMS), runs=args.runs, iters=ITERS, pop_size=POP)
        equal = equal_evaluations(sc, paper, args.runs)
        out = {"case": case, "runs": args.runs, "paper": paper, "equal": equal,
               "seconds": time.perf_counter() - t0}
        (HERE / "data" / f"case{case}.json").write_text(json.dumps(out, indent=1))
        print(f"## case {case} ({args.runs} runs, {out['seconds']:.0f} s)\n\npaper budget\n\n"
              f"{tables(paper)}\n\nequal evaluations\n\n{tables(equal)}\n", flush=True)


if __name__ == "__main__":
    main()
