"""What ``plan --compile`` costs: the one-time compilation with a cold and a warm Inductor cache,
the time it saves per candidate evaluation, and how far its plan lies from eager's.

    python experiments/speed/compile_cost.py [--out experiments/speed/compile_cost.json]

Three configurations, each in a fresh subprocess (so no in-memory compile cache is shared):
``eager``, ``cold`` (``compile=True`` with a fresh, empty ``TORCHINDUCTOR_CACHE_DIR``) and ``warm``
(``compile=True`` again on the directory ``cold`` filled). Each runs

1. the default plan of case 3 (``torchiso plan --case 3``: GWO, 50 per UAV, 100 generations,
   seed 0, float32), timing every generation; the compiled runs report
   :class:`~torchiso.core.compile.CompileStats` (seconds of the calls that compiled, FX graph
   cache hits and misses);
   and the compiled fitness of its last population against the eager one;
2. after ``torch._dynamo.reset()``, ``LARGE_POP`` per UAV for ``LARGE_ITERS`` generations: the
   median of the generations after the compiling ones gives the seconds saved per candidate
   evaluation at a large population.

The parent compares each compiled plan with eager's (final cost, largest waypoint difference
relative to the plan's largest coordinate, first generation whose best cost differs) and derives the
break-even number of evaluations: compile seconds / seconds saved per evaluation.
The load average before and after is recorded: on a shared machine the timings are rough.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

LARGE_POP, LARGE_ITERS, COMPILING_GENERATIONS = 2000, 7, 2  # the first 2 generations compile
CASE, ALGORITHM, POP, ITERS, SEED = 3, "gwo", 50, 100, 0  # `torchiso plan --case 3`'s defaults


def _run_plan(pop: int, iters: int, compile: bool) -> dict:
    import torch

    from torchiso.uav import Scenario
    from torchiso.uav.planner import Planner

    start = time.perf_counter()
    planner = Planner(Scenario.paper_case(CASE), ALGORITHM, pop, iters, seed=SEED, compile=compile)
    seconds = []
    while planner.generation < iters:
        t = time.perf_counter()
        planner.step()
        seconds.append(time.perf_counter() - t)
    total = time.perf_counter() - start
    stats = getattr(planner.compile_stats, "__dict__", None)
    # the fitness of the last population, compiled (the graph already built) against eager
    x, reps = planner.population(), planner.optimizer.best_x
    eager = planner.problem.fitness(x, reps)[0]
    fitness = planner.coevolution.problem.fitness(x, reps)[0]  # the compiled twin when compiling
    fitness_rel = ((fitness - eager).abs() / eager.abs()).max().item()
    out = {"pop": pop, "iters": iters, "wall_s": total, "generation_s": seconds,
           "steady_generation_s": statistics.median(seconds[COMPILING_GENERATIONS:]),
           "compile": stats, "fitness_max_relative_difference": fitness_rel,
           "cost": planner.cost.total.item(),
           "history": planner.history.tolist(), "paths": planner.best_paths().tolist()}
    torch._dynamo.reset()
    return out


def child(mode: str, threads: int) -> dict:
    import torch

    torch.set_num_threads(threads)
    compile = mode != "eager"
    return {"mode": mode, "default": _run_plan(POP, ITERS, compile),
            "large": _run_plan(LARGE_POP, LARGE_ITERS, compile)}


def _machine(threads: int) -> dict:
    import torch

    model = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text()
                  .splitlines() if line.startswith("model name")), platform.processor())
    return {"cpu": model, "cores": os.cpu_count(), "capability": torch.backends.cpu.get_cpu_capability(),
            "torch": torch.__version__, "python": platform.python_version(), "threads": threads}


def _compare(eager: dict, other: dict) -> dict:
    import torch

    pe, po = torch.tensor(eager["paths"]), torch.tensor(other["paths"])
    he, ho = eager["history"], other["history"]
    first = next((g for g, (a, b) in enumerate(zip(he, ho, strict=True)) if a != b), None)
    return {"cost": other["cost"], "cost_relative_difference": abs(other["cost"] - eager["cost"])
            / eager["cost"],
            "max_waypoint_difference_m": (po - pe).abs().max().item(),
            "max_relative_difference": ((po - pe).abs().max() / pe.abs().max()).item(),
            "first_generation_differing": None if first is None else first + 1,
            "relative_difference_there": None if first is None else abs(ho[first] - he[first])
            / he[first]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="experiments/speed/compile_cost.json")
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads in each run (default 1: the machine is shared)")
    ap.add_argument("--child", choices=["eager", "cold", "warm"], help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        json.dump(child(args.child, args.threads), sys.stdout)
        return
    results, load = {}, [os.getloadavg()]
    started = time.strftime("%Y-%m-%d %H:%M:%S")
    with tempfile.TemporaryDirectory(prefix="torchiso-compile-cost-") as cache:
        env = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": cache}
        for mode in ("eager", "cold", "warm"):
            proc = subprocess.run([sys.executable, __file__, "--child", mode, "--threads",
                                   str(args.threads)], env=env, capture_output=True, text=True)
            if proc.returncode:
                sys.exit(f"{mode}: {proc.stderr.strip().splitlines()[-1]}")
            results[mode] = json.loads(proc.stdout)
            if mode == "cold":
                cache_bytes = sum(f.stat().st_size for f in Path(cache).rglob("*") if f.is_file())
            load.append(os.getloadavg())
            d = results[mode]["default"]
            print(f"{mode}: default plan {d['wall_s']:.1f} s, cost {d['cost']:.6f}, "
                  f"compile {d['compile']}, load {load[-1]}", flush=True)
    eager = results["eager"]
    saved = {m: (eager["large"]["steady_generation_s"] - results[m]["large"]["steady_generation_s"])
             / (LARGE_POP * 6) for m in ("cold", "warm")}
    summary = {}
    for m in ("cold", "warm"):
        comp = results[m]["default"]["compile"]
        summary[m] = {
            "compile_s": comp["seconds"], "cache": comp,
            "default_plan_wall_s": results[m]["default"]["wall_s"],
            "large_compile_s": results[m]["large"]["compile"]["seconds"],
            "steady_generation_s_default": results[m]["default"]["steady_generation_s"],
            "steady_generation_s_large": results[m]["large"]["steady_generation_s"],
            "saved_s_per_evaluation_large": saved[m],
            "break_even_evaluations": comp["seconds"] / saved[m] if saved[m] > 0 else None,
            "fitness_max_relative_difference": results[m]["default"]
            ["fitness_max_relative_difference"],
            "against_eager": _compare(eager["default"], results[m]["default"]),
        }
    report = {"machine": _machine(args.threads), "started": started, "loadavg": load,
              "plan": {"case": CASE, "algorithm": ALGORITHM, "pop": POP, "iters": ITERS,
                       "seed": SEED, "dtype": "float32", "uavs": 6},
              "large": {"pop": LARGE_POP, "iters": LARGE_ITERS},
              "cache_bytes_after_cold": cache_bytes,
              "eager": {"default_plan_wall_s": eager["default"]["wall_s"],
                        "cost": eager["default"]["cost"],
                        "steady_generation_s_default": eager["default"]["steady_generation_s"],
                        "steady_generation_s_large": eager["large"]["steady_generation_s"]},
              **summary}
    Path(args.out).write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps({k: v for k, v in report.items() if k not in ("cold", "warm")}, indent=1))
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
