"""Real terrain: the cost on the Jacksboro DEM beside the analytic terrain, and the example planned.

Usage: python experiments/real_terrain/run.py [--individuals 1500] [--compile] [--repeat 9] [--out FILE]

1. Fitness throughput (``PlanningProblem.fleet_fitness``, decoding included, paths per second,
   best of 5) in one process, eager (and compiled with ``--compile``): paper case 3 on the
   analytic terrain (6 UAVs, n = 10, m = 10, the cones of Table 4) beside the Jacksboro DEM
   with the same fleet size, n and m and no zones (the raster ground alone), and the
   ``examples/jacksboro.toml`` scenario as shipped (4 UAVs, n = 12, its m, two threat sites
   and one no-fly polygon).
2. Planning time: paper case 3, the DEM at case 3's sizes and the Jacksboro example with GWO
   (the command line's engine) and ISO (the Python ``plan``'s), 50 individuals, 100
   generations, seed 0, after a short warm-up plan of each, the scenarios interleaved
   ``--repeat`` times (a load change on a shared machine then falls on all): median seconds,
   and the median of each alternation's ratio to case 3; the
   example's dense check (ISO) and each UAV's range beside its straight line.
Writes ``experiments/real_terrain/results.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import platform
import statistics
import time
from pathlib import Path

import torch

from torchiso.core.compile import maybe_compile
from torchiso.core.io import write_json_atomic
from torchiso.uav import PlanningProblem, Scenario, check_plan
from torchiso.uav.planner import plan

HERE = Path(__file__).resolve().parent
EXAMPLE = HERE.parents[1] / "examples" / "jacksboro.toml"


def rate(problem: PlanningProblem, individuals: int, compiled: bool, repeat: int = 5) -> float:
    """Paths per second of the co-evolution fitness of ``individuals`` per UAV."""
    g = torch.Generator().manual_seed(0)
    lo, hi = problem.bounds()
    x = lo[:, None] + torch.rand(problem.n_uavs, individuals, problem.dim, generator=g) * (hi - lo)[:, None]
    rep = x[:, 0].clone()
    fn = maybe_compile(problem.fleet_fitness, compiled)
    fn(x, rep)  # warm up (and compile)
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(x, rep)
        best = min(best, time.perf_counter() - t0)
    return problem.n_uavs * individuals / best


def jacksboro_like_case3(example: Scenario) -> Scenario:
    """The DEM with paper case 3's fleet size, n and m, and no zones: six UAVs west to east."""
    (x0, y0, _), (x1, y1, _) = example.space_box
    uavs = []
    for u in range(6):
        y = y0 + 1000.0 + u * (y1 - y0 - 2000.0) / 5
        ends = []
        for x in (x0 + 1000.0, x1 - 1000.0):
            ground = float(example.terrain.grid.height(x, y))
            ends.append((x, y, ground + 100.0))
        uavs.append(dataclasses.replace(example.uavs[0], start=ends[0], target=ends[1],
                                        safe_altitude=150.0 + 50.0 * u))
    return dataclasses.replace(example, uavs=tuple(uavs), zones=(), n_waypoints=10,
                               samples_per_segment=10, name="Jacksboro DEM, case-3 sizes")


def planning_times(scenarios: dict[str, Scenario], engine: str, repeat: int) -> tuple[dict, dict]:
    """``({name: seconds of each plan}, {name: the last plan})``, the scenarios interleaved."""
    for sc in scenarios.values():
        plan(sc, engine, 50, 10, seed=0)  # warm-up
    seconds: dict[str, list[float]] = {name: [] for name in scenarios}
    last = {}
    for _ in range(repeat):
        for name, sc in scenarios.items():
            last[name] = plan(sc, engine, 50, 100, seed=0)
            seconds[name].append(last[name].seconds)
    return seconds, last


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--individuals", type=int, default=1500, help="individuals per UAV per call")
    ap.add_argument("--compile", action="store_true", help="also time the compiled fitness")
    ap.add_argument("--repeat", type=int, default=9, help="interleaved plans of each scenario")
    ap.add_argument("--out", default=str(HERE / "results.json"))
    args = ap.parse_args()

    case3 = Scenario.paper_case(3)
    example = Scenario.from_file(EXAMPLE)
    scenarios = {"paper case 3 (analytic)": case3,
                 "Jacksboro DEM, case-3 sizes, no zones": jacksboro_like_case3(example),
                 f"examples/jacksboro.toml (n {example.n_waypoints}, m {example.samples_per_segment}, "
                 "zones)": example}
    throughput = []
    for name, sc in scenarios.items():
        pb = PlanningProblem(sc)
        row = {"scenario": name, "uavs": sc.n_uavs, "n": sc.n_waypoints, "m": sc.samples_per_segment,
               "zones": len(sc.zones), "eager_paths_per_s": rate(pb, args.individuals, False)}
        if args.compile:
            try:
                row["compiled_paths_per_s"] = rate(pb, args.individuals, True)
            except Exception as exc:  # report, do not hide, a compile failure
                row["compiled_error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
        throughput.append(row)
        print(json.dumps(row))

    pair = {"paper case 3": case3, "examples/jacksboro.toml": example}
    timed = {"paper case 3": case3,
             "Jacksboro DEM, case-3 sizes": scenarios["Jacksboro DEM, case-3 sizes, no zones"],
             "examples/jacksboro.toml": example}
    timing, plans = [], {}
    for engine in ("gwo", "iso"):
        seconds, plans[engine] = planning_times(timed, engine, args.repeat)
        median = {name: statistics.median(s) for name, s in seconds.items()}
        # the ratio of each alternating pair, then their median: a change of load between pairs
        # (seen here) then moves neither side alone
        ratios = {name: statistics.median(e / c for c, e in zip(seconds["paper case 3"], s, strict=True))
                  for name, s in seconds.items() if name != "paper case 3"}
        row = {"engine": engine, "seconds": seconds, "median_s": median,
               "ratio": ratios["examples/jacksboro.toml"], "ratios": ratios}
        timing.append(row)
        print(json.dumps(row))

    runs = []
    for name, sc in pair.items():
        result = plans["iso"][name]
        report = check_plan(sc, result.paths)
        straight = [math.dist(u.start, u.target) / 1000.0 for u in sc.uavs]
        row = {"scenario": name, "seconds": result.seconds, "feasible": report["feasible"],
               "violations": report["violations"], "warnings": report["warnings"],
               "range_km": [u["length_m"] / 1000.0 for u in report["uavs"]],
               "straight_km": straight,
               "min_clearance_m": [u["min_clearance_m"] for u in report["uavs"]],
               "min_separation_m": report["min_separation_m"],
               "arrival_time_s": report["arrival_time_s"], "cost_total": result.cost.total.item()}
        runs.append(row)
        print(json.dumps(row))
    write_json_atomic(args.out, {
        "machine": {"python": platform.python_version(), "torch": torch.__version__,
                    "threads": torch.get_num_threads(), "processor": platform.processor()},
        "individuals_per_uav": args.individuals, "throughput": throughput,
        "planning_time": timing, "plans": runs})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
